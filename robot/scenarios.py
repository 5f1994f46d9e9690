"""Scenario scripts: how lights, heat, food and the predator move, one control cycle at a time.

Each mover has ``reset(rng)`` and ``step(cycle, dt) -> (x, y)``; positions are in metres in the
world frame. Randomness (random walk, food respawn, predator wandering) draws from the
``numpy.random.Generator`` given to ``reset``.
"""

from __future__ import annotations

import math

import numpy as np

from robot.worlds import LightConfig, PredatorConfig


class CirclePath:
    """Constant speed on a circle. ``phase`` is the start angle (deg, CCW from east)."""

    def __init__(self, cx: float, cy: float, radius: float, speed: float, phase: float, cw: bool):
        self.cx, self.cy, self.r = cx, cy, radius
        self.omega = (-1.0 if cw else 1.0) * speed / radius
        self.theta0 = math.radians(phase)
        self.theta = self.theta0

    def reset(self, rng: np.random.Generator) -> tuple[float, float]:
        self.theta = self.theta0
        return self.position()

    def position(self) -> tuple[float, float]:
        return self.cx + self.r * math.cos(self.theta), self.cy + self.r * math.sin(self.theta)

    def step(self, dt: float) -> tuple[float, float]:
        self.theta += self.omega * dt
        return self.position()


class RectanglePath:
    """Constant speed around an axis-aligned rectangle, counter-clockwise unless ``cw``."""

    def __init__(
        self, cx: float, cy: float, hw: float, hh: float, speed: float, phase: float, cw: bool
    ):
        self.cx, self.cy, self.hw, self.hh = cx, cy, hw, hh
        self.speed = speed
        self.cw = cw
        self.perimeter = 4 * (hw + hh)
        self.s0 = self.arc_of_angle(math.radians(phase))
        self.s = self.s0

    def arc_of_angle(self, theta: float) -> float:
        """Arc length (from the east edge's midpoint, CCW) of the rectangle point at ``theta``."""
        c, s = math.cos(theta), math.sin(theta)
        scale = min(
            self.hw / abs(c) if abs(c) > 1e-12 else math.inf,
            self.hh / abs(s) if abs(s) > 1e-12 else math.inf,
        )
        return self.arc_of_point(self.cx + c * scale, self.cy + s * scale)

    def arc_of_point(self, x: float, y: float) -> float:
        """Arc length of the rectangle point nearest to the ray from the centre through (x, y)."""
        hw, hh = self.hw, self.hh
        dx, dy = x - self.cx, y - self.cy
        if abs(dx) < 1e-12 and abs(dy) < 1e-12:
            return 0.0
        scale = min(
            hw / abs(dx) if abs(dx) > 1e-12 else math.inf,
            hh / abs(dy) if abs(dy) > 1e-12 else math.inf,
        )
        px, py = dx * scale, dy * scale
        if abs(px - hw) < 1e-9:  # east edge, going north from the midpoint
            s = py if py >= 0 else 2 * (hw + hh) * 2 + py
        elif abs(py - hh) < 1e-9:  # north edge, going west
            s = hh + (hw - px)
        elif abs(px + hw) < 1e-9:  # west edge, going south
            s = hh + 2 * hw + (hh - py)
        else:  # south edge, going east
            s = 3 * hh + 2 * hw + (px + hw)
        return s % self.perimeter

    def reset(self, rng: np.random.Generator) -> tuple[float, float]:
        self.s = self.s0
        return self.position()

    def position(self) -> tuple[float, float]:
        hw, hh = self.hw, self.hh
        s = self.s % self.perimeter
        if s < hh:
            x, y = hw, s
        elif s < hh + 2 * hw:
            x, y = hw - (s - hh), hh
        elif s < 3 * hh + 2 * hw:
            x, y = -hw, hh - (s - hh - 2 * hw)
        elif s < 3 * hh + 4 * hw:
            x, y = -hw + (s - 3 * hh - 2 * hw), -hh
        else:
            x, y = hw, -hh + (s - 3 * hh - 4 * hw)
        return self.cx + x, self.cy + y

    def step(self, dt: float) -> tuple[float, float]:
        self.s += (-1.0 if self.cw else 1.0) * self.speed * dt
        return self.position()


class RandomWalkPath:
    """Constant speed with a randomly turning heading, reflected at the arena's walls."""

    def __init__(self, x: float, y: float, speed: float, turn_std_deg: float, limit: float):
        self.x0, self.y0 = x, y
        self.speed = speed
        self.turn_std = math.radians(turn_std_deg)
        self.limit = limit
        self.x, self.y, self.heading = x, y, 0.0
        self.rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator) -> tuple[float, float]:
        self.rng = rng
        self.x, self.y = self.x0, self.y0
        self.heading = float(rng.uniform(0, 2 * math.pi))
        return self.x, self.y

    def position(self) -> tuple[float, float]:
        return self.x, self.y

    def step(self, dt: float) -> tuple[float, float]:
        self.heading += float(self.rng.normal(0.0, self.turn_std))
        x = self.x + self.speed * dt * math.cos(self.heading)
        y = self.y + self.speed * dt * math.sin(self.heading)
        lim = self.limit
        if abs(x) > lim:
            x = math.copysign(2 * lim - abs(x), x)
            self.heading = math.pi - self.heading
        if abs(y) > lim:
            y = math.copysign(2 * lim - abs(y), y)
            self.heading = -self.heading
        self.x, self.y = x, y
        return x, y


