"""The paper's architectures: several learners behind one controller.

All of them are :class:`~controllers.base.Controller`\\ s (messages in, a
:class:`~controllers.base.Decision` out, payoffs in), so any of them runs on ``SimRobot``
now and on the CAN robot later. Every module and the coordinator is a
:class:`~controllers.learner.Learner` of either kind (strength or accuracy).

- **monolithic**: one learner on the concatenated messages of every input (two lights:
  20-bit messages; three behaviours: 12-bit messages).
- **vectorial**: each low-level module (a learner on its own stimulus) proposes a move; a
  fixed procedure sums the proposed direction vectors and performs the nearest of the 8
  directions, or "stay" when the sum is shorter than ``stay_below``.
- **hierarchical** (paper Fig. 15): the modules post their proposals and send them to a
  coordinator. When more than one module proposes, the coordinator reads the proposals
  (concatenated, 4 bits each: it must know which module proposed what) and answers with one
  2-bit excitation code per module (levels ``excitation_levels``: it raises or lowers each
  module's excitation). The performed move is the weighted average of the proposed
  direction vectors, weight = the proposing learner's :meth:`~controllers.learner.Learner.weight`
  (the strength of the proposing classifier, for the paper's LCS) x the excitation of its
  module, mapped back to the nearest direction (stay when shorter than ``stay_below``).
- **switch** (Fig. 19a): each module sends 5 bits, its 4-bit proposal plus an "active" bit
  (its stimulus is present). When more than one module is active, the switch reads the
  3-bit activity message and answers with 3 bits naming the modules it lets act; of those
  (all active ones if it names none of them) the proposal of the module with the largest
  weight controls the robot.

A module is *active* when its first input (its stimulus' 4-bit direction message) is not
``0000``; an inactive module neither steps nor proposes. The monolithic learner always acts.

Rewards (:meth:`Architecture.reward`): a float is a black-box payoff given to every learner
that acted this cycle; a mapping gives each named learner its own payoff (the per-module
scheme: the task judges each module's proposal by its own behaviour and the coordinator or
switch by the performed move). ``to_dict``/``from_dict`` follow the rule-set envelope; the
layout (modules, inputs, parameters) travels in the envelope's ``layout``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from contract import STAY, motor_message, motor_vector
from controllers.base import Controller, Decision, ModuleSpec, Proposal, check_payoff_names
from controllers.learner import Learner, make_learner, sized
from controllers.ruleset import RuleSet, ruleset_from_dict, ruleset_to_dict

#: Excitation of a module for the coordinator's 2-bit codes 00, 01, 10, 11 (the default).
EXCITATION_LEVELS = (0.25, 0.5, 0.75, 1.0)
#: A summed (vectorial) or averaged (hierarchical) move shorter than this is "stay".
STAY_BELOW = {"vectorial": 0.5, "hierarchical": 0.3}


def nearest_direction(vx: float, vy: float, stay_below: float = 1e-6) -> int:
    """The motor message of the direction nearest to a vector (a move).

    Returns "stay" when the vector is shorter than ``stay_below``; this is how a sum of
    proposed moves maps back to a motor message. The angle is numpy's ``arctan2`` (a
    vector exactly between two directions rounds by its last bit, so the same function
    must be used wherever decisions are to be reproduced).
    """
    if vx * vx + vy * vy < stay_below * stay_below:
        return STAY
    angle = np.arctan2(vx, vy)  # clockwise from north
    return motor_message(int(np.round(angle / (np.pi / 4))) % 8, True)


#: tan(22.5 degrees) = sqrt(2) - 1, the nearest double: the boundary between two of the 8
#: directions in :func:`nearest_direction_exact`.
TAN_22_5 = 0.41421356237309503


def nearest_direction_exact(vx: float, vy: float, stay_below: float = 1e-6) -> int:
    """:func:`nearest_direction` by comparisons instead of an arctangent: the onboard rule
    (``docs/architecture.md``, "Onboard semantics"), the same in Python and in the C
    firmware, which has no maths library.

    Stay when shorter than ``stay_below``; else with ``a = |vx|``, ``b = |vy|``: north or
    south when ``a <= TAN_22_5 * b``, east or west when ``b <= TAN_22_5 * a``, otherwise the
    diagonal of the signs. It differs from :func:`nearest_direction` only for a vector on a
    boundary to within rounding (a sum of N and NE of equal weight: the arctangent rounds
    it by its last bit, this rule to N).
    """
    if vx * vx + vy * vy < stay_below * stay_below:
        return STAY
    a, b = abs(vx), abs(vy)
    if a <= TAN_22_5 * b:
        d = 0 if vy > 0 else 4
    elif b <= TAN_22_5 * a:
        d = 2 if vx > 0 else 6
    elif vx > 0:
        d = 1 if vy > 0 else 3
    else:
        d = 7 if vy > 0 else 5
    return motor_message(d, True)


def _message(messages: Mapping[str, int], inputs: Sequence[tuple[str, int]]) -> int:
    msg = 0
    for name, bits in inputs:
        try:
            v = int(messages[name])
        except KeyError:
            raise ValueError(
                f"this controller reads modality {name!r}, but the robot sends only "
                f"{sorted(messages)}"
            ) from None
        if not 0 <= v < (1 << bits):
            raise ValueError(f"modality {name!r}: expected a {bits}-bit message, got {v}")
        msg = (msg << bits) | v
    return msg


class Architecture(Controller):
    """Base of the architectures: modules (and a coordinator), rewards, rule sets.

    Args:
        specs: the modules, in order.
        learners: one learner per module name, plus the coordinator's when the
            architecture has one (:attr:`coordinator_name`).
        params: architecture parameters (``stay_below``, ``excitation_levels``).
    """

    name = "lcs"
    architecture = "architecture"
    coordinator_name: str | None = None
    #: The keys of the architecture's ``layout.params``.
    param_keys: tuple[str, ...] = ("stay_below", "excitation_levels")
    reports_telemetry = True
    #: How a summed or averaged move maps back to one of the 8 directions
    #: (:func:`nearest_direction`; the onboard runtime sets :func:`nearest_direction_exact`).
    direction = staticmethod(nearest_direction)

    def __init__(
        self,
        specs: Sequence[ModuleSpec],
        learners: Mapping[str, Learner],
        params: Mapping[str, Any] | None = None,
    ):
        self.specs = tuple(specs)
        if not self.specs:
            raise ValueError("an architecture needs at least one module")
        names = [s.name for s in self.specs]
        if len(set(names)) != len(names):
            raise ValueError(f"module names must be unique, got {names}")
        coord = self.coordinator_name
        missing = [n for n in names if n not in learners]
        if missing:
            raise ValueError(f"no learner for module(s) {missing}")
        self.learners: dict[str, Learner] = {n: learners[n] for n in names}
        for s in self.specs:
            cfg = self.learners[s.name].config
            if cfg.condition_bits != s.bits or cfg.action_bits != 4:
                raise ValueError(
                    f"module {s.name!r} reads {s.bits} bits and acts with 4, but its learner "
                    f"has condition_bits={cfg.condition_bits}, action_bits={cfg.action_bits}"
                )
        if coord is not None:
            if coord not in learners:
                raise ValueError(f"the {self.architecture} architecture needs a {coord!r} learner")
            c = learners[coord].config
            cbits, abits = self.coordinator_bits(len(self.specs))
            if c.condition_bits != cbits or c.action_bits != abits:
                raise ValueError(
                    f"the {coord} of {len(self.specs)} modules reads {cbits} bits and answers "
                    f"{abits}; it has condition_bits={c.condition_bits}, "
                    f"action_bits={c.action_bits}"
                )
            self.learners[coord] = learners[coord]
        self.params = dict(params or {})
        unknown = [k for k in self.params if k not in self.param_keys]
        if unknown:  # built or loaded alike: a rule set that was built always loads
            raise ValueError(
                f"layout.params: unknown key(s) {unknown}; the parameters are "
                f"{', '.join(self.param_keys)}"
            )
        _check_params(self.params)
        if self.architecture in STAY_BELOW:  # the effective value travels with the rule set
            self.params["stay_below"] = float(
                self.params.get("stay_below", STAY_BELOW[self.architecture])
            )
        self.stay_below = self.params.get("stay_below", 0.0)
        self.last = Decision(STAY)
        # where each module's stimulus field starts in its message (absent: all zeros)
        self._stimulus_shift = tuple(s.bits - s.inputs[0][1] for s in self.specs)
        self._names = tuple(s.name for s in self.specs)

    @staticmethod
    def coordinator_bits(n_modules: int) -> tuple[int, int]:
        """(condition_bits, action_bits) of the coordinator of ``n_modules`` modules."""
        raise NotImplementedError

    # -- the contract ------------------------------------------------------------------------

    @property
    def modules(self) -> tuple[ModuleSpec, ...]:
        return self.specs

    @property
    def coordinator(self) -> str | None:
        return self.coordinator_name

    @property
    def learning(self) -> bool:  # type: ignore[override]
        """True while any learner learns; setting it sets every learner."""
        return any(lr.learning for lr in self.learners.values())

    @learning.setter
    def learning(self, value: bool) -> None:
        for lr in self.learners.values():
            lr.learning = bool(value)

    def set_learning(self, names: Sequence[str], value: bool) -> None:
        """Freeze or resume the named learners only (two-phase training)."""
        for n in names:
            if n not in self.learners:
                raise ValueError(
                    f"no learner {n!r} in this {self.architecture}; has {list(self.learners)}"
                )
            self.learners[n].learning = bool(value)

    def reset(self) -> None:
        for lr in self.learners.values():
            lr.reset()

    def decide(self, messages: Mapping[str, int]) -> Decision:
        self.last = d = self._decide(messages)
        return d

    def _decide(self, messages: Mapping[str, int]) -> Decision:
        raise NotImplementedError

    def _propose(self, messages: Mapping[str, int]) -> dict[str, Proposal]:
        """Step every active module; its proposals by name, in module order."""
        out = {}
        for s, shift in zip(self.specs, self._stimulus_shift, strict=True):
            msg = _message(messages, s.inputs)
            if (msg >> shift) == 0:  # stimulus absent
                continue
            out[s.name] = Proposal(self.learners[s.name].step([msg]), s.behaviour)
        return out

    def reward(self, payoff: float | Mapping[str, float]) -> None:
        """Black box (a float for every learner that acted; an overruled one is told its
        move was not performed) or per learner (a mapping: each judged on its own)."""
        acted = self.last.acted
        if isinstance(payoff, Mapping):
            check_payoff_names(payoff, list(self.learners))
            for name, p in payoff.items():
                if name in acted:
                    self.learners[name].reward(p)
            return
        overruled = self.last.overruled
        for name in acted:
            self.learners[name].reward(payoff, executed=name not in overruled)

    # -- rule sets and telemetry -------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        layout = {
            "modules": [s.to_dict() for s in self.specs],
            "coordinator": self.coordinator_name,
            "params": self.params,
        }
        return ruleset_to_dict(self.learners, self.architecture, layout=layout)

    def rule_tables(self) -> dict[str, list[dict[str, Any]]]:
        return {name: lr.rule_table() for name, lr in self.learners.items()}

    def telemetry(self, top: int = 3) -> dict[str, dict[str, Any]]:
        """Per learner: its own :meth:`~controllers.learner.Learner.telemetry` (for one that
        did not act this cycle ``matched`` is 0 and ``winner`` empty), whether it ``acted``
        and, where they apply, the module's ``excitation`` and whether it is ``in_control``."""
        d = self.last
        out = {}
        for name, lr in self.learners.items():
            info = lr.telemetry(top)
            acted = name in d.acted
            if not acted:
                info.update(matched=0, winner="", winner_value=0.0)
            info["acted"] = acted
            if name in d.excitation:
                info["excitation"] = d.excitation[name]
            if d.in_control is not None:
                info["in_control"] = name == d.in_control
            out[name] = info
        return out


