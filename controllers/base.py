"""The controller contract: messages in, a decision record out, payoffs in.

Every brain of the robot -- the architectures of classifier systems as well as fixed
policies -- implements :class:`Controller`, so the same object drives a
:class:`robot.SimRobot` today and a CAN robot later. :meth:`Controller.decide` returns a
:class:`Decision`: the motor message plus what the episode loop needs to judge and reward
the modules (each module's :class:`Proposal`, who acted, who was in control), so the loop
never looks inside a controller. This package imports numpy only (and ``contract``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class ModuleSpec:
    """One low-level module: its name, its inputs and the behaviour that judges it.

    Attributes:
        name: module name (``light``, ``danger``, ``food``...; ``lcs`` for a monolithic one).
        inputs: ``(modality, bits)`` pairs concatenated MSB first into the module's message.
        behaviour: the task behaviour that judges its proposals under per-module rewards
            (``""``: judged by the performed move, as a monolithic LCS is).
    """

    name: str
    inputs: tuple[tuple[str, int], ...]
    behaviour: str = ""

    @property
    def bits(self) -> int:
        """Bits of the module's message (the sum of its inputs' widths)."""
        return sum(b for _, b in self.inputs)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "inputs": [list(i) for i in self.inputs],
                "behaviour": self.behaviour}  # fmt: skip

    @classmethod
    def from_dict(cls, d: Any) -> ModuleSpec:
        """Read :meth:`to_dict`'s output; ``ValueError`` saying what a module needs."""
        try:
            inputs = tuple((str(m), _width(b)) for m, b in d["inputs"])
            if not inputs:
                raise ValueError
            return cls(str(d["name"]), inputs, str(d["behaviour"]))
        except (KeyError, TypeError, ValueError, OverflowError):
            raise ValueError(
                f"layout.modules: each module needs name, inputs [[modality, bits]...] and "
                f"behaviour, got {_short(d)}"
            ) from None


def _width(b: Any) -> int:
    if isinstance(b, bool) or not isinstance(b, int) or not 1 <= b <= 62:
        raise ValueError(b)
    return b


def _short(d: Any) -> str:
    text = repr(d)
    return text if len(text) <= 120 else text[:117] + "..."


@dataclass(frozen=True)
class Proposal:
    """A module's proposed motor message and the behaviour that judges it."""

    motor: int
    behaviour: str = ""


@dataclass(frozen=True)
class Decision:
    """What a controller decided in one cycle.

    Attributes:
        motor: the 4-bit motor message to perform.
        proposals: each module that proposed a move, by name (a coordinator or switch
            proposes nothing: it is judged by the performed move).
        acted: every learner that acted this cycle, by name; a payoff goes to these.
        in_control: switch: the module whose proposal was performed.
        excitation: hierarchical: each module's excitation level this cycle.
        overruled: the modules that acted but whose proposal was not performed (a switch
            gave control to another): a black-box payoff reaches them with
            ``executed=False`` (see :meth:`controllers.learner.Learner.reward`).
    """

    motor: int
    proposals: Mapping[str, Proposal] = field(default_factory=dict)
    acted: tuple[str, ...] = ()
    in_control: str | None = None
    excitation: Mapping[str, float] = field(default_factory=dict)
    overruled: tuple[str, ...] = ()


def check_payoff_names(payoff: Mapping[str, float], names: Sequence[str]) -> None:
    """``ValueError`` naming the learners of a per-learner payoff that are not ``names``."""
    unknown = set(payoff) - set(names)
    if unknown:
        raise ValueError(f"payoff for unknown learner(s) {sorted(unknown)}; has {list(names)}")


class Controller(ABC):
    """One robot brain. Subclasses implement :meth:`decide`; learning ones also :meth:`reward`.

    ``messages`` maps a modality name (``"light"``, ``"heat"``, ``"us"``, ``"ir"``,
    ``"touch"``, ``"food"``, ``"predator"``, ``"light_dist"``...) to its message as an int
    (MSB first, N E S W for 4-bit messages). A controller reads the modalities it needs.
    """

    #: Name reported in a run's files, e.g. ``"random"``; set by subclasses.
    name: str = "controller"
    #: Whether the controller changes itself from rewards (False for fixed policies).
    learning: bool = False
    #: Whether :meth:`telemetry` reports anything (recordings then get an ``lcs/`` tab).
    reports_telemetry: bool = False

    @abstractmethod
    def decide(self, messages: Mapping[str, int]) -> Decision:
        """The decision for this cycle's sensor messages."""

    def act(self, messages: Mapping[str, int]) -> int:
        """Just the motor message of :meth:`decide`."""
        return self.decide(messages).motor

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget per-episode state (message lists, previous winners); keep what was learned."""

    def reward(self, payoff: float | Mapping[str, float]) -> None:  # noqa: B027
        """Payoff for the decision just performed: one float, or one per learner by name."""

    @property
    def modules(self) -> tuple[ModuleSpec, ...]:
        """The learning modules (empty for fixed policies)."""
        return ()

    @property
    def coordinator(self) -> str | None:
        """Name of the coordinator or switch learner, if the controller has one."""
        return None

    def set_learning(self, names: Sequence[str], value: bool) -> None:
        """Freeze or resume the named learners only (two-phase training)."""
        raise ValueError(f"the {self.name} controller has no learners to freeze or resume")

    def telemetry(self) -> dict[str, dict[str, Any]]:
        """Per learner, numbers and texts for recordings (empty when nothing learns)."""
        return {}

    def rule_tables(self) -> dict[str, list[dict[str, Any]]]:
        """Per learner, its rules as rows (a snapshot for recordings; empty if none)."""
        return {}

    def to_dict(self) -> dict[str, Any] | None:
        """The learned rule set (the rule-set envelope), or None if nothing learns."""
        return None
