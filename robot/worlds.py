"""World configuration: the arena, the robot, every source and the sensor layer's settings.

A world is a :class:`WorldConfig` tree of validated dataclasses; the named worlds the
presets use are registered in :data:`WORLDS`. Every field can be overridden with a dotted
key (``light.radius=0.8``, see :func:`robot.config.override`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from robot.config import ConfigError, check_choice, check_range

PATHS = ("circle", "rectangle", "random", "static")


@dataclass(frozen=True)
class SimConfig:
    """Physics and control timing.

    Attributes:
        timestep: physics timestep in seconds (MuJoCo ``opt.timestep``).
        control_period: seconds of simulated time per control cycle; must be a whole
            number of timesteps.
    """

    timestep: float = 0.002
    control_period: float = 0.1

    def __post_init__(self):
        check_range("sim", "timestep", self.timestep, 0, 0.05, lo_open=True)
        check_range("sim", "control_period", self.control_period, 0, 10, lo_open=True)
        n = self.control_period / self.timestep
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ConfigError(
                "sim.control_period must be a whole number of sim.timestep "
                f"({self.control_period} / {self.timestep} = {n:.3f})"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control cycle."""
        return int(round(self.control_period / self.timestep))


@dataclass(frozen=True)
class BodyConfig:
    """The robot body.

    Attributes:
        model: ``rob1``, ``rob2`` or a path to an MJCF file defining the same named sites,
            joints, actuators and sensors (see models/common/chassis.xml).
        speed: robot speed in m/s along any of the 8 directions (0.2 m/s = 0.02 m a cycle).
        x, y: start position in metres.
        respawn_every: every this many cycles the robot is put, at rest, at a uniformly
            random place at least 0.3 m from the walls (0: never; a training world's
            episodes: two-phase training's predator world uses it).
    """

    model: str = "rob1"
    speed: float = 0.2
    x: float = 0.0
    y: float = 0.0
    respawn_every: int = 0

    def __post_init__(self):
        if not isinstance(self.model, str) or not self.model:
            raise ConfigError("robot.model must be rob1, rob2 or a path to an MJCF file")
        check_range("robot", "speed", self.speed, 0, 1.0, lo_open=True)
        check_range("robot", "x", self.x)
        check_range("robot", "y", self.y)
        check_range("robot", "respawn_every", self.respawn_every, 0, whole="cycles")


@dataclass(frozen=True)
class ArenaConfig:
    """The square arena.

    Attributes:
        half_size: the walls' inner faces lie at x, y = +-half_size (metres).
        obstacles: boxes as ``"x,y,half_x,half_y"`` separated by ``;`` (empty: none).
    """

    half_size: float = 2.0
    obstacles: str = ""

    def __post_init__(self):
        check_range("arena", "half_size", self.half_size, 0.5, 20)
        self.obstacle_boxes()

    def obstacle_boxes(self) -> list[tuple[float, float, float, float]]:
        """Parse :attr:`obstacles` into ``(x, y, half_x, half_y)`` tuples."""
        boxes = []
        for part in [p for p in self.obstacles.split(";") if p.strip()]:
            try:
                vals = tuple(float(v) for v in part.split(","))
            except ValueError:
                vals = ()
            if len(vals) != 4 or vals[2] <= 0 or vals[3] <= 0:
                raise ConfigError(
                    "arena.obstacles takes boxes 'x,y,half_x,half_y' (half sizes > 0) "
                    f"separated by ';', got {part!r}"
                )
            boxes.append(vals)
        return boxes


