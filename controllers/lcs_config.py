"""The strength-based LCS's parameters: :class:`LCSConfig`, frozen and validated."""

from __future__ import annotations

from dataclasses import dataclass

from controllers._config import ValidatedConfig
from controllers.rules import MAX_BITS

PAYMENTS = ("winner", "action_set")
EFFECTOR_CHOICES = ("max", "roulette")


@dataclass(frozen=True)
class LCSConfig(ValidatedConfig):
    """Parameters of one strength-based classifier system; validated on construction, then
    immutable (derive variants with ``dataclasses.replace``).

    The defaults suit the robot's light tasks and the multiplexer; the README's "Defaults
    and why" table has the measurements behind them.

    Attributes:
        condition_bits: Bits per condition (= per message on the list). Robot: 4 per modality.
        action_bits: Bits of the action part. Robot: 4 (the motor message ``d d d m``).
        population_size: Number of classifiers (the paper used 300).
        message_list_size: Capacity of the message list, detector messages included; 1 is
            the stimulus-response variant.
        n_conditions: Conditions per rule, all of which must be satisfied (paper: 2).
        ga_period: Learning cycles between two GA invocations.
        ga_replace: Offspring per GA invocation, each replacing one of the weakest
            classifiers (or a similar weak one under crowding); 0 disables the GA.
        initial_strength: Strength of the initial random classifiers.
        bid_coefficient: Fraction of strength bid (SCS's cbid).
        bid_specificity: Weight of specificity in the bid factor ``(1 - w) + w * spec``;
            0 bids on strength alone (SCS's ebid2 = 0).
        bid_noise: Relative standard deviation of the auction noise (a little exploration).
        bid_tax: Fraction of strength every matched classifier pays per cycle (SCS bid tax):
            never-rewarded matchers decay.
        life_tax: Fraction of strength every classifier pays per cycle.
        payment: ``"winner"`` (only the effector winner pays and is paid, SCS) or
            ``"action_set"`` (all matched external classifiers advocating the chosen action
            pay their bids and share the payoff, ZCS-like).
        effector_choice: ``"max"`` (highest noisy bid acts) or ``"roulette"``
            (bid-proportional).
        env_chain: Pay detector messages' shares to the previous cycle's action set (the
            environment as a link in the chain). For tasks where an action sets the stage
            for a later reward; call :meth:`ClassifierSystem.reset` at episode ends.
        internal_messages: Allow internal (classifier-to-classifier) messages where possible
            (``action_bits == condition_bits`` and ``message_list_size > 1``). Internal
            messages are tagged apart from detector messages, so a detector condition is
            never satisfied by an internal message.
        pass_through: Allow ``*`` in actions (bits copied from the matched message); only
            where ``action_bits == condition_bits``.
        p_internal: When internal messages are possible: probability that a new random
            classifier posts internal messages, and that each of its conditions after the
            first reads internal messages (``@``). Mutation then also flips both flags.
        p_negation: Probability that a new random condition is negated; when > 0, mutation
            also flips negation flags.
        p_wildcard: Probability of ``*`` per position of a new random classifier (with two
            conditions over one message a position is general only when both are ``*``).
        cover_wildcard: Probability of ``*`` per position of a covering classifier (ZCS: 0.33).
        cover_threshold: Covering also fires when the matching external classifiers' total
            strength is below this fraction of the mean strength (ZCS's phi); 0 turns this
            trigger off.
        p_crossover: Probability that a pair of parents is crossed (one point, whole rule).
        p_mutation: Per-position mutation probability (to one of the other two symbols).
        offspring_strength: Offspring strength as a fraction of the parents' mean strength.
        crowding_factor: 0 replaces the weakest; k > 0 uses De Jong crowding: for each
            offspring, the most similar of k weakest-of-``crowding_subpop`` draws is replaced.
        crowding_subpop: Draws per crowding trial.
        min_strength: Lower strength bound (> 0 so every classifier can still bid).
        max_strength: Upper strength bound.
    """

    condition_bits: int = 4
    action_bits: int = 4
    population_size: int = 300
    message_list_size: int = 1
    n_conditions: int = 2
    ga_period: int = 50
    ga_replace: int = 10
    initial_strength: float = 10.0
    bid_coefficient: float = 0.1
    bid_specificity: float = 0.0
    bid_noise: float = 0.05
    bid_tax: float = 0.01
    life_tax: float = 0.0
    payment: str = "winner"
    effector_choice: str = "max"
    env_chain: bool = False
    internal_messages: bool = True
    pass_through: bool = False
    p_internal: float = 0.5
    p_negation: float = 0.0
    p_wildcard: float = 0.5
    cover_wildcard: float = 0.33
    cover_threshold: float = 0.5
    p_crossover: float = 0.8
    p_mutation: float = 0.01
    offspring_strength: float = 0.5
    crowding_factor: int = 0
    crowding_subpop: int = 5
    min_strength: float = 0.01
    max_strength: float = 10000.0

    def _check(self) -> None:
        need = self._need
        for name in ("condition_bits", "action_bits"):
            need(1 <= getattr(self, name) <= MAX_BITS, name, f"use 1..{MAX_BITS} bits")
        need(
            1 <= self.population_size <= 1_000_000,
            "population_size",
            "use 1..1000000 classifiers (the paper used 300)",
        )
        need(
            1 <= self.message_list_size <= 4096,
            "message_list_size",
            "use 1 (stimulus-response) .. 4096",
        )
        need(1 <= self.n_conditions <= 8, "n_conditions", "use 1..8 conditions (paper: 2)")
        need(self.ga_period >= 1, "ga_period", "use a period of at least 1 cycle (default 50)")
        need(
            0 <= self.ga_replace <= self.population_size,
            "ga_replace",
            "use 0 (no GA) .. population_size offspring per GA call",
        )
        need(
            0.0 < self.min_strength < self.max_strength,
            "min_strength",
            "need 0 < min_strength < max_strength",
        )
        need(
            self.min_strength <= self.initial_strength <= self.max_strength,
            "initial_strength",
            f"must lie in [min_strength, max_strength] = [{self.min_strength}, "
            f"{self.max_strength}]",
        )
        need(0.0 < self.bid_coefficient <= 1.0, "bid_coefficient", "use a value in (0, 1]")
        for name in ("bid_tax", "life_tax"):
            need(0.0 <= getattr(self, name) < 1.0, name, "use a fraction in [0, 1)")
        need(
            self.bid_coefficient + self.bid_tax + self.life_tax <= 1.0,
            "bid_coefficient",
            "bid_coefficient + bid_tax + life_tax must not exceed 1 (a classifier cannot pay "
            "more than its strength)",
        )
        need(self.bid_noise >= 0.0, "bid_noise", "use 0 (no noise) or a positive deviation")
        for name in (
            "bid_specificity",
            "p_internal",
            "p_negation",
            "p_wildcard",
            "cover_wildcard",
            "p_crossover",
            "p_mutation",
        ):
            need(0.0 <= getattr(self, name) <= 1.0, name, "use a probability in [0, 1]")
        need(self.cover_threshold >= 0.0, "cover_threshold", "use 0 (off) or a positive fraction")
        need(self.offspring_strength > 0.0, "offspring_strength", "use a positive fraction")
        need(self.payment in PAYMENTS, "payment", f"use one of {PAYMENTS}")
        need(self.effector_choice in EFFECTOR_CHOICES, "effector_choice",
             f"use one of {EFFECTOR_CHOICES}")  # fmt: skip
        need(
            0 <= self.crowding_factor <= 1000,
            "crowding_factor",
            "use 0 (replace the weakest) .. 1000 trials",
        )
        need(1 <= self.crowding_subpop <= 1000, "crowding_subpop", "use 1..1000 draws per trial")

    @property
    def internal_enabled(self) -> bool:
        """Whether internal messages are possible with these settings."""
        return (
            self.internal_messages
            and self.action_bits == self.condition_bits
            and self.message_list_size > 1
        )

    @property
    def pass_through_enabled(self) -> bool:
        """Whether ``*`` (pass-through) is allowed in actions."""
        return self.pass_through and self.action_bits == self.condition_bits
