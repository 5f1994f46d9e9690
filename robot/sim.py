"""``SimRobot``: the robot and its world on MuJoCo.

One :meth:`SimRobot.step` is one control cycle: the motor layer sets the velocity targets,
the scenario moves the sources, the physics runs ``control_period / timestep`` substeps, and
the sensor layer reads the new state. During the substeps MuJoCo's sensors are disabled
(``mjDSBL_SENSOR``); one ``mj_forward`` with sensors on at the end of the cycle computes the
rangefinders and touch sensors at the final state, which is all the sensor layer reads.

Two bodies (``robot.body``):

- ``holonomic`` (the paper's): two velocity-servoed slide joints; the motor layer sets the
  (vx, vy) velocity target of the commanded direction once a cycle.
- ``diff``: a differential-drive chassis on a free joint with two driven wheels. The motor
  layer (:meth:`SimRobot._drive`, every ``motors.control_steps`` physics steps) turns the
  absolute direction into wheel speeds: heading error ``e`` (wrapped to +-pi) gives a turn
  rate ``clip(heading_gain * e, +-turn_rate)``; while ``|e| > turn_threshold`` the robot
  brakes (both wheels held) until it has nearly stopped, then turns in place, else it
  drives at ``speed * cos(e)`` while turning. "Stay" stops the wheels. The sensor layer
  then makes the paper's absolute N/E/S/W messages from the heading (``sensors.frame``).
  :attr:`SimRobot.turning` is the share of the last cycle the motor layer spent braking or
  turning in place (the task judges a cycle spent so for at least half by its command).

Actuator realism (``motors.time_constant``, ``motors.accel_limit``, wheel gain errors, all
off by default) shapes the velocity targets of either body inside the cycle; sensor delays
(``sensors.delay_steps``) make the sensor layer read the state of some physics steps ago.
"""

from __future__ import annotations

import math
import time
from collections import deque

import mujoco
import numpy as np

from contract import motor_vector
from robot.config import keys as config_keys
from robot.interface import Observation, RobotInterface
from robot.scenarios import LightMover, PredatorMover, random_place
from robot.sensors import (
    Corruptor,
    bits_above,
    bits_below,
    distance_code,
    distance_estimate,
    source_readings,
)
from robot.world import HEIGHT, build_world
from robot.worlds import WorldConfig, world_config


def _lookup(cfg, key: str):
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


def motor_velocity(motor: int, speed: float) -> tuple[float, float]:
    """The motor layer: a 4-bit message ``d d d m`` to the (vx, vy) velocity target."""
    ux, uy = motor_vector(motor)
    return ux * speed, uy * speed


_TWO_PI = 2.0 * math.pi
_QUARTER = 0.5 * math.pi


def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi)."""
    return (a + math.pi) % _TWO_PI - math.pi


def yaw_of(w: float, x: float, y: float, z: float) -> float:
    """Heading (rad, counter-clockwise from east) of a unit quaternion (w, x, y, z)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


#: The diff body brakes before it turns in place while it still moves faster than this
#: fraction of ``robot.speed`` (see :func:`diff_command`).
BRAKE_BELOW = 0.1


def diff_command(
    motor: int,
    heading: float,
    speed: float,
    gain: float,
    turn_rate: float,
    threshold: float,
    moving: float = 0.0,
) -> tuple[float, float]:
    """The diff body's heading controller: (forward speed m/s, turn rate rad/s).

    A move of direction ``d`` aims at the angle of ``contract.DIRECTION_VECTORS[d]``; the turn
    rate is ``clip(gain * error, +-turn_rate)``; within ``threshold`` (radians) of the aim the
    robot drives at ``speed * cos(error)``, beyond it it turns in place. Before turning in
    place it brakes (both wheels held, (0, 0)) while it still moves (``moving``, its speed
    over the floor, m/s) faster than :data:`BRAKE_BELOW` of ``speed``: wheels spinning
    against each other would not stop the robot, which would slide on the old way for most
    of a cycle. "Stay": (0, 0).
    """
    ux, uy = motor_vector(motor)
    if ux == 0.0 and uy == 0.0:
        return 0.0, 0.0
    return steer(math.atan2(uy, ux), heading, speed, gain, turn_rate, threshold, moving)


