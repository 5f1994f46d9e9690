"""The complete model's architecture: Tinbergen's instinct centers (paper section IV-A).

A hierarchy of *centers*, each a classifier system of either kind. The lowest level's
centers (the *leaves*) are the behaviour modules, each on its own stimulus, as in the other
architectures; the centers above (*higher centers*) coordinate their children. A center
may have several parents (characteristic 11). Each cycle, from the top level down
(``docs/architecture.md``, "The complete model"):

1. **Stimulus.** A leaf's stimulus ``s`` is 1 when its stimulus field is not ``0000``
   (the other architectures' "active") and, for a leaf with a *domain*
   (``layout.params.domains``, made by extendibility on messages below), is one of the
   domain's values; else 0. A higher center's is 1 when any leaf below it is stimulated
   (a leaf split off one of them included).
2. **Excitation** ``E = stimulus_gain * s + motivation_gain * M + sum of the parents'
   signals``. ``M`` in [0, 1] is the center's motivation, read from the robot's internal
   state as a message (Rob2's ``hunger`` level, ``M = value / (2**bits - 1)``; 0 for a
   center without one). A parent's signal to a child is ``parent_gain`` times the level
   (``parent_levels``) its 2-bit code for that child names: positive levels excite,
   negative ones inhibit.
3. **Inhibition** (competition, characteristic 6): ``I = inhibition * sum of max(A', 0)``
   over the same level's other centers that were *released* on the previous cycle and are
   still stimulated, ``A'`` their activation then (a center whose stimulus has gone stops
   inhibiting at once). The **activational status** is ``A = E - I``. With ``settle`` = T
   > 0 the competition runs within the cycle instead: from ``A = E``, T rounds of ``A = E -
   inhibition * sum of max(A, 0)`` over the same level's other *stimulated* centers, each
   round from the previous round's values (a center whose stimulus has just appeared
   inhibits its rivals on that very cycle, not one cycle later).
4. **Release** (the innate releasing mechanism, characteristic 5): a stimulated center is
   released when ``A >= release_threshold``, and stays released while
   ``A >= release_threshold - release_hysteresis`` (hysteresis: once released, a center
   is not dropped for a dip of its activation); one without its stimulus never is. With
   ``release_threshold`` 0 the releasing mechanisms are off: a stimulated center is
   released whenever ``A > 0``.
5. **Higher levels learn.** A released higher center with at least two stimulated
   leaves below it (a conflict to settle) steps its learner on the stimulus bits of the
   leaves below it (its receptive field, in leaf order) and answers one 2-bit code per
   child; the codes are its signals to its children this cycle (0 otherwise). It
   proposes its *subtree's move*, the activation-weighted average of the released leaves
   below it (as in 6), judged under per-module rewards by the first active behaviour of
   its leaves (``Proposal.behaviour`` ``"predator|light"``); a black-box payoff pays it
   for the performed move.
6. **The move** (characteristic 8): every stimulated leaf steps its learner and proposes a
   move (so that under per-module rewards each learns from its own behaviour, released or
   not); the performed move is the activation-weighted average of the *released* leaves'
   proposed direction vectors, mapped to the nearest direction ("stay" when shorter than
   ``stay_below``, or when no leaf is released). The released leaf with the largest
   weight is the one *in control*; stimulated leaves that were not released are
   *overruled* (a black-box payoff reaches them with ``executed=False``).

**Growth** (characteristic 4 and extendibility), when the controller was built fresh
(:class:`Growth`; a loaded rule set grows only after :meth:`Tinbergen.allow_growth`, which
``animat run --ruleset`` calls unless ``--frozen``):

- **Association** (``associate`` = a window of W cycles, 0: off): over the last W cycles,
  the controller counts for each pair of same-level centers the cycles in which both were
  released, unless a center already covers the leaves below both (a common ancestor, or
  one of the two itself: that one is adopted as their coordinator, nothing is made).
  When a pair's count reaches ``associate_threshold * W``, a center is created above the
  two, named after the leaves below it (``light+food``); it learns from then on, as every
  center does, and the counts start again.
- **Extendibility** (``candidates``: modules the robot can sense but no center handles):
  the first cycle a candidate's stimulus is present, it becomes a new leaf with a fresh
  learner, under a new center over it and the hierarchy's top centers (or lone leaves),
  named after the leaves below it; the others keep what they learned.
- **Extendibility on messages** (``novelty`` = N cycles, 0: off): a leaf watches the
  values of its stimulus field (at most :data:`DOMAIN_BITS` bits) it meets. A value it has
  not met is its own (it learns it) unless the leaf has gone N stimulated cycles without
  meeting a new value *and* its learner covers the value on that cycle (its rules do not
  match it: for the strength kind, no rule or their strength below ``cover_threshold`` of
  the mean, its ZCS-style covering; for the accuracy kind, fewer than ``theta_mna``
  actions). Then, after the cycle, the leaf *splits*: it keeps the
  values it has met as its domain (and what it learned: it is no longer stimulated by the
  others, so it is not retrained on them), and a new leaf (``light'``: same inputs,
  behaviour and motivation, a fresh learner) takes every other value. The new leaf stands
  in its source's place (``split_from``): the centers above the source read "the source
  or the new leaf is stimulated" in the source's bit, send the new leaf what they send
  the source, and count it among their subtree's leaves; association counts it as its
  source. A leaf splits once (a leaf with a domain never does).

Each center's ``created_at`` is the controller's cycle it was created in (0: given).

A rule set carries the learners and the hierarchy, not the centers' activations and
releases of the last cycle: a loaded one starts as a fresh episode (no inhibition, nothing
released, on its first cycle).

The centers above the leaves travel in the rule set's ``layout.params.centers`` (``[{"name",
"children"}]``, children before parents), the motivations in ``layout.params.motivations``
(``{leaf: [modality, bits]}``), the domains in ``layout.params.domains`` (``{leaf: [value,
...]}``) and the split leaves in ``layout.params.split_from`` (``{leaf: source}``; a source
comes before its split leaf, both have disjoint domains and the same inputs).
"""

