"""The robot's brain: learning classifier systems and the architectures built of them.

Imports numpy only (ARCHITECTURE.md's layering contract).
"""

from controllers.base import (
    DIRECTION_NAMES,
    DIRECTION_VECTORS,
    Controller,
    FixedController,
    RandomController,
    decode_motor,
    motor_message,
    nearest_direction,
)

__all__ = [
    "DIRECTION_NAMES",
    "DIRECTION_VECTORS",
    "Controller",
    "FixedController",
    "RandomController",
    "decode_motor",
    "motor_message",
    "nearest_direction",
]