def steer(
    aim: float,
    heading: float,
    speed: float,
    gain: float,
    turn_rate: float,
    threshold: float,
    moving: float,
) -> tuple[float, float]:
    """:func:`diff_command` for a move whose direction's angle is ``aim`` (radians): the
    motor layer takes the aim once a cycle and steers toward it several times a cycle."""
    e = wrap_angle(aim - heading)
    if abs(e) > threshold and moving > BRAKE_BELOW * speed:
        return 0.0, 0.0
    w = gain * e
    if w > turn_rate:
        w = turn_rate
    elif w < -turn_rate:
        w = -turn_rate
    v = speed * math.cos(e) if abs(e) <= threshold else 0.0
    return v, w


#: Config keys :meth:`SimRobot.reconfigure` applies to a running robot (a section name
#: means every key of it).
LIVE_KEYS = (
    "robot.speed",
    "robot.respawn_every",
    "motors",
    "sensors",
    "light.power",
    "light_b.power",
    "heat.power",
    "food.power",
    "food.hunger_rate",
    "food.hunger_threshold",
    "food.eat_radius",
    "predator.power",
)


class SimRobot(RobotInterface):
    """A simulated Rob1/Rob2 in its world.

    Args:
        config: the world (see :mod:`robot.worlds`).
        seed: seeds every random choice of the world (random light walk, food respawn,
            predator wandering, sensor corruption).

    Attributes:
        turning: the share (0 to 1) of the last cycle's physics time that the diff body's
            motor layer spent braking or turning in place toward the commanded direction
            (its heading error above ``motors.turn_threshold``) rather than driving; 0 on
            the holonomic body, for a "stay" and before the first step.
    """

    def __init__(self, config: WorldConfig, seed: int = 0):
        if not isinstance(config, WorldConfig):
            raise TypeError(f"SimRobot needs a robot.WorldConfig, got {type(config).__name__}")
        self.config = config
        built = build_world(config)
        self.model_path = built.model_path
        self.xml = built.xml
        self.model = built.model
        self.data = mujoco.MjData(self.model)
        self.modalities = built.modalities
        self.sources = built.sources
        self.prefix = p = built.prefix
        self.control_period = config.sim.control_period
        self.timestep = config.sim.timestep
        self.substeps = config.sim.substeps
        m = self.model

        def sid(name: str) -> int:
            return int(m.sensor(p + name).adr[0])

        self._us_adr = [[sid(f"us_{s}_{k}") for k in range(3)] for s in "nesw"]
        self._ir_adr = [sid(f"ir_{s}") for s in "nesw"]
        self._touch_adr = [sid(f"touch_{s}") for s in "nesw"]
        self.body = config.robot.body
        self._diff = diff = self.body == "diff"
        if diff:
            # The free joint sits on the attachment frame (robot/world.py); its qpos is the
            # world position (x, y, z) and orientation quaternion (w, x, y, z).
            jnt = int(m.body_jntadr[m.body(p).id])
            self._qx = int(m.jnt_qposadr[jnt])
            self._qy = self._qx + 1
            self._dof = int(m.jnt_dofadr[jnt])
            self._wheel_dofs = [
                int(m.joint(p + w).dofadr[0]) for w in ("wheel_left", "wheel_right")
            ]
            self._ax = int(m.actuator(p + "wheel_left").id)
            self._ay = int(m.actuator(p + "wheel_right").id)
            self._wheel_geoms = [int(m.geom(p + w).id) for w in ("wheel_left", "wheel_right")]
            self._friction0 = m.geom_friction[self._wheel_geoms, 0].copy()
            self._compass_adr = sid("compass")
            self._origin = (0.0, 0.0)
        else:
            self._qx = int(m.joint(p + "slide_x").qposadr[0])
            self._qy = int(m.joint(p + "slide_y").qposadr[0])
            self._vx = int(m.joint(p + "slide_x").dofadr[0])
            self._vy = int(m.joint(p + "slide_y").dofadr[0])
            self._ax = int(m.actuator(p + "drive_x").id)
            self._ay = int(m.actuator(p + "drive_y").id)
            self._origin = (config.robot.x, config.robot.y)
        self._chassis = int(m.body(p + "chassis").id)
        self._mocap = {name: int(m.body(name).mocapid[0]) for name in self.sources}
        self._flags = int(m.opt.disableflags)
        self._flags_nosensor = self._flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

        limit = config.arena.half_size - 0.15
        self._movers = {}
        if config.light.enabled:
            self._movers["light"] = LightMover(config.light, limit)
        if config.light_b.enabled:
            self._movers["light_b"] = LightMover(config.light_b, limit)
        # Heat and food do not move by themselves (food reappears when eaten).
        self._static = {}
        if config.heat.enabled:
            self._static["heat"] = (config.heat.x, config.heat.y)
        if config.food.enabled:
            self._static["food"] = (config.food.x, config.food.y)
        self._predator = PredatorMover(config.predator, limit) if config.predator.enabled else None
        self._limit = limit
        self._speed = self.default_speed = config.robot.speed
        #: Set True to accumulate the wall time of the physics in :attr:`physics_s`.
        self.profile = False
        #: Seconds spent in the physics (substeps and the sensors' ``mj_forward``) while
        #: :attr:`profile` was on.
        self.physics_s = 0.0
        self._pinned: set[str] = set()
        self._closed = False
        self._history: deque | None = None
        self._apply_live(config)
        self.reset(seed)

    def _apply_live(self, config: WorldConfig) -> None:
        """Cache the settings :meth:`reconfigure` may change on a running robot."""
        mc = config.motors
        self._tau = mc.time_constant
        self._accel = mc.accel_limit
        self._gains = (1.0 + mc.gain_left, 1.0 + mc.gain_right)
        self._control_steps = mc.control_steps
        self._ctrl_params = (
            mc.heading_gain,
            mc.turn_rate,
            math.radians(mc.turn_threshold),
            mc.wheel_radius,
            mc.track,
        )
        # The motor layer runs inside the cycle only when it has work to do; otherwise the
        # holonomic body keeps the one-shot velocity target of the paper's motor layer.
        self._delay = config.sensors.delay_steps
        self._chunked = self._diff or self._tau > 0 or self._accel > 0 or self._delay > 0
        self._body_frame = self._diff and config.sensors.frame == "body"
        if self._diff:
            f = self._friction0 if mc.friction <= 0 else np.full(2, mc.friction)
            self.model.geom_friction[self._wheel_geoms, 0] = f
        self.__dict__.pop("_light_like_cache", None)
        if self._delay > 0:
            old = self._history
            self._history = deque(old or (), maxlen=self._delay + 1)
        else:
            self._history = None

    def reconfigure(self, config: WorldConfig) -> None:
        """Apply a new :class:`WorldConfig` to this running robot without rebuilding it.

        Live keys (:data:`LIVE_KEYS`): ``robot.speed`` (also resets :meth:`set_speed`),
        ``robot.respawn_every``, every ``motors.*`` key (lag, acceleration limit, gain errors,
        wheel friction through ``model.geom_friction``, the diff controller), every
        ``sensors.*`` key (thresholds, noise, frame, delays: the corruptor is rebuilt on the
        same random generator and keeps the messages on their way), source powers and the
        food's hunger settings. The robot, the sources and the scenario carry on.

        Raises:
            TypeError: ``config`` is no WorldConfig.
            ValueError: a key that needs a new SimRobot changed (the message names the first:
                arena, model, body, sources enabled or moved, timing...).
        """
        if not isinstance(config, WorldConfig):
            raise TypeError(f"reconfigure needs a robot.WorldConfig, got {type(config).__name__}")
        if type(config) is not type(self.config):
            raise TypeError(
                f"reconfigure needs a {type(self.config).__name__}, the kind of config this "
                f"SimRobot was built from, got {type(config).__name__}"
            )
        old = self.config
        for key in config_keys(old):
            a, b = _lookup(old, key), _lookup(config, key)
            if a != b and not any(key == k or key.startswith(k + ".") for k in LIVE_KEYS):
                raise ValueError(
                    f"{key} cannot change on a running SimRobot ({a!r} -> {b!r}); "
                    "make a new SimRobot for it"
                )
        self.config = config
        if config.robot.speed != old.robot.speed:
            self._speed = self.default_speed = config.robot.speed
        if config.sensors != old.sensors:
            before = self._corrupt
            self._corrupt = Corruptor(config.sensors, before.rng)
            # the messages already on their way stay on their way (a shorter latency drops
            # the oldest)
            self._corrupt.buffer.extend(before.buffer)
        was_chunked = self._chunked
        self._apply_live(config)
        if self._chunked and not was_chunked:  # the drives' state starts from their targets
            d = self.data
            self._cmd = [float(d.ctrl[self._ax]), float(d.ctrl[self._ay])]

    # -- interface ---------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> Observation:
        """Back to the start; ``seed`` (default: the last one) reseeds every random choice."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
            self.seed = int(seed)
        ss = np.random.SeedSequence(self.seed)
        scen, food, pred, sens, respawn = (np.random.default_rng(s) for s in ss.spawn(5))
        self._rng_food = food
        self._rng_respawn = respawn
        mujoco.mj_resetData(self.model, self.data)
        self.cycle = 0
        self._pinned.clear()
        for name, mover in self._movers.items():
            self._put(name, *mover.reset(scen))
        for name, (x, y) in self._static.items():
            self._put(name, x, y)
        if self._predator is not None:
            self._put("predator", *self._predator.reset(pred))
        self.hunger = self.config.food.hunger_start
        self.meals = 0
        self._corrupt = Corruptor(self.config.sensors, sens)
        self._set_motor(0)
        self._cmd = [0.0, 0.0]
        self._target = (0.0, 0.0)
        self._turn_now = False
        self.turning = 0.0
        self._forward()
        self._restart_history()
        self._obs = self._sense()
        return self._obs

    def observe(self) -> Observation:
        return self._obs

    def step(self, motor: int) -> Observation:
        if self._closed:
            raise RuntimeError("this SimRobot is closed; make a new one")
        d = self.data
        vx, vy = motor_velocity(motor, self._speed)
        self._set_motor(motor)
        if self._chunked:
            self._target = (vx, vy)  # the motor layer runs inside the cycle (_drive)
        else:
            d.ctrl[self._ax] = vx
            d.ctrl[self._ay] = vy
        dt = self.control_period
        pinned = self._pinned
        mocap = d.mocap_pos
        for name, mover in self._movers.items():
            if name not in pinned:
                x, y = mover.step(dt)
                row = mocap[self._mocap[name]]
                row[0] = x
                row[1] = y
        if self._predator is not None and "predator" not in pinned:
            x, y = self._predator.step(dt, self.robot_position())
            self._put("predator", x, y)
        self._physics()
        self.cycle += 1
        if self.config.food.enabled:
            self._update_hunger()
        every = self.config.robot.respawn_every
        if every and self.cycle % every == 0:
            self._respawn()
        self._obs = self._sense()
        return self._obs

    def _set_motor(self, motor: int) -> None:
        """The motor message the motor layer drives this cycle (diff body: and its aim, the
        angle of its direction, or None for "stay")."""
        self._motor = int(motor)
        if self._diff:
            ux, uy = motor_vector(motor)
            self._aim = None if ux == 0.0 and uy == 0.0 else math.atan2(uy, ux)

    def _respawn(self) -> None:
        """Put the robot, at rest, at a uniformly random place 0.3 m or more from the walls."""
        lim = self.config.arena.half_size - 0.3
        x, y = (float(v) for v in self._rng_respawn.uniform(-lim, lim, size=2))
        self._place_robot(x, y)
        self._forward()
        self._restart_history()

    def _place_robot(self, x: float, y: float, heading: float | None = None) -> None:
        """Put the robot at rest at arena position ``(x, y)`` (call ``_forward`` after).

        The diff body keeps its heading (or takes ``heading``), level on the floor."""
        d = self.data
        d.qpos[self._qx] = x - self._origin[0]
        d.qpos[self._qy] = y - self._origin[1]
        if self._diff:
            th = self.heading() if heading is None else float(heading)
            q = self._qx
            d.qpos[q + 2] = 0.0
            d.qpos[q + 3 : q + 7] = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
            d.qvel[self._dof : self._dof + 6] = 0.0
            for dof in self._wheel_dofs:
                d.qvel[dof] = 0.0
            self._cmd = [0.0, 0.0]
            d.ctrl[self._ax] = d.ctrl[self._ay] = 0.0
        else:
            d.qvel[self._vx] = 0.0
            d.qvel[self._vy] = 0.0
            if self._chunked:
                self._cmd = [0.0, 0.0]
                d.ctrl[self._ax] = d.ctrl[self._ay] = 0.0

    def heading(self) -> float:
        """The chassis heading in radians, counter-clockwise from east, in [-pi, pi)
        (the holonomic body never turns: 0)."""
        if not self._diff:
            return 0.0
        q = self.data.qpos
        a = self._qx + 3
        return yaw_of(float(q[a]), float(q[a + 1]), float(q[a + 2]), float(q[a + 3]))

    def set_heading(self, heading: float) -> Observation:
        """Diff body: turn the robot, at rest where it is, to ``heading`` (radians, CCW
        from east); returns the new observation.

        Raises:
            ValueError: on the holonomic body, or for a non-finite heading.
        """
        if not self._diff:
            raise ValueError("set_heading needs robot.body=diff (the holonomic body never turns)")
        if (
            isinstance(heading, bool)
            or not isinstance(heading, (int, float))
            or not math.isfinite(heading)
        ):
            raise ValueError(f"heading is a finite angle in radians, got {heading!r}")
        self._place_robot(*self.robot_position(), heading=heading)
        self._forward()
        self._restart_history()
        self._corrupt.reset()
        self._obs = self._sense()
        return self._obs

    def _close(self) -> None:
        self.data = None  # type: ignore[assignment]

    @property
    def speed(self) -> float:
        """The speed (m/s) of the next moves."""
        return self._speed

    def set_speed(self, speed: float | None) -> None:
        """Move at ``speed`` m/s from the next step on (None: back to ``robot.speed``).

        Raises:
            ValueError: unless 0 < speed <= 1 m/s.
        """
        if speed is None:
            self._speed = self.default_speed
            return
        if isinstance(speed, bool) or not isinstance(speed, int | float) or not 0 < speed <= 1:
            raise ValueError(f"speed must lie in (0, 1] m/s, got {speed!r}")
        self._speed = float(speed)

    # -- positions ---------------------------------------------------------------------------

    def robot_position(self) -> tuple[float, float]:
        q = self.data.qpos
        return self._origin[0] + float(q[self._qx]), self._origin[1] + float(q[self._qy])

    def get_position(self, name: str) -> tuple[float, float]:
        """Position (x, y) of ``"robot"`` or of a source (``light``, ``heat``, ``food``...)."""
        if name == "robot":
            return self.robot_position()
        if name not in self._mocap:
            raise ValueError(self._unknown(name))
        pos = self.data.mocap_pos[self._mocap[name]]
        return float(pos[0]), float(pos[1])

    def set_position(self, name: str, x: float, y: float) -> Observation:
        """Place the robot (at rest) or a source; a placed source stays put until reset.

        Returns the observation of the new scene (the sensors are read again).
        """
        for v in (x, y):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"positions are finite numbers in metres, got {v!r}")
        h = self.config.arena.half_size
        if name == "robot":
            if abs(x) > h - 0.1 or abs(y) > h - 0.1:
                raise ValueError(
                    f"the robot must stay inside the arena walls: |x|, |y| <= {h - 0.1:.2f} m"
                )
            self._place_robot(x, y)
        else:
            if name not in self._mocap:
                raise ValueError(self._unknown(name))
            self._put(name, x, y)
            self._pinned.add(name)
        self._forward()
        self._restart_history()
        self._corrupt.reset()
        self._obs = self._sense()
        return self._obs

    def names(self) -> tuple[str, ...]:
        """Names accepted by :meth:`get_position` and :meth:`set_position`."""
        return ("robot", *self.sources)

    def _unknown(self, name: str) -> str:
        return f"no entity {name!r} in this world; known: {', '.join(self.names())}"

    def _put(self, name: str, x: float, y: float) -> None:
        self.data.mocap_pos[self._mocap[name]] = (x, y, HEIGHT)

    # -- physics and sensing -----------------------------------------------------------------

    def _physics(self) -> None:
        m, d = self.model, self.data
        t0 = time.perf_counter() if self.profile else 0.0
        m.opt.disableflags = self._flags_nosensor
        if self._chunked:
            n, k, ts = self.substeps, self._control_steps, self.timestep
            history = self._history
            if history is not None:
                mocap = d.mocap_pos.copy()  # sources move once a cycle, before the physics
            done = turned = 0
            while done < n:
                c = min(k, n - done)
                self._drive(c * ts)
                if self._turn_now:  # physics steps counted whole: no rounding at a half
                    turned += c
                if history is None:
                    mujoco.mj_step(m, d, c)
                else:
                    for _ in range(c):
                        mujoco.mj_step(m, d)
                        history.append((d.qpos.copy(), d.qvel.copy(), mocap))
                done += c
            self.turning = turned / n
        else:
            mujoco.mj_step(m, d, self.substeps)
            self.turning = 0.0
        m.opt.disableflags = self._flags
        mujoco.mj_forward(m, d)
        if self.profile:
            self.physics_s += time.perf_counter() - t0

    def _drive(self, dt: float) -> None:
        """The motor layer inside the cycle, for the next ``dt`` seconds: the drives'
        targets (diff body: the heading controller's wheel speeds), through the gain errors,
        the first-order lag and the acceleration limit, into the actuators' controls."""
        d = self.data
        if self._diff:
            gain, rate, thr, radius, track = self._ctrl_params
            aim = self._aim  # taken once a cycle (step); None: stay
            if aim is None:
                v = w = 0.0
            else:
                dof, a = self._dof, self._qx + 3
                vx, vy = d.qvel[dof : dof + 2].tolist()
                heading = yaw_of(*d.qpos[a : a + 4].tolist())
                v, w = steer(aim, heading, self._speed, gain, rate, thr, math.hypot(vx, vy))
            self._turn_now = aim is not None and v == 0.0  # braking or turning in place
            half = 0.5 * track * w
            gl, gr = self._gains
            targets = ((v - half) * gl, (v + half) * gr)
        else:
            targets = self._target
            radius = 1.0
        cmd = self._cmd
        tau, accel = self._tau, self._accel
        if tau <= 0 and accel <= 0:  # no lag, no limit: the targets as they are
            cmd[0], cmd[1] = targets
            d.ctrl[self._ax] = targets[0] / radius
            d.ctrl[self._ay] = targets[1] / radius
            return
        out = []
        for i in (0, 1):
            t, c = targets[i], cmd[i]
            if tau > 0:
                # Exact first-order lag over the chunk: the control is the value at its
                # midpoint, the state its end value.
                mid = t + (c - t) * math.exp(-0.5 * dt / tau)
                end = t + (c - t) * math.exp(-dt / tau)
            else:
                mid = end = t
            if accel > 0:
                lim = accel * dt
                end = min(max(end, c - lim), c + lim)
                lo, hi = c - 0.5 * lim, c + 0.5 * lim
                mid = min(max(mid, lo), hi) if tau > 0 else end
            cmd[i] = end
            out.append(mid)
        d.ctrl[self._ax] = out[0] / radius
        d.ctrl[self._ay] = out[1] / radius

    def _restart_history(self) -> None:
        """Sensor delays: forget the past (a reset or a placement is seen at once)."""
        if self._history is not None:
            d = self.data
            self._history.clear()
            self._history.append((d.qpos.copy(), d.qvel.copy(), d.mocap_pos.copy()))

    def _forward(self) -> None:
        m = self.model
        m.opt.disableflags = self._flags
        mujoco.mj_forward(m, self.data)

    def _update_hunger(self) -> None:
        cfg = self.config.food
        self.hunger = min(1.0, self.hunger + cfg.hunger_rate)
        if self.hunger >= cfg.hunger_threshold:
            rx, ry = self.robot_position()
            fx, fy = self.get_position("food")
            if math.hypot(fx - rx, fy - ry) < cfg.eat_radius:
                self.hunger = 0.0
                self.meals += 1
                if "food" not in self._pinned:
                    self._put("food", *random_place(self._rng_food, self._limit, (rx, ry), 1.0))

    @property
    def hungry(self) -> bool:
        return self.config.food.enabled and self.hunger >= self.config.food.hunger_threshold

    def _occluded(self, rx: float, ry: float, sx: float, sy: float) -> bool:
        vec = np.array([sx - rx, sy - ry, 0.0])
        dist = float(np.linalg.norm(vec))
        if dist < 1e-9:
            return False
        geomid = np.array([-1], dtype=np.int32)
        hit = mujoco.mj_ray(
            self.model,
            self.data,
            np.array([rx, ry, HEIGHT]),
            vec / dist,
            None,
            1,
            self._chassis,
            geomid,
        )
        return 0 <= hit < dist

    def _sense(self) -> Observation:
        if self._history is None or len(self._history) < 2:
            return self._sense_now()
        # Sensor delay: read the state of delay_steps physics steps ago, then restore.
        m, d = self.model, self.data
        now = (d.qpos.copy(), d.qvel.copy(), d.mocap_pos.copy())
        qpos, qvel, mocap = self._history[0]
        d.qpos[:], d.qvel[:], d.mocap_pos[:] = qpos, qvel, mocap
        m.opt.disableflags = self._flags
        mujoco.mj_forward(m, d)
        try:
            return self._sense_now()
        finally:
            d.qpos[:], d.qvel[:], d.mocap_pos[:] = now
            mujoco.mj_forward(m, d)

    def _sense_now(self) -> Observation:
        cfg = self.config.sensors
        sd = self.data.sensordata.tolist()
        noisy = self._corrupt.noisy
        raw: dict[str, tuple[float, ...]] = {}
        msgs: dict[str, int] = {}
        widths: dict[str, int] = {}
        # Obstacle modalities: rangefinders report -1 for no hit.
        us_r, ir_r = cfg.us_range, cfg.ir_range
        us = []
        for side in self._us_adr:
            best = us_r
            for a in side:
                v = sd[a]
                if 0.0 <= v < best:
                    best = v
            us.append(best)
        ir = []
        for a in self._ir_adr:
            v = sd[a]
            ir.append(v if 0.0 <= v < ir_r else ir_r)
        touch = tuple(sd[a] for a in self._touch_adr)
        if self._diff:
            a = self._compass_adr
            heading = yaw_of(sd[a], sd[a + 1], sd[a + 2], sd[a + 3])
            if not self._body_frame:
                # Each face reports on the absolute side it points to most: after q quarter
                # turns counter-clockwise, absolute side j (N E S W) is face (j + q) % 4.
                q = int(round(heading / _QUARTER)) % 4
                if q:
                    us = us[q:] + us[:q]
                    ir = ir[q:] + ir[:q]
                    touch = touch[q:] + touch[:q]
        else:
            heading = 0.0
        raw["us"] = us = noisy(tuple(us), "us")
        raw["ir"] = ir = noisy(tuple(ir), "ir")
        raw["touch"] = touch = noisy(touch, "touch")
        msgs["us"] = bits_below(us, cfg.us_threshold)
        msgs["ir"] = bits_below(ir, cfg.ir_threshold)
        msgs["touch"] = bits_above(touch, cfg.touch_threshold)
        widths["us"] = widths["ir"] = widths["touch"] = 4
        # Light-like modalities, computed from geometry.
        rx, ry = self.robot_position()
        if self._body_frame:
            ch, sh = math.cos(heading), math.sin(heading)
        mocap = self.data.mocap_pos
        thr = cfg.light_threshold
        wc = self.config
        for name, power, rng in self._light_like():
            pos = mocap[self._mocap[name]]
            sx, sy = float(pos[0]), float(pos[1])
            if name == "food" and not self.hungry:
                r = (0.0, 0.0, 0.0, 0.0)
            elif cfg.occlusion and self._occluded(rx, ry, sx, sy):
                r = (0.0, 0.0, 0.0, 0.0)
            else:
                dx, dy = sx - rx, sy - ry
                if self._body_frame:  # the offset in the body frame: rotate back by the heading
                    dx, dy = ch * dx + sh * dy, ch * dy - sh * dx
                r = noisy(source_readings(dx, dy, power, rng), "light")
            raw[name] = r
            msgs[name] = bits_above(r, thr)
            widths[name] = 4
            if name.startswith("light") and wc.light_b.enabled:
                dname = name + "_dist"
                msgs[dname] = distance_code(distance_estimate(r, power), cfg.distance_levels)
                widths[dname] = 6
        internal = {}
        if wc.food.enabled:
            internal = {"hunger": self.hunger, "hungry": 1.0 if self.hungry else 0.0}
            if cfg.hunger_bits:  # the hunger level as a message (a motivation)
                top = (1 << cfg.hunger_bits) - 1
                msgs["hunger"] = min(top, int(self.hunger * (1 << cfg.hunger_bits)))
                widths["hunger"] = cfg.hunger_bits
        raw["compass"] = (heading,)
        msgs = self._corrupt.messages(msgs, widths)
        return Observation(self.cycle, msgs, widths, raw, internal)

    def _light_like(self):
        try:
            return self._light_like_cache
        except AttributeError:
            pass
        wc = self.config
        out = []
        if wc.light.enabled and "light" in self.modalities:
            out.append(("light", wc.light.power, math.inf))
        if wc.light_b.enabled and "light" in self.modalities:
            out.append(("light_b", wc.light_b.power, math.inf))
        if wc.heat.enabled:
            out.append(("heat", wc.heat.power, wc.heat.threshold))
        if wc.food.enabled:
            out.append(("food", wc.food.power, wc.food.sense_range))
        if wc.predator.enabled:
            out.append(("predator", wc.predator.power, wc.predator.sense_range))
        self._light_like_cache = tuple(out)
        return self._light_like_cache


def make(name: str, seed: int = 0, config: WorldConfig | None = None) -> SimRobot:
    """A ready :class:`SimRobot` for a named world (``"light-circle"``, ``"heat-light"``...).

    Args:
        name: a world of :data:`robot.worlds.WORLDS`.
        seed: the world's seed.
        config: optional full config to use instead of the named world's defaults.
    """
    return SimRobot(config if config is not None else world_config(name), seed=seed)
