"""The episode hook interface: what the loop tells its observers, at start and every cycle.

The episode loop (:mod:`animat.runner`) knows three things besides the robot: the
controller's :class:`~controllers.Decision`, the task's :class:`~animat.tasks.Judgement`
and the hooks. A hook is a :class:`Hook`: it gets one :class:`EpisodeInfo` when the loop
starts, one :class:`CycleRecord` after every cycle, and ``close()`` at the end (also when
the loop is interrupted; ``abort()`` instead when it stopped before its first cycle).
``metrics()`` lets a hook add to ``metrics.json``, ``outputs()`` names the files it wrote.
The episode's CSV (:mod:`animat.episode_csv`), its metrics (:mod:`animat.metrics`) and its
rerun recording (:mod:`animat.recording`) are hooks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from animat.tasks import Judgement, Scene, Task
from controllers import Controller, Decision
from robot.interface import Observation
from robot.sim import SimRobot


@dataclass(frozen=True)
class EpisodeInfo:
    """What the loop tells its hooks when it starts.

    Attributes:
        name: the preset's name (or a phase's label, ``"PRESET phase 1: food"``).
        cfg: the resolved run config of this loop's world.
        seed: the run's seed.
        cycles: cycles this loop will run.
        offset: the loop numbers its cycles ``offset + 1 ...`` (two-phase training).
        robot: the simulated robot (ground truth; its public API only).
        controller: the controller.
        task: the task that judges the cycles.
        sources: the world's sources in a fixed order.
        message_names: the modalities of the observation, in the robot's order.
        widths: bits per message, by modality.
    """

    name: str
    cfg: Any
    seed: int
    cycles: int
    offset: int
    robot: SimRobot
    controller: Controller
    task: Task
    sources: tuple[str, ...]
    message_names: tuple[str, ...]
    widths: Mapping[str, int]


@dataclass(frozen=True)
class CycleRecord:
    """One cycle, as the loop saw it.

    Attributes:
        cycle: the cycle's number (1-based, the loop's offset included).
        index: its index within this loop (0-based).
        seen: the messages the controller decided on.
        decision: the controller's decision.
        obs: the observation after the move.
        scene: ground truth: positions at decision time and after the move.
        judgement: the task's verdict.
    """

    cycle: int
    index: int
    seen: Mapping[str, int]
    decision: Decision
    obs: Observation
    scene: Scene
    judgement: Judgement


class Hook:
    """An observer of an episode; override what you need."""

    def on_start(self, info: EpisodeInfo) -> None:  # noqa: B027 - optional
        """The loop is about to run its first cycle."""

    def on_cycle(self, record: CycleRecord) -> None:  # noqa: B027 - optional
        """A cycle is complete (decided, performed, judged, rewarded)."""

    def close(self) -> None:  # noqa: B027 - optional
        """The loop ended (also after an interruption); release and finish files."""

    def abort(self) -> None:
        """The loop stopped before its first cycle (an interrupt or an error at start-up):
        release, and leave no file behind. By default :meth:`close`."""
        self.close()

    def outputs(self) -> list[str]:
        """The files this hook wrote (a run keeps them in its folder); none by default."""
        return []

    def metrics(self) -> dict[str, Any]:
        """Entries to add to the run's ``metrics.json`` (after the loop)."""
        return {}
