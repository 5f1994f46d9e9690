"""Tasks: which behaviour is active, whether a move was correct, and the reward.

Performance is the paper's: the proportion of correct moves in a window. Each behaviour's
rule (``docs/architecture.md``, "Task rules"):

- **approach** (light, food): outside the capture radius (centre to centre, at decision
  time) a move is correct when the robot moves (m = 1) in a direction within 45 degrees of
  the bearing to the target at decision time; inside it, correct when the robot ends the
  cycle still inside (staying counts).
- **escape** (predator): correct when the robot moves in a direction more than 90 degrees
  from the bearing to the predator at decision time (staying is wrong).
- **danger** (heat): inside the danger radius, correct when the commanded move does not
  bring the robot closer: it stays, or moves in a direction at least 90 degrees from the
  bearing to the heat source.

- **two lights** (``lights``), two readings (``task.two_lights``): ``nearest``, approach
  the nearer light (the approach rule for the light nearer at decision time); ``sum``,
  minimise the mean distance to the two lights: correct when moving within 45 degrees of
  the steepest descent ``u_a + u_b`` (the sum of the unit vectors towards the lights);
  when the lights lie more than 135 degrees apart the robot is near the segment between
  them and staying is correct too. Under per-module rewards each light module is judged
  by the approach rule for its own light.

A task lists its behaviours in priority order. A behaviour is *active* when its stimulus
is present: light always (when the world has it); food when the robot is hungry; predator
when it is within the predator sensors' range; heat when the robot is inside the danger
radius. The *governing* behaviour of a cycle is the first active one; the cycle's
correctness and reward are its judgement, and a behaviour's performance counts the cycles
it governs (so a move that escapes the predator is not counted as a failure to follow the
light). Reward: ``+task.reward`` for a correct move, ``-task.punishment`` otherwise.

**The direction of a move.** On the holonomic body (``robot.body=holonomic``, the paper's)
the robot slides in the commanded direction, and a move's direction is the commanded one.
On the differential-drive body (``robot.body=diff``) the command is a wish: the robot first
turns toward it, and wheel slip, gain mismatch or a lagging drive make it curve, so the
direction that counts is that of the robot's *actual displacement* over the cycle
(:attr:`Scene.robot` to :attr:`Scene.robot_after`): a displacement toward the light is
correct even when the command was not, one away from it is wrong even when the command was
right. Two kinds of cycle are judged by the commanded direction instead
(:meth:`Task.actual`):

- a **turning cycle**: the motor layer spent at least :data:`TURNING_SHARE` (half) of
  the cycle braking or turning in place toward the command (:attr:`Scene.turning`, the
  robot's :attr:`robot.sim.SimRobot.turning`), or the displacement is shorter than
  :data:`TURNING_FRACTION` (25 %) of a full move (``robot.speed * sim.control_period``: the
  robot turned or was blocked by a wall). Its displacement says nothing about where it is
  going; its command says where it will go, the brake and the turn being what the command
  itself causes. Judging the millimetres it coasts the old way while it brakes (4-7 mm of a
  20 mm move after a change of direction at full speed), or a blocked robot's jitter, would
  punish the learner for the very turn its command asked for, and reward or punish at
  random: by displacement alone, a right command after a change of direction was punished
  whenever the coasting passed 5 mm, which kept the hand-written oracle at 0.89 on
  light-circle and the learners at 0.78-0.83. Judging by the command is also what the
  holonomic body does with a robot pushing against a wall (a displacement of 0).
- a displacement longer than :data:`PUT_FRACTION` (3) full moves: the robot did not move
  there, it was put there (``robot.respawn_every``, ``set_position``).

A "stay" command (m = 0) is judged as a stay on either body, whatever a coasting robot
still does. Everything that judges the performed move uses this direction: every
behaviour's rule, :class:`Approach`'s payoff inside the capture radius, :class:`Danger`'s
pain. The counterfactual ceiling (:meth:`Task.correct_moves`) and module proposals
(:meth:`Task.judge_proposal`) ask which *commanded* moves would have been correct, on
either body: the robot's position after each is predicted as one step in its commanded
direction, the holonomic body's model of a move.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from contract import DIRECTION_VECTORS, N_MOTOR, decode_motor, motor_vector
from controllers import Decision
from robot.config import ConfigError, check_choice, check_range

COS45 = math.cos(math.radians(45.0)) - 1e-9


def nearest_direction_vector(ux: float, uy: float) -> tuple[float, float]:
    """The unit vector of the one of the 8 directions nearest the unit vector (ux, uy)."""
    return max(DIRECTION_VECTORS, key=lambda v: v[0] * ux + v[1] * uy)


#: Diff body: a displacement shorter than this fraction of a full move is a turning cycle,
#: judged by its commanded direction (module docstring).
TURNING_FRACTION = 0.25
#: Diff body: a cycle whose motor layer spent at least this share of it braking or turning
#: in place (:attr:`Scene.turning`) is a turning cycle too.
TURNING_SHARE = 0.5
#: Diff body: a displacement longer than this many full moves was a placement (a respawn),
#: not a move, and is judged by its commanded direction.
PUT_FRACTION = 3.0


@dataclass(frozen=True)
class TaskConfig:
    """Task parameters.

    Attributes:
        capture_radius: approach tasks: inside this distance (m) the target is caught.
        reward: payoff for a correct move.
        punishment: subtracted for a wrong move (the payoff is ``-punishment``).
        eval_fraction: the evaluation window is the last fraction of the cycles.
        heat_stay_reward: payoff for staying inside the danger radius (judged correct).
        heat_pain: within the heat sensors' range, a move towards the heat source costs
            this times the cosine of its angle to the source's bearing (payoff only).
        capture_reward: approach tasks: payoff for a correct move inside the capture
            radius that does not head for the target (staying, or moving sideways).
        two_lights: two-lights worlds: ``nearest`` (approach the nearer light) or ``sum``
            (move along the steepest descent of the summed distances to both).
        center_pain: per-module rewards: a complete-model center whose subtree holds the
            danger behaviour is paid its proposal's heat pain too (as a coordinator is for
            the performed move); off by default, the centers are judged by their subtree's
            behaviour alone.
    """

    capture_radius: float = 0.1
    reward: float = 1.0
    punishment: float = 0.5
    eval_fraction: float = 0.2
    heat_stay_reward: float = 0.0
    heat_pain: float = 2.0
    capture_reward: float = 0.0
    two_lights: str = "sum"
    center_pain: bool = False

    def __post_init__(self):
        check_range("task", "capture_radius", self.capture_radius, 0, 5, lo_open=True)
        check_range("task", "reward", self.reward, 0)
        check_range("task", "punishment", self.punishment, 0)
        check_range("task", "eval_fraction", self.eval_fraction, 0, 1, lo_open=True)
        check_range("task", "heat_stay_reward", self.heat_stay_reward)
        check_range("task", "heat_pain", self.heat_pain, 0)
        check_range("task", "capture_reward", self.capture_reward)
        check_choice("task", "two_lights", self.two_lights, TWO_LIGHTS)
        if not isinstance(self.center_pain, bool):
            raise ConfigError(f"task.center_pain takes true or false, got {self.center_pain!r}")


@dataclass(frozen=True)
class Scene:
    """Ground truth of one cycle: positions at decision time and after the move.

    ``heading`` is the unit vector of the move's direction when it is not the commanded
    one (the diff body's actual displacement, set by :meth:`Task.actual`); None: the
    commanded direction. ``turning`` is the share of the cycle the diff body's motor layer
    spent braking or turning in place (:attr:`robot.sim.SimRobot.turning`; 0 otherwise).
    """

    robot: tuple[float, float]
    robot_after: tuple[float, float]
    sources: Mapping[str, tuple[float, float]]
    sources_after: Mapping[str, tuple[float, float]]
    hungry: bool = False
    heading: tuple[float, float] | None = None
    turning: float = 0.0


def _move_vector(motor: int, heading: tuple[float, float] | None) -> tuple[float, float] | None:
    """The unit vector of a move: ``heading`` if given, else the commanded direction's;
    None when the command is "stay"."""
    direction, move = decode_motor(motor)
    if not move:
        return None
    return DIRECTION_VECTORS[direction] if heading is None else heading


def _bearing_cos(
    motor: int,
    frm: tuple[float, float],
    to: tuple[float, float],
    heading: tuple[float, float] | None = None,
) -> float | None:
    """cos of the angle between the move's direction (``heading``, default the commanded
    one) and the bearing; None when the command is "stay"."""
    u = _move_vector(motor, heading)
    if u is None:
        return None
    dx, dy = to[0] - frm[0], to[1] - frm[1]
    d = math.hypot(dx, dy)
    if d < 1e-12:
        return 1.0
    ux, uy = u
    return (ux * dx + uy * dy) / d


class Behaviour:
    """One behaviour's activity test and correct-move rule."""

    name = "behaviour"
    source = ""

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        raise NotImplementedError

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        raise NotImplementedError

    def payoff(self, ok: bool, motor: int, scene: Scene, cfg: TaskConfig) -> float:
        """The reward for a judged move: ``+reward`` if correct, ``-punishment`` if not."""
        return cfg.reward if ok else -cfg.punishment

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
        c = _bearing_cos(motor, scene.robot, target, scene.heading)
        return c is not None and c >= COS45

    def payoff(self, ok: bool, motor: int, scene: Scene, cfg: TaskConfig) -> float:
        """Inside the capture radius a move is judged correct when the robot stays inside,
        whatever its direction; but only heading for the target (within 45 degrees of its
        bearing) pays ``+reward`` there; other correct moves pay ``task.capture_reward``
        (default 0). The robot sees the same light message just inside and just outside the
        radius, so paying any move that happens to stay inside would teach it moves that are
        wrong a few centimetres away (the README's "Tasks and performance" has the numbers).
        """
        if not ok:
            return -cfg.punishment
        target = scene.sources[self.source]
        rx, ry = scene.robot
        if math.hypot(target[0] - rx, target[1] - ry) < cfg.capture_radius:
            c = _bearing_cos(motor, scene.robot, target, scene.heading)
            if c is None or c < COS45:
                return cfg.capture_reward
        return cfg.reward


