"""The paper's architectures: several classifier systems behind one controller.

All of them are :class:`~controllers.base.Controller`\\ s (messages in, a 4-bit motor message
out, rewards in), so any of them runs on ``SimRobot`` now and on the CAN robot later.

- **monolithic**: one LCS on the concatenated messages of every input (two lights: 20-bit
  messages, 60-bit rules; three behaviours: 12-bit messages, 36-bit rules).
- **vectorial**: each low-level module (an LCS on its own stimulus) proposes a move; a
  fixed procedure sums the proposed direction vectors and performs the nearest of the 8
  directions, or "stay" when the sum is near zero.
- **hierarchical** (paper Fig. 15): the modules post their proposals and send them to a
  coordinator LCS. When more than one module proposes, the coordinator reads the proposals
  (concatenated, 4 bits each: it must know which module proposed what) and answers with one
  2-bit excitation code per module (levels ``excitation_levels``: it raises or lowers each
  module's excitation). The performed move is the weighted average of the proposed
  direction vectors, weight = strength of the proposing classifier x excitation of its
  module, mapped back to the nearest direction (stay when near zero). The coordinator is
  rewarded when the resulting move is correct.
- **switch** (Fig. 19a): each module sends 5 bits, its 4-bit proposal plus an "active" bit
  (its stimulus is present). When more than one module is active, LCS-switch reads the
  3-bit activity message and answers with 3 bits naming the modules it lets act (9-bit
  rules); of those (all active ones if it names none of them) the proposal of the strongest
  proposing classifier controls the robot.

A module is *active* when its first input (its stimulus' 4-bit direction message) is not
``0000``; an inactive module neither steps nor proposes. The monolithic LCS always acts.

Rewards (:meth:`Architecture.reward`): a float is a black-box payoff given to every LCS
that acted this cycle; a mapping gives each named LCS its own payoff (the per-module
scheme; the runner judges each module's proposal by its own behaviour and rewards the
coordinator or switch by the performed move). ``to_dict``/``from_dict`` follow the rule-set
contract; the layout (modules, inputs, parameters) travels in the envelope's ``layout``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.base import DIRECTION_VECTORS, Controller, nearest_direction
from controllers.lcs import ClassifierSystem, LCSConfig, ruleset_from_dict, ruleset_to_dict

#: Excitation of a module for the coordinator's 2-bit codes 00, 01, 10, 11.
EXCITATION_LEVELS = (0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class ModuleSpec:
    """One low-level module: its name, its inputs and the behaviour that judges it.

    Attributes:
        name: module name (``light``, ``danger``, ``food``...).
        inputs: ``(modality, bits)`` pairs concatenated MSB first into the module's message.
        behaviour: the task behaviour that judges its proposals under per-module rewards.
    """

    name: str
    inputs: tuple[tuple[str, int], ...]
    behaviour: str

    @property
    def bits(self) -> int:
        return sum(b for _, b in self.inputs)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "inputs": [list(i) for i in self.inputs],
                "behaviour": self.behaviour}  # fmt: skip

    @classmethod
    def from_dict(cls, d: Any) -> ModuleSpec:
        try:
            inputs = tuple((str(m), int(b)) for m, b in d["inputs"])
            return cls(str(d["name"]), inputs, str(d["behaviour"]))
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                f"layout.modules: each module needs name, inputs [[modality, bits]...] and "
                f"behaviour, got {d!r}"
            ) from None


def acting_strength(lcs: ClassifierSystem) -> float:
    """Strength of the strongest classifier of the LCS's last action set (0 if none)."""
    idx = lcs.action_set
    if idx.size == 0:
        return 0.0
    return float(lcs.strength[idx].max())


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


def _vector(motor: int) -> tuple[float, float]:
    if not motor & 1:
        return 0.0, 0.0
    return DIRECTION_VECTORS[(motor >> 1) & 7]


