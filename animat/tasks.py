"""Tasks: which behaviour is active, whether a move was correct, and the reward.

Performance is the paper's: the proportion of correct moves in a window. Each behaviour's
rule (ARCHITECTURE.md, "Correct moves and performance"):

- **approach** (light, food): outside the capture radius (centre to centre, at decision
  time) a move is correct when the robot moves (m = 1) in a direction within 45 degrees of
  the bearing to the target at decision time; inside it, correct when the robot ends the
  cycle still inside (staying counts).
- **escape** (predator): correct when the robot moves in a direction more than 90 degrees
  from the bearing to the predator at decision time (staying is wrong).
- **danger** (heat): inside the danger radius, correct when the commanded move does not
  bring the robot closer: it stays, or moves in a direction at least 90 degrees from the
  bearing to the heat source.

- **two lights** (``lights``): approach the midpoint between the two lights, the point
  that minimises the mean squared distance to both (our reading of the paper's "minimise
  the average distance to the two light sources"; the paper stresses that the robot needs
  each light's distance, which only a distance-weighted target requires). Under per-module
  rewards each light module is judged by the approach rule for its own light.

A task lists its behaviours in priority order. A behaviour is *active* when its stimulus
is present: light always (when the world has it); food when the robot is hungry; predator
when it is within the predator sensors' range; heat when the robot is inside the danger
radius. The *governing* behaviour of a cycle is the first active one; the cycle's
correctness and reward are its judgement, and a behaviour's performance counts the cycles
it governs (so a move that escapes the predator is not counted as a failure to follow the
light). Reward: ``+task.reward`` for a correct move, ``-task.punishment`` otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from controllers import DIRECTION_VECTORS, Controller, decode_motor, nearest_direction
from robot.config import check_range

COS45 = math.cos(math.radians(45.0)) - 1e-9


@dataclass(frozen=True)
class TaskConfig:
    """Task parameters.

    Attributes:
        capture_radius: approach tasks: inside this distance (m) the target is caught.
        reward: payoff for a correct move.
        punishment: subtracted for a wrong move (the payoff is ``-punishment``).
        eval_fraction: the evaluation window is the last fraction of the cycles.
    """

    capture_radius: float = 0.1
    reward: float = 1.0
    punishment: float = 0.5
    eval_fraction: float = 0.2

    def __post_init__(self):
        check_range("task", "capture_radius", self.capture_radius, 0, 5, lo_open=True)
        check_range("task", "reward", self.reward, 0)
        check_range("task", "punishment", self.punishment, 0)
        check_range("task", "eval_fraction", self.eval_fraction, 0, 1, lo_open=True)


@dataclass(frozen=True)
class Scene:
    """Ground truth of one cycle: positions at decision time and after the move."""

    robot: tuple[float, float]
    robot_after: tuple[float, float]
    sources: Mapping[str, tuple[float, float]]
    sources_after: Mapping[str, tuple[float, float]]
    hungry: bool = False


def _bearing_cos(motor: int, frm: tuple[float, float], to: tuple[float, float]) -> float | None:
    """cos of the angle between the commanded direction and the bearing; None when staying."""
    direction, move = decode_motor(motor)
    if not move:
        return None
    dx, dy = to[0] - frm[0], to[1] - frm[1]
    d = math.hypot(dx, dy)
    if d < 1e-12:
        return 1.0
    ux, uy = DIRECTION_VECTORS[direction]
    return (ux * dx + uy * dy) / d


class Behaviour:
    """One behaviour's activity test and correct-move rule."""

    name = "behaviour"
    source = ""

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        raise NotImplementedError

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        raise NotImplementedError

    def distance(self, scene: Scene) -> float:
        sx, sy = scene.sources[self.source]
        return math.hypot(sx - scene.robot[0], sy - scene.robot[1])


class Approach(Behaviour):
    """Approach a target (light or food); see the module docstring for the rule."""

    def __init__(self, name: str, source: str, when_hungry: bool = False):
        self.name, self.source, self.when_hungry = name, source, when_hungry

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        return scene.hungry if self.when_hungry else True

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        target = scene.sources[self.source]
        rx, ry = scene.robot
        if math.hypot(target[0] - rx, target[1] - ry) < cfg.capture_radius:
            ax, ay = scene.robot_after
            tx, ty = scene.sources_after[self.source]
            return math.hypot(tx - ax, ty - ay) < cfg.capture_radius
        c = _bearing_cos(motor, scene.robot, target)
        return c is not None and c >= COS45


class Escape(Behaviour):
    """Escape the predator: move more than 90 degrees away from its bearing."""

    def __init__(self, name: str = "predator", source: str = "predator", sense_range: float = 1.0):
        self.name, self.source, self.range = name, source, sense_range

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        return self.distance(scene) < self.range

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        c = _bearing_cos(motor, scene.robot, scene.sources[self.source])
        return c is not None and c < -1e-9


class Danger(Behaviour):
    """Heat: inside the danger radius, do not move closer to the source."""

    def __init__(self, name: str = "heat", source: str = "heat", radius: float = 0.35):
        self.name, self.source, self.radius = name, source, radius

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        return self.distance(scene) < self.radius

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        c = _bearing_cos(motor, scene.robot, scene.sources[self.source])
        return c is None or c <= 1e-9


