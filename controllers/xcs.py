"""XCS, the accuracy-based classifier system (Wilson 1995; Butz & Wilson 2001).

One :class:`XCSClassifierSystem` is the ``accuracy`` kind of
:class:`controllers.learner.Learner`; its parameters are
:class:`controllers.xcs_config.XCSConfig`. A classifier is one ternary condition over the
detector message and an action (rule text ``"1*0*1 -> 0101"``, :class:`controllers.rules.Rule`
with one condition) with a prediction p, an error e, a fitness F, a numerosity n (a
macro-classifier stands for n identical micro-classifiers), an experience, an action-set
size estimate and a GA time stamp. There is no message list.

One learning step (:meth:`XCSClassifierSystem.step`, then :meth:`~XCSClassifierSystem.reward`),
after Butz & Wilson's algorithmic description:

1. Match set [M]: every classifier whose condition matches the message (bitmasks:
   ``m & care == value``). Covering: while [M] holds fewer than ``theta_mna`` distinct
   actions, a classifier is created that copies the message with each bit turned into
   ``#`` with probability ``p_hash`` and advocates an action missing from [M] (uniformly
   among them), with the initial prediction, error and fitness, numerosity 1, experience 0,
   action-set size 1 and the current time stamp; it is added, a classifier is deleted if the
   numerosities now exceed N, and [M] is formed again.
2. Prediction array: per action in [M], the fitness-weighted mean prediction.
3. Action selection (explicit and seeded): a learning step draws one uniform u from the
   block of uniforms (below); it *explores* when ``u < p_explr`` and then takes a uniformly
   random action among the actions present in [M] (a second uniform); otherwise, and always
   while frozen, it takes the action with the highest prediction-array value; a tie goes
   to the action with the larger fitness sum behind it, then to the lowest action index. A
   frozen step on a message nothing matches takes a
   uniformly random action in use (one uniform).
4. Action set [A]: the classifiers of [M] advocating the action.
5. Reinforcement with payoff P (single-step, ``gamma = 0``: P is the reward, at once;
   multi-step: when the next step has its prediction array, the previous [A] gets
   ``P = r + gamma * max PA``, and :meth:`~XCSClassifierSystem.reset` pays a pending [A]
   the last reward alone; a frozen step breaks the chain). For each classifier of [A]:
   experience + 1; then, with the MAM technique (the running average while experience <
   1/beta, else the Widrow-Hoff rule with rate beta), the error towards ``|P - p|`` (p
   before this update, as in Wilson's and the reference implementations; B&W's listing
   updates p first), the prediction towards P, the action-set size estimate towards the
   numerosity of [A]. Then accuracy ``kappa = 1`` if ``e < epsilon_0 * payoff_range``
   else ``alpha (e / eps0)^-nu``, and ``F += beta (kappa n / sum(kappa n over [A]) - F)``;
   then action-set subsumption (the most general accurate experienced classifier absorbs
   the more specific ones; ties: the first in [A]).
6. GA in [A] when ``time - mean time stamp (numerosity-weighted) > theta_ga``: time stamps
   set; two parents (tournament or roulette); children copied, crossed with probability
   ``chi`` (uniform or two-point, condition only), prediction the parents' mean and error
   0.25 times their mean after crossover (else each parent's, error times 0.25), fitness
   0.1 times the (mean) fitness per micro-classifier; niche mutation (a mutated position
   becomes ``#`` or the current message's bit, so children still match; the action becomes
   another one with probability ``mu``); GA subsumption by a parent, else insertion (an
   identical classifier gains numerosity), for both children before any deletion (so
   both parents are alive for the test); then deletion while the numerosities exceed N
   (roulette over ``as * n``, times ``mean F / (F/n)`` when experience > theta_del and
   ``F/n < delta * mean F``).

Randomness: every random choice draws from the ``numpy.random.Generator`` passed in, in
blocks of :data:`UNIFORM_BLOCK` uniforms (``rng.random``), consumed in a fixed order by the
kernels (:mod:`controllers._xcs_kernels`): a block is discarded and a new one drawn when
fewer are left than a phase may need. The unused part of the block is saved with the state,
so :meth:`~XCSClassifierSystem.from_dict` continues exactly. Both backends (numba, numpy)
consume and compute bit for bit alike.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from controllers import _xcs_kernels as X
from controllers._config import (
    check_classifier_entry,
    check_finite,
    check_int,
    check_keys,
    check_learner_args,
    check_module_keys,
)
from controllers.learner import Learner, register
from controllers.rules import Rule, unmask
from controllers.xcs_config import CROSSOVERS, SELECTIONS, XCSConfig

#: Uniforms drawn from the generator at a time (more when one phase needs more).
UNIFORM_BLOCK = 512

_CLASSIFIER_KEYS = (
    "rule",
    "prediction",
    "error",
    "fitness",
    "numerosity",
    "experience",
    "as_size",
    "time_stamp",
)
_STATE_KEYS = (
    "time",
    "learning",
    "message",
    "action",
    "explored",
    "matched",
    "action_set",
    "prediction_array",
    "pending",
    "reward",
    "covered",
    "ga_events",
    "subsumed",
    "deleted",
    "uniforms",
)


#: Largest count or clock a saved XCS may hold (its kernels count in int64).
_MAX_COUNT = 2**62


@register
class XCSClassifierSystem(Learner):
    """One XCS (see the module docstring for the step, the exploration and the randomness).

    Args:
        config: The parameters.
        rng: The only source of randomness (covering, exploration, GA, deletion).
        backend: ``"numba"``, ``"numpy"`` or None (numba when available and not disabled by
            ``ANIMAT_NO_NUMBA=1``). Both give identical results.

    Example:
        >>> cfg = XCSConfig(condition_bits=6, action_bits=1, population_size=400)
        >>> xcs = XCSClassifierSystem(cfg, np.random.default_rng(0))
        >>> action = xcs.step([0b100110])
        >>> xcs.reward(1000.0 if action == 1 else 0.0)
    """

    kind = "accuracy"
    config_class = XCSConfig

    def __init__(self, config: XCSConfig, rng: np.random.Generator, *, backend: str | None = None):
        check_learner_args(config, XCSConfig, rng)
        self.config = config
        self.rng = rng
        self.backend = X.default_backend() if backend is None else backend
        self._kstep, self._kreward = X.get_backend(self.backend)
        cap = config.population_size + 2
        self._ci = np.zeros((cap, X.N_CI), np.int64)
        self._cf = np.zeros((cap, X.N_CF))
        self._sets = np.zeros((X.N_SETS, cap), np.int64)
        self._pa = np.full((3, 1 << config.action_bits), np.nan)
        self._pa[X.P_CNT] = 0.0
        self._u = np.zeros(UNIFORM_BLOCK)
        self._cmask = (1 << config.condition_bits) - 1
        self._multi = config.gamma > 0.0
        iv = np.zeros(X.N_IV, np.int64)
        iv[X.I_CB] = config.condition_bits
        iv[X.I_NACT] = config.actions_used
        iv[X.I_NPA] = 1 << config.action_bits
        iv[X.I_MNA] = config.min_actions
        iv[X.I_N] = config.population_size
        iv[X.I_THGA] = config.theta_ga
        iv[X.I_THDEL] = config.theta_del
        iv[X.I_THSUB] = config.theta_sub
        iv[X.I_SEL] = SELECTIONS.index(config.selection)
        iv[X.I_XO] = CROSSOVERS.index(config.crossover)
        iv[X.I_GASUB] = config.do_ga_subsumption
        iv[X.I_ASSUB] = config.do_as_subsumption
        iv[X.I_MULTI] = self._multi
        iv[X.I_LEARN] = 1
        iv[X.I_ACTION] = -1
        iv[X.I_MSG] = -1
        self._iv = iv
        fv = np.zeros(X.N_FV)
        fv[X.V_BETA] = config.beta
        fv[X.V_INVBETA] = 1.0 / config.beta
        fv[X.V_ALPHA] = config.alpha
        fv[X.V_EPS0] = config.error_threshold
        fv[X.V_NU] = config.nu
        fv[X.V_GAMMA] = config.gamma
        fv[X.V_CHI] = config.chi
        fv[X.V_MU] = config.mu
        fv[X.V_DELTA] = config.delta
        fv[X.V_PHASH] = config.p_hash
        fv[X.V_PEXPLR] = config.p_explr
        fv[X.V_PINIT] = config.prediction_init
        fv[X.V_EINIT] = config.error_init
        fv[X.V_FINIT] = config.fitness_init
        fv[X.V_TAU] = config.tau
        self._fv = fv
        self._learning = True
        self._texts: dict[tuple[int, int, int], str] = {}

    # --------------------------------------------------------------------- the contract

    def step(self, messages: Sequence[int] | int) -> int:
        """Run one step on exactly one detector message and return the action.

        Args:
            messages: ``[message]`` (an int of ``condition_bits`` bits) or the bare int.

        Returns:
            The action, an int in ``0..n_actions-1``.

        Raises:
            ValueError: For anything but exactly one message in range.
        """
        m = messages
        if type(m) is list and len(m) == 1:
            m = m[0]
        if type(m) is not int or m < 0 or m > self._cmask:
            m = self._message(messages)
        a = self._kstep(self._ci, self._cf, self._sets, self._iv, self._fv, self._pa, self._u, m)
        while a == X.NEED:
            self._refill()
            a = self._kstep(
                self._ci, self._cf, self._sets, self._iv, self._fv, self._pa, self._u, m
            )
        return a

    def reward(self, payoff: float, *, executed: bool = True) -> None:
        """Payoff (any sign) for the action just performed.

        Single-step (``gamma = 0``): [A] is updated at once (and its GA runs when due);
        calling it twice for one step updates twice. Multi-step: the payoff is added to the
        pending [A]'s reward, paid out by the next step or :meth:`reset`. Ignored while
        frozen, when no classifier acted, and when the action was not ``executed`` (another
        module's move was performed: its payoff says nothing of this action).

        Raises:
            ValueError: For a non-finite payoff.
        """
        p = payoff if type(payoff) is float else self._payoff(payoff)
        if p - p != 0.0:
            raise ValueError(f"payoff must be a finite number, got {payoff!r}")
        if not self._learning or not executed:
            return
        if self._multi:
            if self._iv[X.I_PENDING]:
                self._fv[X.V_RACC] += p
            return
        r = self._kreward(self._ci, self._cf, self._sets, self._iv, self._fv, self._pa, self._u, p)
        while r == X.NEED:
            self._refill()
            r = self._kreward(
                self._ci, self._cf, self._sets, self._iv, self._fv, self._pa, self._u, p
            )

    def reset(self) -> None:
        """End an episode. Multi-step: a pending [A] is paid its last reward alone (and its
        GA runs when due). Then [A] is forgotten: a :meth:`reward` before the next
        :meth:`step` pays nobody. The population is kept."""
        iv = self._iv
        if self._multi and self._learning and iv[X.I_PENDING] and iv[X.I_NA] > 0:
            p = float(self._fv[X.V_RACC])
            args = (self._ci, self._cf, self._sets, iv, self._fv, self._pa)
            while self._kreward(*args, self._u, p) == X.NEED:
                self._refill()
        iv[X.I_PENDING] = 0
        iv[X.I_NA] = 0
        self._fv[X.V_RACC] = 0.0

    def _learning_changed(self) -> None:
        self._iv[X.I_LEARN] = int(self._learning)

    @property
    def action_set(self) -> np.ndarray:
        """Indices of the macro-classifiers in [A] of the last step (a copy)."""
        return self._sets[X.S_A, : self._iv[X.I_NA]].copy()

    def weight(self) -> float:
        """The prediction-array value of the last action, clipped at 0 (0 when nothing
        matched)."""
        a = int(self._iv[X.I_ACTION])
        if a < 0 or self._iv[X.I_MATCHED] == 0:
            return 0.0
        v = float(self._pa[X.P_VAL, a])
        return v if v > 0.0 else 0.0

    def telemetry(self, top: int = 3) -> dict[str, Any]:
        """For recordings: ``matched`` (|[M]| of the last step), ``winner`` (the rule of the
        fittest classifier of [A]) and its prediction ``winner_value``, ``top_rules`` (the
        ``top`` fittest classifiers that have been updated, as ``(text, prediction)``),
        ``ga_events``, ``covered``, ``macro`` and ``micro`` (population counts), ``explore``
        (whether the last step explored) and ``mean_error`` (numerosity-weighted mean error
        of [A], 0 when empty)."""
        iv, ci, cf = self._iv, self._ci, self._cf
        idx = self._sets[X.S_A, : iv[X.I_NA]]
        winner, value, mean_error = "", 0.0, 0.0
        if idx.size:
            best = int(idx[np.argmax(cf[idx, X.F_F])])
            winner, value = self._text(best), float(cf[best, X.F_P])
            num = ci[idx, X.C_NUM]
            mean_error = float((cf[idx, X.F_E] * num).sum() / num.sum())
        n = int(iv[X.I_NMAC])
        acted = np.flatnonzero(ci[:n, X.C_EXP] > 0)
        fit = cf[acted, X.F_F]
        k = min(max(int(top), 0), acted.size)
        ranked = acted[np.argsort(-fit, kind="stable")[:k]] if k else acted[:0]
        return {
            "matched": int(iv[X.I_MATCHED]),
            "winner": winner,
            "winner_value": value,
            "top_rules": [(self._text(int(i)), float(cf[i, X.F_P])) for i in ranked],
            "ga_events": int(iv[X.I_NGA]),
            "covered": int(iv[X.I_NCOV]),
            "macro": n,
            "micro": int(iv[X.I_NSUM]),
            "explore": bool(iv[X.I_EXPLORED]),
            "mean_error": mean_error,
        }

    def rule_table(self) -> list[dict[str, Any]]:
        """Every macro-classifier, in population order, as :meth:`to_dict` lists them."""
        return self._classifiers()

    # --------------------------------------------------------------------- handles

    @property
    def prediction(self) -> np.ndarray:
        """Predictions of the live macro-classifiers (a copy)."""
        return self._cf[: self._iv[X.I_NMAC], X.F_P].copy()

    @property
    def error(self) -> np.ndarray:
        """Prediction errors of the live macro-classifiers (a copy)."""
        return self._cf[: self._iv[X.I_NMAC], X.F_E].copy()

    @property
    def fitness(self) -> np.ndarray:
        """Fitnesses of the live macro-classifiers (a copy)."""
        return self._cf[: self._iv[X.I_NMAC], X.F_F].copy()

    @property
    def as_size(self) -> np.ndarray:
        """Action-set size estimates of the live macro-classifiers (a copy)."""
        return self._cf[: self._iv[X.I_NMAC], X.F_AS].copy()

    @property
    def numerosity(self) -> np.ndarray:
        """Numerosities of the live macro-classifiers (a copy)."""
        return self._ci[: self._iv[X.I_NMAC], X.C_NUM].copy()

    @property
    def experience(self) -> np.ndarray:
        """Experiences (times in an updated action set) of the live macro-classifiers."""
        return self._ci[: self._iv[X.I_NMAC], X.C_EXP].copy()

    @property
    def time_stamp(self) -> np.ndarray:
        """GA time stamps of the live macro-classifiers (a copy)."""
        return self._ci[: self._iv[X.I_NMAC], X.C_TS].copy()

    @property
    def rules(self) -> list[Rule]:
        """The live macro-classifiers' rules, in population order."""
        return [self.rule(i) for i in range(self.n_macro)]

    def rule(self, i: int) -> Rule:
        """The rule of macro-classifier ``i``.

        Raises:
            IndexError: For ``i`` outside ``0..n_macro-1``.
        """
        i = operator.index(i)
        if not 0 <= i < self.n_macro:
            raise IndexError(f"classifier {i} does not exist; there are {self.n_macro}")
        ci = self._ci
        cond = unmask(int(ci[i, X.C_CARE]), int(ci[i, X.C_VAL]), self.config.condition_bits)
        return Rule((cond,), format(int(ci[i, X.C_ACT]), f"0{self.config.action_bits}b"))

    def rule_text(self, i: int) -> str:
        """``str(self.rule(i))``, from a cache (cheaper for recordings).

        Raises:
            IndexError: For ``i`` outside ``0..n_macro-1``.
        """
        i = operator.index(i)
        if not 0 <= i < self.n_macro:
            raise IndexError(f"classifier {i} does not exist; there are {self.n_macro}")
        return self._text(i)

    def prediction_array(self) -> list[float]:
        """The last step's prediction array, one entry per action ``0..2**action_bits-1``
        (NaN for an action absent from [M])."""
        return self._pa[X.P_VAL].tolist()

    @property
    def n_macro(self) -> int:
        """Live macro-classifiers."""
        return int(self._iv[X.I_NMAC])

    @property
    def n_micro(self) -> int:
        """Sum of the numerosities (at most ``population_size``)."""
        return int(self._iv[X.I_NSUM])

    @property
    def time(self) -> int:
        """Learning steps so far (the GA's clock)."""
        return int(self._iv[X.I_TIME])

    @property
    def n_matched(self) -> int:
        """Macro-classifiers in [M] of the last step."""
        return int(self._iv[X.I_MATCHED])

    @property
    def explored(self) -> bool:
        """Whether the last step explored."""
        return bool(self._iv[X.I_EXPLORED])

    @property
    def n_covered(self) -> int:
        """Covering classifiers created."""
        return int(self._iv[X.I_NCOV])

    @property
    def n_ga(self) -> int:
        """GA invocations."""
        return int(self._iv[X.I_NGA])

    @property
    def n_subsumed(self) -> int:
        """Micro-classifiers absorbed by GA or action-set subsumption."""
        return int(self._iv[X.I_NSUB])

    @property
    def n_deleted(self) -> int:
        """Micro-classifiers removed by deletion."""
        return int(self._iv[X.I_NDEL])

    # --------------------------------------------------------------------- serialisation

    def to_dict(self) -> dict[str, Any]:
        """The module's rule set plus the state to resume exactly (JSON-able; floats
        round-trip exactly through ``json``).

        Returns:
            ``{"config": {...}, "classifiers": [{"rule", "prediction", "error", "fitness",
            "numerosity", "experience", "as_size", "time_stamp"}, ...], "state": {"time",
            "learning", "message", "action", "explored", "matched", "action_set",
            "prediction_array", "pending", "reward", "covered", "ga_events", "subsumed",
            "deleted", "uniforms"}}``: ``message``/``action`` of the last step (-1 before
            the first), ``action_set`` the indices of [A], ``prediction_array`` with null
            for absent actions, ``pending``/``reward`` the multi-step [A] awaiting payment
            and the payoff received for it, the counters, and ``uniforms`` the unused part
            of the block of uniforms.
        """
        iv, fv = self._iv, self._fv
        return {
            "config": self.config.to_dict(),
            "classifiers": self._classifiers(),
            "state": {
                "time": int(iv[X.I_TIME]),
                "learning": self._learning,
                "message": int(iv[X.I_MSG]),
                "action": int(iv[X.I_ACTION]),
                "explored": bool(iv[X.I_EXPLORED]),
                "matched": int(iv[X.I_MATCHED]),
                "action_set": self.action_set.tolist(),
                "prediction_array": [
                    None if math.isnan(v) else v for v in self._pa[X.P_VAL].tolist()
                ],
                "pending": bool(iv[X.I_PENDING]),
                "reward": float(fv[X.V_RACC]),
                "covered": int(iv[X.I_NCOV]),
                "ga_events": int(iv[X.I_NGA]),
                "subsumed": int(iv[X.I_NSUB]),
                "deleted": int(iv[X.I_NDEL]),
                "uniforms": self._u[iv[X.I_UCUR] : iv[X.I_UEND]].tolist(),
            },
        }

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], rng: np.random.Generator, *, backend: str | None = None
    ) -> XCSClassifierSystem:
        """Rebuild from :meth:`to_dict`'s output.

        ``"state"`` is optional: a bare rule set starts fresh (learning on, clock at its
        newest time stamp, no last step). With it, the system continues exactly where the
        saved one stopped, given an rng in the same state.

        Raises:
            ValueError: Naming the bad field (``config.beta``, ``classifiers[3].fitness``,
                ``state.action_set[0]``, ...).
        """
        check_module_keys(d, "XCS module")
        cfg = XCSConfig.from_dict(d["config"])
        self = cls(cfg, rng, backend=backend)
        self._load_classifiers(d["classifiers"])
        if "state" in d:
            self._load_state(d["state"])
        else:
            n = self.n_macro
            self._iv[X.I_TIME] = int(self._ci[:n, X.C_TS].max()) if n else 0
        return self

    # --------------------------------------------------------------------- internals

    def _message(self, messages: Any) -> int:
        if isinstance(messages, numbers.Integral) and not isinstance(messages, bool):
            items = [messages]
        elif isinstance(messages, Sequence) and not isinstance(messages, str | bytes):
            items = list(messages)
        else:
            raise ValueError(
                f"step() takes one detector message (an int, or a list of one), got "
                f"{type(messages).__name__}"
            )
        if len(items) != 1:
            raise ValueError(
                f"XCS reads exactly one detector message per step, got {len(items)}; "
                "concatenate the inputs into one message"
            )
        m = items[0]
        if not isinstance(m, numbers.Integral) or isinstance(m, bool | np.bool_):
            raise ValueError(f"a message is an int, got {type(m).__name__} {m!r}")
        m = operator.index(m)
        if not 0 <= m <= self._cmask:
            raise ValueError(
                f"message {m} does not fit condition_bits={self.config.condition_bits} "
                f"(use 0..{self._cmask})"
            )
        return m

    @staticmethod
    def _payoff(payoff: Any) -> float:
        if not isinstance(payoff, numbers.Real) or isinstance(payoff, bool | np.bool_):
            raise ValueError(f"payoff must be a finite number, got {payoff!r}")
        try:
            return float(payoff)
        except OverflowError:
            return math.inf

    def _refill(self) -> None:
        """Discard the rest of the block and draw a new one (at least what was asked)."""
        n = max(UNIFORM_BLOCK, int(self._iv[X.I_NEED]))
        if self._u.size < n:
            self._u = np.zeros(n)
        self.rng.random(out=self._u[:n])
        self._iv[X.I_UCUR] = 0
        self._iv[X.I_UEND] = n

    def _text(self, i: int) -> str:
        ci = self._ci
        key = (int(ci[i, X.C_CARE]), int(ci[i, X.C_VAL]), int(ci[i, X.C_ACT]))
        text = self._texts.get(key)
        if text is None:
            if len(self._texts) > 4 * self.config.population_size:
                self._texts.clear()
            cfg = self.config
            cond = unmask(key[0], key[1], cfg.condition_bits)
            text = self._texts[key] = f"{cond} -> {key[2]:0{cfg.action_bits}b}"
        return text

    def _classifiers(self) -> list[dict[str, Any]]:
        ci, cf = self._ci, self._cf
        return [
            {
                "rule": self._text(i),
                "prediction": float(cf[i, X.F_P]),
                "error": float(cf[i, X.F_E]),
                "fitness": float(cf[i, X.F_F]),
                "numerosity": int(ci[i, X.C_NUM]),
                "experience": int(ci[i, X.C_EXP]),
                "as_size": float(cf[i, X.F_AS]),
                "time_stamp": int(ci[i, X.C_TS]),
            }
            for i in range(self.n_macro)
        ]

    def _load_classifiers(self, classifiers: Any) -> None:
        cfg = self.config
        if not isinstance(classifiers, list):
            raise ValueError("classifiers: must be a list of {'rule': ..., 'prediction': ...}")
        if len(classifiers) > cfg.population_size:
            raise ValueError(
                f"classifiers: {len(classifiers)} macro-classifiers exceed "
                f"config.population_size={cfg.population_size}"
            )
        seen: dict[tuple[int, int, int], int] = {}
        total = 0
        ci, cf = self._ci, self._cf
        for i, entry in enumerate(classifiers):
            where = f"classifiers[{i}]"
            check_classifier_entry(entry, where, _CLASSIFIER_KEYS, "1*0* -> 0101")
            try:
                rule = Rule.parse(
                    entry["rule"],
                    condition_bits=cfg.condition_bits,
                    action_bits=cfg.action_bits,
                    n_conditions=1,
                    allow_internal=False,
                    allow_pass_through=False,
                    allow_negation=False,
                )
            except ValueError as exc:
                raise ValueError(f"{where}.rule: {exc}") from None
            (care,), (val,), _, act = rule.masks()
            if act >= cfg.actions_used:
                raise ValueError(
                    f"{where}.rule: action {act} is not in use (config.n_actions="
                    f"{cfg.n_actions}: actions 0..{cfg.actions_used - 1})"
                )
            key = (care, val, act)
            if key in seen:
                raise ValueError(
                    f"{where}.rule: {entry['rule']!r} repeats classifiers[{seen[key]}]; "
                    "macro-classifiers are unique (add their numerosities instead)"
                )
            seen[key] = i
            p = check_finite(entry["prediction"], f"{where}.prediction")
            e = check_finite(entry["error"], f"{where}.error", 0.0)
            f = check_finite(entry["fitness"], f"{where}.fitness", 0.0, 1.0)
            if f == 0.0:  # XCS keeps fitness > 0; a zero-fitness niche would predict 0
                raise ValueError(f"{where}.fitness: must be > 0 (XCS fitness lies in (0, 1])")
            num = check_int(entry["numerosity"], f"{where}.numerosity", 1, cfg.population_size)
            exp = check_int(entry["experience"], f"{where}.experience", 0, _MAX_COUNT)
            a = check_finite(entry["as_size"], f"{where}.as_size", 1.0)
            ts = check_int(entry["time_stamp"], f"{where}.time_stamp", 0, _MAX_COUNT)
            total += num
            if total > cfg.population_size:
                raise ValueError(
                    f"{where}.numerosity: the numerosities sum to more than "
                    f"config.population_size={cfg.population_size}"
                )
            ci[i] = (care, val, act, num, exp, ts, care.bit_count())
            cf[i] = (p, e, f, a, 0.0)
        self._iv[X.I_NMAC] = len(classifiers)
        self._iv[X.I_NSUM] = total

    def _load_state(self, st: Any) -> None:
        cfg = self.config
        if not isinstance(st, Mapping):
            raise ValueError("state: must be a dict")
        check_keys(st, "state", _STATE_KEYS)
        iv, ci = self._iv, self._ci
        n = self.n_macro
        newest = int(ci[:n, X.C_TS].max()) if n else 0
        time = check_int(st["time"], "state.time", newest, _MAX_COUNT)
        for key in ("learning", "explored", "pending"):
            if not isinstance(st[key], bool):
                raise ValueError(f"state.{key}: must be true or false")
        msg = check_int(st["message"], "state.message", -1, self._cmask)
        action = check_int(st["action"], "state.action", -1, cfg.actions_used - 1)
        # |[M]| when the last action was chosen: a GA or covering since may have deleted
        # some of those classifiers, so it is bounded by the population, not by n
        matched = check_int(st["matched"], "state.matched", 0,
                            max(n, cfg.population_size + cfg.actions_used))  # fmt: skip
        aset = st["action_set"]
        if not isinstance(aset, list):
            raise ValueError("state.action_set: must be a list of classifier indices")
        idx = [check_int(x, f"state.action_set[{k}]", 0, n - 1) for k, x in enumerate(aset)]
        if len(set(idx)) != len(idx):
            raise ValueError("state.action_set: indices must be distinct")
        for k, i in enumerate(idx):
            if ci[i, X.C_ACT] != action or (msg & ci[i, X.C_CARE]) != ci[i, X.C_VAL]:
                raise ValueError(
                    f"state.action_set[{k}]: classifier {i} does not match state.message "
                    f"{msg} with state.action {action}"
                )
        pa = st["prediction_array"]
        npa = 1 << cfg.action_bits
        if not isinstance(pa, list) or len(pa) != npa:
            raise ValueError(f"state.prediction_array: must be a list of {npa} numbers or null")
        values = [
            math.nan if v is None else check_finite(v, f"state.prediction_array[{a}]")
            for a, v in enumerate(pa)
        ]
        if st["pending"] and not self._multi:
            raise ValueError("state.pending: only a multi-step XCS (config.gamma > 0) pends")
        racc = check_finite(st["reward"], "state.reward")
        counters = [
            check_int(st[key], f"state.{key}", 0, _MAX_COUNT)
            for key in ("covered", "ga_events", "subsumed", "deleted")
        ]
        us = st["uniforms"]
        if not isinstance(us, list):
            raise ValueError("state.uniforms: must be a list of numbers in [0, 1)")
        for k, u in enumerate(us):
            if check_finite(u, f"state.uniforms[{k}]", 0.0, 1.0) >= 1.0:
                raise ValueError(f"state.uniforms[{k}]: must be below 1")
        iv[X.I_TIME] = time
        self.learning = st["learning"]
        iv[X.I_MSG] = msg
        iv[X.I_ACTION] = action
        iv[X.I_EXPLORED] = st["explored"]
        iv[X.I_MATCHED] = matched
        self._sets[X.S_A, : len(idx)] = idx
        iv[X.I_NA] = len(idx)
        self._pa[X.P_VAL] = values
        iv[X.I_PENDING] = st["pending"]
        self._fv[X.V_RACC] = racc
        iv[X.I_NCOV], iv[X.I_NGA], iv[X.I_NSUB], iv[X.I_NDEL] = counters
        self._u = np.zeros(max(UNIFORM_BLOCK, len(us)))
        self._u[: len(us)] = us
        iv[X.I_UCUR] = 0
        iv[X.I_UEND] = len(us)