class Escape(Behaviour):
    """Escape the predator: move more than 90 degrees away from its bearing."""

    def __init__(self, name: str = "predator", source: str = "predator", sense_range: float = 1.0):
        self.name, self.source, self.range = name, source, sense_range

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        return self.distance(scene) < self.range

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        c = _bearing_cos(motor, scene.robot, scene.sources[self.source], scene.heading)
        return c is not None and c < -1e-9


class Danger(Behaviour):
    """Heat: inside the danger radius, do not move closer to the source.

    ``perceived`` is the heat sensors' range: within it, :meth:`pain` is the payoff the
    trainer subtracts for moving towards the source (``task.heat_pain`` times the cosine
    of the angle between the move and the source's bearing; the paper's feedback models
    are tied to physical quantities such as temperature). Pain changes payoffs only, never
    the judgement of a move.
    """

    def __init__(
        self,
        name: str = "heat",
        source: str = "heat",
        radius: float = 0.35,
        perceived: float = 0.7,
    ):
        self.name, self.source, self.radius, self.perceived = name, source, radius, perceived

    def pain(self, motor: int, scene: Scene, cfg: TaskConfig) -> float:
        if cfg.heat_pain <= 0 or self.distance(scene) >= self.perceived:
            return 0.0
        c = _bearing_cos(motor, scene.robot, scene.sources[self.source], scene.heading)
        return cfg.heat_pain * c if c is not None and c > 0 else 0.0

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        return self.distance(scene) < self.radius

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        c = _bearing_cos(motor, scene.robot, scene.sources[self.source], scene.heading)
        return c is None or c <= 1e-9

    def payoff(self, ok: bool, motor: int, scene: Scene, cfg: TaskConfig) -> float:
        """Staying in the heat is judged not wrong (it brings the robot no closer) but pays
        ``task.heat_stay_reward`` (default 0): the robot is paid for getting out of the
        danger zone, not for standing in it. Without this, staying is an attractor that
        pays every cycle and the robot learns to sit on the heat source."""
        if ok and not decode_motor(motor)[1]:
            return cfg.heat_stay_reward
        return cfg.reward if ok else -cfg.punishment