from __future__ import annotations

import collections
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from contract import STAY, motor_vector
from controllers.architectures import Architecture, _message
from controllers.base import Decision, ModuleSpec, Proposal
from controllers.learner import Learner, make_learner, sized

#: Defaults of the numeric parameters (``arch.*`` keys of a run's config).
DEFAULTS: dict[str, Any] = {
    "release_threshold": 0.5,
    "release_hysteresis": 0.25,
    "inhibition": 0.5,
    "stimulus_gain": 1.0,
    "motivation_gain": 1.0,
    "parent_gain": 2.0,
    "parent_levels": (-1.0, 0.0, 0.5, 1.0),
    "stay_below": 0.3,
    "associate": 0,
    "associate_threshold": 0.2,
    "settle": 0,
    "novelty": 0,
}
#: The most rounds of competition within a cycle (``settle``).
MAX_SETTLE = 20
#: The keys of a tinbergen layout's ``params``.
PARAM_KEYS = (*DEFAULTS, "centers", "motivations", "candidates", "domains", "split_from",
              "known")  # fmt: skip
#: The most children a higher center may have (its answer is 2 bits per child).
MAX_CHILDREN = 8
#: The longest name a grown center gets: a module name in the rule-set binary holds 16 ASCII
#: characters (``sim2real.packing``), so a grown hierarchy exports like a given one.
NAME_MAX = 16
#: The widest stimulus field a leaf's domain may restrict (its 16 values fit the C runtime's
#: 16-bit mask: ``sim2real.packing``); a wider leaf never splits (``novelty``).
DOMAIN_BITS = 4


@dataclass(frozen=True)
class Center:
    """A center above the leaves: its name, its children (centers or leaves) and level."""

    name: str
    children: tuple[str, ...]
    level: int = 2


def centers_from_params(value: Any, leaves: Sequence[str]) -> tuple[Center, ...]:
    """Read ``layout.params.centers``: higher centers, each after its children.

    Raises:
        ValueError: naming the bad entry.
    """
    if not isinstance(value, list | tuple):
        raise ValueError(
            "layout.params.centers: takes a list of centers above the leaves, e.g. "
            '[{"name": "root", "children": ["light", "food"]}] (or [] for none)'
        )
    level = {leaf: 1 for leaf in leaves}
    out: list[Center] = []
    for k, c in enumerate(value):
        where = f"layout.params.centers[{k}]"
        if not isinstance(c, Mapping) or set(c) - {"name", "children", "level"}:
            raise ValueError(f"{where}: takes name and children, got {c!r}")
        name, children = c.get("name"), c.get("children")
        if not isinstance(name, str) or not name:
            raise ValueError(f"{where}.name: must be a non-empty string, got {name!r}")
        if name in level:
            raise ValueError(f"{where}.name: {name!r} is used twice (center names are unique)")
        if (not isinstance(children, list | tuple) or not 2 <= len(children) <= MAX_CHILDREN
                or not all(isinstance(ch, str) for ch in children)):  # fmt: skip
            raise ValueError(
                f"{where}.children: takes 2 to {MAX_CHILDREN} center names, got {children!r}"
            )
        if len(set(children)) != len(children):
            raise ValueError(f"{where}.children: names a child twice: {list(children)}")
        unknown = [ch for ch in children if ch not in level]
        if unknown:
            raise ValueError(
                f"{where}.children: {unknown} are not leaves or centers listed before it "
                f"(leaves: {list(leaves)}; list a center after its children)"
            )
        lv = 1 + max(level[ch] for ch in children)
        if "level" in c and c["level"] != lv:
            raise ValueError(f"{where}.level: {name!r} lies on level {lv}, got {c['level']!r}")
        level[name] = lv
        out.append(Center(name, tuple(children), lv))
    return tuple(out)


def _number(params: Mapping[str, Any], key: str, lo: float, hi: float) -> float:
    v = params.get(key, DEFAULTS[key])
    if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
        raise ValueError(f"layout.params.{key}: takes a number in [{lo:g}, {hi:g}], got {v!r}")
    return float(v)


