"""A strength-based learning classifier system (Holland / Goldberg's SCS / Riolo's CFS-C).

One :class:`ClassifierSystem` is one LCS of the paper (section II): a population of rules
(:mod:`controllers.rules`) with strengths, a message list, a performance system (matching,
auction, effector conflict resolution), the bucket brigade, and a genetic algorithm with
covering. It is the ``strength`` kind of :class:`controllers.learner.Learner`; its
parameters are :class:`controllers.lcs_config.LCSConfig`.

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
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from controllers import _kernels as K
from controllers._config import (
    check_classifier_entry,
    check_finite,
    check_int,
    check_keys,
    check_learner_args,
    check_module_keys,
)
from controllers.lcs_config import EFFECTOR_CHOICES, LCSConfig
from controllers.learner import Learner, register
from controllers.rules import Rule, unmask

#: Calls of :meth:`ClassifierSystem.telemetry` between two re-rankings of its top rules.
RANK_EVERY = 10


@register
class ClassifierSystem(Learner):
    """One strength-based learning classifier system (see the module docstring for the cycle).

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

    kind = "strength"
    config_class = LCSConfig

    def __init__(
        self,
        config: LCSConfig,
        rng: np.random.Generator,
        *,
        backend: str | None = None,
        _empty: bool = False,
    ):
        check_learner_args(config, LCSConfig, rng)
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
        #: Learning cycles each classifier was in the action set (0 for new or replaced ones).
        self.experience = np.zeros(n, np.int64)
        self._texts: tuple[tuple[int, int], dict[int, str]] = ((-1, -1), {})
        self._ranked: list[int] = []
        self._rank_calls = 0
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

    def weight(self) -> float:
        """Strength of the strongest classifier of the last action set (0 if none)."""
        idx = self._last_as
        if idx.size == 0:
            return 0.0
        return float(self.strength[idx].max())

    def rule_text(self, i: int) -> str:
        """``str(self.rule(i))``, cached until the GA or covering changes the rules."""
        key = (self.n_ga, self.n_covered)
        if self._texts[0] != key:
            self._texts = (key, {})
        cache = self._texts[1]
        text = cache.get(i)
        if text is None:
            text = cache[i] = str(self.rule(i))
        return text

    def telemetry(self, top: int = 3) -> dict[str, Any]:
        """For recordings: ``matched``, the ``winner`` (strongest of the last action set)
        and its strength ``winner_value``, ``top_rules`` (the ``top`` strongest among the
        classifiers that have acted, re-ranked every :data:`RANK_EVERY` calls), ``ga_events``
        and ``covered``."""
        idx = self._last_as
        strength = self.strength
        winner, value = "", 0.0
        if idx.size:
            best = int(idx[0]) if idx.size == 1 else int(idx[np.argmax(strength[idx])])
            winner, value = self.rule_text(best), float(strength[best])
        n_acted = int(np.count_nonzero(self.experience))
        stale = len(self._ranked) < min(top, n_acted) or any(
            self.experience[i] == 0 for i in self._ranked
        )
        if stale or self._rank_calls % RANK_EVERY == 0:
            acted = np.flatnonzero(self.experience)
            k = min(top, acted.size)
            best_k = acted[np.argsort(-strength[acted], kind="stable")[:k]] if k else acted
            self._ranked = best_k.tolist()
        self._rank_calls += 1
        return {
            "matched": int(self.n_matched),
            "winner": winner,
            "winner_value": value,
            "top_rules": [(self.rule_text(i), float(strength[i])) for i in self._ranked],
            "ga_events": int(self.n_ga),
            "covered": int(self.n_covered),
        }

    def rule_table(self) -> list[dict[str, Any]]:
        """Every classifier: ``rule``, ``strength`` and ``experience``, in population order."""
        return [
            {"rule": self.rule_text(i), "strength": float(s), "experience": int(e)}
            for i, (s, e) in enumerate(zip(self.strength, self.experience, strict=True))
        ]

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
        if n_as and self._learning:
            self.experience[self._last_as] += 1
        self._pend_msgs = self._out_imsg[:n_iw].copy()
        self._pend_posters = self._out_iw[:n_iw].copy()
        self.cycle += 1
        if self._learning:
            self._ga_clock += 1
        return action

    def reward(self, payoff: float, *, executed: bool = True) -> None:
        """Give the payoff for the cycle just performed to the action set (split equally).

        Negative payoff is punishment. Ignored while frozen or when no classifier acted (the
        frozen fallback action). Calling it twice for one cycle pays twice. ``executed`` is
        not looked at: an LCS whose proposal a switch overruled is paid the black box's
        payoff all the same (the paper's black-box reward, with its noise).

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
        self.experience[idx] = 0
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
            "state": {"cycle", "ga_clock", "learning", "pending", "action_set",
            "experience"}}``, where
            ``pending`` lists ``[message, poster]`` of the internal messages for the next list
            (poster -2 = replaced since) and ``action_set`` the indices of the classifiers
            that acted last (they receive the next reward and, with ``env_chain``, the next
            chain payment) and ``experience`` how often each classifier acted (optional on
            load). JSON-able; floats round-trip exactly through ``json``.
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
                "experience": [int(e) for e in self.experience],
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
        check_module_keys(d, "LCS state")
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
            check_classifier_entry(entry, where, ("rule", "strength"), "*1*;011 -> 010")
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
                check_finite(
                    entry["strength"],
                    f"{where}.strength",
                    cfg.min_strength,
                    cfg.max_strength,
                    bounds="[min_strength, max_strength]",
                )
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
        check_keys(st, "state", ("cycle", "ga_clock", "learning", "pending", "action_set"),
                   ("experience",))  # fmt: skip
        cycle = check_int(st["cycle"], "state.cycle", 0, 2**62)  # the kernels' int64
        # with the GA off (ga_replace 0) the clock counts on past the period, harmlessly
        top = cfg.ga_period if cfg.ga_replace else 2**62
        ga_clock = check_int(st["ga_clock"], "state.ga_clock", 0, top)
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
            msgs.append(check_int(pair[0], f"state.pending[{i}][0]", 0, self._cmask))
            posters.append(check_int(pair[1], f"state.pending[{i}][1]", K.GONE, n - 1))
            if posters[-1] == K.ENV:
                raise ValueError(
                    f"state.pending[{i}][1]: poster -1 is a detector; use a classifier index "
                    f"0..{n - 1} or -2 (replaced)"
                )
        aset = st["action_set"]
        if not isinstance(aset, list):
            raise ValueError("state.action_set: must be a list of classifier indices")
        idx = [check_int(x, f"state.action_set[{i}]", 0, n - 1) for i, x in enumerate(aset)]
        if len(set(idx)) != len(idx):
            raise ValueError("state.action_set: indices must be distinct")
        self.cycle = cycle
        self._ga_clock = ga_clock
        self._learning = st["learning"]
        self._pend_msgs = np.array(msgs, np.int64)
        self._pend_posters = np.array(posters, np.int64)
        self._last_as = np.array(idx, np.int64)
        if "experience" in st:
            exp = st["experience"]
            if not isinstance(exp, list) or len(exp) != n:
                raise ValueError(f"state.experience: must be a list of {n} counts")
            self.experience[:] = [
                check_int(x, f"state.experience[{i}]", 0, 2**62) for i, x in enumerate(exp)
            ]