class TwoLights(Behaviour):
    """Two lights: minimise the mean distance to both (the paper's wording).

    The direction of steepest descent of the mean distance is ``g = u_a + u_b``, the sum of
    the unit vectors towards the two lights. A move is correct when it is within 45 degrees
    of ``g``. When the lights lie in nearly opposite directions (bearings more than 135
    degrees apart, ``|g| < 2 cos(67.5 deg)``) the robot is on or near the segment between
    them, where the mean distance is already minimal: there staying is correct as well. A
    light the robot sits exactly on (closer than 1e-9 m) has no bearing and is left out.
    """

    BETWEEN = 2 * math.cos(math.radians(67.5))

    def __init__(self, name: str = "lights", a: str = "light", b: str = "light_b"):
        self.name, self.a, self.b = name, a, b
        self.source = a

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        return True

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        rx, ry = scene.robot
        gx = gy = 0.0
        for src in (self.a, self.b):
            sx, sy = scene.sources[src]
            d = math.hypot(sx - rx, sy - ry)
            if d < 1e-9:
                continue
            gx += (sx - rx) / d
            gy += (sy - ry) / d
        g = math.hypot(gx, gy)
        u = _move_vector(motor, scene.heading)
        if g < self.BETWEEN and u is None:
            return True
        if u is None or g < 1e-9:
            return False
        ux, uy = u
        return (ux * gx + uy * gy) / g >= COS45

    def distance(self, scene: Scene) -> float:
        rx, ry = scene.robot
        return 0.5 * sum(
            math.hypot(scene.sources[s][0] - rx, scene.sources[s][1] - ry) for s in (self.a, self.b)
        )


