"""Gymnasium environments: the presets' worlds and tasks behind the ``gymnasium.Env`` API.

``import animat.gym`` registers one environment per world the presets run in
(:data:`ENV_IDS`): ``animat/LightCircle-v0``, ``animat/LightFast-v0``,
``animat/LightRandom-v0``, ``animat/LightRectangle-v0``, ``animat/HeatLight-v0``,
``animat/TwoLights-v0`` and ``animat/Three-v0``. Each runs, by default, the first preset of
:data:`animat.presets.PRESETS` in its world; ``gymnasium.make(id, preset=..., overrides=[...],
cycles=...)`` picks another preset of that world, overrides config keys as ``--set`` does and
sets the episode length.

One step is one control cycle of :func:`animat.runner.episode_loop` without a controller:

- **observation**: a ``Dict`` of ``MultiBinary(width)``, one per modality the preset's
  controllers read (:func:`animat.runner.controller_reads`; ``light`` on the light worlds,
  ``light`` and ``heat`` on ``heat-light``...), the message's bits most significant first as
  in :meth:`robot.interface.Observation.message_text` (``[1, 1, 0, 0]`` is ``1100``, a light
  to the north-east). :func:`messages` turns it back into the ``{modality: int}`` an animat
  controller's ``decide()`` takes.
- **action**: ``Discrete(16)``, the 4-bit motor message ``d d d m`` (``5`` = ``0101`` moves
  east; every even action stays).
- **reward**: the task's payoff for the performed move (:meth:`animat.tasks.Task.judge_move`,
  the ``reward`` of the runner's :class:`animat.tasks.Judgement`, heat pain included).
- **info**: ``correct`` (the task's verdict), ``behaviour`` (the governing behaviour, ``""``
  when none governs), ``positions`` (``{"robot": (x, y), source: (x, y)}`` after the move),
  ``turning`` (the diff body's share of the cycle spent braking or turning in place, which
  the verdict uses: :attr:`robot.sim.SimRobot.turning`; 0 on the holonomic body),
  ``cycle``, and ``payoffs``: under per-module rewards (``training.rewards=modules``) for
  every module of the preset's architecture that a behaviour judges, the payoff of each of
  the 16 motor messages as that module's proposal (an array of 16), empty otherwise.
  :func:`payoff` turns a controller's :class:`controllers.Decision` and these into what its
  ``reward()`` takes, exactly as the episode loop does. ``reset()``'s info has ``seed`` (the
  world's seed) and ``positions``.
- **episode**: ``truncated`` after ``cycles`` steps (default: the preset's); ``terminated`` is
  always False, the task has no terminal states.
- **seeding**: ``reset(seed=s)`` seeds ``np_random`` (Gymnasium's convention) and the world
  with ``s`` itself, so it starts from exactly the state ``animat run PRESET --seed s`` starts
  from; ``reset()`` without a seed draws the world's seed from ``np_random``. The SimRobot is
  built once (about 35 ms) and reset for every episode (about 0.2 ms); a reset world is the
  same as a fresh one.

Gymnasium is an optional dependency (``pip install -e '.[gym]'``); nothing else in
``animat`` imports this module.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - exercised by a test with gymnasium hidden
    raise ImportError(
        "animat.gym needs gymnasium, an optional dependency: pip install -e '.[gym]' "
        "(or pip install 'gymnasium>=1.0')"
    ) from exc

import numpy as np

from animat.presets import PRESETS, RunConfig, module_specs, resolve
from animat.runner import controller_reads
from animat.tasks import Scene, make_task
from contract import N_MOTOR
from controllers import Decision
from robot.sim import SimRobot

#: The Gymnasium namespace of the environments.
NAMESPACE = "animat"
#: Highest world seed ``reset()`` draws from ``np_random`` when it is given none (exclusive).
SEED_BOUND = 2**31


def env_id(world: str) -> str:
    """The environment id of a world: ``light-circle`` -> ``animat/LightCircle-v0``."""
    return f"{NAMESPACE}/{''.join(part.capitalize() for part in world.split('-'))}-v0"


def world_presets(world: str) -> tuple[str, ...]:
    """The presets that run in ``world``, in :data:`animat.presets.PRESETS` order."""
    return tuple(name for name, p in PRESETS.items() if p.world == world)


#: Environment id -> the world it runs (every world a preset runs in, in presets order).
ENV_IDS: dict[str, str] = {env_id(w): w for w in dict.fromkeys(p.world for p in PRESETS.values())}


def messages(observation: Mapping[str, Any]) -> dict[str, int]:
    """An observation's messages as ints, ``{modality: message}``, the form an animat
    controller's ``decide()`` takes (bits most significant first: ``[1, 1, 0, 0]`` -> 12).

    Raises:
        ValueError: for a value that is not a 1-D sequence of 0s and 1s.
    """
    out = {}
    for name, bits in observation.items():
        values = bits.tolist() if isinstance(bits, np.ndarray) else bits
        value = 0
        try:
            for b in values:
                if b != 0 and b != 1:
                    raise TypeError
                value = (value << 1) | int(b)
        except TypeError:  # a nested list (a batch) or a bit that is not 0 or 1
            value = -1
        if value < 0 or not values:
            raise ValueError(
                f"observation[{name!r}] must be a 1-D array of 0s and 1s (one environment's "
                f"observation, not a batch), got {bits!r}"
            )
        out[name] = value
    return out


def payoff(decision: Decision, reward: float, info: Mapping[str, Any]) -> float | dict[str, float]:
    """What a controller's ``reward()`` takes for ``decision`` after the step that performed
    its motor message, as :func:`animat.runner.episode_loop` gives it: the step's ``reward``
    when the task judges no modules (``info["payoffs"]`` empty) or no learner acted; else a
    payoff per learner that acted, each proposing module by its own behaviour's judgement of
    its proposal (``info["payoffs"][module][proposal]``), a coordinator, a switch or a
    monolithic learner by ``reward``.

    Raises:
        ValueError: when a module proposed that the task does not judge (a controller made
            for another preset).
    """
    table = info.get("payoffs")
    if not table:
        return float(reward)
    out: dict[str, float] = {}
    for name in decision.acted:
        p = decision.proposals.get(name)
        if p is None or not p.behaviour:
            out[name] = float(reward)
            continue
        if name not in table:
            raise ValueError(
                f"module {name!r} proposed a move but this environment judges only the "
                f"modules {', '.join(table)}: is the controller made for another preset?"
            )
        out[name] = float(table[name][p.motor])
    return out or float(reward)


class AnimatEnv(gym.Env):
    """A preset's world and task as a Gymnasium environment (see the module docstring).

    Args:
        world: a world the presets run in (a value of :data:`ENV_IDS`); default: the preset's.
        preset: a preset of that world (default: the world's first in
            :data:`animat.presets.PRESETS`).
        overrides: ``key=value`` config overrides, as ``animat run --set`` takes them.
        cycles: steps per episode before ``truncated`` (default: the preset's cycles).
        render_mode: only None (the environments do not render; a run's rerun recording
            shows one, ``animat run``).

    Raises:
        ValueError: for an unknown world or preset, a preset of another world, a bad
            override (a :class:`robot.config.ConfigError`), ``cycles`` below 1 or a render
            mode.
        TypeError: for arguments of the wrong type.
    """

    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(
        self,
        world: str | None = None,
        preset: str | None = None,
        overrides: Sequence[str] = (),
        cycles: int | None = None,
        render_mode: str | None = None,
    ):
        self.preset, self.world = _choose(world, preset)
        self.id = env_id(self.world)
        if isinstance(overrides, str | bytes) or not isinstance(overrides, Sequence):
            raise TypeError(
                f"{self.id}: overrides takes a sequence of 'key=value' strings, e.g. "
                f"['light.radius=0.8'], got {overrides!r}"
            )
        if not all(isinstance(o, str) for o in overrides):
            raise TypeError(f"{self.id}: every override is a 'key=value' string, got {overrides!r}")
        self.overrides = tuple(overrides)
        self.config: RunConfig = resolve(PRESETS[self.preset], self.overrides)
        n = PRESETS[self.preset].cycles if cycles is None else cycles
        if isinstance(n, bool) or not isinstance(n, int | np.integer):
            raise TypeError(f"{self.id}: cycles takes a whole number >= 1, got {cycles!r}")
        if n < 1:
            raise ValueError(f"{self.id}: cycles takes a whole number >= 1, got {cycles!r}")
        self.cycles = int(n)
        if render_mode is not None:
            raise ValueError(
                f"{self.id} does not render (render_modes is empty), got render_mode="
                f"{render_mode!r}; `animat run {self.preset}` records an episode for rerun"
            )
        self.render_mode = None
        cfg = self.config
        self.task = make_task(cfg, per_module=cfg.training.rewards == "modules")
        #: The modalities observed, in the order the monolithic LCS concatenates them.
        self.reads = controller_reads(cfg)
        #: Under per-module rewards, each judged module's behaviour by module name.
        self.judged = (
            {s.name: s.behaviour for s in module_specs(cfg, cfg.arch.name) if s.behaviour}
            if self.task.per_module
            else {}
        )
        self._robot: SimRobot | None = SimRobot(cfg, seed=0)
        widths = self._robot.observe().widths
        self.widths = {m: int(widths[m]) for m in self.reads}
        self._shifts = {m: np.arange(w - 1, -1, -1) for m, w in self.widths.items()}
        self.observation_space = spaces.Dict(
            {m: spaces.MultiBinary(w) for m, w in self.widths.items()}
        )
        self.action_space = spaces.Discrete(N_MOTOR)
        self._t: int | None = None  # steps done in this episode; None before the first reset
        self._before: tuple[Any, ...] = ()

    # -- the Gymnasium API --------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; ``seed`` seeds ``np_random`` and the world (the world with
        ``seed`` itself, as ``animat run --seed``); without one the world's seed is drawn
        from ``np_random``. Takes no options."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"{self.id}: reset() takes no options, got {options!r}")
        robot = self._open()
        world_seed = int(seed) if seed is not None else int(self.np_random.integers(SEED_BOUND))
        obs = robot.reset(world_seed)
        self._t = 0
        self._before = self._ground()
        info = {"seed": world_seed, "positions": self._positions(*self._before[:2])}
        return self._observation(obs.messages), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One control cycle: perform the motor message ``action`` and judge it."""
        robot = self._open()
        if self._t is None:
            raise RuntimeError(f"{self.id}: call reset() before step()")
        if self._t >= self.cycles:
            raise RuntimeError(
                f"{self.id}: the episode was truncated after {self.cycles} cycles; call reset()"
            )
        motor = _motor(action)
        obs = robot.step(motor)
        r_before, before, hungry = self._before
        self._before = after = self._ground()
        scene = Scene(r_before, after[0], before, after[1], hungry, turning=robot.turning)
        behaviour, correct, reward = self.task.judge_move(motor, scene)
        payoffs = {name: self._payoffs(b, scene) for name, b in self.judged.items()}
        self._t += 1
        info = {
            "correct": bool(correct),
            "behaviour": behaviour,
            "positions": self._positions(after[0], after[1]),
            "turning": robot.turning,
            "cycle": self._t,
            "payoffs": payoffs,
        }
        truncated = self._t >= self.cycles
        return self._observation(obs.messages), float(reward), False, truncated, info

    def close(self) -> None:
        """Close the SimRobot; safe to call more than once."""
        if self._robot is not None:
            self._robot.close()
            self._robot = None
        super().close()

    # -- helpers ------------------------------------------------------------------------------

    def _open(self) -> SimRobot:
        if self._robot is None:
            raise RuntimeError(f"{self.id} is closed; make a new one")
        return self._robot

    def _ground(self) -> tuple[tuple[float, float], dict[str, tuple[float, float]], bool]:
        """The robot's position, the sources' and hunger, read from the SimRobot's public API."""
        robot = self._open()
        pos = robot.get_position
        return robot.robot_position(), {s: pos(s) for s in robot.sources}, robot.hungry

    @staticmethod
    def _positions(robot: tuple[float, float], sources: Mapping[str, tuple[float, float]]):
        return {"robot": tuple(robot), **{s: tuple(p) for s, p in sources.items()}}

    def _payoffs(self, behaviour: str, scene: Scene) -> np.ndarray:
        """The payoff of each motor message as a proposal judged by ``behaviour``
        (:meth:`animat.tasks.Task.judge_proposal`). A stay (``m = 0``) moves nowhere whatever
        its direction bits, so the task judges the 8 stays alike: one is judged for all."""
        judge = self.task.judge_proposal
        out = np.empty(N_MOTOR)
        out[0::2] = judge(behaviour, 0, scene)[1]
        for m in range(1, N_MOTOR, 2):
            out[m] = judge(behaviour, m, scene)[1]
        return out

    def _observation(self, msgs: Mapping[str, int]) -> dict[str, np.ndarray]:
        return {m: ((msgs[m] >> s) & 1).astype(np.int8) for m, s in self._shifts.items()}


def _choose(world: Any, preset: Any) -> tuple[str, str]:
    """(preset, world) of the constructor's arguments, checked."""
    for arg, value in (("world", world), ("preset", preset)):
        if value is not None and not isinstance(value, str):
            raise TypeError(f"{arg} takes a name (a string), got {value!r}")
    if world is None and preset is None:
        raise TypeError(
            "AnimatEnv needs a world or a preset; use gymnasium.make with one of "
            + ", ".join(ENV_IDS)
        )
    if world is not None and world not in ENV_IDS.values():
        raise ValueError(
            f"no animat environment runs world {world!r}; the worlds: {', '.join(ENV_IDS.values())}"
        )
    if preset is None:
        return world_presets(world)[0], world
    if preset not in PRESETS:
        allowed = world_presets(world) if world is not None else tuple(PRESETS)
        raise ValueError(f"unknown preset {preset!r}; choose one of: {', '.join(allowed)}")
    own = PRESETS[preset].world
    if world is not None and own != world:
        raise ValueError(
            f"preset {preset!r} runs in world {own!r} ({env_id(own)}), not {world!r} "
            f"({env_id(world)}); {env_id(world)} takes preset= one of: "
            f"{', '.join(world_presets(world))}"
        )
    return preset, own


def _motor(action: Any) -> int:
    """The motor message of an action (an int or a 0-d integer array in 0..15)."""
    a = action
    if isinstance(a, np.ndarray) and a.shape == ():
        a = a[()]
    if isinstance(a, bool | np.bool_) or not isinstance(a, int | np.integer):
        raise TypeError(f"an action is a motor message, an int in 0..15, got {action!r}")
    if not 0 <= a < N_MOTOR:
        raise ValueError(f"an action is a motor message, an int in 0..15, got {action!r}")
    return int(a)


for _id, _world in ENV_IDS.items():
    if _id not in gym.registry:  # importing again (a reload) registers nothing twice
        gym.register(id=_id, entry_point="animat.gym:AnimatEnv", kwargs={"world": _world})
