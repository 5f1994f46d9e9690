"""``SimRobot``: the robot and its world on MuJoCo.

One :meth:`SimRobot.step` is one control cycle: the motor layer sets the velocity targets,
the scenario moves the sources, the physics runs ``control_period / timestep`` substeps, and
the sensor layer reads the new state. During the substeps MuJoCo's sensors are disabled
(``mjDSBL_SENSOR``); one ``mj_forward`` with sensors on at the end of the cycle computes the
rangefinders and touch sensors at the final state, which is all the sensor layer reads.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from contract import motor_vector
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


def motor_velocity(motor: int, speed: float) -> tuple[float, float]:
    """The motor layer: a 4-bit message ``d d d m`` to the (vx, vy) velocity target."""
    ux, uy = motor_vector(motor)
    return ux * speed, uy * speed


class SimRobot(RobotInterface):
    """A simulated Rob1/Rob2 in its world.

    Args:
        config: the world (see :mod:`robot.worlds`).
        seed: seeds every random choice of the world (random light walk, food respawn,
            predator wandering, sensor corruption).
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
        self._qx = int(m.joint(p + "slide_x").qposadr[0])
        self._qy = int(m.joint(p + "slide_y").qposadr[0])
        self._vx = int(m.joint(p + "slide_x").dofadr[0])
        self._vy = int(m.joint(p + "slide_y").dofadr[0])
        self._ax = int(m.actuator(p + "drive_x").id)
        self._ay = int(m.actuator(p + "drive_y").id)
        self._chassis = int(m.body(p + "chassis").id)
        self._origin = (config.robot.x, config.robot.y)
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
        self.reset(seed)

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
        self._motor = 0
        self._forward()
        self._obs = self._sense()
        return self._obs

    def observe(self) -> Observation:
        return self._obs

    def step(self, motor: int) -> Observation:
        if self._closed:
            raise RuntimeError("this SimRobot is closed; make a new one")
        d = self.data
        vx, vy = motor_velocity(motor, self._speed)
        self._motor = int(motor)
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

    def _respawn(self) -> None:
        """Put the robot, at rest, at a uniformly random place 0.3 m or more from the walls."""
        lim = self.config.arena.half_size - 0.3
        x, y = (float(v) for v in self._rng_respawn.uniform(-lim, lim, size=2))
        self._place_robot(x, y)
        self._forward()

    def _place_robot(self, x: float, y: float) -> None:
        """Put the robot at rest at arena position ``(x, y)`` (call ``_forward`` after)."""
        d = self.data
        d.qpos[self._qx] = x - self._origin[0]
        d.qpos[self._qy] = y - self._origin[1]
        d.qvel[self._vx] = 0.0
        d.qvel[self._vy] = 0.0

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
        mujoco.mj_step(m, d, self.substeps)
        m.opt.disableflags = self._flags
        mujoco.mj_forward(m, d)
        if self.profile:
            self.physics_s += time.perf_counter() - t0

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
        raw["us"] = us = noisy(tuple(us))
        raw["ir"] = ir = noisy(tuple(ir))
        raw["touch"] = touch = noisy(touch)
        msgs["us"] = bits_below(us, cfg.us_threshold)
        msgs["ir"] = bits_below(ir, cfg.ir_threshold)
        msgs["touch"] = bits_above(touch, cfg.touch_threshold)
        widths["us"] = widths["ir"] = widths["touch"] = 4
        # Light-like modalities, computed from geometry.
        rx, ry = self.robot_position()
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
                r = noisy(source_readings(sx - rx, sy - ry, power, rng))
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