@dataclass(frozen=True)
class LightConfig:
    """A light source moved along a path by the scenario.

    Attributes:
        enabled: whether the world has this light.
        colour: colour name; each set of light sensors sees one colour only.
        path: ``circle``, ``rectangle``, ``random`` (random walk) or ``static``.
        center_x, center_y: centre of the circle or rectangle (m).
        radius: circle radius (m); also the rectangle's default half size.
        half_width, half_height: rectangle half sizes (m); 0 means ``radius``.
        speed: light speed along its path (m/s).
        phase: start angle on the circle (degrees, counter-clockwise from east); on the
            rectangle, the start point's angle from the centre.
        clockwise: direction of travel on circle and rectangle.
        turn_std: random walk: standard deviation of the heading change per cycle (deg).
        x, y: start position of the random walk and of a static light.
        switch_to: path to switch to at ``switch_cycle`` (empty: never switch).
        switch_cycle: control cycle of the switch (0: never).
        power: source power, the reading's scale (intensity = power * cos / distance^2).
    """

    enabled: bool = True
    colour: str = "yellow"
    path: str = "circle"
    center_x: float = 0.0
    center_y: float = 0.0
    radius: float = 1.2
    half_width: float = 0.0
    half_height: float = 0.0
    speed: float = 0.1
    phase: float = 0.0
    clockwise: bool = False
    turn_std: float = 20.0
    x: float = 1.2
    y: float = 0.0
    switch_to: str = ""
    switch_cycle: int = 0
    power: float = 1.0

    def __post_init__(self):
        check_choice("light", "path", self.path, PATHS)
        if self.switch_to:
            check_choice("light", "switch_to", self.switch_to, PATHS)
        for name in ("center_x", "center_y", "phase", "x", "y"):
            check_range("light", name, getattr(self, name))
        check_range("light", "radius", self.radius, 0, 20, lo_open=True)
        check_range("light", "half_width", self.half_width, 0, 20)
        check_range("light", "half_height", self.half_height, 0, 20)
        check_range("light", "speed", self.speed, 0, 5)
        check_range("light", "turn_std", self.turn_std, 0, 180)
        check_range("light", "switch_cycle", self.switch_cycle, 0)
        check_range("light", "power", self.power, 0, lo_open=True)


@dataclass(frozen=True)
class HeatConfig:
    """A hot, dangerous object; it stays where it is put (``x``, ``y``).

    Attributes:
        enabled: whether the world has a heat source.
        x, y: position (m).
        threshold: the heat sensors perceive the source only closer than this (m).
        danger_radius: closer than this the robot is in danger (m), the heat task's zone.
        power: source power (intensity scale).
    """

    enabled: bool = False
    x: float = 0.0
    y: float = 1.2
    threshold: float = 0.7
    danger_radius: float = 0.35
    power: float = 1.0

    def __post_init__(self):
        check_range("heat", "x", self.x)
        check_range("heat", "y", self.y)
        check_range("heat", "threshold", self.threshold, 0, 20, lo_open=True)
        check_range("heat", "danger_radius", self.danger_radius, 0, 20, lo_open=True)
        check_range("heat", "power", self.power, 0, lo_open=True)


@dataclass(frozen=True)
class FoodConfig:
    """Food for Rob2, reachable when the robot is hungry (hunger is an internal state).

    Hunger rises by ``hunger_rate`` a cycle up to 1; the robot is hungry at or above
    ``hunger_threshold``. A hungry robot within ``eat_radius`` eats: hunger drops to 0 and the
    food reappears at a random place at least 1 m away. The food sensors perceive the food
    within ``sense_range`` and only while hungry (hunger gates the food-seeking stimulus).

    Attributes:
        enabled: whether the world has food.
        x, y: first position (m).
        hunger_rate: hunger added each cycle.
        hunger_threshold: hungry at or above this hunger level.
        hunger_start: hunger at reset.
        eat_radius: eating distance (m, centre to centre).
        sense_range: the food sensors' range (m).
        power: source power (intensity scale).
    """

    enabled: bool = False
    x: float = -1.2
    y: float = -1.2
    hunger_rate: float = 0.004
    hunger_threshold: float = 0.5
    hunger_start: float = 0.0
    eat_radius: float = 0.15
    sense_range: float = 6.0
    power: float = 1.0

    def __post_init__(self):
        check_range("food", "x", self.x)
        check_range("food", "y", self.y)
        check_range("food", "hunger_rate", self.hunger_rate, 0, 1)
        check_range("food", "hunger_threshold", self.hunger_threshold, 0, 1)
        check_range("food", "hunger_start", self.hunger_start, 0, 1)
        check_range("food", "eat_radius", self.eat_radius, 0, 5, lo_open=True)
        check_range("food", "sense_range", self.sense_range, 0, 50, lo_open=True)
        check_range("food", "power", self.power, 0, lo_open=True)


