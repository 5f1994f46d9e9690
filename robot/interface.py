"""The robot's hardware abstraction: one small abstract interface for every body.

:class:`RobotInterface` is implemented by :class:`robot.SimRobot` (MuJoCo) and by
``sim2real.CanRobot`` (a robot behind a CAN bus), so every controller runs unchanged
against simulation or hardware. Like python-can's ``BusABC``: a small abstract surface, a
context manager, and ``close()`` safe to call twice.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

from contract import message_text


@dataclass(frozen=True)
class Observation:
    """What the robot perceives after a control cycle.

    Attributes:
        cycle: control cycles completed since reset.
        messages: the sensor layer's messages by modality (ints, MSB first, N E S W for
            4-bit messages), as delivered to the controller (after corruption).
        widths: bits per message, by modality.
        raw: raw readings by modality (per side N, E, S, W; metres for ``us``/``ir``,
            newtons for ``touch``, intensity for light-like modalities).
        internal: internal state (``hunger`` in 0..1 and ``hungry`` 0/1 for Rob2).
    """

    cycle: int
    messages: dict[str, int]
    widths: dict[str, int]
    raw: dict[str, tuple[float, ...]] = field(default_factory=dict)
    internal: dict[str, float] = field(default_factory=dict)

    def message_text(self, name: str) -> str:
        """A message as its bit string, e.g. ``"1100"``."""
        return message_text(self.messages[name], self.widths[name])


class RobotInterface(ABC):
    """A robot body: reset with a seed, observe, act one control cycle, close."""

    #: Seconds per control cycle.
    control_period: float = 0.1

    @abstractmethod
    def reset(self, seed: int | None = None) -> Observation:
        """Put the robot and its world back to the start; returns the first observation."""

    @abstractmethod
    def observe(self) -> Observation:
        """The latest observation (no time passes)."""

    @abstractmethod
    def step(self, motor: int) -> Observation:
        """Apply a 4-bit motor message for exactly one control period; returns what follows."""

    @abstractmethod
    def _close(self) -> None:
        """Release resources; called once by :meth:`close`."""

    def close(self) -> None:
        """Release the robot's resources. Safe to call more than once."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self._close()

    @property
    def closed(self) -> bool:
        return getattr(self, "_closed", False)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