class Architecture(Controller):
    """Base of the architectures: modules (and a coordinator), rewards, rule sets."""

    name = "architecture"
    architecture = "architecture"
    coordinator_name: str | None = None

    def __init__(
        self,
        specs: Sequence[ModuleSpec],
        lcs: Mapping[str, ClassifierSystem],
        params: Mapping[str, Any] | None = None,
    ):
        self.specs = tuple(specs)
        if not self.specs:
            raise ValueError("an architecture needs at least one module")
        coord = self.coordinator_name
        self.lcs: dict[str, ClassifierSystem] = {k: v for k, v in lcs.items() if k != coord}
        names = [s.name for s in self.specs]
        if len(set(names)) != len(names):
            raise ValueError(f"module names must be unique, got {names}")
        for s in self.specs:
            cfg = self.lcs[s.name].config
            if cfg.condition_bits != s.bits or cfg.action_bits != 4:
                raise ValueError(
                    f"module {s.name!r} reads {s.bits} bits and acts with 4, but its LCS has "
                    f"condition_bits={cfg.condition_bits}, action_bits={cfg.action_bits}"
                )
        if coord is not None:
            c = lcs[coord].config
            cbits, abits = self.coordinator_bits(len(self.specs))
            if c.condition_bits != cbits or c.action_bits != abits:
                raise ValueError(
                    f"the {coord} of {len(self.specs)} modules reads {cbits} bits and answers "
                    f"{abits}; it has condition_bits={c.condition_bits}, "
                    f"action_bits={c.action_bits}"
                )
            self.lcs[coord] = lcs[coord]
        self.params = dict(params or {})
        self.proposals: dict[str, int] = {}
        self.acted: list[str] = []
        self.in_control: str | None = None
        self.excitation: dict[str, float] = {}

    @staticmethod
    def coordinator_bits(n_modules: int) -> tuple[int, int]:
        """(condition_bits, action_bits) of the coordinator of ``n_modules`` modules."""
        raise NotImplementedError

    # -- learning switches -------------------------------------------------------------------

    @property
    def learning(self) -> bool:  # type: ignore[override]
        """True while any LCS learns; setting it sets every LCS."""
        return any(lcs.learning for lcs in self.lcs.values())

    @learning.setter
    def learning(self, value: bool) -> None:
        for lcs in self.lcs.values():
            lcs.learning = bool(value)

    def set_learning(self, names: Sequence[str], value: bool) -> None:
        """Freeze or resume the named LCSs only (two-phase training)."""
        for n in names:
            if n not in self.lcs:
                raise ValueError(f"no LCS {n!r} in this {self.architecture}; has {list(self.lcs)}")
            self.lcs[n].learning = bool(value)

    def reset(self) -> None:
        for lcs in self.lcs.values():
            lcs.reset()

    # -- cycle -------------------------------------------------------------------------------

    def _propose(self, messages: Mapping[str, int]) -> None:
        self.proposals = {}
        self.acted = []
        for s in self.specs:
            msg = _message(messages, s.inputs)
            if (msg >> (s.bits - s.inputs[0][1])) == 0:  # stimulus absent
                continue
            self.proposals[s.name] = self.lcs[s.name].step([msg])
            self.acted.append(s.name)

    def reward(self, payoff: float | Mapping[str, float]) -> None:
        """Black box (a float for every LCS that acted) or per LCS (a mapping by name)."""
        if isinstance(payoff, Mapping):
            unknown = set(payoff) - set(self.lcs)
            if unknown:
                raise ValueError(f"payoff for unknown LCS {sorted(unknown)}; has {list(self.lcs)}")
            for name, p in payoff.items():
                if name in self.acted:
                    self.lcs[name].reward(p)
            return
        for name in self.acted:
            self.lcs[name].reward(payoff)

    # -- rule sets ---------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        layout = {
            "modules": [s.to_dict() for s in self.specs],
            "coordinator": self.coordinator_name,
            "params": self.params,
        }
        return ruleset_to_dict(self.lcs, self.architecture, layout=layout)

    def _rule_text(self, name: str, lcs: ClassifierSystem, i: int) -> str:
        # Rules change only when the GA runs or covering fires: cache their text until then.
        key = (lcs.n_ga, lcs.n_covered)
        cache = self._texts.get(name)
        if cache is None or cache[0] != key:
            cache = self._texts[name] = (key, {})
        text = cache[1].get(i)
        if text is None:
            text = cache[1][i] = str(lcs.rule(i))
        return text

    def telemetry(self, top: int = 3) -> dict[str, dict[str, Any]]:
        """Per LCS, for recordings: whether it acted, how many classifiers matched, the
        strongest rule of its action set (the winner) and its strength, the ``top``
        strongest rules ``[(text, strength), ...]`` (ranked anew every 10th call), GA runs,
        and, where they apply, the module's excitation and whether it controls the robot."""
        if not hasattr(self, "_texts"):
            self._texts: dict[str, tuple] = {}
            self._ranks: dict[str, tuple] = {}
        out = {}
        for name, lcs in self.lcs.items():
            acted = name in self.acted
            idx = lcs._last_as  # noqa: SLF001 - read only (action_set would copy it)
            strength = lcs.strength
            winner, wstrength = "", 0.0
            if acted and idx.size:
                best = int(idx[0]) if idx.size == 1 else int(idx[np.argmax(strength[idx])])
                winner, wstrength = self._rule_text(name, lcs, best), float(strength[best])
            # The ranking is recomputed every 10th call (strengths are read fresh each time).
            calls, strongest = self._ranks.get(name, (0, None))
            if strongest is None or calls % 10 == 0:
                k = min(top, lcs.strength.size)
                strongest = np.argpartition(lcs.strength, -k)[-k:]
                strongest = strongest[np.argsort(-lcs.strength[strongest])].tolist()
            self._ranks[name] = (calls + 1, strongest)
            info: dict[str, Any] = {
                "acted": acted,
                "matched": lcs.n_matched if acted else 0,
                "winner": winner,
                "winner_strength": wstrength,
                "top_rules": [
                    (self._rule_text(name, lcs, i), float(strength[i])) for i in strongest
                ],
                "ga_events": int(lcs.n_ga),
            }
            if name in self.excitation:
                info["excitation"] = self.excitation[name]
            if self.in_control is not None:
                info["in_control"] = name == self.in_control
            out[name] = info
        return out


