"""The accuracy-based classifier system's parameters: :class:`XCSConfig`, frozen and validated."""

from __future__ import annotations

from dataclasses import dataclass

from controllers._config import ValidatedConfig
from controllers.rules import MAX_BITS

#: Crossover operators of the GA (on the condition only: both parents share the action).
CROSSOVERS = ("uniform", "two_point")
#: Parent selection schemes of the GA.
SELECTIONS = ("tournament", "roulette")
#: The most action bits XCS accepts (its prediction array has ``2**action_bits`` entries).
MAX_ACTION_BITS = 12


@dataclass(frozen=True)
class XCSConfig(ValidatedConfig):
    """Parameters of one XCS (Wilson 1995; Butz & Wilson 2001); validated on construction,
    then immutable (derive variants with ``dataclasses.replace``).

    Names follow Butz & Wilson's "An algorithmic description of XCS"; the defaults are their
    standard values unless a field says otherwise. Payoffs are in the environment's units;
    only ``epsilon_0`` is relative (to ``payoff_range``), so one config serves the
    multiplexer (1000/0) and the robot (+1/-2) once ``payoff_range`` is set.

    Attributes:
        condition_bits: Bits of the detector message; a condition is one ternary string of
            this length (robot: 4..20, the 11-multiplexer: 11).
        action_bits: Bits of an action (robot motor message: 4; coordinators 2..6;
            multiplexer: 1); at most 12.
        population_size: N, the bound on the sum of numerosities (micro-classifiers). 800:
            Wilson's 11-multiplexer size; it also holds several copies of the robot's
            complete 4-bit, 16-action map.
        beta: Learning rate of prediction, error, action-set size and fitness (0.2).
        alpha: Accuracy fall-off beyond the error threshold (0.1).
        epsilon_0: Error threshold as a fraction of ``payoff_range``: a classifier whose
            error is below ``epsilon_0 * payoff_range`` is accurate (0.01, i.e. 1 % of the
            payoff range, B&W's 10 on a 1000 range).
        payoff_range: Difference between the largest and the smallest payoff (1000, the
            multiplexer's 1000/0; the robot's +1/-2 is 3). It only scales ``epsilon_0``.
        nu: Exponent of the accuracy fall-off (5).
        gamma: Discount of the next step's best prediction. 0 (default): single-step, each
            :meth:`~controllers.xcs.XCSClassifierSystem.reward` updates the action set at
            once; > 0: multi-step (the previous action set is paid ``r + gamma * max PA``
            when the next step has its prediction array; 0.71 is B&W's value).
        theta_ga: The GA runs in an action set when the numerosity-weighted mean time stamp
            of its classifiers is more than this many learning steps old (25).
        chi: Probability of crossover per GA invocation (0.8).
        crossover: ``"uniform"`` (each position exchanged with probability 1/2; default,
            xcsf's operator; 11-multiplexer after 30,000 steps: 1.00 on 25 of 25 seeds,
            two-point 24 of 25) or ``"two_point"`` (B&W's; it keeps runs of neighbouring
            bits, such as one modality's message, together).
        mu: Mutation probability per condition position and for the action (0.04); niche
            mutation: a position becomes ``#`` or the current input's bit.
        theta_del: Experience above which a low-fitness classifier's deletion vote grows
            (20).
        delta: A classifier whose fitness per micro-classifier is below ``delta`` times the
            population's mean has its deletion vote raised (0.1).
        theta_sub: Experience above which an accurate classifier may subsume (20).
        p_hash: Probability of ``#`` per position of a covering classifier (0.33).
        p_explr: Probability that a learning step explores (a uniformly random action among
            those in the match set) instead of taking the best one; every learning step
            updates. 1.0: learning steps are Wilson's explore problems, frozen steps his
            exploit problems (11-multiplexer: 1.00 on 25 of 25 seeds). B&W's mixed 0.5 gave
            0.993..1.00 with transient dips: an exploit step pays an overgeneral rule only
            when it is right, so it looks accurate and action-set subsumption lets it
            absorb accurate rules. A robot that must perform while learning wants about 0.1
            with ``do_as_subsumption`` off.
        theta_mna: Covering goes on until the match set holds at least this many distinct
            actions; 0 (default) means all the actions in use (``n_actions``).
        do_ga_subsumption: A parent that is accurate, experienced and more general absorbs
            its offspring (True).
        do_as_subsumption: The most general accurate experienced classifier of an action set
            absorbs the more specific ones (True).
        prediction_init: Prediction of a covering classifier, in payoff units (0.0; the
            first update replaces it, see the MAM technique).
        error_init: Error of a covering classifier (0.0).
        fitness_init: Fitness of a covering classifier (0.01; in (0, 1]).
        selection: GA parent selection: ``"tournament"`` (Butz, Sastry & Goldberg 2003;
            default) or ``"roulette"`` (fitness proportionate, Wilson 1995).
        tau: Tournament size as a fraction of the action set's numerosity (0.4).
        n_actions: Number of actions in use, 0..n-1 (at most ``2**action_bits``); 0 means
            all ``2**action_bits``.
    """

    condition_bits: int = 4
    action_bits: int = 4
    population_size: int = 800
    beta: float = 0.2
    alpha: float = 0.1
    epsilon_0: float = 0.01
    payoff_range: float = 1000.0
    nu: float = 5.0
    gamma: float = 0.0
    theta_ga: int = 25
    chi: float = 0.8
    crossover: str = "uniform"
    mu: float = 0.04
    theta_del: int = 20
    delta: float = 0.1
    theta_sub: int = 20
    p_hash: float = 0.33
    p_explr: float = 1.0
    theta_mna: int = 0
    do_ga_subsumption: bool = True
    do_as_subsumption: bool = True
    prediction_init: float = 0.0
    error_init: float = 0.0
    fitness_init: float = 0.01
    selection: str = "tournament"
    tau: float = 0.4
    n_actions: int = 0

    def _check(self) -> None:
        need = self._need
        need(1 <= self.condition_bits <= MAX_BITS, "condition_bits", f"use 1..{MAX_BITS} bits")
        need(
            1 <= self.action_bits <= MAX_ACTION_BITS,
            "action_bits",
            f"use 1..{MAX_ACTION_BITS} bits (the prediction array has 2**action_bits entries)",
        )
        need(
            1 <= self.population_size <= 1_000_000,
            "population_size",
            "use 1..1000000 micro-classifiers (B&W: 400 for the 6-, 800 for the 11-multiplexer)",
        )
        top = 1 << self.action_bits
        need(
            0 <= self.n_actions <= top,
            "n_actions",
            f"use 0 (all {top} actions of action_bits={self.action_bits}) or 1..{top}",
        )
        used = self.n_actions or top
        need(
            0 <= self.theta_mna <= used,
            "theta_mna",
            f"use 0 (all {used} actions in use) or 1..{used}",
        )
        mna = self.theta_mna or used
        need(
            self.population_size >= mna,
            "population_size",
            f"use at least {mna}, the distinct actions covering puts in every match set "
            f"(theta_mna, 0 = all {used} in use; or lower theta_mna): with fewer, covering "
            "deletes what it covered and never ends",
        )
        for name in ("beta", "alpha", "tau"):
            need(0.0 < getattr(self, name) <= 1.0, name, "use a value in (0, 1]")
        need(
            0.0 < self.epsilon_0 <= 1.0,
            "epsilon_0",
            "use a fraction of payoff_range in (0, 1] (B&W: 0.01)",
        )
        need(
            self.payoff_range > 0.0,
            "payoff_range",
            "use the positive difference between the largest and smallest payoff (e.g. 1000)",
        )
        need(self.nu > 0.0, "nu", "use a positive exponent (B&W: 5)")
        need(
            0.0 <= self.gamma < 1.0,
            "gamma",
            "use 0 (single-step) or a discount in (0, 1) for multi-step tasks",
        )
        for name in ("theta_ga", "theta_del", "theta_sub"):
            need(
                0 <= getattr(self, name) <= 2**62,
                name,
                "use a non-negative number of steps, at most 2**62",
            )
        for name in ("chi", "mu", "delta", "p_hash", "p_explr"):
            need(0.0 <= getattr(self, name) <= 1.0, name, "use a probability in [0, 1]")
        need(self.error_init >= 0.0, "error_init", "use a non-negative error (B&W: 0)")
        need(
            0.0 < self.fitness_init <= 1.0,
            "fitness_init",
            "use a fitness in (0, 1] (B&W: 0.01)",
        )
        need(self.crossover in CROSSOVERS, "crossover", f"use one of {CROSSOVERS}")
        need(self.selection in SELECTIONS, "selection", f"use one of {SELECTIONS}")

    @property
    def actions_used(self) -> int:
        """The number of actions in use (``n_actions``, or ``2**action_bits`` when 0)."""
        return self.n_actions or (1 << self.action_bits)

    @property
    def min_actions(self) -> int:
        """Distinct actions covering guarantees in a match set (``theta_mna``, 0 = all)."""
        return self.theta_mna or self.actions_used

    @property
    def error_threshold(self) -> float:
        """The error threshold in payoff units: ``epsilon_0 * payoff_range``."""
        return self.epsilon_0 * self.payoff_range