@dataclass(frozen=True)
class PredatorConfig:
    """A predator for Rob2: it wanders slowly, and chases the robot when near.

    Attributes:
        enabled: whether the world has a predator.
        x, y: start position (m).
        chase_radius: it chases the robot when closer than this (m).
        speed: chasing speed (m/s); wandering is at half of it.
        sense_range: the predator sensors' range (m).
        catch_radius: at this distance it has caught the robot and retreats to a random
            place at least 1.5 m away.
        power: source power (intensity scale).
    """

    enabled: bool = False
    x: float = 1.5
    y: float = 1.5
    chase_radius: float = 1.0
    speed: float = 0.12
    sense_range: float = 1.0
    catch_radius: float = 0.2
    power: float = 1.0

    def __post_init__(self):
        check_range("predator", "x", self.x)
        check_range("predator", "y", self.y)
        check_range("predator", "chase_radius", self.chase_radius, 0, 50)
        check_range("predator", "speed", self.speed, 0, 5)
        check_range("predator", "sense_range", self.sense_range, 0, 50, lo_open=True)
        check_range("predator", "catch_radius", self.catch_radius, 0, 5)
        check_range("predator", "power", self.power, 0, lo_open=True)


@dataclass(frozen=True)
class SensorConfig:
    """The sensor layer: thresholds and optional corruption (sim-to-real robustness).

    Attributes:
        light_threshold: a light/heat/food/predator side's bit is on when its reading
            (power * cos(angle to the face normal) / distance^2) exceeds this. It acts as the
            half-plane dead band: 0.01 makes the band 1 cm wide at 1 m.
        occlusion: walls and obstacles block light, heat, food and predator (``mj_ray``).
        us_range: ultrasonic range (m): no echo reads as this value.
        us_threshold: an ultrasonic bit is on when the side's nearest echo is closer (m).
        ir_range: infrared range (m).
        ir_threshold: an infrared bit is on when the side's reading is closer (m).
        touch_threshold: a touch bit is on when the face's contact force exceeds this (N).
        distance_levels: two-lights task: the 6 distance thresholds (m) of the thermometer
            distance code (bit k on when the light is farther than level k).
        noise_std: relative Gaussian noise on every raw reading (reading * (1 + std * n)).
        flip_prob: probability that each bit of each message is flipped.
        latency: messages reach the controller this many cycles late.
    """

    light_threshold: float = 0.01
    occlusion: bool = False
    us_range: float = 3.0
    us_threshold: float = 0.5
    ir_range: float = 0.3
    ir_threshold: float = 0.25
    touch_threshold: float = 0.01
    distance_levels: tuple[float, float, float, float, float, float] = (
        0.3,
        0.6,
        0.9,
        1.2,
        1.8,
        2.4,
    )
    noise_std: float = 0.0
    flip_prob: float = 0.0
    latency: int = 0

    def __post_init__(self):
        check_range("sensors", "light_threshold", self.light_threshold, 0, lo_open=True)
        check_range("sensors", "us_range", self.us_range, 0, 50, lo_open=True)
        check_range("sensors", "us_threshold", self.us_threshold, 0, self.us_range)
        check_range("sensors", "ir_range", self.ir_range, 0, 5, lo_open=True)
        check_range("sensors", "ir_threshold", self.ir_threshold, 0, self.ir_range)
        check_range("sensors", "touch_threshold", self.touch_threshold, 0)
        levels = tuple(self.distance_levels)
        if len(levels) != 6 or any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
            raise ConfigError(
                "sensors.distance_levels takes 6 increasing distances in metres, "
                f"got {self.distance_levels!r}"
            )
        for v in levels:
            check_range("sensors", "distance_levels", v, 0, lo_open=True)
        check_range("sensors", "noise_std", self.noise_std, 0, 10)
        check_range("sensors", "flip_prob", self.flip_prob, 0, 1)
        check_range("sensors", "latency", self.latency, 0, 1000, whole="cycles")


