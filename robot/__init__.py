"""The robot's body in simulation: MuJoCo world, scenarios, sensor and motor layers.

Imports mujoco, dm_control and numpy; never ``controllers`` or ``sim2real``.
"""

import os

# Headless: nothing here renders, so keep dm_control from probing for a display (GLFW).
os.environ.setdefault("MUJOCO_GL", "disable")

from robot.config import ConfigError, override
from robot.interface import Observation, RobotInterface
from robot.sim import SimRobot, make, motor_velocity
from robot.worlds import WORLDS, WorldConfig, world_config

__all__ = [
    "WORLDS",
    "ConfigError",
    "Observation",
    "RobotInterface",
    "SimRobot",
    "WorldConfig",
    "make",
    "motor_velocity",
    "override",
    "world_config",
]