class StaticPath:
    """A source that does not move."""

    def __init__(self, x: float, y: float):
        self.x, self.y = x, y

    def reset(self, rng: np.random.Generator) -> tuple[float, float]:
        return self.x, self.y

    def position(self) -> tuple[float, float]:
        return self.x, self.y

    def step(self, dt: float) -> tuple[float, float]:
        return self.x, self.y


def make_path(cfg: LightConfig, path: str, limit: float):
    """Build the mover of a light config for one of its paths (``cfg.path`` or ``switch_to``)."""
    hw = cfg.half_width or cfg.radius
    hh = cfg.half_height or cfg.radius
    if path == "circle":
        return CirclePath(
            cfg.center_x, cfg.center_y, cfg.radius, cfg.speed, cfg.phase, cfg.clockwise
        )
    if path == "rectangle":
        return RectanglePath(
            cfg.center_x, cfg.center_y, hw, hh, cfg.speed, cfg.phase, cfg.clockwise
        )
    if path == "random":
        return RandomWalkPath(cfg.x, cfg.y, cfg.speed, cfg.turn_std, limit)
    return StaticPath(cfg.x, cfg.y)


class LightMover:
    """A light on its path, switching to ``switch_to`` at ``switch_cycle`` if set.

    At the switch the new path starts at its point nearest (radially) to the light's
    position, so a circle of radius r switching to the rectangle of half size r jumps at most
    (sqrt(2) - 1) r and not at all on the axes.
    """

    def __init__(self, cfg: LightConfig, limit: float):
        self.cfg = cfg
        self.limit = limit
        self.first = make_path(cfg, cfg.path, limit)
        self.active = self.first
        self.cycle = 0

    def reset(self, rng: np.random.Generator) -> tuple[float, float]:
        self.rng = rng
        self.cycle = 0
        self.active = self.first
        return self.active.reset(rng)

    def position(self) -> tuple[float, float]:
        return self.active.position()

    def step(self, dt: float) -> tuple[float, float]:
        self.cycle += 1
        cfg = self.cfg
        if cfg.switch_to and cfg.switch_cycle and self.cycle == cfg.switch_cycle:
            x, y = self.active.position()
            nxt = make_path(cfg, cfg.switch_to, self.limit)
            nxt.reset(self.rng)
            if isinstance(nxt, RectanglePath):
                nxt.s = nxt.arc_of_point(x, y)
            elif isinstance(nxt, CirclePath):
                nxt.theta = math.atan2(y - nxt.cy, x - nxt.cx)
            elif isinstance(nxt, RandomWalkPath):
                nxt.x, nxt.y = x, y
            self.active = nxt
        return self.active.step(dt)


def random_place(
    rng: np.random.Generator, limit: float, away_from: tuple[float, float], min_dist: float
) -> tuple[float, float]:
    """A uniformly random point in the square ``[-limit, limit]^2`` at least ``min_dist``
    from ``away_from`` (the farthest of 32 draws if none is that far)."""
    best, best_d = (0.0, 0.0), -1.0
    for _ in range(32):
        x, y = (float(v) for v in rng.uniform(-limit, limit, size=2))
        d = math.hypot(x - away_from[0], y - away_from[1])
        if d >= min_dist:
            return x, y
        if d > best_d:
            best, best_d = (x, y), d
    return best


#: Where a predator that has not appeared yet waits (m, on both axes): far outside the arena.
AWAY = 100.0


class PredatorMover:
    """Chases the robot at ``speed`` when within ``chase_radius``, else wanders at half speed.

    When it reaches ``catch_radius`` it has caught the robot and retreats to a random place at
    least 1.5 m from it (the episode goes on; the escape task counts the catch as a failure
    of the moves that led to it).
    """

    def __init__(self, cfg: PredatorConfig, limit: float):
        self.cfg = cfg
        self.limit = limit
        self.x, self.y = cfg.x, cfg.y
        self.heading = 0.0
        self.catches = 0
        self.t = 0

    def reset(self, rng: np.random.Generator) -> tuple[float, float]:
        self.rng = rng
        self.x, self.y = self.cfg.x, self.cfg.y
        self.heading = float(rng.uniform(0, 2 * math.pi))
        self.catches = 0
        self.t = 0
        if self.cfg.appear_at:  # it waits outside the arena until its cycle comes
            return AWAY, AWAY
        return self.x, self.y

    def position(self) -> tuple[float, float]:
        if self.t < self.cfg.appear_at:
            return AWAY, AWAY
        return self.x, self.y

    def step(self, dt: float, robot: tuple[float, float]) -> tuple[float, float]:
        cfg = self.cfg
        self.t += 1
        if self.t < cfg.appear_at:
            return AWAY, AWAY
        if self.t == cfg.appear_at:  # it enters the arena at its start position
            return self.x, self.y
        dx, dy = robot[0] - self.x, robot[1] - self.y
        d = math.hypot(dx, dy)
        if d < cfg.catch_radius:
            self.catches += 1
            self.x, self.y = random_place(self.rng, self.limit, robot, 1.5)
            return self.x, self.y
        if d < cfg.chase_radius and d > 1e-9:
            step = min(cfg.speed * dt, d)
            self.x += step * dx / d
            self.y += step * dy / d
        else:
            self.heading += float(self.rng.normal(0.0, 0.3))
            self.x += 0.5 * cfg.speed * dt * math.cos(self.heading)
            self.y += 0.5 * cfg.speed * dt * math.sin(self.heading)
        lim = self.limit
        if abs(self.x) > lim:
            self.x = math.copysign(lim, self.x)
            self.heading = math.pi - self.heading
        if abs(self.y) > lim:
            self.y = math.copysign(lim, self.y)
            self.heading = -self.heading
        return self.x, self.y