@dataclass(frozen=True)
class WorldConfig:
    """Everything that defines a simulated world. Sub-configs are addressed by dotted keys.

    Two lights (``light`` and ``light_b``, different colours) make a two-lights world: their
    messages are then named ``light_a``/``light_b`` (4-bit direction) and
    ``light_a_dist``/``light_b_dist`` (6-bit distance code).
    """

    sim: SimConfig = field(default_factory=SimConfig)
    robot: BodyConfig = field(default_factory=BodyConfig)
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    light: LightConfig = field(default_factory=LightConfig)
    light_b: LightConfig = field(
        default_factory=lambda: LightConfig(
            enabled=False, colour="blue", path="rectangle", radius=0.8, speed=0.07, phase=180.0
        )
    )
    heat: HeatConfig = field(default_factory=HeatConfig)
    food: FoodConfig = field(default_factory=FoodConfig)
    predator: PredatorConfig = field(default_factory=PredatorConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)

    def __post_init__(self):
        lim = self.arena.half_size - 0.1
        if abs(self.robot.x) > lim or abs(self.robot.y) > lim:
            raise ConfigError(
                f"robot.x and robot.y must lie inside the arena (|value| <= {lim:.2f} m)"
            )
        if self.light_b.enabled and self.light_b.colour == self.light.colour:
            raise ConfigError("light.colour and light_b.colour must differ in a two-lights world")


def _light_circle() -> WorldConfig:
    return WorldConfig()


def _light_fast() -> WorldConfig:
    # 1.5x the robot's speed (docs/architecture.md, "Worlds").
    return WorldConfig(light=LightConfig(speed=0.3))


def _light_random() -> WorldConfig:
    return WorldConfig(light=LightConfig(path="random", x=1.2, y=0.0, turn_std=20.0))


def _light_rectangle() -> WorldConfig:
    return WorldConfig(light=LightConfig(switch_to="rectangle", switch_cycle=1000))


def _heat_light() -> WorldConfig:
    # The hot object sits on the light's circular path (paper Fig. 14).
    return WorldConfig(heat=HeatConfig(enabled=True, x=0.0, y=1.2))


def _two_lights() -> WorldConfig:
    return WorldConfig(
        light=LightConfig(colour="red"),
        light_b=LightConfig(
            enabled=True,
            colour="blue",
            path="rectangle",
            radius=0.8,
            speed=0.07,
            phase=180.0,
            clockwise=True,
        ),
    )


def _three() -> WorldConfig:
    return WorldConfig(
        robot=BodyConfig(model="rob2"),
        food=FoodConfig(enabled=True),
        predator=PredatorConfig(enabled=True),
    )


#: Named worlds (the worlds the presets use). ``robot.make(name)`` builds one.
WORLDS: dict[str, Callable[[], WorldConfig]] = {
    "light-circle": _light_circle,
    "light-fast": _light_fast,
    "light-random": _light_random,
    "light-rectangle": _light_rectangle,
    "heat-light": _heat_light,
    "two-lights": _two_lights,
    "three": _three,
}


def world_config(name: str) -> WorldConfig:
    """The :class:`WorldConfig` of a named world; raises ``ValueError`` for an unknown name."""
    try:
        return WORLDS[name]()
    except KeyError:
        raise ConfigError(f"unknown world {name!r}; known worlds: {', '.join(WORLDS)}") from None