class Monolithic(Architecture):
    """One LCS on all inputs concatenated; it acts every cycle."""

    name = "lcs"
    architecture = "monolithic"

    def act(self, messages: Mapping[str, int]) -> int:
        s = self.specs[0]
        motor = self.lcs[s.name].step([_message(messages, s.inputs)])
        self.proposals = {s.name: motor}
        self.acted = [s.name]
        self.in_control = None
        return motor


class Vectorial(Architecture):
    """Sum of the active modules' proposed direction vectors (stay when near zero)."""

    name = "lcs"
    architecture = "vectorial"

    def act(self, messages: Mapping[str, int]) -> int:
        self._propose(messages)
        vx = vy = 0.0
        for motor in self.proposals.values():
            ux, uy = _vector(motor)
            vx += ux
            vy += uy
        return nearest_direction(vx, vy, self.params.get("stay_below", 0.5))


class Hierarchical(Architecture):
    """Modules plus a coordinator LCS that sets each module's excitation (Fig. 15)."""

    name = "lcs"
    architecture = "hierarchical"
    coordinator_name = "coordinator"

    @staticmethod
    def coordinator_bits(n_modules: int) -> tuple[int, int]:
        return 4 * n_modules, 2 * n_modules  # the proposals in, a 2-bit excitation code each

    def __init__(self, specs, lcs, params=None):
        super().__init__(specs, lcs, params)
        self.levels = tuple(self.params.get("excitation_levels", EXCITATION_LEVELS))

    def act(self, messages: Mapping[str, int]) -> int:
        self._propose(messages)
        self.excitation = {}
        if not self.proposals:
            return 0
        if len(self.proposals) == 1:
            return next(iter(self.proposals.values()))
        msg = 0
        for s in self.specs:
            msg = (msg << 4) | self.proposals.get(s.name, 0)
        code = self.lcs["coordinator"].step([msg])
        self.acted.append("coordinator")
        n = len(self.specs)
        vx = vy = wsum = 0.0
        for k, s in enumerate(self.specs):
            level = self.levels[(code >> (2 * (n - 1 - k))) & 3]
            self.excitation[s.name] = level
            if s.name not in self.proposals:
                continue
            w = acting_strength(self.lcs[s.name]) * level
            ux, uy = _vector(self.proposals[s.name])
            vx += w * ux
            vy += w * uy
            wsum += w
        if wsum <= 0:
            return 0
        return nearest_direction(vx / wsum, vy / wsum, self.params.get("stay_below", 0.3))