class Midpoint(Approach):
    """Two lights: approach the midpoint between them (the point that minimises the mean
    squared distance to both). The approach rule applies with the midpoint as the target,
    so the robot must weigh the farther light more: it needs the distance codes."""

    def __init__(self, name: str = "lights", a: str = "light", b: str = "light_b"):
        self.name, self.a, self.b, self.when_hungry = name, a, b, False
        self.source = "midpoint"

    @staticmethod
    def _mid(src, a, b):
        (ax, ay), (bx, by) = src[a], src[b]
        return (0.5 * (ax + bx), 0.5 * (ay + by))

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        mid = {"midpoint": self._mid(scene.sources, self.a, self.b)}
        mid_after = {"midpoint": self._mid(scene.sources_after, self.a, self.b)}
        return super().correct(
            motor, Scene(scene.robot, scene.robot_after, mid, mid_after, scene.hungry), cfg
        )

    def distance(self, scene: Scene) -> float:
        mx, my = self._mid(scene.sources, self.a, self.b)
        return math.hypot(mx - scene.robot[0], my - scene.robot[1])


class Task:
    """A prioritised list of behaviours that judges each cycle.

    Args:
        behaviours: the behaviours that can govern a cycle, highest priority first.
        cfg: the task's settings.
        judges: further behaviours by name that only judge modules' proposals (the two
            lights' own approach rules under per-module rewards).
    """

    def __init__(
        self,
        behaviours: list[Behaviour],
        cfg: TaskConfig,
        judges: Mapping[str, Behaviour] | None = None,
    ):
        if not behaviours:
            raise ValueError("a task needs at least one behaviour")
        self.behaviours = behaviours
        self.cfg = cfg
        self.names = tuple(b.name for b in behaviours)
        self.judges = {b.name: b for b in behaviours}
        self.judges.update(judges or {})

    def judge_proposal(self, behaviour: str, motor: int, scene: Scene, step: float) -> bool:
        """Whether a module's proposed move is correct by its own behaviour's rule.

        The module proposed because its stimulus is present, so the rule applies whatever
        the behaviour's activity test says (LCS-danger learns from the heat sensors' range
        on, not only inside the danger radius). The robot's position after the proposal is
        predicted as one step of ``step`` metres in the proposed direction (the proposal may
        not be the move performed).
        """
        b = self.judges[behaviour]
        ux, uy = DIRECTION_VECTORS[(motor >> 1) & 7] if motor & 1 else (0.0, 0.0)
        rx, ry = scene.robot
        predicted = Scene(
            scene.robot,
            (rx + step * ux, ry + step * uy),
            scene.sources,
            scene.sources_after,
            scene.hungry,
        )
        return b.correct(motor, predicted, self.cfg)

    def governing(self, scene: Scene) -> Behaviour | None:
        for b in self.behaviours:
            if b.active(scene, self.cfg):
                return b
        return None

    def judge(self, motor: int, scene: Scene) -> tuple[str, bool, float]:
        """(governing behaviour name or "", correct, reward) for one cycle."""
        b = self.governing(scene)
        if b is None:
            return "", True, 0.0
        ok = b.correct(motor, scene, self.cfg)
        return b.name, ok, (self.cfg.reward if ok else -self.cfg.punishment)

    def judge_all(self, motor: int, scene: Scene) -> dict[str, bool]:
        """Every active behaviour's own judgement of a move (for per-module rewards)."""
        return {
            b.name: b.correct(motor, scene, self.cfg)
            for b in self.behaviours
            if b.active(scene, self.cfg)
        }


def make_task(world, cfg: TaskConfig) -> Task:
    """The task of a world config, in priority order predator > heat > food > light(s)."""
    behaviours: list[Behaviour] = []
    if world.predator.enabled:
        behaviours.append(Escape("predator", "predator", world.predator.sense_range))
    if world.heat.enabled:
        behaviours.append(Danger("heat", "heat", world.heat.danger_radius))
    if world.food.enabled:
        behaviours.append(Approach("food", "food", when_hungry=True))
    if world.light.enabled and world.light_b.enabled:
        behaviours.append(Midpoint("lights", "light", "light_b"))
        judges = {"light": Approach("light", "light"), "light_b": Approach("light_b", "light_b")}
        return Task(behaviours, cfg, judges)
    if world.light.enabled:
        behaviours.append(Approach("light", "light"))
    return Task(behaviours, cfg)


def _vector(message: int) -> tuple[float, float]:
    """Direction vector of a 4-bit N E S W half-plane message."""
    return (
        (1.0 if message & 4 else 0.0) - (1.0 if message & 1 else 0.0),
        (1.0 if message & 8 else 0.0) - (1.0 if message & 2 else 0.0),
    )


class OracleController(Controller):
    """The hand-written reference policy: the best a learner that sees only messages can do.

    Priority as the task's: a perceived predator -> move directly away from it; a perceived
    heat source -> the direction nearest the light's that does not point towards the heat;
    hungry and food perceived -> towards the food; else towards the light (stay on ``0000``).
    """

    name = "oracle"

    def act(self, messages: Mapping[str, int]) -> int:
        pred = messages.get("predator", 0)
        if pred:
            vx, vy = _vector(pred)
            return nearest_direction(-vx, -vy) if (vx or vy) else 1  # N if surrounded
        food = messages.get("food", 0)
        if food:
            return nearest_direction(*_vector(food))
        lx, ly = _vector(messages.get("light", 0))
        heat = messages.get("heat", 0)
        if heat and (lx or ly):
            hx, hy = _vector(heat)
            best, best_c = 0, -2.0
            norm = math.hypot(lx, ly)
            for k, (ux, uy) in enumerate(DIRECTION_VECTORS):
                if ux * hx + uy * hy > 1e-9:
                    continue
                c = (ux * lx + uy * ly) / norm
                if c > best_c:
                    best, best_c = (k << 1) | 1, c
            return best
        return nearest_direction(lx, ly)
