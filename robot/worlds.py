"""World configuration: the arena, the robot, every source and the sensor layer's settings.

A world is a :class:`WorldConfig` tree of validated dataclasses; the named worlds the
presets use are registered in :data:`WORLDS`. Every field can be overridden with a dotted
key (``light.radius=0.8``, see :func:`robot.config.override`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from robot.config import ConfigError, check_choice, check_range

PATHS = ("circle", "rectangle", "random", "static")
#: Robot bodies: ``holonomic`` (the paper's: slides in 8 absolute directions, never turns) or
#: ``diff`` (differential drive: two driven wheels and two casters, turns to move).
BODIES = ("holonomic", "diff")
#: Frames of the sensor messages on a turning body (see :class:`SensorConfig`).
FRAMES = ("absolute", "body")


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
        model: ``rob1``, ``rob2``, ``rob2h`` (Rob2 with Rob1's heat sensors, for the
            ``four`` world) or a path to an MJCF file defining the same named sites,
            joints, actuators and sensors (see models/common/chassis.xml).
        speed: robot speed in m/s along any of the 8 directions (0.2 m/s = 0.02 m a cycle).
        x, y: start position in metres.
        respawn_every: every this many cycles the robot is put, at rest, at a uniformly
            random place at least 0.3 m from the walls (0: never; a training world's
            episodes: two-phase training's predator world uses it).
        body: ``holonomic`` (default: the paper's body, two velocity-servoed slide joints,
            it never turns) or ``diff`` (differential drive: the same chassis and sensors on
            a free joint, two driven wheels and two frictionless casters; the motor layer
            turns it toward the commanded direction, then drives; see :class:`MotorConfig`).
            ``rob1``, ``rob2`` and ``rob2h`` have both bodies (models/rob1_diff.xml, ...).
    """

    model: str = "rob1"
    speed: float = 0.2
    x: float = 0.0
    y: float = 0.0
    respawn_every: int = 0
    body: str = "holonomic"

    def __post_init__(self):
        if not isinstance(self.model, str) or not self.model:
            raise ConfigError("robot.model must be rob1, rob2 or a path to an MJCF file")
        check_range("robot", "speed", self.speed, 0, 1.0, lo_open=True)
        check_range("robot", "x", self.x)
        check_range("robot", "y", self.y)
        check_range("robot", "respawn_every", self.respawn_every, 0, whole="cycles")
        check_choice("robot", "body", self.body, BODIES)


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
        appear_at: the predator enters the arena (at ``x``, ``y``) only after this many
            cycles; until then it waits far outside it (at ``AWAY`` = 100 m, where nothing
            senses it and no task judges it). 0: there from the start.
    """

    enabled: bool = False
    x: float = 1.5
    y: float = 1.5
    chase_radius: float = 1.0
    speed: float = 0.12
    sense_range: float = 1.0
    catch_radius: float = 0.2
    power: float = 1.0
    appear_at: int = 0

    def __post_init__(self):
        check_range("predator", "x", self.x)
        check_range("predator", "y", self.y)
        check_range("predator", "chase_radius", self.chase_radius, 0, 50)
        check_range("predator", "speed", self.speed, 0, 5)
        check_range("predator", "sense_range", self.sense_range, 0, 50, lo_open=True)
        check_range("predator", "catch_radius", self.catch_radius, 0, 5)
        check_range("predator", "power", self.power, 0, lo_open=True)
        check_range("predator", "appear_at", self.appear_at, 0, whole="cycles")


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
        frame: on a turning body (``robot.body=diff``), ``absolute`` (default): the messages
            keep the paper's world-frame N/E/S/W (light-like readings are computed in the
            world frame; each face's rangefinders and touch report on the absolute side the
            face points to most); ``body``: the faces as they are (N = the body's left when
            heading east). No effect on the holonomic body, whose faces never turn.
        delay_steps: the sensor layer reads the world as it was this many physics steps
            before the end of the cycle (robot pose; sources as they were then); 0: now.
        hunger_bits: Rob2 (a world with food): publish the robot's hunger as the message
            ``hunger`` of this many bits, the level ``min(2**bits - 1, floor(hunger *
            2**bits))`` (a motivation for the ``tinbergen`` architecture); 0 (default): not
            published. It goes through the sensor corruption (``flip_prob``) like the other
            messages.

    Sensor realism (:class:`robot.sensors.Corruptor`; every key 0 = off, the default, and
    an off feature draws no random number). The suggested values are a datasheet's figure
    or derived from one (the sources are in :mod:`robot.sensors`):

        us_noise_abs: ultrasonic range noise, constant part of its standard deviation (m):
            ``std = us_noise_abs + us_noise_rel * range``. Realistic: 0.003 (HC-SR04,
            "ranging accuracy can reach 3 mm"; MaxBotix HR: "typically less than 5 mm").
        us_noise_rel: ultrasonic range noise, the part proportional to the range (a
            fraction). Realistic: 0.005 (0.5 % of range: echo-timing jitter and the speed
            of sound's 0.17 %/K dependence on the air's temperature).
        ir_noise_quad: infrared range noise (1/m): ``std = ir_noise_quad * d**2`` (a
            Sharp GP2Y0A-class sensor's output voltage is inversely proportional to the
            distance, so a constant voltage noise is a distance noise growing as d^2).
            Realistic: 0.1 (about 10 mV of output noise on a GP2Y0A41SK0F: 9 mm at 0.3 m,
            1 mm at 0.1 m).
        light_noise_shot: light-like readings (light, heat, food, predator), shot-noise
            coefficient (reading units): ``std = sqrt(light_noise_shot * r +
            light_noise_floor**2)``. Realistic: 1e-4 (1 % at a light 1 m away on axis).
        light_noise_floor: light-like readings, the noise of a dark sensor (dark current,
            amplifier and ADC; reading units). Realistic: 0.002 (a fifth of the default
            ``light_threshold``).
        us_resolution: ultrasonic readings are rounded to this step (m). Realistic: 0.003
            (HC-SR04), 0.0254 (MaxBotix LV-MaxSonar-EZ, 1 inch), 0.001 (MaxBotix HR).
        ir_resolution: infrared readings are rounded to this step (m). Realistic: 0.005
            (one step of a 10-bit ADC on a GP2Y0A41SK0F at 0.3 m).
        light_bits: light-like readings go through an ADC of this many bits over
            ``light_full_scale`` (readings above it saturate; 0: no ADC). Realistic: 10
            (ATmega328), 12 (STM32, ESP32).
        light_full_scale: the reading at the ADC's top code (reading units; only used when
            ``light_bits`` > 0). Realistic: 4.0 (a unit-power light 0.5 m away on axis).
        dropout_prob: each side's reading of each modality is lost with this probability:
            a lost ultrasonic or infrared reading reads its range (no echo), a lost light-like
            or touch reading reads 0. Realistic: 0.01 to 0.05 (missed echoes off soft or
            slanted surfaces).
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
    us_noise_abs: float = 0.0
    us_noise_rel: float = 0.0
    ir_noise_quad: float = 0.0
    light_noise_shot: float = 0.0
    light_noise_floor: float = 0.0
    us_resolution: float = 0.0
    ir_resolution: float = 0.0
    light_bits: int = 0
    light_full_scale: float = 4.0
    dropout_prob: float = 0.0
    frame: str = "absolute"
    delay_steps: int = 0
    hunger_bits: int = 0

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
        check_choice("sensors", "frame", self.frame, FRAMES)
        check_range("sensors", "delay_steps", self.delay_steps, 0, 5000, whole="physics steps")
        check_range("sensors", "us_noise_abs", self.us_noise_abs, 0, self.us_range)
        check_range("sensors", "us_noise_rel", self.us_noise_rel, 0, 1)
        check_range("sensors", "ir_noise_quad", self.ir_noise_quad, 0, 100)
        check_range("sensors", "light_noise_shot", self.light_noise_shot, 0, 100)
        check_range("sensors", "light_noise_floor", self.light_noise_floor, 0, 100)
        check_range("sensors", "us_resolution", self.us_resolution, 0, self.us_range)
        check_range("sensors", "ir_resolution", self.ir_resolution, 0, self.ir_range)
        check_range("sensors", "light_bits", self.light_bits, 0, 24, whole="bits")
        check_range("sensors", "light_full_scale", self.light_full_scale, 0, lo_open=True)
        check_range("sensors", "dropout_prob", self.dropout_prob, 0, 1)
        check_range("sensors", "hunger_bits", self.hunger_bits, 0, 8, whole="bits")


@dataclass(frozen=True)
class MotorConfig:
    """Actuator realism and the differential-drive controller (``--set motors.KEY=...``).

    Every realism key defaults to 0 (off), which keeps the ideal actuators: the holonomic
    body's velocity targets and the diff body's wheel targets are applied at once. Suggested
    realistic values (small hobby robot; see the README section "Differential drive and
    actuator realism"): ``time_constant`` 0.02-0.05 s (a Pololu micro metal gearmotor's
    mechanical time constant), ``accel_limit`` 1-3 m/s^2, ``gain_left``/``gain_right`` a few
    percent (+-0.02..0.05, motor-to-motor spread), ``friction`` 0.6-1.0 (rubber tyre on
    lino/wood).

    Attributes:
        time_constant: first-order lag (s) of each drive's velocity target toward the motor
            layer's command: the target follows ``1 - exp(-t / time_constant)`` (0: none).
            Holonomic body: the x/y velocity targets; diff body: each wheel's speed.
        accel_limit: the most a velocity target may change, in m/s per second (0: none).
        gain_left, gain_right: diff body: fractional gain error of each wheel (0.05 = the
            wheel turns 5 % faster than commanded); a mismatch makes the robot curve. Does
            not apply to the holonomic body.
        friction: diff body: wheel-floor sliding friction coefficient; 0 keeps the model's
            own (1.0). Lower values let the wheels slip. No effect on the holonomic body
            (its chassis does not touch the floor).
        control_steps: the motor layer (lag, acceleration limit, heading controller) runs
            every this many physics steps inside a cycle (only when it has work to do:
            the diff body, or lag / acceleration limit on the holonomic body).
        heading_gain: diff body: proportional heading control, turn rate (rad/s) per radian
            of heading error.
        turn_rate: diff body: the largest turn rate (rad/s).
        turn_threshold: diff body: heading error (degrees) above which the robot brakes
            (while it still moves) and turns in place; below it, it drives at
            ``robot.speed * cos(error)`` while it turns. 20 degrees: a 45-degree change of
            direction stops and turns (driving the arc instead makes the robot move for most
            of the cycle in neither the old direction nor the new one).
        wheel_radius, track: diff body: the wheel radius and the distance between the wheels
            (m) the controller assumes (the models' are 0.03 m and 0.16 m).
    """

    time_constant: float = 0.0
    accel_limit: float = 0.0
    gain_left: float = 0.0
    gain_right: float = 0.0
    friction: float = 0.0
    control_steps: int = 10
    heading_gain: float = 15.0
    turn_rate: float = 12.0
    turn_threshold: float = 20.0
    wheel_radius: float = 0.03
    track: float = 0.16

    def __post_init__(self):
        check_range("motors", "time_constant", self.time_constant, 0, 10)
        check_range("motors", "accel_limit", self.accel_limit, 0, 1000)
        check_range("motors", "gain_left", self.gain_left, -0.9, 1.0)
        check_range("motors", "gain_right", self.gain_right, -0.9, 1.0)
        check_range("motors", "friction", self.friction, 0, 10)
        check_range("motors", "control_steps", self.control_steps, 1, 1000, whole="physics steps")
        check_range("motors", "heading_gain", self.heading_gain, 0, 1000, lo_open=True)
        check_range("motors", "turn_rate", self.turn_rate, 0, 100, lo_open=True)
        check_range("motors", "turn_threshold", self.turn_threshold, 0, 180)
        check_range("motors", "wheel_radius", self.wheel_radius, 0, 1, lo_open=True)
        check_range("motors", "track", self.track, 0, 2, lo_open=True)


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
    motors: MotorConfig = field(default_factory=MotorConfig)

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


def _four() -> WorldConfig:
    # Rob2's three behaviours plus the heat of heat-light, on the light's circular path.
    return replace(_three(), robot=BodyConfig(model="rob2h"),
                   heat=HeatConfig(enabled=True, x=0.0, y=1.2))  # fmt: skip


#: Named worlds (the worlds the presets use). ``robot.make(name)`` builds one.
WORLDS: dict[str, Callable[[], WorldConfig]] = {
    "light-circle": _light_circle,
    "light-fast": _light_fast,
    "light-random": _light_random,
    "light-rectangle": _light_rectangle,
    "heat-light": _heat_light,
    "two-lights": _two_lights,
    "three": _three,
    "four": _four,
}


def world_config(name: str) -> WorldConfig:
    """The :class:`WorldConfig` of a named world; raises ``ValueError`` for an unknown name."""
    try:
        return WORLDS[name]()
    except KeyError:
        raise ConfigError(f"unknown world {name!r}; known worlds: {', '.join(WORLDS)}") from None