class Switch(Architecture):
    """Modules plus LCS-switch, which chooses the module in control (Fig. 19a)."""

    name = "lcs"
    architecture = "switch"
    coordinator_name = "switch"

    @staticmethod
    def coordinator_bits(n_modules: int) -> tuple[int, int]:
        return n_modules, n_modules  # activity bits in, the modules it lets act out

    def act(self, messages: Mapping[str, int]) -> int:
        self._propose(messages)
        self.in_control = None
        if not self.proposals:
            return 0
        names = [s.name for s in self.specs]
        if len(self.proposals) == 1:
            self.in_control = next(iter(self.proposals))
            return self.proposals[self.in_control]
        n = len(names)
        activity = 0
        for k, name in enumerate(names):
            if name in self.proposals:
                activity |= 1 << (n - 1 - k)
        choice = self.lcs["switch"].step([activity]) & activity
        self.acted.append("switch")
        chosen = [nm for k, nm in enumerate(names) if choice >> (n - 1 - k) & 1]
        if not chosen:
            chosen = [nm for nm in names if nm in self.proposals]
        best = max(chosen, key=lambda nm: (acting_strength(self.lcs[nm]), -names.index(nm)))
        self.in_control = best
        return self.proposals[best]


ARCHITECTURES: dict[str, type[Architecture]] = {
    "monolithic": Monolithic,
    "vectorial": Vectorial,
    "hierarchical": Hierarchical,
    "switch": Switch,
}


def build(
    architecture: str,
    specs: Sequence[ModuleSpec],
    base: LCSConfig,
    rng: np.random.Generator,
    coordinator: LCSConfig | None = None,
    params: Mapping[str, Any] | None = None,
    backend: str | None = None,
) -> Architecture:
    """Build an architecture with fresh LCSs.

    Args:
        architecture: ``monolithic``, ``vectorial``, ``hierarchical`` or ``switch``.
        specs: the modules (a monolithic architecture takes exactly one).
        base: LCS settings for every module; bit widths are set from each module's inputs.
        rng: seeds one child generator per LCS, in module order.
        coordinator: settings of the coordinator or switch (default: ``base``).
        params: architecture parameters (``stay_below``, ``excitation_levels``).
        backend: LCS backend (``numba``/``numpy``/None).
    """
    from dataclasses import replace

    if architecture not in ARCHITECTURES:
        raise ValueError(
            f"unknown architecture {architecture!r}; use one of {', '.join(ARCHITECTURES)}"
        )
    cls = ARCHITECTURES[architecture]
    specs = tuple(specs)
    if architecture == "monolithic" and len(specs) != 1:
        raise ValueError("a monolithic architecture has exactly one module")
    seeds = rng.spawn(len(specs) + 1)
    lcs = {
        s.name: ClassifierSystem(
            replace(base, condition_bits=s.bits, action_bits=4), seeds[k], backend=backend
        )
        for k, s in enumerate(specs)
    }
    if cls.coordinator_name is not None:
        cbits, abits = cls.coordinator_bits(len(specs))
        c = replace(
            coordinator or base,
            condition_bits=cbits,
            action_bits=abits,
            internal_messages=False,
        )
        lcs[cls.coordinator_name] = ClassifierSystem(c, seeds[-1], backend=backend)
    return cls(specs, lcs, params)


def from_dict(
    d: Mapping[str, Any], rng: np.random.Generator, backend: str | None = None
) -> Architecture:
    """Load any architecture's rule set (the envelope with its ``layout``)."""
    rs = ruleset_from_dict(d, rng, backend=backend)
    if rs.architecture not in ARCHITECTURES:
        raise ValueError(
            f"architecture: expected one of {', '.join(ARCHITECTURES)}, got {rs.architecture!r}"
        )
    layout = rs.extra.get("layout")
    if not isinstance(layout, Mapping) or not isinstance(layout.get("modules"), list):
        raise ValueError("layout: a rule set of an architecture needs layout.modules")
    specs = [ModuleSpec.from_dict(m) for m in layout["modules"]]
    cls = ARCHITECTURES[rs.architecture]
    missing = [s.name for s in specs if s.name not in rs.modules]
    if cls.coordinator_name and cls.coordinator_name not in rs.modules:
        missing.append(cls.coordinator_name)
    if missing:
        raise ValueError(f"modules: missing {missing} named in the layout")
    params = layout.get("params") or {}
    if not isinstance(params, Mapping):
        raise ValueError("layout.params: must be an object")
    return cls(specs, rs.modules, params)
