"""The controller contract: messages in, a 4-bit motor message out, rewards in.

Every brain of the robot -- the learning classifier systems and the architectures built of
them, as well as the hand-written reference policies -- implements :class:`Controller`, so
the same object drives a :class:`robot.SimRobot` today and a CAN robot later. This package
imports numpy only.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

#: Motor message layout (ARCHITECTURE.md): ``d d d m``; direction index 0..7 clockwise from N.
DIRECTION_NAMES = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")

#: Unit vectors (x east, y north) of the 8 directions, indexed like ``DIRECTION_NAMES``.
_S = 0.7071067811865476
DIRECTION_VECTORS = (
    (0.0, 1.0),
    (_S, _S),
    (1.0, 0.0),
    (_S, -_S),
    (0.0, -1.0),
    (-_S, -_S),
    (-1.0, 0.0),
    (-_S, _S),
)


def motor_message(direction: int, move: bool = True) -> int:
    """Build a 4-bit motor message from a direction index (0 = N, clockwise) and a move flag."""
    if not 0 <= int(direction) <= 7:
        raise ValueError(f"direction index must be 0..7 (0 = N, clockwise), got {direction}")
    return (int(direction) << 1) | int(bool(move))


def decode_motor(message: int) -> tuple[int, bool]:
    """Split a 4-bit motor message into (direction index, move flag)."""
    if not 0 <= int(message) <= 15:
        raise ValueError(f"a motor message has 4 bits (0..15), got {message}")
    return (int(message) >> 1) & 7, bool(int(message) & 1)


def nearest_direction(vx: float, vy: float, stay_below: float = 1e-6) -> int:
    """Map a vector to the motor message of the nearest of the 8 directions.

    Returns the "stay" message (direction 0, m = 0) when the vector's length is below
    ``stay_below``; this is how a sum of proposed moves maps back to a motor message.
    """
    if vx * vx + vy * vy < stay_below * stay_below:
        return 0
    angle = np.arctan2(vx, vy)  # clockwise from north
    index = int(np.round(angle / (np.pi / 4))) % 8
    return motor_message(index, True)


class Controller(ABC):
    """One robot brain. Subclasses implement :meth:`act`; learning ones also :meth:`reward`.

    ``messages`` maps a modality name (``"light"``, ``"heat"``, ``"us"``, ``"ir"``,
    ``"touch"``, ``"food"``, ``"predator"``, ``"light_a"``...) to its message as an int
    (MSB first, N E S W for 4-bit messages). A controller reads the modalities it needs.
    """

    #: Registry name, e.g. ``"random"``; set by subclasses.
    name: str = "controller"
    #: Whether the controller changes itself from rewards (False for fixed policies).
    learning: bool = False

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget per-episode state (message lists, previous winners); keep what was learned."""

    @abstractmethod
    def act(self, messages: Mapping[str, int]) -> int:
        """Return the 4-bit motor message for this cycle's sensor messages."""

    def reward(self, payoff: float | Mapping[str, float]) -> None:  # noqa: B027
        """Payoff for the action just performed: one float, or one per module by name."""

    def to_dict(self) -> dict[str, Any] | None:
        """The learned rule set (ARCHITECTURE.md's rule-set contract), or None if nothing learns."""
        return None


class RandomController(Controller):
    """Uniformly random motor messages (all 16, half of which are "stay")."""

    name = "random"

    def __init__(self, rng: np.random.Generator):
        self._rng = rng

    def act(self, messages: Mapping[str, int]) -> int:
        return int(self._rng.integers(16))


class FixedController(Controller):
    """Always the same motor message, e.g. ``FixedController("0101")`` moves east."""

    name = "fixed"

    def __init__(self, bits: str | int):
        if isinstance(bits, str):
            if len(bits) != 4 or set(bits) - {"0", "1"}:
                raise ValueError(
                    f"a fixed motor message is 4 bits of 0/1 like '0101' (move east), got {bits!r}"
                )
            bits = int(bits, 2)
        decode_motor(bits)
        self.message = int(bits)

    def act(self, messages: Mapping[str, int]) -> int:
        return self.message