class Monolithic(Architecture):
    """One learner on all inputs concatenated; it acts every cycle."""

    architecture = "monolithic"

    def __init__(self, specs, learners, params=None):
        super().__init__(specs, learners, params)
        if len(self.specs) != 1:
            raise ValueError("a monolithic architecture has exactly one module")
        self._spec = self.specs[0]
        self._learner = self.learners[self._spec.name]
        self._acted = (self._spec.name,)

    def _decide(self, messages: Mapping[str, int]) -> Decision:
        s = self._spec
        motor = self._learner.step([_message(messages, s.inputs)])
        return Decision(motor, {s.name: Proposal(motor, s.behaviour)}, self._acted)


class Vectorial(Architecture):
    """Sum of the active modules' proposed direction vectors (stay when short)."""

    architecture = "vectorial"

    def _decide(self, messages: Mapping[str, int]) -> Decision:
        proposals = self._propose(messages)
        vx = vy = 0.0
        for p in proposals.values():
            ux, uy = motor_vector(p.motor)
            vx += ux
            vy += uy
        return Decision(self.direction(vx, vy, self.stay_below), proposals, tuple(proposals))


class Hierarchical(Architecture):
    """Modules plus a coordinator learner that sets each module's excitation (Fig. 15)."""

    architecture = "hierarchical"
    coordinator_name = "coordinator"

    @staticmethod
    def coordinator_bits(n_modules: int) -> tuple[int, int]:
        return 4 * n_modules, 2 * n_modules  # the proposals in, a 2-bit excitation code each

    def __init__(self, specs, learners, params=None):
        super().__init__(specs, learners, params)
        self.levels = _levels(self.params.get("excitation_levels", EXCITATION_LEVELS))

    def _decide(self, messages: Mapping[str, int]) -> Decision:
        proposals = self._propose(messages)
        if len(proposals) < 2:
            motor = next(iter(proposals.values())).motor if proposals else STAY
            return Decision(motor, proposals, tuple(proposals))
        msg = 0
        for s in self.specs:
            p = proposals.get(s.name)
            msg = (msg << 4) | (p.motor if p is not None else 0)
        code = self.learners["coordinator"].step([msg])
        n = len(self.specs)
        excitation = {}
        motors, weights = [], []
        for k, s in enumerate(self.specs):
            excitation[s.name] = self.levels[(code >> (2 * (n - 1 - k))) & 3]
            p = proposals.get(s.name)
            motors.append(None if p is None else p.motor)
            weights.append(0.0 if p is None else self.learners[s.name].weight())
        motor = self.fuse(motors, weights, tuple(excitation.values()))
        return Decision(motor, proposals, (*proposals, "coordinator"), excitation=excitation)

    def fuse(self, motors: Sequence[int | None], weights: Sequence[float],
             levels_per_module: Sequence[float]) -> int:  # fmt: skip
        """The move of the modules' proposals (module order; None: no proposal): the nearest
        direction to their average, each weighted by weight x excitation level (STAY when
        no weight is left)."""
        vx = vy = wsum = 0.0
        for motor, weight, level in zip(motors, weights, levels_per_module, strict=True):
            if motor is None:
                continue
            w = weight * level
            ux, uy = motor_vector(motor)
            vx += w * ux
            vy += w * uy
            wsum += w
        return STAY if wsum <= 0 else self.direction(vx / wsum, vy / wsum, self.stay_below)


