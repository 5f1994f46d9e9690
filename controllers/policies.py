"""Fixed policies: a uniformly random controller and one that always sends one message."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from contract import N_MOTOR, decode_motor
from controllers.base import Controller, Decision


class RandomController(Controller):
    """Uniformly random motor messages (all 16, half of which are "stay")."""

    name = "random"

    def __init__(self, rng: np.random.Generator):
        self._rng = rng

    def decide(self, messages: Mapping[str, int]) -> Decision:
        return Decision(int(self._rng.integers(N_MOTOR)))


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
        self._decision = Decision(self.message)

    def decide(self, messages: Mapping[str, int]) -> Decision:
        return self._decision
