"""A strength-based learning classifier system (Holland / Goldberg's SCS / Riolo's CFS-C).

One :class:`ClassifierSystem` is one LCS of the paper (section II): a population of rules
(:mod:`controllers.rules`) with strengths, a message list, a performance system (matching,
auction, effector conflict resolution), the bucket brigade, and a genetic algorithm with
covering. :class:`LCSController` wraps one as a robot :class:`~controllers.base.Controller`.

One cycle (:meth:`ClassifierSystem.step`):

1. Every ``ga_period`` learning cycles the GA runs first (after the previous reward).
2. The message list is the environment (detector) messages, always kept, followed by the
   internal messages posted on the previous cycle, up to ``message_list_size`` in all.
3. Every classifier is matched against the list with bitmasks, the whole population at
   once. List messages carry a source tag (detector or internal): a plain condition is
   satisfied by some detector message, an ``@`` condition by some internal message, a
   negated (``~``) one by none of its source; a classifier is matched when all its
   conditions are satisfied.
4. When learning, covering fires if no external classifier matches, or (ZCS-style) if the
   matching external classifiers' total strength is below ``cover_threshold`` times the
   mean strength; it replaces the weakest classifier by one that matches, then matching is
   redone.
5. Matched classifiers bid ``bid_coefficient * strength * ((1 - bid_specificity) +
   bid_specificity * specificity)``; the auction compares noisy bids ``bid * (1 +
   bid_noise * N(0, 1))``.
6. Effector conflict resolution: the external classifier with the highest noisy bid
   (``effector_choice="max"``) or one drawn with probability proportional to its bid
   (``"roulette"``) decides the action. The *action set* is that winner alone
   (``payment="winner"``, SCS) or every matched external classifier advocating the same
   action (``payment="action_set"``, ZCS-like).
7. Internal classifiers with the highest noisy bids fill the free slots of the next
   message list (``message_list_size`` minus the number of detector messages); internal
   messages exist only when ``action_bits == condition_bits``, ``message_list_size > 1``
   and ``internal_messages`` is on. ``message_list_size=1`` is the paper's
   stimulus-response LCS.
8. Bucket brigade (when learning): each payer (action set and internal winners) pays its
   bid, split equally over the messages that satisfied its conditions, to their posters:
   an internal message's share goes to the classifier that posted it; a detector message's
   share goes to the previous cycle's action set when ``env_chain`` is on (the environment
   carries the chain from one action to the next, the implicit bucket brigade) and is
   otherwise lost. Every matched classifier pays ``bid_tax * strength``, every classifier
   ``life_tax * strength``; strengths are clipped to ``[min_strength, max_strength]``.

:meth:`ClassifierSystem.reward` then gives the payoff (any sign; negative payoff is
punishment) to the action set, split equally. :meth:`ClassifierSystem.reset` ends an
episode: it empties the message list and forgets the previous action set, so that no chain
payment crosses an episode boundary.

Defaults (:class:`LCSConfig`) are tuned for the robot's tasks (a 4-bit light message in, a
4-bit motor message out, +1 for a correct move and a negative payoff for a wrong one, the
same message for long stretches) and also solve the 6-multiplexer; see the field docs.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from controllers import _kernels as K
from controllers.base import Controller
from controllers.rules import MAX_BITS, Rule, unmask

RULESET_FORMAT = "animat-ruleset"
RULESET_VERSION = 1

PAYMENTS = ("winner", "action_set")
EFFECTOR_CHOICES = ("max", "roulette")


# ----------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LCSConfig:
    """Parameters of one classifier system; validated on construction, then immutable
    (derive variants with ``dataclasses.replace``).

    The defaults work for the robot's light tasks and the multiplexer; the reasons are the
    prototype findings in ARCHITECTURE.md and the measurements in ``tests/test_lcs*.py``.

    Attributes:
        condition_bits: Bits per condition (= per message on the list). Robot: 4 per modality.
        action_bits: Bits of the action part. Robot: 4 (the motor message ``d d d m``).
        population_size: Number of classifiers (the paper used 300).
        message_list_size: Capacity of the message list, detector messages included; 1 is
            the stimulus-response variant (the paper found no difference with a longer list).
        n_conditions: Conditions per rule, all of which must be satisfied (paper: 2).
        ga_period: Learning cycles between two GA invocations. 50 (prototype: more
            frequent or larger GA steps hurt, 0.77-0.81 on the multiplexer).
        ga_replace: Offspring per GA invocation, each replacing one of the weakest
            classifiers (or a similar weak one under crowding); 0 disables the GA.
        initial_strength: Strength of the initial random classifiers.
        bid_coefficient: Fraction of strength bid (SCS's cbid). 0.1: with ZCS-style covering
            that proposes an action no matcher advocates, the winner-only payment learns the
            light world at 0.1 (the prototype, without that, needed 0.3 or the action set);
            here 0.3 fell to 0.38 on the fast light and 0.62 on the multiplexer.
        bid_specificity: Weight of specificity in the bid factor ``(1 - w) + w * spec``;
            0 bids on strength alone (SCS's ebid2 = 0).
        bid_noise: Relative standard deviation of the auction noise. Small (0.05): the
            prototype lost accuracy with large noise (0.86) but the light world needs
            a little exploration.
        bid_tax: Fraction of strength every matched classifier pays per cycle (SCS bid tax).
            0.01: it lets never-rewarded matchers decay and keeps strengths bounded.
        life_tax: Fraction of strength every classifier pays per cycle. 0: a life tax of
            0.005 cut the prototype's multiplexer accuracy to 0.58.
        payment: ``"winner"`` (only the effector winner pays and is paid, SCS; default) or
            ``"action_set"`` (all matched external classifiers advocating the chosen action
            pay their bids and share the payoff, ZCS-like). Measured here: kinematic light
            world (8 seeds, last 20 % of 5,000 cycles, light at 1.5x the robot's speed):
            winner 0.986, action set 0.947; simulator ``light-random`` (10 seeds): 0.95
            against 0.70.
        effector_choice: ``"max"`` (highest noisy bid acts; default) or ``"roulette"``
            (bid-proportional; 0.88 against 0.96 in the prototype).
        env_chain: Pay detector messages' shares to the previous cycle's action set (the
            environment as a link in the chain). Off by default: with immediate rewards
            every cycle (the robot, the multiplexer) it only blurs the strengths; turn it on
            for tasks where an action sets the stage for a later reward, and call
            :meth:`ClassifierSystem.reset` at episode ends.
        internal_messages: Allow internal (classifier-to-classifier) messages where possible
            (``action_bits == condition_bits`` and ``message_list_size > 1``). Internal
            messages are tagged apart from detector messages, so a detector condition is
            never satisfied by an internal message (without the tag, a list of 8 on a
            4-bit task collapsed: all strengths at the floor, 7 % right).
        pass_through: Allow ``*`` in actions (bits copied from the matched message); only
            where ``action_bits == condition_bits``. Off: for the robot a motor bit copied
            from a light bit means nothing.
        p_internal: When internal messages are possible: probability that a new random
            classifier posts internal messages, and that each of its conditions after the
            first reads internal messages (``@``). Mutation then also flips both flags.
        p_negation: Probability that a new random condition is negated; when > 0, mutation
            also flips negation flags. 0 (off): the robot's tasks don't need not-matches.
        p_wildcard: Probability of ``*`` per position of a new random classifier. 0.5: with
            two conditions over one message a position is general only when both are ``*``.
        cover_wildcard: Probability of ``*`` per position of a covering classifier (ZCS: 0.33).
        cover_threshold: Covering also fires when the matching external classifiers' total
            strength is below this fraction of the mean strength (ZCS's phi = 0.5); needed
            in the light world, where a rarely seen message is otherwise matched only by
            wrong, weak classifiers and plain covering never fires (0: the slow kinematic
            light fell from 1.00 to 0.81).
        p_crossover: Probability that a pair of parents is crossed (one point, whole rule).
        p_mutation: Per-position mutation probability (to one of the other two symbols).
        offspring_strength: Offspring strength as a fraction of the parents' mean strength.
            0.5: new rules must earn their strength; at 1.0 the light world fell to 0.45-0.49
            and the multiplexer to 0.51.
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

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            kind = f.type if isinstance(f.type, str) else f.type.__name__
            object.__setattr__(self, f.name, _coerce(f.name, value, kind))
        self._check()

    def _check(self) -> None:
        def need(ok: bool, name: str, msg: str) -> None:
            if not ok:
                raise ValueError(f"LCSConfig.{name}={getattr(self, name)!r}: {msg}")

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

    def to_dict(self) -> dict[str, Any]:
        """All fields as a JSON-able dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LCSConfig:
        """Build from :meth:`to_dict`'s output; every field must be present.

        Raises:
            ValueError: Naming a missing, unknown or bad field (``config.<name>``).
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"config must be a dict of LCSConfig fields, got {type(d).__name__}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(str(k) for k in d if k not in names)
        if unknown:
            raise ValueError(f"config: unknown field(s) {unknown}; known fields are {names}")
        missing = [n for n in names if n not in d]
        if missing:
            raise ValueError(f"config: missing field(s) {missing}")
        try:
            return cls(**{n: d[n] for n in names})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"config: {exc}") from None


def _coerce(name: str, value: Any, kind: str) -> Any:
    """Type-check one config field (TypeError), normalising numpy scalars to Python ones."""
    if kind == "bool":
        if isinstance(value, bool | np.bool_):
            return bool(value)
        raise TypeError(f"LCSConfig.{name} must be True or False, got {value!r}")
    if kind == "int":
        if isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_):
            return int(value)
        raise TypeError(f"LCSConfig.{name} must be an int, got {type(value).__name__} {value!r}")
    if kind == "float":
        if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
            try:
                out = float(value)
            except OverflowError:
                out = math.inf
            if not math.isfinite(out):
                raise ValueError(f"LCSConfig.{name} must be finite, got {value!r}")
            return out
        raise TypeError(f"LCSConfig.{name} must be a number, got {type(value).__name__} {value!r}")
    if kind == "str":
        if isinstance(value, str):
            return value
        raise TypeError(f"LCSConfig.{name} must be a string, got {type(value).__name__}")
    raise AssertionError(kind)  # pragma: no cover - every field has one of the kinds above


# ----------------------------------------------------------------------------------------
# the classifier system
# ----------------------------------------------------------------------------------------


class ClassifierSystem:
    """One learning classifier system (see the module docstring for the cycle).

    Args:
        config: The parameters.
        rng: The only source of randomness (initial population, noise, GA, covering).
        backend: ``"numba"``, ``"numpy"`` or None (numba when available and not disabled by
            ``ANIMAT_NO_NUMBA=1``). Both give identical results.

    Example:
        >>> cfg = LCSConfig(condition_bits=6, action_bits=1, population_size=400)
        >>> lcs = ClassifierSystem(cfg, rng=np.random.default_rng(0))
        >>> action = lcs.step([0b100110])
        >>> lcs.reward(1.0)
    """

    def __init__(
        self,
        config: LCSConfig,
        rng: np.random.Generator,
        *,
        backend: str | None = None,
        _empty: bool = False,
    ):
        if not isinstance(config, LCSConfig):
            raise TypeError(f"config must be an LCSConfig, got {type(config).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(
                "rng must be a numpy.random.Generator, e.g. np.random.default_rng(seed); got "
                f"{type(rng).__name__}"
            )
        self.config = config
        self.rng = rng
        self.backend = K.default_backend() if backend is None else backend
        self._match, self._auction = K.get_backend(self.backend)
        n, c = config.population_size, config.n_conditions
        self.care = np.zeros((n, c), np.int64)
        self.val = np.zeros((n, c), np.int64)
        self.neg = np.zeros((n, c), np.uint8)
        self.act_care = np.zeros(n, np.int64)
        self.act_val = np.zeros(n, np.int64)
        self.internal = np.zeros(n, np.uint8)
        self.strength = np.full(n, config.initial_strength)
        self.bidf = np.ones(n)
        self._cmask = (1 << config.condition_bits) - 1
        #: Source tag bit of a list message (set = internal); every condition cares about it.
        self._tag = 1 << config.condition_bits
        self._amask = (1 << config.action_bits) - 1
        self._ga_on = config.ga_replace > 0
        self._noisy = config.bid_noise > 0.0
        self._roulette = config.effector_choice == "roulette"
        self._internal_on = config.internal_enabled
        self._genes = c * config.condition_bits + config.action_bits
        self._cw = np.left_shift(1, np.arange(config.condition_bits - 1, -1, -1, dtype=np.int64))
        self._aw = np.left_shift(1, np.arange(config.action_bits - 1, -1, -1, dtype=np.int64))
        # state
        self._learning = True
        #: Cycles run (saved with the state).
        self.cycle = 0
        #: Diagnostics since construction (not saved): covering events and GA invocations.
        self.n_covered = 0
        #: Classifiers that matched on the last cycle (after covering).
        self.n_matched = 0
        self.n_ga = 0
        self._ga_clock = 0
        self._pend_msgs = np.zeros(0, np.int64)
        self._pend_posters = np.zeros(0, np.int64)
        self._last_as = np.zeros(0, np.int64)
        # scratch buffers for the kernels
        L = config.message_list_size
        self._msgs = np.zeros(L + 8, np.int64)
        self._posters = np.zeros(L + 8, np.int64)
        self._active = np.zeros(n, np.int64)
        self._pmsg = np.zeros(n, np.int64)
        self._stats = np.zeros(3)
        self._out_as = np.zeros(n, np.int64)
        self._out_iw = np.zeros(max(L, 1), np.int64)
        self._out_imsg = np.zeros(max(L, 1), np.int64)
        self._recv = np.zeros(n)
        self._isp = np.zeros(n, np.uint8)
        self._pay = np.zeros(n)
        self._eb = np.zeros(n)
        self._acts = np.zeros(n, np.int64)
        self._res = np.zeros(3, np.int64)
        self._noise0 = np.zeros(0)
        self._fp = np.array(
            [
                config.bid_coefficient,
                config.bid_tax,
                config.life_tax,
                config.bid_noise,
                config.min_strength,
                config.max_strength,
                0.0,
            ]
        )
        self._ip = np.array(
            [
                0,
                int(config.payment == "action_set"),
                EFFECTOR_CHOICES.index(config.effector_choice),
                int(config.env_chain),
                1,
                self._amask,
            ],
            np.int64,
        )
        if not _empty:
            self._randomise()

    # --------------------------------------------------------------------- properties

    @property
    def learning(self) -> bool:
        """Whether strengths, the GA and covering change the population (True by default)."""
        return self._learning

    @learning.setter
    def learning(self, value: bool) -> None:
        if not isinstance(value, bool | np.bool_):
            raise TypeError(f"learning must be True or False, got {value!r}")
        self._learning = bool(value)

    @property
    def rules(self) -> list[Rule]:
        """The population's rules, in population order."""
        return [self.rule(i) for i in range(self.config.population_size)]

    def rule(self, i: int) -> Rule:
        """The rule of classifier ``i`` (cheaper than :attr:`rules` for one classifier)."""
        cb, ab = self.config.condition_bits, self.config.action_bits
        conds = tuple(
            unmask(int(self.care[i, j]), int(self.val[i, j]), cb)
            for j in range(self.config.n_conditions)
        )
        return Rule(
            conds,
            unmask(int(self.act_care[i]), int(self.act_val[i]), ab),
            tuple(bool(x) for x in self.neg[i]),
            bool(self.internal[i]),
            tuple(bool(int(v) & self._tag) for v in self.val[i]),
        )

    @property
    def action_set(self) -> np.ndarray:
        """Indices of the classifiers that acted on the last cycle (empty after a fallback
        action or :meth:`reset`); they receive the next :meth:`reward`."""
        return self._last_as.copy()

    @property
    def strengths(self) -> np.ndarray:
        """A copy of the strengths, in population order."""
        return self.strength.copy()

    # --------------------------------------------------------------------- the cycle

    def step(self, messages: Sequence[int] | int) -> int:
        """Run one cycle on the detector messages and return the effector action.

        Args:
            messages: The environment's messages (ints of ``condition_bits`` bits), at least
                one; a single int is accepted as a list of one.

        Returns:
            The action (an int of ``action_bits`` bits).

        Raises:
            ValueError: For an empty list or a message out of range.
        """
        cfg = self.config
        env = self._env_messages(messages)
        n_env = len(env)
        if self._learning and self._ga_on and self._ga_clock >= cfg.ga_period:
            self._ga()
            self.n_ga += 1
            self._ga_clock = 0
        n_msgs = self._fill_list(env)
        n = self._match(
            self.care, self.val, self.neg, self.internal, self.strength,
            self._msgs, n_msgs, self._active, self._pmsg, self._stats,
        )  # fmt: skip
        if self._learning:
            n_ext, ext_sum, pop_sum = self._stats
            if n_ext == 0 or ext_sum < cfg.cover_threshold * (pop_sum / cfg.population_size):
                self._cover(env, n_msgs, n)
                self.n_covered += 1
                n = self._match(
                    self.care, self.val, self.neg, self.internal, self.strength,
                    self._msgs, n_msgs, self._active, self._pmsg, self._stats,
                )  # fmt: skip
        self.n_matched = int(n)
        noise = self.rng.standard_normal(n) if self._noisy and n else self._noise0
        if self._roulette:
            self._fp[K.F_U] = self.rng.random()
        ip = self._ip
        ip[K.I_SLOTS] = max(0, cfg.message_list_size - n_env) if self._internal_on else 0
        ip[K.I_LEARN] = self._learning
        self._auction(
            self.care, self.val, self.neg, self.act_care, self.act_val, self.internal,
            self.strength, self.bidf, self._msgs, self._posters, n_msgs, self._active,
            self._pmsg, n, noise, self._last_as, self._last_as.size, self._fp, ip,
            self._out_as, self._out_iw, self._out_imsg, self._recv, self._isp, self._pay,
            self._eb, self._acts, self._res,
        )  # fmt: skip
        action, n_as, n_iw = self._res.tolist()
        if action < 0:  # nothing external matched and covering is off (frozen)
            action = int(self.rng.integers(self._amask + 1))
        self._last_as = self._out_as[:n_as].copy()
        self._pend_msgs = self._out_imsg[:n_iw].copy()
        self._pend_posters = self._out_iw[:n_iw].copy()
        self.cycle += 1
        if self._learning:
            self._ga_clock += 1
        return action

    def reward(self, payoff: float) -> None:
        """Give the payoff for the action just performed to the action set (split equally).

        Negative payoff is punishment. Ignored while frozen or when no classifier acted (the
        frozen fallback action). Calling it twice for one cycle pays twice.

        Raises:
            ValueError: For a non-finite payoff.
        """
        p = float(payoff)
        if not math.isfinite(p):
            raise ValueError(f"payoff must be a finite number, got {payoff!r}")
        n = self._last_as.size
        if not self._learning or n == 0:
            return
        share = p / n
        lo, hi = self.config.min_strength, self.config.max_strength
        s = self.strength
        for i in self._last_as.tolist():
            s[i] = min(max(float(s[i]) + share, lo), hi)

    def reset(self) -> None:
        """End an episode: empty the message list and forget the last action set.

        The population and strengths are kept. A :meth:`reward` after :meth:`reset` and
        before the next :meth:`step` pays nobody.
        """
        self._pend_msgs = np.zeros(0, np.int64)
        self._pend_posters = np.zeros(0, np.int64)
        self._last_as = np.zeros(0, np.int64)

    # --------------------------------------------------------------------- internals

    def _env_messages(self, messages: Sequence[int] | int) -> list[int]:
        top = self._cmask
        if type(messages) is list and messages:  # fast path: a list of plain ints in range
            for m in messages:
                if type(m) is not int or m < 0 or m > top:
                    break
            else:
                return messages
        if isinstance(messages, numbers.Integral):
            messages = [messages]
        env = [operator.index(m) for m in messages]
        if not env:
            raise ValueError("step() needs at least one environment message")
        for m in env:
            if m < 0 or m > top:
                raise ValueError(
                    f"message {m} does not fit condition_bits={self.config.condition_bits} "
                    f"(use 0..{top})"
                )
        return env

    def _fill_list(self, env: list[int]) -> int:
        n_env = len(env)
        free = max(0, self.config.message_list_size - n_env)
        k = min(free, self._pend_msgs.size)
        total = n_env + k
        if total > self._msgs.size:
            self._msgs = np.zeros(total + 8, np.int64)
            self._posters = np.zeros(total + 8, np.int64)
        self._msgs[:n_env] = env
        self._posters[:n_env] = K.ENV
        self._msgs[n_env:total] = self._pend_msgs[:k] | self._tag
        self._posters[n_env:total] = self._pend_posters[:k]
        return total

    def _random_genomes(self, n: int) -> tuple[np.ndarray, ...]:
        """Random rules: symbols, negation flags, internal-source flags, internal tags.

        Condition 1 always reads detector messages; further conditions read internal ones
        with probability ``p_internal`` (when internal messages are possible).
        """
        cfg = self.config
        rng = self.rng
        sym = rng.integers(2, size=(n, self._genes)).astype(np.int8)
        wild = rng.random((n, self._genes)) < cfg.p_wildcard
        if not cfg.pass_through_enabled:
            wild[:, -cfg.action_bits :] = False
        sym[wild] = 2
        neg = (rng.random((n, cfg.n_conditions)) < cfg.p_negation).astype(np.uint8)
        on = cfg.internal_enabled
        src = (rng.random((n, cfg.n_conditions)) < cfg.p_internal) & on
        src[:, 0] = False
        internal = (rng.random(n) < cfg.p_internal) & on
        return sym, neg, src.astype(np.uint8), internal.astype(np.uint8)

    def _randomise(self) -> None:
        sym, neg, src, internal = self._random_genomes(self.config.population_size)
        idx = np.arange(self.config.population_size)
        strength = np.full(idx.size, self.config.initial_strength)
        self._set_genomes(idx, sym, neg, src, internal, strength)

    def _set_genomes(
        self,
        idx: np.ndarray,
        sym: np.ndarray,
        neg: np.ndarray,
        src: np.ndarray,
        internal: np.ndarray,
        strength: np.ndarray,
    ) -> None:
        cfg = self.config
        cb, c = cfg.condition_bits, cfg.n_conditions
        cs = sym[:, : c * cb].reshape(len(idx), c, cb).astype(np.int64)
        a = sym[:, c * cb :].astype(np.int64)
        self.care[idx] = ((cs != 2) * self._cw).sum(axis=2) | self._tag
        self.val[idx] = ((cs == 1) * self._cw).sum(axis=2) | (src.astype(np.int64) * self._tag)
        self.act_care[idx] = ((a != 2) * self._aw).sum(axis=1)
        self.act_val[idx] = ((a == 1) * self._aw).sum(axis=1)
        self.neg[idx] = neg
        self.internal[idx] = internal
        self.strength[idx] = np.clip(strength, cfg.min_strength, cfg.max_strength)
        self._update_bidf(idx)
        self._forget(idx)

    def _update_bidf(self, idx: np.ndarray) -> None:
        cfg = self.config
        cared = np.bitwise_count(self.care[idx]).sum(axis=1) - cfg.n_conditions  # minus tag bits
        spec = cared / (cfg.n_conditions * cfg.condition_bits)
        w = cfg.bid_specificity
        self.bidf[idx] = (1.0 - w) + w * spec

    def _forget(self, idx: np.ndarray) -> None:
        """Drop replaced classifiers from the bookkeeping (posters, last action set)."""
        if self._pend_posters.size:
            gone = (self._pend_posters[:, None] == idx[None, :]).any(axis=1)
            if gone.any():
                self._pend_posters = np.where(gone, K.GONE, self._pend_posters)
        if self._last_as.size:
            keep = ~(self._last_as[:, None] == idx[None, :]).any(axis=1)
            if not keep.all():
                self._last_as = self._last_as[keep]

    def _genomes(self, idx: np.ndarray) -> np.ndarray:
        cfg = self.config
        c, cb = cfg.n_conditions, cfg.condition_bits
        care = self.care[idx][:, :, None] & self._cw
        val = self.val[idx][:, :, None] & self._cw
        cs = np.where(care != 0, (val != 0).astype(np.int8), np.int8(2)).reshape(len(idx), c * cb)
        ac = self.act_care[idx][:, None] & self._aw
        av = self.act_val[idx][:, None] & self._aw
        a = np.where(ac != 0, (av != 0).astype(np.int8), np.int8(2))
        return np.concatenate((cs, a), axis=1).astype(np.int8)

    def _ga(self) -> None:
        """One GA invocation: strength-proportional parents, one-point crossover over the
        whole rule, mutation over {0, 1, *}, offspring replace the weakest (or crowding)."""
        cfg = self.config
        rng = self.rng
        n_off = cfg.ga_replace
        N = cfg.population_size
        G = self._genes
        cb, c = cfg.condition_bits, cfg.n_conditions
        s = self.strength
        cum = np.cumsum(s)
        n_par = n_off + (n_off & 1)
        u = rng.random(n_par) * cum[-1]
        parents = np.minimum(np.searchsorted(cum, u, side="right"), N - 1)
        sym = self._genomes(parents)
        neg = self.neg[parents].copy()
        src = ((self.val[parents] & self._tag) != 0).astype(np.uint8)
        tag = self.internal[parents].copy()
        n_pairs = n_par // 2
        do_cross = rng.random(n_pairs) < cfg.p_crossover
        points = rng.integers(1, G, size=n_pairs) if G > 1 else np.ones(n_pairs, np.int64)
        cond_start = np.arange(c) * cb
        for k in np.flatnonzero(do_cross):
            a, b, pt = 2 * k, 2 * k + 1, int(points[k])
            sym[[a, b], pt:] = sym[[b, a], pt:]
            tail = cond_start >= pt
            neg[[a, b]] = np.where(tail, neg[[b, a]], neg[[a, b]])
            src[[a, b]] = np.where(tail, src[[b, a]], src[[a, b]])
            tag[[a, b]] = tag[[b, a]]  # the tag travels with the action (always in the tail)
        mut = rng.random((n_par, G)) < cfg.p_mutation
        shift = rng.integers(1, 3, size=(n_par, G)).astype(np.int8)
        mutated = (sym + shift) % 3
        if not cfg.pass_through_enabled:
            act = slice(c * cb, G)
            mutated[:, act] = 1 - sym[:, act]
        sym = np.where(mut, mutated, sym).astype(np.int8)
        if cfg.p_negation > 0.0:
            flip = rng.random((n_par, c)) < cfg.p_mutation
            neg = np.where(flip, 1 - neg, neg).astype(np.uint8)
        if cfg.internal_enabled:
            flip = rng.random((n_par, c)) < cfg.p_mutation
            src = np.where(flip, 1 - src, src).astype(np.uint8)
            flip = rng.random(n_par) < cfg.p_mutation
            tag = np.where(flip, 1 - tag, tag).astype(np.uint8)
        pair_mean = (s[parents[0::2]] + s[parents[1::2]]) / 2.0
        off_strength = np.repeat(pair_mean * cfg.offspring_strength, 2)[:n_off]
        sym, neg, src, tag = sym[:n_off], neg[:n_off], src[:n_off], tag[:n_off]
        victims = self._victims(sym)
        self._set_genomes(victims, sym, neg, src, tag, off_strength)

    def _victims(self, offspring: np.ndarray) -> np.ndarray:
        cfg = self.config
        n_off = offspring.shape[0]
        if cfg.crowding_factor == 0:
            return np.argsort(self.strength, kind="stable")[:n_off]
        rng = self.rng
        s = self.strength.copy()
        chosen = np.zeros(n_off, np.int64)
        N = cfg.population_size
        for o in range(n_off):
            draws = rng.integers(N, size=(cfg.crowding_factor, cfg.crowding_subpop))
            worst = draws[np.arange(cfg.crowding_factor), np.argmin(s[draws], axis=1)]
            sim = (self._genomes(worst) == offspring[o]).sum(axis=1)
            pick = int(worst[np.argmax(sim)])
            if not math.isfinite(s[pick]):  # every draw already chosen: take the weakest left
                pick = int(np.argmin(s))
            chosen[o] = pick
            s[pick] = math.inf
        return chosen

    def _cover(self, env: list[int], n_msgs: int, n_active: int) -> None:
        """Replace the weakest classifier by an external one matching a detector message.

        Each condition copies a randomly chosen detector message with every bit turned into
        ``*`` with probability ``cover_wildcard``; the action is drawn among those no matching
        external classifier advocates (all, if every action is advocated); the strength is
        the population's mean.
        """
        cfg = self.config
        rng = self.rng
        s = self.strength
        victim = int(np.argmin(s))
        mean = float(np.cumsum(s)[-1]) / cfg.population_size
        for j in range(cfg.n_conditions):
            m = env[int(rng.integers(len(env)))]
            wild = int(self._cw[rng.random(cfg.condition_bits) < cfg.cover_wildcard].sum())
            care = self._cmask & ~wild
            self.care[victim, j] = care | self._tag  # a detector condition
            self.val[victim, j] = m & care
        act = self._active[:n_active]
        is_ext = self.internal[act] == 0
        ext = act[is_ext]
        pm = self._pmsg[:n_active][is_ext]
        base = np.where(pm >= 0, self._msgs[np.maximum(pm, 0)], 0)
        advocated = set(((self.act_val[ext] | (base & ~self.act_care[ext])) & self._amask).tolist())
        if cfg.action_bits <= 12 and len(advocated) <= self._amask:
            choices = [a for a in range(self._amask + 1) if a not in advocated]
            action = choices[int(rng.integers(len(choices)))]
        else:
            action = int(rng.integers(self._amask + 1))
        self.act_care[victim] = self._amask
        self.act_val[victim] = action
        self.neg[victim] = 0
        self.internal[victim] = 0
        self.strength[victim] = min(max(mean, cfg.min_strength), cfg.max_strength)
        idx = np.array([victim])
        self._update_bidf(idx)
        self._forget(idx)

    # --------------------------------------------------------------------- serialisation

    def to_dict(self) -> dict[str, Any]:
        """The module's part of the rule-set contract, plus the state to resume exactly.

        Returns:
            ``{"config": {...}, "classifiers": [{"rule": str, "strength": float}, ...],
            "state": {"cycle", "ga_clock", "learning", "pending", "action_set"}}``, where
            ``pending`` lists ``[message, poster]`` of the internal messages for the next list
            (poster -2 = replaced since) and ``action_set`` the indices of the classifiers
            that acted last (they receive the next reward and, with ``env_chain``, the next
            chain payment). JSON-able; floats round-trip exactly through ``json``.
        """
        return {
            "config": self.config.to_dict(),
            "classifiers": [
                {"rule": str(r), "strength": float(s)}
                for r, s in zip(self.rules, self.strength, strict=True)
            ],
            "state": {
                "cycle": int(self.cycle),
                "ga_clock": int(self._ga_clock),
                "learning": bool(self._learning),
                "pending": [
                    [int(m), int(p)]
                    for m, p in zip(self._pend_msgs, self._pend_posters, strict=True)
                ],
                "action_set": [int(i) for i in self._last_as],
            },
        }

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], rng: np.random.Generator, *, backend: str | None = None
    ) -> ClassifierSystem:
        """Rebuild a classifier system from :meth:`to_dict`'s output.

        ``"state"`` is optional (a bare rule set starts a fresh episode, learning on); with
        it, the system continues exactly where the saved one stopped, given an rng in the
        same state.

        Raises:
            ValueError: Naming the bad field, for anything missing, mistyped or out of range.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"an LCS state must be a dict, got {type(d).__name__}")
        for key in ("config", "classifiers"):
            if key not in d:
                raise ValueError(f"LCS state: missing key {key!r}")
        unknown = sorted(str(k) for k in d if k not in ("config", "classifiers", "state"))
        if unknown:
            raise ValueError(f"LCS state: unknown key(s) {unknown}")
        cfg = LCSConfig.from_dict(d["config"])
        classifiers = d["classifiers"]
        if not isinstance(classifiers, list):
            raise ValueError("classifiers: must be a list of {'rule': ..., 'strength': ...}")
        if len(classifiers) != cfg.population_size:
            raise ValueError(
                f"classifiers: has {len(classifiers)} entries but config.population_size is "
                f"{cfg.population_size}"
            )
        self = cls(cfg, rng, backend=backend, _empty=True)
        rules, strengths = [], []
        for i, entry in enumerate(classifiers):
            where = f"classifiers[{i}]"
            if not isinstance(entry, Mapping):
                raise ValueError(f"{where}: must be a dict with 'rule' and 'strength'")
            for key in ("rule", "strength"):
                if key not in entry:
                    raise ValueError(f"{where}: missing key {key!r}")
            extra = sorted(str(k) for k in entry if k not in ("rule", "strength"))
            if extra:
                raise ValueError(f"{where}: unknown key(s) {extra}")
            if not isinstance(entry["rule"], str):
                raise ValueError(f"{where}.rule: must be rule text like '*1*;011 -> 010'")
            try:
                rule = Rule.parse(
                    entry["rule"],
                    condition_bits=cfg.condition_bits,
                    action_bits=cfg.action_bits,
                    n_conditions=cfg.n_conditions,
                    allow_internal=cfg.internal_enabled,
                    allow_pass_through=cfg.pass_through_enabled,
                )
            except ValueError as exc:
                raise ValueError(f"{where}.rule: {exc}") from None
            rules.append(rule)
            strengths.append(
                _finite(entry["strength"], f"{where}.strength", cfg.min_strength, cfg.max_strength)
            )
        for i, rule in enumerate(rules):
            care, val, acare, aval = rule.masks()
            self.care[i] = [c | self._tag for c in care]
            self.val[i] = [
                v | (self._tag if r else 0) for v, r in zip(val, rule.sources, strict=True)
            ]
            self.neg[i] = rule.negated
            self.act_care[i] = acare
            self.act_val[i] = aval
            self.internal[i] = rule.internal
        self.strength[:] = strengths
        self._update_bidf(np.arange(cfg.population_size))
        if "state" in d:
            self._load_state(d["state"])
        return self

    def _load_state(self, st: Any) -> None:
        cfg = self.config
        n = cfg.population_size
        if not isinstance(st, Mapping):
            raise ValueError("state: must be a dict")
        keys = ("cycle", "ga_clock", "learning", "pending", "action_set")
        for key in keys:
            if key not in st:
                raise ValueError(f"state: missing key {key!r}")
        unknown = sorted(str(k) for k in st if k not in keys)
        if unknown:
            raise ValueError(f"state: unknown key(s) {unknown}")
        cycle = _int(st["cycle"], "state.cycle", 0, None)
        ga_clock = _int(st["ga_clock"], "state.ga_clock", 0, cfg.ga_period)
        if not isinstance(st["learning"], bool):
            raise ValueError("state.learning: must be true or false")
        pending = st["pending"]
        if not isinstance(pending, list) or len(pending) > cfg.message_list_size:
            raise ValueError(
                f"state.pending: must be a list of at most message_list_size="
                f"{cfg.message_list_size} [message, poster] pairs"
            )
        if pending and not cfg.internal_enabled:
            raise ValueError("state.pending: internal messages are off for this config")
        msgs, posters = [], []
        for i, pair in enumerate(pending):
            if not isinstance(pair, list | tuple) or len(pair) != 2:
                raise ValueError(f"state.pending[{i}]: must be a [message, poster] pair")
            msgs.append(_int(pair[0], f"state.pending[{i}][0]", 0, self._cmask))
            posters.append(_int(pair[1], f"state.pending[{i}][1]", K.GONE, n - 1))
            if posters[-1] == K.ENV:
                raise ValueError(
                    f"state.pending[{i}][1]: poster -1 is a detector; use a classifier index "
                    f"0..{n - 1} or -2 (replaced)"
                )
        aset = st["action_set"]
        if not isinstance(aset, list):
            raise ValueError("state.action_set: must be a list of classifier indices")
        idx = [_int(x, f"state.action_set[{i}]", 0, n - 1) for i, x in enumerate(aset)]
        if len(set(idx)) != len(idx):
            raise ValueError("state.action_set: indices must be distinct")
        self.cycle = cycle
        self._ga_clock = ga_clock
        self._learning = st["learning"]
        self._pend_msgs = np.array(msgs, np.int64)
        self._pend_posters = np.array(posters, np.int64)
        self._last_as = np.array(idx, np.int64)


def _int(x: Any, where: str, lo: int | None, hi: int | None) -> int:
    if not isinstance(x, int) or isinstance(x, bool):
        raise ValueError(f"{where}: must be an integer, got {type(x).__name__}")
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise ValueError(f"{where}: {x} is out of range [{lo}, {hi}]")
    return x


def _finite(x: Any, where: str, lo: float, hi: float) -> float:
    if not isinstance(x, int | float) or isinstance(x, bool):
        raise ValueError(f"{where}: must be a number, got {type(x).__name__}")
    try:
        v = float(x)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f"{where}: must be finite, got {x!r}")
    if not lo <= v <= hi:
        raise ValueError(f"{where}: {v} lies outside [min_strength, max_strength] = [{lo}, {hi}]")
    return v


# ----------------------------------------------------------------------------------------
# rule-set envelope
# ----------------------------------------------------------------------------------------


@dataclass
class RuleSet:
    """A loaded rule set: the architecture's name, its modules and any extra fields."""

    architecture: str
    modules: dict[str, ClassifierSystem]
    extra: dict[str, Any]