class Switch(Architecture):
    """Modules plus a switch learner, which chooses the module in control (Fig. 19a)."""

    architecture = "switch"
    coordinator_name = "switch"

    @staticmethod
    def coordinator_bits(n_modules: int) -> tuple[int, int]:
        return n_modules, n_modules  # activity bits in, the modules it lets act out

    def _decide(self, messages: Mapping[str, int]) -> Decision:
        proposals = self._propose(messages)
        if not proposals:
            return Decision(STAY)
        if len(proposals) == 1:
            (only,) = proposals
            return Decision(proposals[only].motor, proposals, (only,), in_control=only)
        names = self._names
        n = len(names)
        activity = 0
        for k, name in enumerate(names):
            if name in proposals:
                activity |= 1 << (n - 1 - k)
        choice = self.learners["switch"].step([activity]) & activity
        chosen = [k for k in range(n) if choice >> (n - 1 - k) & 1]
        if not chosen:
            chosen = [k for k in range(n) if names[k] in proposals]
        # the chosen module backed most strongly; a tie goes to the earlier module
        best = names[max(chosen, key=lambda k: (self.learners[names[k]].weight(), -k))]
        overruled = tuple(nm for nm in proposals if nm != best)
        return Decision(proposals[best].motor, proposals, (*proposals, "switch"), in_control=best,
                        overruled=overruled)  # fmt: skip