class NearestLight(Behaviour):
    """Two lights, approach the nearer one (``task.two_lights=nearest``).

    The paper gives each light's distance because "Rob1 must learn from sensory data which
    light is the closest and which one is the most distant": the nearer light (at decision
    time; light ``a`` on a tie) is the target, judged and paid by the approach rule
    (:class:`Approach`: within 45 degrees of its bearing, or, inside its capture radius,
    ending the cycle inside).
    """

    def __init__(self, name: str = "lights", a: str = "light", b: str = "light_b"):
        self.name, self.a, self.b = name, a, b
        self.source = a
        self._approach = {a: Approach(a, a), b: Approach(b, b)}

    def target(self, scene: Scene) -> str:
        """The nearer light's name."""
        rx, ry = scene.robot
        (ax, ay), (bx, by) = scene.sources[self.a], scene.sources[self.b]
        return self.a if math.hypot(ax - rx, ay - ry) <= math.hypot(bx - rx, by - ry) else self.b

    def active(self, scene: Scene, cfg: TaskConfig) -> bool:
        return True

    def correct(self, motor: int, scene: Scene, cfg: TaskConfig) -> bool:
        return self._approach[self.target(scene)].correct(motor, scene, cfg)

    def payoff(self, ok: bool, motor: int, scene: Scene, cfg: TaskConfig) -> float:
        return self._approach[self.target(scene)].payoff(ok, motor, scene, cfg)

    def distance(self, scene: Scene) -> float:
        return self._approach[self.target(scene)].distance(scene)


#: The readings of the two-lights task (``task.two_lights``).
TWO_LIGHTS = {"sum": TwoLights, "nearest": NearestLight}


@dataclass(frozen=True)
class Judgement:
    """The task's verdict on one cycle.

    Attributes:
        behaviour: the governing behaviour (``""`` when none governs; then the cycle is
            judged correct with payoff 0 and counts in no performance).
        correct: whether the performed move was correct by that behaviour's rule.
        reward: the payoff of the performed move.
        payoffs: under per-module rewards, the payoff of every learner that acted (a module
            by its own behaviour's judgement of its proposal, a coordinator or switch by
            the performed move); empty otherwise.
        modules: under per-module rewards, each proposing module's own judgement.
    """

    behaviour: str
    correct: bool
    reward: float
    payoffs: Mapping[str, float] = field(default_factory=dict)
    modules: Mapping[str, bool] = field(default_factory=dict)


