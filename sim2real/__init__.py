"""The bridge to hardware: the CAN protocol, both ends of the bus, and rule-set deployment.

- :mod:`sim2real.protocol`: ``robot.dbc`` (the single source of truth) bound to a node id;
- :class:`CanRobot`: a ``robot.RobotInterface`` over a python-can bus;
- :class:`RobotNode`: the robot's firmware twin serving any ``RobotInterface`` over CAN,
  with its deploy receiver (:mod:`sim2real.receiver`) and onboard runtime
  (:mod:`sim2real.onboard`);
- :mod:`sim2real.packing`: rule sets to a compact binary; :mod:`sim2real.cheader`: to a C
  header;
- :func:`deploy`: a rule set to the node over ISO-TP; :class:`OnboardController` runs it there;
- :func:`virtual_rig`: the whole loop on a ``virtual`` bus, for hardware-in-the-loop runs.

Imports ``contract``, ``robot`` and ``controllers``, never ``animat`` (the layering of
``docs/architecture.md``).
"""

from sim2real.bus import ImpairedBus
from sim2real.can_robot import CanRobot, CanTimeoutError, NodeError, OnboardController
from sim2real.cheader import ruleset_to_c
from sim2real.deploy import DeployError, Pulled, PullError, deploy, pull
from sim2real.node import MODES, RobotNode
from sim2real.packing import (
    FORMAT_VERSION,
    STRENGTH_STEP,
    PackError,
    load_ruleset,
    pack_ruleset,
    unpack_ruleset,
)
from sim2real.protocol import DBC_PATH, InvalidFrame, Protocol, load_dbc, protocol_table
from sim2real.rig import Rig, virtual_rig

__all__ = [
    "DBC_PATH",
    "FORMAT_VERSION",
    "MODES",
    "STRENGTH_STEP",
    "CanRobot",
    "CanTimeoutError",
    "DeployError",
    "ImpairedBus",
    "InvalidFrame",
    "NodeError",
    "OnboardController",
    "PackError",
    "Protocol",
    "PullError",
    "Pulled",
    "Rig",
    "RobotNode",
    "deploy",
    "load_dbc",
    "load_ruleset",
    "pack_ruleset",
    "protocol_table",
    "pull",
    "ruleset_to_c",
    "unpack_ruleset",
    "virtual_rig",
]