def _levels(value: Any) -> tuple[float, float, float, float]:
    try:
        levels = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        levels = ()
    if len(levels) != 4 or not all(0.0 <= v <= 1.0 for v in levels):
        raise ValueError(
            f"layout.params.excitation_levels: takes 4 numbers in [0, 1] (one per 2-bit code), "
            f"got {value!r}"
        )
    return levels  # type: ignore[return-value]


# The complete model builds on Architecture (it lives in its own module).
from controllers.tinbergen import Tinbergen, centers_from_params  # noqa: E402
from controllers.tinbergen import build_learners as build_tinbergen_learners  # noqa: E402

ARCHITECTURES: dict[str, type[Architecture]] = {
    "monolithic": Monolithic,
    "vectorial": Vectorial,
    "hierarchical": Hierarchical,
    "switch": Switch,
    "tinbergen": Tinbergen,
}


def build(
    architecture: str,
    specs: Sequence[ModuleSpec],
    base: Any,
    rng: np.random.Generator,
    coordinator: Any = None,
    params: Mapping[str, Any] | None = None,
    backend: str | None = None,
) -> Architecture:
    """Build an architecture with fresh learners.

    Args:
        architecture: ``monolithic``, ``vectorial``, ``hierarchical``, ``switch`` or
            ``tinbergen`` (:mod:`controllers.tinbergen`; its ``params`` name the centers).
        specs: the modules (a monolithic architecture takes exactly one).
        base: the modules' learner config, either kind (``LCSConfig`` or ``XCSConfig``);
            bit widths are set from each module's inputs.
        rng: seeds one child generator per learner, in module order, the coordinator last.
        coordinator: the coordinator's or switch's learner config (default: ``base``);
            tinbergen: every higher center's.
        params: architecture parameters (``stay_below``, ``excitation_levels``; tinbergen:
            :data:`controllers.tinbergen.PARAM_KEYS`).
        backend: the learners' backend (``numba``/``numpy``/None).
    """
    if architecture not in ARCHITECTURES:
        raise ValueError(
            f"unknown architecture {architecture!r}; use one of {', '.join(ARCHITECTURES)}"
        )
    cls = ARCHITECTURES[architecture]
    specs = tuple(specs)
    if architecture == "monolithic" and len(specs) != 1:
        raise ValueError("a monolithic architecture has exactly one module")
    if cls is Tinbergen:
        learners, growth = build_tinbergen_learners(
            specs, params or {}, base, coordinator or base, rng, backend
        )
        return Tinbergen(specs, learners, params, growth)
    seeds = rng.spawn(len(specs) + 1)
    learners = {
        s.name: make_learner(sized(base, s.bits, 4), seeds[k], backend=backend)
        for k, s in enumerate(specs)
    }
    if cls.coordinator_name is not None:
        cbits, abits = cls.coordinator_bits(len(specs))
        c = sized(coordinator or base, cbits, abits, internal_messages=False)
        learners[cls.coordinator_name] = make_learner(c, seeds[-1], backend=backend)
    return cls(specs, learners, params)