class Task:
    """A prioritised list of behaviours that judges each cycle.

    Args:
        behaviours: the behaviours that can govern a cycle, highest priority first.
        cfg: the task's settings.
        judges: further behaviours by name that only judge modules' proposals (the two
            lights' own approach rules under per-module rewards).
        step: the robot's step per cycle (m), a full move: to predict where a proposal
            would lead, and on the diff body the scale of a turning cycle.
        per_module: judge every module's proposal by its own behaviour (per-module
            rewards); otherwise a judgement carries the performed move's verdict only.
        body: ``holonomic`` (a move's direction is the commanded one) or ``diff`` (the
            performed move's direction is its actual displacement's; see the module
            docstring and :meth:`actual`).
    """

    def __init__(
        self,
        behaviours: list[Behaviour],
        cfg: TaskConfig,
        judges: Mapping[str, Behaviour] | None = None,
        step: float = 0.02,
        per_module: bool = False,
        body: str = "holonomic",
    ):
        if not behaviours:
            raise ValueError("a task needs at least one behaviour")
        self.behaviours = behaviours
        self.cfg = cfg
        self.names = tuple(b.name for b in behaviours)
        self.judges = {b.name: b for b in behaviours}
        self.judges.update(judges or {})
        self.painful = [b for b in behaviours if isinstance(b, Danger)]
        self.step = float(step)
        self.per_module = bool(per_module)
        if body not in ("holonomic", "diff"):
            raise ValueError(f"body must be holonomic or diff, got {body!r}")
        self.body = body

    def actual(self, motor: int, scene: Scene) -> Scene:
        """The scene with the performed move's direction that counts (:attr:`Scene.heading`).

        Holonomic body: ``scene`` itself (the commanded direction counts). Diff body: the
        one of the 8 directions nearest the robot's displacement over the cycle (the
        direction of the move it made, at the motor layer's resolution), except for a "stay"
        command, a turning cycle (the motor layer braking or turning in place for at least
        :data:`TURNING_SHARE` of it, or a displacement shorter than
        :data:`TURNING_FRACTION` of a full move, :attr:`step`) and a placement (longer than
        :data:`PUT_FRACTION` full moves), which keep the commanded direction.
        """
        if self.body != "diff" or not decode_motor(motor)[1] or scene.turning >= TURNING_SHARE:
            return scene
        dx = scene.robot_after[0] - scene.robot[0]
        dy = scene.robot_after[1] - scene.robot[1]
        d = math.hypot(dx, dy)
        if d < TURNING_FRACTION * self.step or d > PUT_FRACTION * self.step:
            return scene
        return replace(scene, heading=nearest_direction_vector(dx / d, dy / d))

    def predicted(self, motor: int, scene: Scene) -> Scene:
        """The scene as if the robot had made ``motor``'s move of one step (the world alike)."""
        ux, uy = motor_vector(motor)
        rx, ry = scene.robot
        after = (rx + self.step * ux, ry + self.step * uy)
        return Scene(scene.robot, after, scene.sources, scene.sources_after, scene.hungry)

    def judge_proposal(self, behaviour: str, motor: int, scene: Scene) -> tuple[bool, float]:
        """(correct, payoff) of a module's proposed move by its own behaviour's rule.

        The module proposed because its stimulus is present, so the rule applies whatever
        the behaviour's activity test says (LCS-danger learns from the heat sensors' range
        on, not only inside the danger radius). The robot's position after the proposal is
        predicted as one step in the proposed direction (the proposal may not be the move
        performed).

        ``behaviour`` may name several, ``"predator|light"`` (the complete model's center
        over those modules, proposing its subtree's move): the first of them, in the task's
        priority order, that is active judges it (none active: correct, payoff 0); names
        that only judge modules (the two lights' ``light|light_b``) leave it to the
        governing behaviour (``lights``). With ``task.center_pain`` a center whose behaviours
        include the danger behaviour is also paid its proposal's heat pain.
        """
        predicted = self.predicted(motor, scene)
        center = "|" in behaviour  # a center's subtree: the first active of its behaviours
        names = behaviour.split("|") if center else ()
        if not center:
            b = self.judges[behaviour]
        elif not (mine := [x for x in self.behaviours if x.name in names]):
            b = self.governing(scene)  # behaviours that only judge modules: the task's
        else:
            b = next((x for x in mine if x.active(scene, self.cfg)), None)
        ok, payoff = True, 0.0
        if b is not None:
            ok = b.correct(motor, predicted, self.cfg)
            payoff = b.payoff(ok, motor, predicted, self.cfg)
        if center and self.cfg.center_pain:  # a center over the danger leaf: its pain too
            for d in self.painful:
                if d.name in names:
                    payoff -= d.pain(motor, predicted, self.cfg)
        return ok, payoff

    def governing(self, scene: Scene) -> Behaviour | None:
        for b in self.behaviours:
            if b.active(scene, self.cfg):
                return b
        return None

    def judge_move(self, motor: int, scene: Scene) -> tuple[str, bool, float]:
        """(governing behaviour name or "", correct, payoff) of one performed move (on the
        diff body by the direction of its actual displacement, :meth:`actual`)."""
        b = self.governing(scene)
        if b is None:
            return "", True, 0.0
        scene = self.actual(motor, scene)
        ok = b.correct(motor, scene, self.cfg)
        payoff = b.payoff(ok, motor, scene, self.cfg)
        for d in self.painful:
            payoff -= d.pain(motor, scene, self.cfg)
        return b.name, ok, payoff

    def judge(self, decision: Decision, scene: Scene) -> Judgement:
        """The :class:`Judgement` of a decision (and, per module, of its proposals)."""
        beh, ok, reward = self.judge_move(decision.motor, scene)
        if not self.per_module:
            return Judgement(beh, ok, reward)
        payoffs: dict[str, float] = {}
        modules: dict[str, bool] = {}
        proposals = decision.proposals
        for name in decision.acted:
            p = proposals.get(name)
            if p is None or not p.behaviour:  # a coordinator, a switch, a monolithic LCS
                payoffs[name] = reward
                continue
            modules[name], payoffs[name] = self.judge_proposal(p.behaviour, p.motor, scene)
        return Judgement(beh, ok, reward, payoffs, modules)

    def correct_moves(self, scene: Scene) -> int:
        """Counterfactual: bit ``m`` set when motor message ``m`` would have been correct.

        Every one of the 16 moves is judged by the governing behaviour's rule with the
        robot's position after it predicted as one step in its direction (nothing else in
        the world changes). All 16 bits are set when no behaviour governs. On the diff body
        too the question is which *commanded* moves would have been correct: a move's
        displacement is known only for the move performed.
        """
        b = self.governing(scene)
        if b is None:
            return (1 << N_MOTOR) - 1
        mask = 0
        for m in range(N_MOTOR):
            if b.correct(m, self.predicted(m, scene), self.cfg):
                mask |= 1 << m
        return mask