_ENVELOPE_KEYS = ("format", "version", "architecture", "modules")


def ruleset_to_dict(
    modules: Mapping[str, ClassifierSystem], architecture: str, **extra: Any
) -> dict[str, Any]:
    """The versioned rule-set envelope (ARCHITECTURE.md's contract).

    Args:
        modules: Module name -> classifier system.
        architecture: The architecture's name, e.g. ``"monolithic"``.
        **extra: Further JSON-able top-level fields (not one of the envelope's own keys).

    Returns:
        ``{"format": "animat-ruleset", "version": 1, "architecture": ..., "modules": {name:
        lcs.to_dict()}, **extra}``.
    """
    if not isinstance(architecture, str) or not architecture:
        raise ValueError("architecture must be a non-empty string like 'monolithic'")
    if not isinstance(modules, Mapping) or not modules:
        raise ValueError("modules must be a non-empty dict {name: ClassifierSystem}")
    clash = [k for k in extra if k in _ENVELOPE_KEYS]
    if clash:
        raise ValueError(f"extra field(s) {clash} clash with the envelope's own keys")
    out: dict[str, Any] = {
        "format": RULESET_FORMAT,
        "version": RULESET_VERSION,
        "architecture": architecture,
        "modules": {},
    }
    for name, lcs in modules.items():
        if not isinstance(name, str) or not isinstance(lcs, ClassifierSystem):
            raise ValueError(f"modules[{name!r}] must map a str to a ClassifierSystem")
        out["modules"][name] = lcs.to_dict()
    out.update(extra)
    return out