def from_dict(
    d: Mapping[str, Any], rng: np.random.Generator, backend: str | None = None
) -> Architecture:
    """Load any architecture's rule set.

    Reads the envelope with its ``layout`` (modules, coordinator, parameters), and also a
    monolithic rule set that names its ``inputs`` instead (the single-LCS controller's
    envelope of earlier versions), which loads as a :class:`Monolithic` of one module.

    Raises:
        ValueError: naming the bad field.
    """
    rs = ruleset_from_dict(d, rng, backend=backend)
    return from_ruleset(rs)


#: The keys of a rule set's ``layout``.
LAYOUT_KEYS = ("modules", "coordinator", "params")


def from_ruleset(rs: RuleSet) -> Architecture:
    """The architecture a loaded rule set (:class:`~controllers.ruleset.RuleSet`) describes.

    Its ``layout`` must name the modules (each once, each with a learner of the right
    widths), the architecture's own coordinator (or none) and only known parameters; a
    monolithic rule set may name its ``inputs`` instead.

    Raises:
        ValueError: naming the bad field.
    """
    if rs.architecture not in ARCHITECTURES:
        raise ValueError(
            f"architecture: expected one of {', '.join(ARCHITECTURES)}, got {rs.architecture!r}"
        )
    cls = ARCHITECTURES[rs.architecture]
    layout = rs.extra.get("layout")
    if layout is None and "inputs" in rs.extra and cls is Monolithic:
        if list(rs.modules) != ["lcs"]:
            raise ValueError(f"modules: expected one module 'lcs', got {list(rs.modules)}")
        spec = ModuleSpec.from_dict({"name": "lcs", "inputs": rs.extra["inputs"], "behaviour": ""})
        return Monolithic([spec], rs.modules)
    if not isinstance(layout, Mapping) or not isinstance(layout.get("modules"), list):
        raise ValueError("layout: a rule set of an architecture needs layout.modules")
    unknown = [k for k in layout if k not in LAYOUT_KEYS]
    if unknown:
        raise ValueError(f"layout: unknown key(s) {unknown}; a layout has {', '.join(LAYOUT_KEYS)}")
    if layout.get("coordinator", cls.coordinator_name) != cls.coordinator_name:
        raise ValueError(
            f"layout.coordinator: a {cls.architecture} architecture's is "
            f"{cls.coordinator_name!r}, got {layout['coordinator']!r}"
        )
    specs = [ModuleSpec.from_dict(m) for m in layout["modules"]]
    missing = [s.name for s in specs if s.name not in rs.modules]
    if cls.coordinator_name and cls.coordinator_name not in rs.modules:
        missing.append(cls.coordinator_name)
    params = layout.get("params") or {}
    if not isinstance(params, Mapping):
        raise ValueError("layout.params: must be an object")
    if cls is Tinbergen:
        centers = centers_from_params(params.get("centers", []), [s.name for s in specs])
        missing += [c.name for c in centers if c.name not in rs.modules]
    if missing:
        raise ValueError(f"modules: missing {missing} named in the layout")
    return cls(specs, rs.modules, params)  # it checks the parameters' keys


def _check_params(params: Mapping[str, Any]) -> None:
    """Validate a layout's parameters as the architectures read them."""
    if "stay_below" in params:
        v = params["stay_below"]
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 2:
            raise ValueError(f"layout.params.stay_below: takes a number in [0, 2], got {v!r}")
    if "excitation_levels" in params:
        _levels(params["excitation_levels"])
