"""Presets: the paper's experiments as named, fully resolved run configurations.

A preset names a world (``robot.worlds``), its task, the controller's defaults and the
episode length. ``RunConfig`` is the whole tree a run resolves, overridable key by key with
``--set`` (``light.radius=0.8``, ``task.punishment=0.2``, ``lcs.population_size=300``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from animat.tasks import TaskConfig
from robot.worlds import WorldConfig, world_config


@dataclass(frozen=True)
class RunConfig(WorldConfig):
    """A world plus the task's settings (see :class:`robot.worlds.WorldConfig`)."""

    task: TaskConfig = field(default_factory=TaskConfig)


@dataclass(frozen=True)
class Preset:
    """A named experiment.

    Attributes:
        name: the contract name (``light-circle``...).
        world: the world it runs in (``robot.worlds.WORLDS``).
        description: one line for ``animat experiments``.
        cycles: default episode length in control cycles.
        config: builds the preset's default :class:`RunConfig`.
    """

    name: str
    world: str
    description: str
    cycles: int
    config: Callable[[], RunConfig]


def _from_world(world: str, **task) -> Callable[[], RunConfig]:
    def build() -> RunConfig:
        w = world_config(world)
        fields = {k: getattr(w, k) for k in WorldConfig.__dataclass_fields__}
        return RunConfig(**fields, task=TaskConfig(**task))

    return build


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            "light-circle",
            "light-circle",
            "Rob1 follows a light on a circle (r 1.2 m, half the robot's speed); paper Fig. 11",
            1000,
            _from_world("light-circle"),
        ),
        Preset(
            "light-fast",
            "light-fast",
            "Rob1 follows a light on a circle at 1.5x the robot's speed; paper Fig. 12",
            1000,
            _from_world("light-fast"),
        ),
        Preset(
            "light-random",
            "light-random",
            "Rob1 follows a light on a random walk; paper Fig. 13",
            1000,
            _from_world("light-random"),
        ),
        Preset(
            "light-rectangle",
            "light-rectangle",
            "Rob1 follows a light on a circle that changes to a rectangle at cycle 1000",
            2000,
            _from_world("light-rectangle"),
        ),
        Preset(
            "heat-light",
            "heat-light",
            "Rob1 follows a light and avoids a heat source on the light's path; Figs. 14-16",
            3000,
            _from_world("heat-light"),
        ),
    )
}


def get_preset(name: str) -> Preset:
    """The preset of that name; ``ValueError`` naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown preset {name!r}; `animat experiments` lists them: {', '.join(PRESETS)}"
        ) from None
