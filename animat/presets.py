"""Presets: the paper's experiments as named, fully resolved run configurations.

A preset names a world (``robot.worlds``), the architecture, the training policy, the LCS
defaults and the episode length. ``RunConfig`` is the whole tree a run resolves, overridable
key by key with ``--set`` (``light.radius=0.8``, ``task.punishment=0.2``,
``lcs.population_size=300``, ``lcs.message_list_size=1``, ``arch.name=vectorial``,
``training.freeze_at=1000``); ``animat config PRESET`` lists every key.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from animat.tasks import TaskConfig
from controllers import ModuleSpec
from controllers.architectures import ARCHITECTURES, EXCITATION_LEVELS
from controllers.learner_config import CONFIG_CLASSES as KINDS
from controllers.learner_config import LearnerConfig, learner_settings
from controllers.tinbergen import DEFAULTS as TINBERGEN
from controllers.tinbergen import MAX_SETTLE, centers_from_params
from robot.config import ConfigError, check_choice, check_range, override
from robot.worlds import WorldConfig, world_config

REWARD_SCHEMES = ("blackbox", "modules")
#: The two-lights presets' reading of the task (``task.two_lights``; see the README).
TWO_LIGHTS = "sum"


@dataclass(frozen=True)
class ArchConfig:
    """The controller's architecture.

    Attributes:
        name: ``monolithic``, ``vectorial``, ``hierarchical``, ``switch`` or ``tinbergen``
            (the complete model's instinct centers). The modules follow from the world: one
            per stimulus (light, light_b, danger for heat, food, predator); monolithic has
            one LCS reading all of them.
        stay_below: vectorial/hierarchical/tinbergen: a summed (averaged) move shorter than
            this is "stay" (none: the architecture's own, ``controllers.architectures.
            STAY_BELOW``; tinbergen 0.3).
        excitation_levels: hierarchical: a module's excitation for the coordinator's 2-bit
            codes 00, 01, 10, 11.
        centers: tinbergen: the centers above the modules, ``default`` (the world's
            hierarchy: :func:`tinbergen_centers`) or ``NAME:CHILD,CHILD;NAME:CHILD,...``
            (children before parents; a child may have several parents).
        motivations: tinbergen: ``MODULE:MODALITY,...``, a motivation message per module
            (``food:hunger``, where the robot publishes it: ``sensors.hunger_bits``); the
            default, ``default``, is ``food:hunger`` where the world has both; ``none``.
        release_threshold: tinbergen: a center is released when its activation reaches
            this (0: the releasing mechanisms are off, released whenever above 0).
        release_hysteresis: tinbergen: a released center stays released down to
            ``release_threshold - release_hysteresis``.
        inhibition: tinbergen: the weight of the inhibition a released center sends its
            same-level neighbours (times its activation).
        stimulus_gain: tinbergen: the excitation of a present stimulus.
        motivation_gain: tinbergen: the excitation of a full motivation.
        parent_gain: tinbergen: the scale of a parent's signals to its children.
        parent_levels: tinbergen: a parent's signal for its 2-bit codes 00, 01, 10, 11, in
            [-1, 1] (negative: inhibition).
        associate: tinbergen: association's window (cycles; 0: off): two same-level
            centers without a common ancestor released together on ``associate_threshold``
            of the window's cycles get a common center above them.
        associate_threshold: tinbergen: the fraction of the window (0.2).
        settle: tinbergen: rounds of competition within a cycle (0 to 20; 3): the same
            level's stimulated centers inhibit each other from this cycle's activations,
            settled over this many rounds; 0, the inhibition of the centers released on the
            previous cycle, by their activation then.
        unknown: tinbergen: modules (``predator``, ``food,predator``) the hand-given
            hierarchy lacks: the controller starts without them and creates a center for
            each the first cycle its stimulus appears (extendibility; "" none).
        novelty: tinbergen: extendibility on messages (cycles; 0: off): a leaf stimulated
            on this many cycles that meets a stimulus value it has not met, and that its
            rules do not match (its learner covers it), splits: a new leaf takes every
            value it has not met.
    """

    name: str = "monolithic"
    stay_below: float | None = None
    excitation_levels: tuple[float, float, float, float] = EXCITATION_LEVELS
    centers: str = "default"
    motivations: str = "default"
    release_threshold: float = TINBERGEN["release_threshold"]
    release_hysteresis: float = TINBERGEN["release_hysteresis"]
    inhibition: float = TINBERGEN["inhibition"]
    stimulus_gain: float = TINBERGEN["stimulus_gain"]
    motivation_gain: float = TINBERGEN["motivation_gain"]
    parent_gain: float = TINBERGEN["parent_gain"]
    parent_levels: tuple[float, float, float, float] = TINBERGEN["parent_levels"]
    associate: int = TINBERGEN["associate"]
    associate_threshold: float = TINBERGEN["associate_threshold"]
    # 3, not the controller's 0 (what a rule set without the key was trained with): on the
    # tuning seeds 0-4 three-tinbergen 0.998 against 0.983, four-tinbergen 0.980 against
    # 0.955, novel-tinbergen 0.978 against 0.965 (README, "The complete model")
    settle: int = 3
    unknown: str = ""
    novelty: int = TINBERGEN["novelty"]

    def __post_init__(self):
        check_choice("arch", "name", self.name, ARCHITECTURES)
        if self.stay_below is not None:
            check_range("arch", "stay_below", self.stay_below, 0, 2)
        if len(self.excitation_levels) != 4:
            raise ConfigError("arch.excitation_levels takes 4 numbers in [0, 1]")
        for v in self.excitation_levels:
            check_range("arch", "excitation_levels", v, 0, 1)
        for key in ("release_threshold", "release_hysteresis", "inhibition", "stimulus_gain",
                    "parent_gain"):  # fmt: skip
            check_range("arch", key, getattr(self, key), 0, 100)
        check_range("arch", "motivation_gain", self.motivation_gain, -100, 100)
        if self.release_threshold > 0 and self.release_hysteresis > self.release_threshold:
            raise ConfigError(
                f"arch.release_hysteresis ({self.release_hysteresis:g}) may not exceed "
                f"arch.release_threshold ({self.release_threshold:g}): a released center's "
                "activation must stay positive"
            )
        if len(self.parent_levels) != 4:
            raise ConfigError("arch.parent_levels takes 4 numbers in [-1, 1]")
        for v in self.parent_levels:
            check_range("arch", "parent_levels", v, -1, 1)
        check_range("arch", "associate", self.associate, 0, 10**6, whole="cycles")
        check_range("arch", "associate_threshold", self.associate_threshold, 0, 1)
        check_range("arch", "settle", self.settle, 0, MAX_SETTLE, whole="rounds")
        check_range("arch", "novelty", self.novelty, 0, 10**6, whole="cycles")
        parse_centers(self.centers)
        parse_motivations(self.motivations)
        if not isinstance(self.unknown, str):
            raise ConfigError(f"arch.unknown takes module names, e.g. predator; got "
                              f"{self.unknown!r}")  # fmt: skip

    @property
    def unknown_modules(self) -> list[str]:
        """``unknown`` as a list of module names."""
        return [m.strip() for m in self.unknown.split(",") if m.strip()]


def parse_centers(text: str) -> list[dict[str, Any]] | None:
    """``arch.centers``: None for ``default``, [] for ``none``, else ``[{"name",
    "children"}]``."""
    if not isinstance(text, str):
        raise ConfigError(f"arch.centers takes default, none or NAME:CHILD,CHILD;..., got {text!r}")
    if text.strip() == "default":
        return None
    if text.strip() == "none":
        return []
    out = []
    for part in text.split(";"):
        name, sep, kids = part.partition(":")
        children = [c.strip() for c in kids.split(",") if c.strip()]
        if not sep or not name.strip() or len(children) < 2:
            raise ConfigError(
                f"arch.centers: {part!r} is not NAME:CHILD,CHILD (a center over two or more "
                "modules or centers), e.g. survive:predator,light;forage:food,light;"
                "drive:survive,forage"
            )
        out.append({"name": name.strip(), "children": children})
    return out


def parse_motivations(text: str) -> dict[str, str] | None:
    """``arch.motivations``: None for ``default``, else ``{module: modality}``."""
    if not isinstance(text, str):
        raise ConfigError(f"arch.motivations takes default, none or MODULE:MODALITY,..., "
                          f"got {text!r}")  # fmt: skip
    text = text.strip()
    if text == "default":
        return None
    if text == "none":
        return {}
    out = {}
    for part in text.split(","):
        module, sep, modality = part.partition(":")
        if not sep or not module.strip() or not modality.strip():
            raise ConfigError(
                f"arch.motivations: {part!r} is not MODULE:MODALITY (e.g. food:hunger)"
            )
        out[module.strip()] = modality.strip()
    return out


def tinbergen_centers(modules: Sequence[str]) -> list[dict[str, Any]]:
    """The default hierarchy above a world's modules.

    - light, food and predator (Rob2, ``three``): ``survive`` over predator and light,
      ``forage`` over food and light, ``drive`` over both (three levels; light has two
      parents);
    - with heat too (``danger``): ``survive`` over predator, danger and light;
    - any other world: one center, ``drive``, over all its modules (two levels; none for
      a single module).
    """
    have = set(modules)
    if len(modules) < 2:
        return []
    if {"light", "food", "predator"} <= have:
        threats = [m for m in modules if m in ("predator", "danger")]
        return [
            {"name": "survive", "children": [*threats, "light"]},
            {"name": "forage", "children": ["food", "light"]},
            {"name": "drive", "children": ["survive", "forage"]},
        ]
    return [{"name": "drive", "children": list(modules)}]


def arch_params(cfg: RunConfig) -> dict[str, Any]:
    """The architecture's ``params`` (its rule set's ``layout.params``) from the config."""
    a = cfg.arch
    params: dict[str, Any] = {"excitation_levels": list(a.excitation_levels)}
    if a.stay_below is not None:
        params["stay_below"] = a.stay_below
    if a.name != "tinbergen":
        return params
    every = stimulus_modules(cfg)
    unknown = a.unknown_modules
    missing = [m for m in unknown if m not in {s.name for s in every}]
    if missing:
        raise ConfigError(f"arch.unknown: no module {missing} in this world (modules: "
                          f"{', '.join(s.name for s in every)})")  # fmt: skip
    modules = [m.name for m in every if m.name not in unknown]
    if not modules:
        raise ConfigError(f"arch.unknown names every module of this world ({a.unknown}): "
                          "the hierarchy needs at least one to start from")  # fmt: skip
    centers = parse_centers(a.centers)
    wanted = parse_motivations(a.motivations)
    if wanted is None:
        wanted = {"food": "hunger"} if "food" in modules and cfg.sensors.hunger_bits else {}
    motivations = {}
    for module, modality in wanted.items():
        if module in unknown:
            raise ConfigError(f"arch.motivations: module {module!r} is in arch.unknown, so the "
                              "hierarchy starts without it; leave its motivation out")  # fmt: skip
        if module not in modules:
            raise ConfigError(f"arch.motivations: no module {module!r} in this world "
                              f"(modules: {', '.join(modules)})")  # fmt: skip
        if modality != "hunger":
            raise ConfigError(f"arch.motivations: the robot's motivation messages are hunger "
                              f"(sensors.hunger_bits), got {modality!r}")  # fmt: skip
        if not (cfg.food.enabled and cfg.sensors.hunger_bits):
            raise ConfigError(
                "arch.motivations names hunger, which the robot publishes only "
                "in a world with food and --set sensors.hunger_bits=2 (1-8)"
            )
        motivations[module] = [modality, cfg.sensors.hunger_bits]
    params.pop("excitation_levels")
    params.update(
        centers=centers if centers is not None else tinbergen_centers(modules),
        motivations=motivations,
        release_threshold=a.release_threshold,
        release_hysteresis=a.release_hysteresis,
        inhibition=a.inhibition,
        stimulus_gain=a.stimulus_gain,
        motivation_gain=a.motivation_gain,
        parent_gain=a.parent_gain,
        parent_levels=list(a.parent_levels),
        associate=a.associate,
        associate_threshold=a.associate_threshold,
        settle=a.settle,
        novelty=a.novelty,
        candidates=[m.to_dict() for m in every if m.name in unknown],
    )
    return params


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
class RandomizeConfig:
    """Domain randomisation: config values drawn from the run's seeded generator.

    ``--set randomize.KEY=LO:HI`` draws ``KEY`` (any numeric config key) uniformly from
    ``[LO, HI]`` (a whole-number key: a whole number from ``LO`` to ``HI``); the draws are
    recorded in ``metrics.json`` (``randomized``).

    Attributes:
        ranges: ``((key, lo, hi), ...)``, one per randomised key (set with
            ``randomize.KEY=LO:HI``, not directly).
        every: draw once per episode (0, the default) or again every this many cycles (only
            for keys the running world takes live: ``robot.SimRobot.reconfigure``).
    """

    ranges: tuple[tuple[str, float, float], ...] = ()
    every: int = 0

    def __post_init__(self):
        check_range("randomize", "every", self.every, 0, whole="cycles")
        for item in self.ranges:
            if (not isinstance(item, tuple | list) or len(item) != 3
                    or not isinstance(item[0], str)):  # fmt: skip
                raise ConfigError("randomize.ranges holds (key, lo, hi) triples: use "
                                  "--set randomize.KEY=LO:HI")  # fmt: skip
            key, lo, hi = item
            for v in (lo, hi):
                if isinstance(v, bool) or not isinstance(v, int | float) or v != v:
                    raise ConfigError(f"randomize.{key} takes LO:HI numbers, got {lo!r}:{hi!r}")
            if lo > hi:
                raise ConfigError(f"randomize.{key}={lo}:{hi}: LO must not exceed HI")


@dataclass(frozen=True)
class RunConfig(WorldConfig):
    """A world plus the task, the architecture, its learners and the training policy.

    ``lcs`` sets every low-level module, or the monolithic learner (their bit widths follow
    from their inputs); ``coordinator`` sets the hierarchical coordinator or the switch.
    Each is a :class:`~controllers.learner_config.LearnerConfig`: ``kind`` (``strength``,
    the paper's LCS, or ``accuracy``, XCS) and the fields of both kinds.
    """

    task: TaskConfig = field(default_factory=TaskConfig)
    arch: ArchConfig = field(default_factory=ArchConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    lcs: LearnerConfig = field(default_factory=LearnerConfig)
    coordinator: LearnerConfig = field(
        default_factory=lambda: learner_settings("strength", population_size=100)
    )
    randomize: RandomizeConfig = field(default_factory=RandomizeConfig)

    def __post_init__(self):
        super().__post_init__()
        for arch in ("switch", "hierarchical", "tinbergen"):
            if self.arch.name == arch and len(stimulus_modules(self)) < 2:
                raise ConfigError(f"arch.name={arch} needs a world with at least two stimuli")
        if self.arch.name == "tinbergen":  # the centers and motivations fit the world
            params = arch_params(self)
            try:
                centers_from_params(params["centers"],
                                    [m.name for m in module_specs(self, "tinbergen")])  # fmt: skip
            except ValueError as exc:
                raise ConfigError(f"arch.centers: {exc}".replace("layout.params.centers", "")
                                  .replace(": : ", ": ")) from None  # fmt: skip
        if self.training.phase1_cycles and self.arch.name == "monolithic":
            raise ConfigError("training.phase1_cycles (two-phase) needs modules, not monolithic")


def stimulus_modules(world: WorldConfig) -> list[ModuleSpec]:
    """One module per stimulus of the world: light (``light_a`` and ``light_b`` with two
    lights, each reading its direction and distance code), ``danger`` for heat, food and
    predator, in that order."""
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
    return mods


def module_specs(world: WorldConfig, architecture: str) -> list[ModuleSpec]:
    """The modules of an architecture in a world: the stimulus modules, or for
    ``monolithic`` one learner ``lcs`` reading all their inputs concatenated."""
    check_choice("arch", "name", architecture, ARCHITECTURES)
    mods = stimulus_modules(world)
    if architecture == "monolithic":
        return [ModuleSpec("lcs", tuple(i for m in mods for i in m.inputs), "")]
    if architecture == "tinbergen":  # without those it is to discover (arch.unknown)
        unknown = getattr(getattr(world, "arch", None), "unknown_modules", [])
        return [m for m in mods if m.name not in unknown]
    return mods


@dataclass(frozen=True)
class Learners:
    """A preset's settings of one learner section, per kind (the fields each sets)."""

    strength: dict[str, Any] = field(default_factory=dict)
    accuracy: dict[str, Any] = field(default_factory=dict)

    def settings(self, kind: str) -> Any:
        """The section's :class:`LearnerConfig` for ``kind``."""
        if kind not in KINDS:
            raise ConfigError(
                f"lcs.kind and coordinator.kind take {', '.join(KINDS)}; got {kind!r}"
            )
        return learner_settings(kind, **getattr(self, kind))


@dataclass(frozen=True)
class Preset:
    """A named experiment.

    Attributes:
        name: the contract name (``light-circle``...).
        world: the world it runs in (``robot.worlds.WORLDS``).
        description: one line for ``animat experiments``.
        cycles: default episode length in control cycles.
        sections: the config sections it changes from the world's and the defaults (a dict
            of fields per world section; :class:`Learners` for ``lcs`` and
            ``coordinator``; a dataclass for ``task``, ``arch`` and ``training``).
        lcs_kind: the modules' learner kind when ``lcs.kind`` is not set (``strength``,
            the paper's, but for a preset that needs what only the other kind does).
    """

    name: str
    world: str
    description: str
    cycles: int
    sections: dict[str, Any] = field(default_factory=dict)
    lcs_kind: str = "strength"

    def config(self, lcs: str | None = None, coordinator: str = "strength") -> RunConfig:
        """The preset's default :class:`RunConfig` for these learner kinds (``lcs`` None:
        the preset's :attr:`lcs_kind`)."""
        lcs = self.lcs_kind if lcs is None else lcs
        w = world_config(self.world)
        values: dict[str, Any] = {k: getattr(w, k) for k in WorldConfig.__dataclass_fields__}
        kinds = {"lcs": lcs, "coordinator": coordinator}
        for section in ("lcs", "coordinator"):
            values[section] = self.sections.get(section, Learners()).settings(kinds[section])
        for key, value in self.sections.items():
            if key in kinds:
                continue
            values[key] = replace(values[key], **value) if isinstance(value, dict) else value
        return RunConfig(**values)


#: The config keys that choose a learner kind (read before a preset's defaults are built).
KIND_KEYS = ("lcs.kind", "coordinator.kind")


def resolve(preset: Preset, overrides: Sequence[str] = ()) -> RunConfig:
    """The preset's config for the learner kinds the overrides choose, with every override
    applied: ``lcs.kind=accuracy`` gives the preset's accuracy settings, then the rest.
    ``randomize.KEY=LO:HI`` sets a range to draw ``KEY`` from (:class:`RandomizeConfig`;
    :func:`randomized` draws it)."""
    kinds = {}
    plain: list[str] = []
    ranges: dict[str, tuple[float, float]] = {}
    for item in overrides:
        key, eq, value = item.partition("=")
        key = key.strip()
        if eq and key in KIND_KEYS:
            kinds[key.split(".")[0]] = value.strip()
        if eq and key == "randomize.ranges":
            raise ConfigError("randomize.ranges is set key by key: --set randomize.KEY=LO:HI")
        if eq and key.startswith("randomize.") and key not in RANDOMIZE_KEYS:
            ranges[key.removeprefix("randomize.")] = _range(key, value)
        else:
            plain.append(item)
    cfg = override(preset.config(**kinds), plain)
    if ranges:
        cfg = replace(cfg, randomize=replace(cfg.randomize, ranges=_check_ranges(cfg, ranges)))
    return cfg


#: The keys of the ``randomize`` section itself (any other ``randomize.KEY`` is a range).
RANDOMIZE_KEYS = ("randomize.every", "randomize.ranges")


def _range(key: str, text: str) -> tuple[float, float]:
    lo, colon, hi = text.partition(":")
    try:
        if not colon:
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        raise ConfigError(
            f"{key} takes LO:HI (two numbers, e.g. {key}=0.05:0.15), got {text!r}"
        ) from None


def _check_ranges(cfg: RunConfig, ranges: dict[str, tuple[float, float]]):
    """Each randomised key must be a numeric key of the config, and both ends values it
    takes; returns the ``ranges`` triples (whole-number keys keep whole ends)."""
    import typing

    from robot.config import keys as config_keys

    known = config_keys(cfg)
    out = []
    for key, (lo, hi) in ranges.items():
        if key not in known or key.startswith("randomize."):
            raise ConfigError(
                f"randomize.{key}: {key!r} is not a config key (`animat config PRESET` lists them)"
            )
        section, _, name = key.rpartition(".")
        owner = cfg
        for part in section.split("."):
            owner = getattr(owner, part)
        typ = typing.get_type_hints(type(owner))[name]
        if typ not in (int, float):
            raise ConfigError(f"randomize.{key}: {key} is not a number; only numeric keys draw")
        if typ is int and not (float(lo).is_integer() and float(hi).is_integer()):
            raise ConfigError(f"randomize.{key}: {key} takes whole numbers, got {lo:g}:{hi:g}")
        if lo > hi:
            raise ConfigError(f"randomize.{key}={lo:g}:{hi:g}: LO must not exceed HI")
        for end in (lo, hi):  # both ends must be values the key takes
            try:
                override(cfg, [f"{key}={int(end) if typ is int else end!r}"])
            except ConfigError as exc:
                raise ConfigError(f"randomize.{key}={lo:g}:{hi:g}: {exc}") from None
        out.append((key, int(lo) if typ is int else lo, int(hi) if typ is int else hi))
    _check_corners(cfg, out)
    return tuple(out)


def _check_corners(cfg: RunConfig, ranges: list[tuple[str, float, float]]) -> None:
    """Ranges whose keys constrain each other (``sensors.us_threshold`` <= ``us_range``)
    must hold together: every corner of the box they span (up to 8 ranges; beyond, every
    pair's corners) is a valid config, so that no seed draws an invalid one."""
    import itertools

    groups = [ranges] if len(ranges) <= 8 else list(itertools.combinations(ranges, 2))
    for group in groups:
        if len(group) < 2:
            continue
        for ends in itertools.product((1, 2), repeat=len(group)):
            sets = [f"{r[0]}={r[e]!r}" for r, e in zip(group, ends, strict=True)]
            try:
                override(cfg, sets)
            except ConfigError as exc:
                raise ConfigError(
                    f"the randomize ranges conflict: with {', '.join(sets)}: {exc} (narrow "
                    "the ranges so that every draw is valid)"
                ) from None


def randomized(cfg: RunConfig, rng) -> tuple[RunConfig, dict[str, float]]:
    """``cfg`` with every ``randomize`` range drawn once from ``rng`` (a
    ``numpy.random.Generator``; in order of the ranges): the config and the values drawn."""
    if not cfg.randomize.ranges:
        return cfg, {}
    drawn: dict[str, float] = {}
    for key, lo, hi in cfg.randomize.ranges:
        if isinstance(lo, int) and isinstance(hi, int):
            drawn[key] = int(rng.integers(lo, hi + 1))
        else:
            drawn[key] = float(rng.uniform(lo, hi))
    sets = [f"{k}={v!r}" for k, v in drawn.items()]
    return override(cfg, sets), drawn


# Learner settings per task and kind (the README's "Presets and tuning" has the measurements).
#
# Accuracy (XCS) on the robot: it must perform while it learns, so it explores little
# (p_explr 0.05) and action-set subsumption is off; payoffs are exact (+1, -0.5 or -2), so a
# classifier counts as accurate only when it is never wrong (epsilon_0 1e-4 of the payoff
# range, not B&W's 1 %: at 1 % a rule right on 99.9 % of the cycles one trajectory shows it
# is "accurate", and frozen it is wrong wherever that trajectory never went).
_ROBOT_XCS = dict(p_explr=0.05, epsilon_0=0.0001, do_as_subsumption=False)
# Strength LCS, light following: covering also when the matching classifiers' strength is
# below 0.8 of the mean, and a punishment of 2 for a wrong move.
_LIGHT = Learners(
    strength=dict(cover_threshold=0.8),
    accuracy=dict(_ROBOT_XCS, population_size=800, payoff_range=3.0),
)
_LIGHT_TASK = TaskConfig(punishment=2.0)
_MODULES = Learners(accuracy=dict(_ROBOT_XCS, population_size=800, payoff_range=1.5))
# Two-phase training: the modules learn alone first and are frozen after, so they may
# explore more (exploration costs only phase-1 cycles), and they average their errors over
# a longer memory (beta 0.05, not B&W's 0.2): at 0.2 a rare message's mistakes fade from a
# general classifier's error within some 40 updates by common ones, it counts as accurate
# again and, frozen, wins the prediction array where it is wrong (food straight south:
# "001* -> SW" learned from "0011"); on seeds 5-14, 0.980 against 0.914.
_PHASE1_MODULES = Learners(
    accuracy=dict(_ROBOT_XCS, population_size=3000, payoff_range=1.5, p_explr=0.2, beta=0.05)
)
# Two lights: 10-bit (modules) or 20-bit (monolithic) messages; the strength LCS wants
# more "don't care" in new and covering rules, XCS a larger population and less
# exploration (p_explr 0.01: every explore move counts in the performance, and the
# monolithic XCS keeps up without them; tuning seeds 0-4, performance / ceiling: p_explr 0
# 0.958, 0.005 0.957, 0.01 0.960, 0.05 0.950).
_TWO = Learners(
    strength=dict(p_wildcard=0.7, cover_wildcard=0.6),
    accuracy=dict(_ROBOT_XCS, population_size=4000, payoff_range=1.5, p_explr=0.01),
)
# Small coordinators: the switch (3 bits in and out) and the two-lights coordinator.
_SMALL_COORD = Learners(
    strength=dict(population_size=60, p_wildcard=0.33),
    accuracy=dict(_ROBOT_XCS, population_size=400, payoff_range=1.5),
)
# The complete model's centers: a strength LCS of 150 rules (three-tinbergen, tuning seeds
# 0-3: 60 rules 0.967, 150 rules 0.977; accuracy centers of 200 or 400 classifiers 0.94).
_CENTERS = Learners(
    strength=dict(population_size=150, p_wildcard=0.33),
    accuracy=dict(_ROBOT_XCS, population_size=400, payoff_range=1.5),
)
# Heat and light: a larger coordinator (its payoffs include the heat pain, up to 2 more).
_COORD = Learners(
    strength=dict(population_size=200, p_wildcard=0.33),
    accuracy=dict(_ROBOT_XCS, population_size=400, payoff_range=3.5),
)

PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("light-circle", "light-circle",
               "Rob1 learns to follow a light on a circle (r 1.2 m, half its speed); Fig. 11",
               1000, dict(lcs=_LIGHT, task=_LIGHT_TASK)),
        Preset("light-fast", "light-fast",
               "Rob1 learns to follow a light circling at 1.5x its speed; Fig. 12",
               1000, dict(lcs=_LIGHT, task=_LIGHT_TASK)),
        Preset("light-random", "light-random",
               "Rob1 learns to follow a light on a random walk; Fig. 13",
               1000, dict(lcs=_LIGHT, task=_LIGHT_TASK)),
        Preset("light-rectangle", "light-rectangle",
               "a circle, then a rectangle from cycle 1000 (training.freeze_at=1000 freezes there)",
               2000, dict(lcs=_LIGHT, task=_LIGHT_TASK)),
        Preset("heat-light", "heat-light",
               "LCS-light, LCS-danger and a coordinator: follow, avoid heat; Figs. 14-16",
               6000, dict(arch=ArchConfig(name="hierarchical"),
                          training=TrainingConfig(rewards="modules"),
                          lcs=_MODULES, coordinator=_COORD)),
        Preset("two-lights-monolithic", "two-lights",
               "one LCS on both lights' 20-bit messages (60-bit rules); Fig. 18",
               60000, dict(lcs=_TWO, task=TaskConfig(two_lights=TWO_LIGHTS))),
        Preset("two-lights-vectorial", "two-lights",
               "two light modules, their moves summed by a fixed procedure; Fig. 18",
               60000, dict(arch=ArchConfig(name="vectorial"),
                           training=TrainingConfig(rewards="modules"), lcs=_TWO,
                           task=TaskConfig(two_lights=TWO_LIGHTS))),
        Preset("two-lights-hierarchical", "two-lights",
               "two light modules weighted by a coordinator LCS; Fig. 18",
               60000, dict(arch=ArchConfig(name="hierarchical"),
                           training=TrainingConfig(rewards="modules"), lcs=_TWO,
                           coordinator=_SMALL_COORD, task=TaskConfig(two_lights=TWO_LIGHTS))),
        Preset("three-monolithic", "three",
               "Rob2: one LCS learns light, food and predator (12-bit messages); Fig. 20",
               42000, dict(lcs=_MODULES)),
        Preset("three-switch", "three",
               "Rob2: three modules and LCS-switch, black-box reward; Fig. 21",
               42000, dict(arch=ArchConfig(name="switch"), lcs=_MODULES,
                           coordinator=_SMALL_COORD)),
        Preset("three-switch-two-phase", "three",
               "Rob2: modules first, each in its own world, then LCS-switch; Fig. 22",
               42000, dict(arch=ArchConfig(name="switch"),
                           training=TrainingConfig(phase1_cycles=30000, phase2_cycles=0),
                           lcs=_PHASE1_MODULES, coordinator=_SMALL_COORD)),
        Preset("three-tinbergen", "three",
               "Rob2: the complete model: light, food and predator centers, the centers above "
               "grown by association; hunger as motivation",
               42000, dict(arch=ArchConfig(name="tinbergen", centers="none", associate=500),
                           training=TrainingConfig(rewards="modules"), lcs=_MODULES,
                           coordinator=_CENTERS, sensors=dict(hunger_bits=2))),
        Preset("four-tinbergen", "four",
               "Rob2: the complete model with heat too: survive over predator, heat and "
               "light, forage over food and light, drive over both",
               # parent_gain 2 (the default): with the competition settled within the
               # cycle, tuning seeds 0-4 gave 0.980 against 0.974 with 4 (README)
               42000, dict(arch=ArchConfig(name="tinbergen", associate=500),
                           training=TrainingConfig(rewards="modules"), lcs=_MODULES,
                           coordinator=_CENTERS, sensors=dict(hunger_bits=2))),
        Preset("novel-tinbergen", "three",
               "Rob2: the complete model meets a predator it has no center for at cycle "
               "20,000 and grows one",
               30000, dict(arch=ArchConfig(name="tinbergen", unknown="predator", associate=500),
                           training=TrainingConfig(rewards="modules"), lcs=_MODULES,
                           coordinator=_CENTERS, sensors=dict(hunger_bits=2),
                           predator=dict(appear_at=20000))),
        # accuracy modules: a strength module's rules match a value it has not met (its
        # random rules' strength is enough for it not to cover), so it never splits (README)
        Preset("moved-tinbergen", "three",
               "Rob2: the complete model; the light stays at the north wall, then circles "
               "from cycle 20,000: the light center meets messages its rules do not match "
               "and a new center grows for them",
               30000, dict(arch=ArchConfig(name="tinbergen", associate=500, novelty=5000),
                           training=TrainingConfig(rewards="modules"), lcs=_MODULES,
                           coordinator=_CENTERS, sensors=dict(hunger_bits=2),
                           light=dict(path="static", x=0.0, y=1.95, switch_to="circle",
                                      switch_cycle=20000)),
               lcs_kind="accuracy"),
    )
}  # fmt: skip


def get_preset(name: str) -> Preset:
    """The preset of that name; ``ValueError`` naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown preset {name!r}; `animat experiments` lists them: {', '.join(PRESETS)}"
        ) from None