def make_task(world, cfg: TaskConfig | None = None, *, per_module: bool = False) -> Task:
    """The task of a world config, in priority order predator > heat > food > light(s).

    Args:
        world: a world config (``robot.WorldConfig`` or a run config).
        cfg: the task's settings (default: the world's ``task`` section).
        per_module: judge each module's proposal by its own behaviour (per-module rewards).
    """
    cfg = world.task if cfg is None else cfg
    behaviours: list[Behaviour] = []
    judges: dict[str, Behaviour] = {}
    if world.predator.enabled:
        behaviours.append(Escape("predator", "predator", world.predator.sense_range))
    if world.heat.enabled:
        behaviours.append(Danger("heat", "heat", world.heat.danger_radius, world.heat.threshold))
    if world.food.enabled:
        behaviours.append(Approach("food", "food", when_hungry=True))
    if world.light.enabled and world.light_b.enabled:
        behaviours.append(TWO_LIGHTS[cfg.two_lights]("lights", "light", "light_b"))
        judges = {"light": Approach("light", "light"), "light_b": Approach("light_b", "light_b")}
    elif world.light.enabled:
        behaviours.append(Approach("light", "light"))
    step = world.robot.speed * world.sim.control_period
    body = getattr(world.robot, "body", "holonomic")
    return Task(behaviours, cfg, judges, step=step, per_module=per_module, body=body)
