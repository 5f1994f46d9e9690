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
from controllers.lcs import (
    ClassifierSystem,
    LCSConfig,
    LCSController,
    RuleSet,
    ruleset_from_dict,
    ruleset_to_dict,
)
from controllers.rules import Rule

__all__ = [
    "ClassifierSystem",
    "LCSConfig",
    "LCSController",
    "Rule",
    "RuleSet",
    "ruleset_from_dict",
    "ruleset_to_dict",
    "DIRECTION_NAMES",
    "DIRECTION_VECTORS",
    "Controller",
    "FixedController",
    "RandomController",
    "decode_motor",
    "motor_message",
    "nearest_direction",
]