def ruleset_from_dict(
    d: Mapping[str, Any],
    rng: np.random.Generator | Mapping[str, np.random.Generator],
    *,
    backend: str | None = None,
) -> RuleSet:
    """Load and validate a rule-set envelope.

    Args:
        d: The envelope (as from :func:`ruleset_to_dict`, possibly through JSON).
        rng: One Generator shared by all modules, or one per module name.
        backend: Passed to :meth:`ClassifierSystem.from_dict`.

    Returns:
        The :class:`RuleSet`; modules keep the envelope's order.

    Raises:
        ValueError: Naming the bad field (``format``, ``version``, ``modules.<name>...``).
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"a rule set must be a dict, got {type(d).__name__}")
    for key in _ENVELOPE_KEYS:
        if key not in d:
            raise ValueError(f"rule set: missing key {key!r}")
    if d["format"] != RULESET_FORMAT:
        raise ValueError(f"format: expected {RULESET_FORMAT!r}, got {d['format']!r}")
    if not isinstance(d["version"], int) or isinstance(d["version"], bool):
        raise ValueError(f"version: must be the integer {RULESET_VERSION}")
    if d["version"] != RULESET_VERSION:
        raise ValueError(
            f"version: this code reads version {RULESET_VERSION}, got {d['version']!r}"
        )
    arch = d["architecture"]
    if not isinstance(arch, str) or not arch:
        raise ValueError("architecture: must be a non-empty string")
    mods = d["modules"]
    if not isinstance(mods, Mapping) or not mods:
        raise ValueError("modules: must be a non-empty dict {name: module state}")
    out: dict[str, ClassifierSystem] = {}
    for name, state in mods.items():
        if not isinstance(name, str):
            raise ValueError(f"modules: names must be strings, got {name!r}")
        if isinstance(rng, Mapping):
            if name not in rng:
                raise ValueError(f"modules.{name}: no rng given for this module")
            r = rng[name]
        else:
            r = rng
        try:
            out[name] = ClassifierSystem.from_dict(state, r, backend=backend)
        except ValueError as exc:
            raise ValueError(f"modules.{name}: {exc}") from None
    extra = {k: v for k, v in d.items() if k not in _ENVELOPE_KEYS}
    return RuleSet(arch, out, extra)


# ----------------------------------------------------------------------------------------
# robot controller
# ----------------------------------------------------------------------------------------

#: Bits of a robot sensor message (N E S W) when a modality is named without a width.
MODALITY_BITS = 4


def _inputs(modalities: Any) -> tuple[tuple[str, int], ...]:
    """Normalise ``["light", ("light_dist", 6)]`` to ``(("light", 4), ("light_dist", 6))``."""
    if isinstance(modalities, str):
        modalities = (modalities,)
    try:
        items = list(modalities)
    except TypeError:
        items = None
    out = []
    for item in items or ():
        if isinstance(item, str) and item:
            out.append((item, MODALITY_BITS))
        elif (
            isinstance(item, list | tuple)
            and len(item) == 2
            and isinstance(item[0], str)
            and item[0]
            and isinstance(item[1], int)
            and not isinstance(item[1], bool)
            and 1 <= item[1] <= MAX_BITS
        ):
            out.append((item[0], int(item[1])))
        else:
            items = None
            break
    if not items:
        raise ValueError(
            "modalities must be a non-empty list of names like ['light'] or [name, bits] pairs "
            f"like [['light', 4], ['light_dist', 6]], got {modalities!r}"
        )
    return tuple(out)


class LCSController(Controller):
    """One classifier system as a monolithic robot brain.

    The messages of ``modalities`` are concatenated into one detector message, the first
    modality in the most significant bits: ``("light", "heat")`` with light ``1100`` and heat
    ``0001`` gives ``11000001``. A modality named alone has 4 bits (N E S W); a
    ``(name, bits)`` pair gives another width. The LCS acts with 4-bit motor messages
    (``d d d m``); rewards and :attr:`learning` are forwarded to it.

    Args:
        modalities: Modalities to read, e.g. ``("light",)``.
        rng: The LCS's randomness (needed unless ``lcs`` is given).
        config: LCS parameters; default ``LCSConfig(condition_bits=<total bits>,
            action_bits=4)``, i.e. the defaults of :class:`LCSConfig`. Its widths must agree.
        lcs: Use this classifier system instead of building one (e.g. a loaded one).
        backend: Passed to :class:`ClassifierSystem`.
    """

    name = "lcs"

    def __init__(
        self,
        modalities: Sequence[str | tuple[str, int]] = ("light",),
        rng: np.random.Generator | None = None,
        config: LCSConfig | None = None,
        *,
        lcs: ClassifierSystem | None = None,
        backend: str | None = None,
    ):
        inputs = _inputs(modalities)
        bits = sum(b for _, b in inputs)
        if bits > MAX_BITS:
            raise ValueError(f"modalities {inputs} need {bits} bits; at most {MAX_BITS} fit")
        if lcs is None:
            if rng is None:
                raise ValueError("LCSController needs rng=np.random.default_rng(seed)")
            if config is None:
                config = LCSConfig(condition_bits=bits, action_bits=4)
            lcs = ClassifierSystem(config, rng, backend=backend)
        cfg = lcs.config
        if cfg.condition_bits != bits or cfg.action_bits != 4:
            raise ValueError(
                f"modalities {[list(i) for i in inputs]} give {bits}-bit messages and the motor "
                f"message has 4 bits; the LCS has condition_bits={cfg.condition_bits}, "
                f"action_bits={cfg.action_bits}: use LCSConfig(condition_bits={bits}, "
                "action_bits=4)"
            )
        self.inputs = inputs
        self.modalities = tuple(n for n, _ in inputs)
        self.lcs = lcs

    @classmethod
    def for_inputs(
        cls,
        modalities: Sequence[str | tuple[str, int]],
        rng: np.random.Generator,
        config: LCSConfig | None = None,
        **overrides: Any,
    ) -> LCSController:
        """Build one with the default config for these inputs, with field overrides.

        Example: ``LCSController.for_inputs(["light"], rng, population_size=200)``.

        Raises:
            ValueError: For bad modalities or config values (TypeError for wrong types).
        """
        inputs = _inputs(modalities)
        bits = sum(b for _, b in inputs)
        base = asdict(config) if config is not None else {}
        base.update({"condition_bits": bits, "action_bits": 4})
        base.update(overrides)
        return cls(inputs, rng, LCSConfig(**base))

    @property
    def learning(self) -> bool:  # type: ignore[override]
        """Forwarded to the classifier system."""
        return self.lcs.learning

    @learning.setter
    def learning(self, value: bool) -> None:
        self.lcs.learning = value

    def reset(self) -> None:
        """End the episode in the LCS (message list and last action set)."""
        self.lcs.reset()

    def act(self, messages: Mapping[str, int]) -> int:
        msg = 0
        for name, bits in self.inputs:
            try:
                v = messages[name]
            except KeyError:
                raise ValueError(
                    f"LCSController reads modality {name!r}, but the messages have only "
                    f"{sorted(messages)}"
                ) from None
            v = int(v)
            if not 0 <= v < (1 << bits):
                raise ValueError(f"modality {name!r}: expected a {bits}-bit message, got {v}")
            msg = (msg << bits) | v
        return self.lcs.step([msg])

    def reward(self, payoff: float | Mapping[str, float]) -> None:
        """Forward the payoff; a mapping must hold the module name ``"lcs"``."""
        if isinstance(payoff, Mapping):
            if "lcs" not in payoff:
                raise ValueError(
                    f"a per-module payoff for LCSController needs key 'lcs', got {sorted(payoff)}"
                )
            payoff = payoff["lcs"]
        self.lcs.reward(payoff)

    def to_dict(self) -> dict[str, Any]:
        """The full rule-set envelope: architecture ``"monolithic"``, one module ``"lcs"``,
        and ``"inputs": [[modality, bits], ...]``."""
        return ruleset_to_dict(
            {"lcs": self.lcs}, "monolithic", inputs=[[n, b] for n, b in self.inputs]
        )

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], rng: np.random.Generator, *, backend: str | None = None
    ) -> LCSController:
        """Load :meth:`to_dict`'s envelope.

        Raises:
            ValueError: If it is not a valid monolithic rule set with one module ``"lcs"``.
        """
        rs = ruleset_from_dict(d, rng, backend=backend)
        if rs.architecture != "monolithic":
            raise ValueError(f"architecture: expected 'monolithic', got {rs.architecture!r}")
        if list(rs.modules) != ["lcs"]:
            raise ValueError(f"modules: expected one module 'lcs', got {list(rs.modules)}")
        if "inputs" not in rs.extra:
            raise ValueError("rule set: missing key 'inputs' ([[modality, bits], ...])")
        try:
            inputs = _inputs(rs.extra["inputs"])
        except ValueError as exc:
            raise ValueError(f"inputs: {exc}") from None
        try:
            return cls(inputs, lcs=rs.modules["lcs"])
        except ValueError as exc:
            raise ValueError(f"inputs: {exc}") from None
