"""Presets: the paper's experiments as named, fully resolved run configurations.

A preset names a world (``robot.worlds``), the architecture, the training policy, the LCS
defaults and the episode length. ``RunConfig`` is the whole tree a run resolves, overridable
key by key with ``--set`` (``light.radius=0.8``, ``task.punishment=0.2``,
``lcs.population_size=300``, ``lcs.message_list_size=1``, ``arch.name=vectorial``,
``training.freeze_at=1000``); ``animat config PRESET`` lists every key.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from animat.tasks import TaskConfig
from controllers.architectures import ARCHITECTURES, ModuleSpec
from controllers.lcs import LCSConfig
from robot.config import ConfigError, check_choice, check_range
from robot.worlds import WorldConfig, world_config

REWARD_SCHEMES = ("blackbox", "modules")


@dataclass(frozen=True)
class ArchConfig:
    """The controller's architecture.

    Attributes:
        name: ``monolithic``, ``vectorial``, ``hierarchical`` or ``switch``. The modules
            follow from the world: one per stimulus (light, light_b, danger for heat, food,
            predator); monolithic has one LCS reading all of them.
        stay_below: vectorial/hierarchical: a summed (averaged) move shorter than this is
            "stay".
        excitation_levels: hierarchical: a module's excitation for the coordinator's 2-bit
            codes 00, 01, 10, 11.
    """

    name: str = "monolithic"
    stay_below: float = 0.5
    excitation_levels: tuple[float, float, float, float] = (0.25, 0.5, 0.75, 1.0)

    def __post_init__(self):
        check_choice("arch", "name", self.name, ARCHITECTURES)
        check_range("arch", "stay_below", self.stay_below, 0, 2)
        if len(self.excitation_levels) != 4:
            raise ConfigError("arch.excitation_levels takes 4 numbers in [0, 1]")
        for v in self.excitation_levels:
            check_range("arch", "excitation_levels", v, 0, 1)


@dataclass(frozen=True)
class TrainingConfig:
    """How the controller is rewarded and when learning stops.

    Attributes:
        rewards: ``blackbox`` (one payoff, the performed move's, to every LCS that acted) or
            ``modules`` (each module judged by its own behaviour on its own proposal; the
            coordinator or switch by the performed move).
        freeze_at: freeze all learning at this cycle (0: never). ``light-rectangle`` uses it
            to compare frozen against continued learning after the path change.
        phase1_cycles: two-phase policy (paper Fig. 22): first train each module this many
            cycles in its own world with only its stimulus, rewarded for its own behaviour;
            then freeze the modules while the switch learns in the full world (0: off).
        phase2_cycles: two-phase: cycles of switch learning in the full world before
            everything is frozen (0: until the end).
    """

    rewards: str = "blackbox"
    freeze_at: int = 0
    phase1_cycles: int = 0
    phase2_cycles: int = 0

    def __post_init__(self):
        check_choice("training", "rewards", self.rewards, REWARD_SCHEMES)
        for name in ("freeze_at", "phase1_cycles", "phase2_cycles"):
            check_range("training", name, getattr(self, name), 0)
            if not float(getattr(self, name)).is_integer():
                raise ConfigError(f"training.{name} takes a whole number of cycles")


@dataclass(frozen=True)
class RunConfig(WorldConfig):
    """A world plus the task, the architecture, its LCS settings and the training policy.

    ``lcs`` sets every low-level module (their bit widths follow from their inputs);
    ``coordinator`` sets the hierarchical coordinator or LCS-switch.
    """

    task: TaskConfig = field(default_factory=TaskConfig)
    arch: ArchConfig = field(default_factory=ArchConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    lcs: LCSConfig = field(default_factory=LCSConfig)
    coordinator: LCSConfig = field(default_factory=lambda: LCSConfig(population_size=100))

    def __post_init__(self):
        super().__post_init__()
        if self.arch.name == "switch" and len(module_specs(self, "vectorial")) < 2:
            raise ConfigError("arch.name=switch needs a world with at least two stimuli")
        if self.arch.name == "hierarchical" and len(module_specs(self, "vectorial")) < 2:
            raise ConfigError("arch.name=hierarchical needs a world with at least two stimuli")
        if self.training.phase1_cycles and self.arch.name == "monolithic":
            raise ConfigError("training.phase1_cycles (two-phase) needs modules, not monolithic")


def module_specs(world: WorldConfig, arch: str) -> list[ModuleSpec]:
    """The modules of an architecture in a world: one per stimulus, or one monolithic LCS."""
    two = world.light.enabled and world.light_b.enabled
    mods: list[ModuleSpec] = []
    if world.light.enabled:
        inputs = (("light", 4), ("light_dist", 6)) if two else (("light", 4),)
        mods.append(ModuleSpec("light_a" if two else "light", inputs, "light"))
    if world.light_b.enabled:
        mods.append(ModuleSpec("light_b", (("light_b", 4), ("light_b_dist", 6)), "light_b"))
    if world.heat.enabled:
        mods.append(ModuleSpec("danger", (("heat", 4),), "heat"))
    if world.food.enabled:
        mods.append(ModuleSpec("food", (("food", 4),), "food"))
    if world.predator.enabled:
        mods.append(ModuleSpec("predator", (("predator", 4),), "predator"))
    if arch == "monolithic":
        inputs = tuple(i for m in mods for i in m.inputs)
        return [ModuleSpec("lcs", inputs, "")]
    return mods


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


def _preset_config(world: str, **sections) -> Callable[[], RunConfig]:
    def build() -> RunConfig:
        w = world_config(world)
        fields = {k: getattr(w, k) for k in WorldConfig.__dataclass_fields__}
        for key, value in sections.items():
            if key in fields and isinstance(value, dict):
                fields[key] = replace(fields[key], **value)
        extra = {k: v for k, v in sections.items() if k not in fields}
        return RunConfig(**fields, **extra)

    return build


# LCS settings per task, tuned on the developers' seeds (README, "Tuning").
# Light following: covering also when the matching classifiers' strength is below 0.8 of
# the mean (not 0.5) and a punishment of 2 for a wrong move (below). Over 70 seeds of
# light-circle, cycles 800-1000: 69 reach 0.85 (mean 0.99); with the LCS defaults and a
# punishment of 0.5, 27 of 30 (one seed 0.415: a rule for one light message learned wrong
# kept winning for hundreds of cycles).
_LIGHT = LCSConfig(cover_threshold=0.8)
_LIGHT_TASK = TaskConfig(punishment=2.0)
_MODULES = LCSConfig()
_SWITCH = LCSConfig(population_size=60, p_wildcard=0.33)
# Two lights: 10-bit messages whose 6 distance bits a light-approach rule must learn to
# ignore; more "don't care" in new and covering rules gets there sooner (0.49 -> 0.56 on
# seed 0 at 10,000 cycles, vectorial).
_TWO = LCSConfig(p_wildcard=0.7, cover_wildcard=0.6)
# Heat and light: a larger coordinator (danger rate over 10 seeds at 6,000 cycles: mean
# 0.017, at most 0.046, against 0.019 and 0.048 with the 60-rule switch settings).
_COORD = LCSConfig(population_size=200, p_wildcard=0.33)

PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            "light-circle",
            "light-circle",
            "Rob1 learns to follow a light on a circle (r 1.2 m, half its speed); Fig. 11",
            1000,
            _preset_config("light-circle", lcs=_LIGHT, task=_LIGHT_TASK),
        ),
        Preset(
            "light-fast",
            "light-fast",
            "Rob1 learns to follow a light circling at 1.5x its speed; Fig. 12",
            1000,
            _preset_config("light-fast", lcs=_LIGHT, task=_LIGHT_TASK),
        ),
        Preset(
            "light-random",
            "light-random",
            "Rob1 learns to follow a light on a random walk; Fig. 13",
            1000,
            _preset_config("light-random", lcs=_LIGHT, task=_LIGHT_TASK),
        ),
        Preset(
            "light-rectangle",
            "light-rectangle",
            "a circle, then a rectangle from cycle 1000 (training.freeze_at=1000 freezes there)",
            2000,
            _preset_config("light-rectangle", lcs=_LIGHT, task=_LIGHT_TASK),
        ),
        Preset(
            "heat-light",
            "heat-light",
            "hierarchical LCS-light, LCS-danger and coordinator: follow, avoid heat; Figs. 14-16",
            6000,
            _preset_config(
                "heat-light",
                arch=ArchConfig(name="hierarchical", stay_below=0.3),
                training=TrainingConfig(rewards="modules"),
                lcs=_MODULES,
                coordinator=_COORD,
            ),
        ),
        Preset(
            "two-lights-monolithic",
            "two-lights",
            "one LCS on both lights' 20-bit messages (60-bit rules); Fig. 18",
            60000,
            _preset_config("two-lights", lcs=_TWO),
        ),
        Preset(
            "two-lights-vectorial",
            "two-lights",
            "two light modules, their moves summed by a fixed procedure; Fig. 18",
            60000,
            _preset_config(
                "two-lights",
                arch=ArchConfig(name="vectorial"),
                training=TrainingConfig(rewards="modules"),
                lcs=_TWO,
            ),
        ),
        Preset(
            "two-lights-hierarchical",
            "two-lights",
            "two light modules weighted by a coordinator LCS; Fig. 18",
            60000,
            _preset_config(
                "two-lights",
                arch=ArchConfig(name="hierarchical", stay_below=0.3),
                training=TrainingConfig(rewards="modules"),
                lcs=_TWO,
                coordinator=_SWITCH,
            ),
        ),
        Preset(
            "three-monolithic",
            "three",
            "Rob2: one LCS learns light, food and predator (12-bit messages); Fig. 20",
            42000,
            _preset_config("three", lcs=_MODULES),
        ),
        Preset(
            "three-switch",
            "three",
            "Rob2: three modules and LCS-switch, black-box reward; Fig. 21",
            42000,
            _preset_config(
                "three", arch=ArchConfig(name="switch"), lcs=_MODULES, coordinator=_SWITCH
            ),
        ),
        Preset(
            "three-switch-two-phase",
            "three",
            "Rob2: modules first, each in its own world, then LCS-switch; Fig. 22",
            42000,
            _preset_config(
                "three",
                arch=ArchConfig(name="switch"),
                training=TrainingConfig(phase1_cycles=30000, phase2_cycles=0),
                lcs=_MODULES,
                coordinator=_SWITCH,
            ),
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