class Tinbergen(Architecture):
    """Instinct centers with excitation, inhibition, release and motivation (module doc).

    Args:
        specs: the leaves (behaviour modules), in order.
        learners: one learner per leaf and per higher center, by name.
        params: the layout's parameters: ``centers``, ``motivations``, the numbers of
            :data:`DEFAULTS` and the growth keys (``associate``, ``associate_threshold``,
            ``candidates``).
        growth: what new centers are made of (:class:`Growth`); without it (a loaded rule
            set, until :meth:`allow_growth`) the hierarchy does not grow.
    """

    architecture = "tinbergen"
    param_keys = PARAM_KEYS

    def __init__(self, specs, learners, params=None, growth: Growth | None = None):
        params = dict(params or {})
        leaves = [s.name for s in specs]
        self.centers = centers_from_params(params.get("centers", []), leaves)
        higher = {c.name: learners.get(c.name) for c in self.centers}
        missing = [n for n, lr in higher.items() if lr is None]
        if missing:
            raise ValueError(f"no learner for center(s) {missing}")
        super().__init__(specs, {n: learners[n] for n in leaves}, params)
        for c in self.centers:
            self._check_center_learner(c, higher[c.name], leaves)
            self.learners[c.name] = higher[c.name]
        p = self.params
        self.threshold = _number(p, "release_threshold", 0.0, 100.0)
        self.hysteresis = _number(p, "release_hysteresis", 0.0, 100.0)
        self.inhibition = _number(p, "inhibition", 0.0, 100.0)
        self.stimulus_gain = _number(p, "stimulus_gain", 0.0, 100.0)
        self.motivation_gain = _number(p, "motivation_gain", -100.0, 100.0)
        self.parent_gain = _number(p, "parent_gain", 0.0, 100.0)
        self.stay_below = _number(p, "stay_below", 0.0, 2.0)
        self.associate = _number(p, "associate", 0, 10**6)
        if not self.associate.is_integer():
            raise ValueError(f"layout.params.associate: takes whole cycles, got {p['associate']!r}")
        self.associate = int(self.associate)
        self.novelty = _number(p, "novelty", 0, 10**6)
        if not self.novelty.is_integer():
            raise ValueError(f"layout.params.novelty: takes whole cycles, got {p['novelty']!r}")
        self.novelty = int(self.novelty)
        settle = p.get("settle", 0)
        if (
            isinstance(settle, bool)
            or not isinstance(settle, int | float)
            or not (float(settle).is_integer() and 0 <= settle <= MAX_SETTLE)
        ):
            raise ValueError(
                f"layout.params.settle: takes whole rounds of competition, 0 to {MAX_SETTLE} "
                f"(0: the previous cycle's inhibition), got {settle!r}"
            )
        self.settle = int(settle)
        if self.threshold > 0 and self.hysteresis > self.threshold:
            raise ValueError(
                f"layout.params.release_hysteresis: at most release_threshold "
                f"({self.threshold:g}), got {self.hysteresis:g} (a released center's "
                "activation must stay positive)"
            )
        self.associate_threshold = _number(p, "associate_threshold", 0.0, 1.0)
        levels = p.get("parent_levels", DEFAULTS["parent_levels"])
        try:
            if isinstance(levels, str):
                raise TypeError
            self.parent_levels = tuple(float(v) for v in levels)
        except (TypeError, ValueError):
            self.parent_levels = ()
        if len(self.parent_levels) != 4 or not all(-1 <= v <= 1 for v in self.parent_levels):
            raise ValueError(
                "layout.params.parent_levels: takes 4 numbers in [-1, 1] (one per 2-bit "
                f"code; negative inhibits), got {levels!r}"
            )
        for key in DEFAULTS:
            value = getattr(self, {"release_threshold": "threshold",
                                   "release_hysteresis": "hysteresis"}.get(key, key))  # fmt: skip
            p[key] = list(value) if isinstance(value, tuple) else value
        self.motivations = self._motivations(p.get("motivations") or {}, leaves)
        self.domains = self._domains(p.get("domains") or {}, specs)
        self.split_from = self._split_from(p.get("split_from") or {}, specs, self.domains)
        under = [ch for c in self.centers for ch in c.children if ch in self.split_from]
        if under:
            raise ValueError(
                f"layout.params.centers: {under} were split off a leaf and stand in its place "
                "(layout.params.split_from): name their source as the child"
            )
        cands = p.get("candidates") or []
        if not isinstance(cands, list | tuple):
            raise ValueError("layout.params.candidates: takes a list of modules")
        try:
            self.candidates = [ModuleSpec.from_dict(c) for c in cands]
        except ValueError as exc:
            raise ValueError(
                str(exc).replace("layout.modules", "layout.params.candidates")
            ) from None
        taken = {*leaves, *(c.name for c in self.centers)}
        names = [c.name for c in self.candidates]
        clash = [n for n in names if n in taken]
        if clash or len(set(names)) != len(names):
            raise ValueError(
                f"layout.params.candidates: {clash or names} name a center already or twice "
                "(a candidate needs a name of its own)"
            )
        p["candidates"] = [c.to_dict() for c in self.candidates]
        self.growth = growth
        #: When each center was created (controller cycles; 0: given).
        self.created_at = dict.fromkeys((*leaves, *(c.name for c in self.centers)), 0)
        self.cycle = 0
        self._together: collections.deque[tuple[str, ...]] = collections.deque()
        self._pairs: collections.Counter[tuple[str, str]] = collections.Counter()
        #: ``novelty``: the stimulus values each leaf has met (``layout.params.known`` in a
        #: rule set), and its stimulated cycles since its last new one (0 when loaded)
        known = self._domains(p.get("known") or {}, specs, "known")
        self._known: dict[str, set[int]] = {n: set(known.get(n, ())) for n in leaves}
        self._met: collections.Counter[str] = collections.Counter()
        self._rebuild()
        self.reset_state()

    def _check_center_learner(self, c: Center, learner: Any, leaves: Sequence[str]) -> None:
        field_bits = len(self.receptive_field(c.name, leaves, self.centers))
        cfg = learner.config
        if cfg.condition_bits != field_bits or cfg.action_bits != 2 * len(c.children):
            raise ValueError(
                f"center {c.name!r} reads the {field_bits} stimulus bits of the leaves "
                f"below it and answers {2 * len(c.children)} bits (2 per child); its "
                f"learner has condition_bits={cfg.condition_bits}, "
                f"action_bits={cfg.action_bits}"
            )

    def _rebuild(self) -> None:
        """The structures that follow from the leaves and the centers."""
        leaves = [s.name for s in self.specs]
        self.params["centers"] = [{"name": c.name, "children": list(c.children)}
                                  for c in self.centers]  # fmt: skip
        self.params["candidates"] = [c.to_dict() for c in self.candidates]
        self.params["motivations"] = {k: [m, b] for k, (m, b) in self.motivations.items()}
        self.params["domains"] = {n: list(v) for n, v in self.domains.items()}
        self.params["split_from"] = dict(self.split_from)
        #: per leaf, the mask of the stimulus values it is stimulated by (None: every one)
        self._domain_mask = tuple(
            sum(1 << v for v in self.domains[s.name]) if s.name in self.domains else None
            for s in self.specs
        )
        self._stimulus_shift = tuple(s.bits - s.inputs[0][1] for s in self.specs)
        self._names = tuple(leaves)
        # the evaluation order: levels from the top down, each in layout order
        self.names = (*leaves, *(c.name for c in self.centers))
        self.level = {n: 1 for n in leaves} | {c.name: c.level for c in self.centers}
        self.top = max(self.level.values())
        self.parents: dict[str, list[tuple[str, int]]] = {n: [] for n in self.names}
        for c in self.centers:
            for k, ch in enumerate(c.children):
                self.parents[ch].append((c.name, k))
        for new, source in self.split_from.items():  # a split leaf has its source's parents
            self.parents[new] = list(self.parents[source])
        self.field = {c.name: self.receptive_field(c.name, leaves, self.centers)
                      for c in self.centers}  # fmt: skip
        #: per source leaf, the leaves split off it (they stand in its place above)
        self._twins: dict[str, list[str]] = {}
        for new, source in self.split_from.items():
            self._twins.setdefault(source, []).append(new)
        #: per center, every leaf below it: its field's and the leaves split off them
        self._below = {
            c: [n for n in leaves if n in f or self.split_from.get(n) in f]
            for c, f in ((c, set(f)) for c, f in self.field.items())
        }
        self.by_level = {lv: [n for n in self.names if self.level[n] == lv]
                         for lv in range(1, self.top + 1)}  # fmt: skip
        self._field_sets = [set(f) for f in self.field.values()]  # for _covered, every cycle
        self._leaf_index = {n: k for k, n in enumerate(leaves)}
        self._center = {c.name: c for c in self.centers}
        behaviour = {s.name: s.behaviour for s in self.specs}
        #: What judges a center's proposal under per-module rewards: its leaves' behaviours
        self._subtree_behaviour = {
            c: "|".join(b for leaf in self.field[c] if (b := behaviour[leaf])) or ""
            for c in self.field
        }

    @staticmethod
    def receptive_field(name: str, leaves: Sequence[str], centers: Sequence[Center]) -> list[str]:
        """The leaves below a center, in leaf order (the bits its learner reads)."""
        kids = {c.name: c.children for c in centers}
        below: set[str] = set()
        todo = [name]
        while todo:
            n = todo.pop()
            for ch in kids.get(n, ()):
                if ch in kids:
                    todo.append(ch)
                else:
                    below.add(ch)
        return [leaf for leaf in leaves if leaf in below]

    @staticmethod
    def _motivations(value: Any, leaves: Sequence[str]) -> dict[str, tuple[str, int]]:
        if not isinstance(value, Mapping):
            raise ValueError("layout.params.motivations: takes {leaf: [modality, bits]}")
        out = {}
        for leaf, spec in value.items():
            if leaf not in leaves:
                raise ValueError(
                    f"layout.params.motivations: {leaf!r} is not a leaf (leaves: {list(leaves)})"
                )
            ok = (isinstance(spec, list | tuple) and len(spec) == 2 and isinstance(spec[0], str)
                  and isinstance(spec[1], int) and not isinstance(spec[1], bool)
                  and 1 <= spec[1] <= 8)  # fmt: skip
            if not ok:
                raise ValueError(
                    f"layout.params.motivations.{leaf}: takes [modality, bits] with 1 to 8 "
                    f"bits, e.g. ['hunger', 2]; got {spec!r}"
                )
            out[leaf] = (spec[0], spec[1])
        return out

    @staticmethod
    def _split_from(
        value: Any, specs: Sequence[ModuleSpec], domains: Mapping[str, tuple[int, ...]]
    ) -> dict[str, str]:
        """Read ``layout.params.split_from``: ``{leaf: source leaf}``, the leaves made by
        extendibility on messages, each standing in its source's place above it."""
        if not isinstance(value, Mapping):
            raise ValueError("layout.params.split_from: takes {leaf: source leaf}")
        inputs = {s.name: s.inputs for s in specs}
        for new, source in value.items():
            where = f"layout.params.split_from.{new}"
            if (
                not isinstance(source, str)
                or new not in inputs
                or source not in inputs
                or (new == source)
            ):
                raise ValueError(f"{where}: takes another leaf (leaves: {list(inputs)}), "
                                 f"got {source!r}")  # fmt: skip
            if source in value:
                raise ValueError(f"{where}: {source!r} was split off a leaf itself")
            twins = [n for n, s in value.items() if s == source]
            if len(twins) > 1:
                raise ValueError(f"{where}: {twins} were split off {source!r}: a leaf splits once")
            if list(inputs).index(source) > list(inputs).index(new):
                raise ValueError(f"{where}: a split leaf comes after its source in the layout")
            if inputs[new] != inputs[source]:
                raise ValueError(f"{where}: a split leaf reads its source's inputs")
            if (
                new not in domains
                or source not in domains
                or set(domains[new]) & set(domains[source])
            ):
                raise ValueError(
                    f"{where}: a split leaf and its source need disjoint domains "
                    "(layout.params.domains): one of them is stimulated at a time"
                )
        return {str(k): str(v) for k, v in value.items()}

    @staticmethod
    def _domains(
        value: Any, specs: Sequence[ModuleSpec], key: str = "domains"
    ) -> dict[str, tuple[int, ...]]:
        """Read ``layout.params.domains``: ``{leaf: [value, ...]}``, the stimulus values
        (the leaf's first input, not 0) a leaf is stimulated by; a leaf not named is
        stimulated by every value but 0. (``key`` ``known``: the values a leaf has met.)"""
        if not isinstance(value, Mapping):
            raise ValueError(f"layout.params.{key}: takes {{leaf: [stimulus value, ...]}}")
        width = {s.name: s.inputs[0][1] for s in specs}
        out = {}
        for leaf, vals in value.items():
            if leaf not in width:
                raise ValueError(
                    f"layout.params.{key}: {leaf!r} is not a leaf (leaves: {list(width)})"
                )
            w = width[leaf]
            top = (1 << w) - 1
            ok = (w <= DOMAIN_BITS and isinstance(vals, list | tuple) and len(vals) > 0
                  and all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= top
                          for v in vals)
                  and len(set(vals)) == len(vals))  # fmt: skip
            if not ok:
                raise ValueError(
                    f"layout.params.{key}.{leaf}: takes distinct stimulus values 1 to {top} "
                    f"(its first input's {w} bits; at most {DOMAIN_BITS} bits), got {vals!r}"
                )
            out[leaf] = tuple(sorted(vals))
        return out

    # -- state -------------------------------------------------------------------------------

    def reset_state(self) -> None:
        """Forget the previous cycle's activations, releases and co-activity (a fresh
        episode)."""
        self._together.clear()
        self._pairs.clear()
        self.activation = dict.fromkeys(self.names, 0.0)
        self.released = dict.fromkeys(self.names, False)
        self.excitation_in = dict.fromkeys(self.names, 0.0)
        self.inhibition_in = dict.fromkeys(self.names, 0.0)
        self.stimulus = dict.fromkeys(self.names, 0)
        self.signals: dict[str, tuple[float, ...]] = {}

    def reset(self) -> None:
        super().reset()
        self.reset_state()

    # -- one cycle ---------------------------------------------------------------------------

    def _decide(self, messages: Mapping[str, int]) -> Decision:
        self.cycle += 1
        if self.candidates and self.growth is not None:
            self._extend(messages)
        leaf_msgs: dict[str, int] = {}
        stim = dict.fromkeys(self.names, 0)
        for s, shift, mask in zip(self.specs, self._stimulus_shift, self._domain_mask,
                                  strict=True):  # fmt: skip
            msg = _message(messages, s.inputs)
            leaf_msgs[s.name] = msg
            value = msg >> shift
            stim[s.name] = int(value != 0 and (mask is None or (mask >> value) & 1))
        for c in self.centers:  # children first: a center's stimulus is any leaf below it
            stim[c.name] = int(any(stim[leaf] for leaf in self._below[c.name]))
        motivation = {}
        for leaf, (modality, bits) in self.motivations.items():
            motivation[leaf] = _message(messages, ((modality, bits),)) / ((1 << bits) - 1)
        prev_a, prev_r = self.activation, self.released
        act, rel = dict(prev_a), dict(prev_r)
        signal = dict.fromkeys(self.names, 0.0)  # the parents' signals, summed
        inhib = dict.fromkeys(self.names, 0.0)
        signals: dict[str, tuple[float, ...]] = {}
        acted: list[str] = []
        for lv in range(self.top, 0, -1):
            names = self.by_level[lv]
            if lv == 1:  # a split leaf gets what its parents send its source
                for new, source in self.split_from.items():
                    signal[new] = signal[source]
            if self.settle:
                settled = self._settle(names, stim, motivation, signal)
            for n in names:
                if self.settle:
                    a, i = settled[n]
                else:
                    e = self._excitation(n, stim, motivation, signal)
                    i = self.inhibition * sum(
                        max(prev_a[o], 0.0) for o in names if o != n and prev_r[o] and stim[o]
                    )
                    a = e - i
                act[n], inhib[n] = a, i
                if not stim[n]:
                    rel[n] = False
                elif self.threshold == 0.0:
                    rel[n] = a > 0.0
                else:
                    low = self.threshold - self.hysteresis if prev_r[n] else self.threshold
                    rel[n] = a >= low
            for n in names:
                c = self._center.get(n)
                if c is None or not rel[n] or sum(stim[leaf] for leaf in self._below[n]) < 2:
                    continue  # released, and a conflict below it: two stimulated leaves
                msg = 0
                for leaf in self.field[n]:  # a leaf's bit: it, or a leaf split off it
                    bit = stim[leaf] or any(stim[t] for t in self._twins.get(leaf, ()))
                    msg = (msg << 1) | bit
                code = self.learners[n].step([msg])
                k = len(c.children)
                levels = tuple(
                    self.parent_gain * self.parent_levels[(code >> (2 * (k - 1 - j))) & 3]
                    for j in range(k)
                )
                signals[n] = levels
                for ch, x in zip(c.children, levels, strict=True):
                    signal[ch] += x
                acted.append(n)
        proposals: dict[str, Proposal] = {}
        best, best_w = None, -1.0
        watch = self.novelty and self.growth is not None
        novel: list[str] = []
        for s, shift in zip(self.specs, self._stimulus_shift, strict=True):
            n = s.name
            if not stim[n]:
                continue
            learner = self.learners[n]
            watched = watch and n not in self.domains and s.inputs[0][1] <= DOMAIN_BITS
            covered = learner.n_covered if watched else 0
            proposals[n] = Proposal(learner.step([leaf_msgs[n]]), s.behaviour)
            if watched:
                value = leaf_msgs[n] >> shift
                known = self._known.setdefault(n, set())  # a candidate's leaf too
                self._met[n] += 1
                if value not in known:
                    if self._met[n] > self.novelty and learner.n_covered > covered:
                        novel.append(n)  # its rules did not match it: a new leaf
                    else:
                        known.add(value)  # its own: the repertoire settles again from here
                        self._met[n] = 0
            if rel[n] and act[n] > best_w:
                best, best_w = n, act[n]
        motor = self._average(self._names, proposals, act, rel)
        for n in acted:  # a center proposes its subtree's move: its released leaves' average
            leaves = self._below[n]
            proposals[n] = Proposal(self._average(leaves, proposals, act, rel),
                                    self._subtree_behaviour[n])  # fmt: skip
        self.activation, self.released = act, rel
        self.excitation_in, self.inhibition_in, self.stimulus = signal, inhib, stim
        self.signals = signals
        if self.associate and self.growth is not None:  # a split leaf counts as its source
            together = {self.split_from.get(n, n) for n in self.names if rel[n]}
            self._associate([n for n in self.names if n in together])
        for n in novel:
            self._split(n)
        overruled = tuple(n for n in proposals if n in self._leaf_index and not rel[n])
        stepped = tuple(n for n in proposals if n in self._leaf_index)
        return Decision(motor, proposals, (*stepped, *acted), in_control=best,
                        excitation={n: act[n] for n in self.names},
                        overruled=overruled)  # fmt: skip

    def _excitation(self, n, stim, motivation, signal) -> float:
        """``E`` of center ``n``: its stimulus, its motivation and its parents' signals."""
        return (self.stimulus_gain * stim[n] + self.motivation_gain * motivation.get(n, 0.0)
                + signal[n])  # fmt: skip

    def _settle(self, names, stim, motivation, signal) -> dict[str, tuple[float, float]]:
        """Competition within the cycle (``settle`` rounds): from ``A = E``, each round every
        center of the level takes ``A = E - inhibition * sum of max(A, 0)`` of the level's
        other stimulated centers, all at once from the previous round's values. Returns
        ``{name: (A, I)}`` of the last round."""
        exc = [self._excitation(n, stim, motivation, signal) for n in names]
        cur = list(exc)
        inh = [0.0] * len(names)
        for _ in range(self.settle):
            inh = [
                self.inhibition * sum(
                    max(cur[j], 0.0) for j, o in enumerate(names) if j != k and stim[o]
                )
                for k in range(len(names))
            ]  # fmt: skip
            cur = [e - i for e, i in zip(exc, inh, strict=True)]
        return {n: (cur[k], inh[k]) for k, n in enumerate(names)}

    def _average(self, leaves, proposals, act, rel) -> int:
        """The move of the released ones of ``leaves``: the nearest direction to their
        proposals' activation-weighted average ("stay" when shorter than ``stay_below``, or
        when none is released)."""
        vx = vy = wsum = 0.0
        for n in leaves:
            p = proposals.get(n)
            if p is None or not rel[n]:
                continue
            w = act[n]
            ux, uy = motor_vector(p.motor)
            vx += w * ux
            vy += w * uy
            wsum += w
        return STAY if wsum <= 0.0 else self.direction(vx / wsum, vy / wsum, self.stay_below)

    # -- rule sets and telemetry -------------------------------------------------------------

    def telemetry(self, top: int = 3) -> dict[str, dict[str, Any]]:
        """The learners' telemetry plus, per center, its ``activation``, ``released``,
        ``excitation_in`` (the parents' signals) and ``inhibition_in``, and ``stimulus``."""
        out = super().telemetry(top)
        for n in self.names:
            info = out[n]
            info["activation"] = float(self.activation[n])
            info["released"] = bool(self.released[n])
            info["excitation_in"] = float(self.excitation_in[n])
            info["inhibition_in"] = float(self.inhibition_in[n])
            info["stimulus"] = bool(self.stimulus[n])
            info.pop("excitation", None)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The rule set; watching for novelty, it carries the values each leaf without a
        domain has met (``layout.params.known``), so a loaded one that goes on learning
        splits as this one would (its count of settled cycles starts again)."""
        known = {n: sorted(v) for n, v in self._known.items() if v and n not in self.domains}
        if self.novelty and known:
            self.params["known"] = known
        else:
            self.params.pop("known", None)
        return super().to_dict()

    def describe_centers(self) -> list[dict[str, Any]]:
        """Every center: ``name``, ``level``, ``parents`` and ``created_at`` (the
        controller's cycle it was created in; 0: given); a leaf split off another also its
        ``split_from`` and both their ``domain``."""
        out = []
        for n in self.names:
            row = {"name": n, "level": self.level[n],
                   "parents": [p for p, _ in self.parents[n]],
                   "created_at": self.created_at.get(n, 0)}  # fmt: skip
            if n in self.split_from:
                row["split_from"] = self.split_from[n]
            if n in self.domains:
                row["domain"] = list(self.domains[n])
            out.append(row)
        return out

    # -- growth --------------------------------------------------------------------------------

    def allow_growth(
        self, rng: np.random.Generator, coordinator: Any = None, backend: str | None = None
    ) -> None:
        """Let a loaded hierarchy grow (association and extendibility, as a fresh one does).

        A loaded rule set has no :class:`Growth`: what new centers are made of is taken here
        from what it holds. A new leaf's learner is sized from the config of its first leaf
        (the leaves' kind and parameters); a new higher center's from the config of its
        first higher center, or, in a hierarchy without one, from ``coordinator`` (the run's
        ``coordinator.*`` config; None: the leaves' config). Each new learner is seeded
        from the next child of ``rng``, in creation order.
        """
        leaf_cfg = self.learners[self.specs[0].name].config
        if self.centers:
            center_cfg = self.learners[self.centers[0].name].config
        else:
            center_cfg = leaf_cfg if coordinator is None else coordinator
        self.growth = Growth(leaf_cfg, center_cfg, rng, backend)

    def _extend(self, messages: Mapping[str, int]) -> None:
        """Extendibility: a candidate module whose stimulus appears becomes a new leaf, under
        a new center over it and the hierarchy's top centers (or lone leaves)."""
        for spec in list(self.candidates):
            if any(m not in messages for m, _ in spec.inputs):
                continue
            msg = _message(messages, spec.inputs)
            if not msg >> (spec.bits - spec.inputs[0][1]):
                continue
            tops = [n for n in self.names if not self.parents[n] and n not in self.split_from]
            self.candidates.remove(spec)
            self.specs = (*self.specs, spec)
            self.learners[spec.name] = self.growth.leaf(spec)
            self.created_at[spec.name] = self.cycle
            self._grown()
            self._add_center([*tops, spec.name])

    def _split(self, source: str) -> None:
        """Extendibility on messages: a new leaf for the stimulus values that ``source``
        has not met (``novelty``). ``source`` keeps the values it has met (its domain
        from now on) and what it learned; the new leaf, same inputs and behaviour (and
        motivation), a fresh learner, takes every other value and stands in the source's
        place above it (``split_from``): its parents read "the source or the new leaf is
        stimulated" in the source's bit and send both the same signal, so what they learned
        about the source holds for the new leaf too."""
        spec = self.specs[self._leaf_index[source]]
        known = self._known[source]
        rest = [v for v in range(1, 1 << spec.inputs[0][1]) if v not in known]
        name = self._name([source])
        new = ModuleSpec(name, spec.inputs, spec.behaviour)
        self.domains[source] = tuple(sorted(known))
        self.domains[name] = tuple(rest)
        self.split_from[name] = source
        if source in self.motivations:
            self.motivations[name] = self.motivations[source]
        self.specs = (*self.specs, new)
        self._known[name] = set()
        self.learners[name] = self.growth.leaf(new)
        self.created_at[name] = self.cycle
        self._grown()

    def _associate(self, released: Sequence[str]) -> None:
        """Association: count, over the last ``associate`` cycles, the cycles in which each
        pair of same-level centers that no center covers yet (:meth:`_covered`) were
        released together; a pair released together on at least ``associate_threshold`` of
        them gets a common center above it."""
        window = self.associate
        pairs = tuple(
            (a, b)
            for i, a in enumerate(released)
            for b in released[i + 1:]
            if self.level[a] == self.level[b] and not self._covered(a, b)
        )  # fmt: skip
        self._together.append(pairs)
        self._pairs.update(pairs)
        if len(self._together) > window:
            self._pairs.subtract(self._together.popleft())
        if len(self._together) < window:
            return
        need = self.associate_threshold * window
        for pair in pairs:
            if self._pairs[pair] >= need:
                self._add_center(list(pair))
                self._together.clear()
                self._pairs.clear()
                return

    def _covered(self, a: str, b: str) -> bool:
        """Whether a center already covers the leaves below ``a`` and ``b`` (a common
        ancestor, or one of the two itself): then it is their coordinator already."""
        below = {*self.field.get(a, [a]), *self.field.get(b, [b])}
        return any(below <= f for f in self._field_sets)

    def _add_center(self, children: list[str]) -> None:
        """A new center over ``children``, named after the leaves below it (:meth:`_name`)."""
        if len(children) < 2:
            return
        children = children[:MAX_CHILDREN]
        leaves = [s.name for s in self.specs]
        below = {leaf for ch in children for leaf in (self.field.get(ch) or [ch])}
        name = self._name([leaf for leaf in leaves if leaf in below])
        c = Center(name, tuple(children), 1 + max(self.level[ch] for ch in children))
        self.centers = (*self.centers, c)
        bits = len(self.receptive_field(name, leaves, self.centers))
        self.learners[name] = self.growth.center(bits, 2 * len(children))
        self.created_at[name] = self.cycle
        self._grown()

    def _name(self, below: list[str]) -> str:
        """A grown center's name: the leaves below it joined by ``+`` (``light+food``), a
        ``'`` added while the name is taken; longer than :data:`NAME_MAX` characters, each
        leaf's name cut to its first k characters, the largest k that fits
        (``light+food+preda``); ``centerN`` if none does."""
        longest = max(len(leaf) for leaf in below)
        for k in range(longest, 0, -1):
            name = "+".join(leaf[:k] for leaf in below)
            taken = {*self.level, *(c.name for c in self.candidates)}
            while name in taken and len(name) < NAME_MAX:
                name += "'"
            if len(name) <= NAME_MAX and name not in taken:
                return name
        n = 1
        while f"center{n}" in self.level or any(c.name == f"center{n}" for c in self.candidates):
            n += 1
        return f"center{n}"

    def _grown(self) -> None:
        """After a new center: the structures again, and a resting state for it."""
        self._rebuild()
        for d in (self.activation, self.excitation_in, self.inhibition_in):
            for n in self.names:
                d.setdefault(n, 0.0)
        for n in self.names:
            self.released.setdefault(n, False)
            self.stimulus.setdefault(n, 0)


@dataclass
class Growth:
    """What new centers are made of: the leaves' and the centers' learner configs, and the
    generator that seeds each new learner (one child per new center, in creation order)."""

    base: Any
    coordinator: Any
    rng: np.random.Generator
    backend: str | None = None

    def leaf(self, spec: ModuleSpec, seed: np.random.Generator | None = None) -> Learner:
        """A leaf's learner, sized to its inputs (seeded from ``seed``, else the next child
        of :attr:`rng`)."""
        seed = self.rng.spawn(1)[0] if seed is None else seed
        return make_learner(sized(self.base, spec.bits, 4), seed, backend=self.backend)

    def center(
        self, bits: int, action_bits: int, seed: np.random.Generator | None = None
    ) -> Learner:
        """A higher center's learner: its receptive field's bits in, 2 bits per child out."""
        seed = self.rng.spawn(1)[0] if seed is None else seed
        cfg = sized(self.coordinator, bits, action_bits, internal_messages=False)
        return make_learner(cfg, seed, backend=self.backend)


def build_learners(
    specs: Sequence[ModuleSpec],
    params: Mapping[str, Any],
    base: Any,
    coordinator: Any,
    rng: np.random.Generator,
    backend: str | None = None,
) -> tuple[dict[str, Learner], Growth]:
    """Fresh learners for a tinbergen layout: a leaf's from ``base`` sized to its inputs,
    a higher center's from ``coordinator`` sized to its receptive field and children. One
    child generator per learner, leaves first, then the centers in layout order, then one
    for the centers the hierarchy grows (:class:`Growth`)."""
    leaves = [s.name for s in specs]
    centers = centers_from_params(params.get("centers", []), leaves)
    seeds = rng.spawn(len(specs) + len(centers))
    growth = Growth(base, coordinator, rng.spawn(1)[0], backend)
    out: dict[str, Learner] = {s.name: growth.leaf(s, seeds[k]) for k, s in enumerate(specs)}
    for k, c in enumerate(centers):
        bits = len(Tinbergen.receptive_field(c.name, leaves, centers))
        out[c.name] = growth.center(bits, 2 * len(c.children), seeds[len(specs) + k])
    return out, growth
