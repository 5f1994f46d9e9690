"""The episode runner: sense -> decide -> act -> judge -> learn, one row per cycle.

``run_episode`` writes the files of ARCHITECTURE.md's contract to ``out_dir``:
``metrics.json``, ``episode.csv`` and, when the controller learns, ``ruleset.json``.
Every file is written to a temporary name and renamed, so an interrupted run never
leaves a half-written file.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from animat.presets import RunConfig, get_preset, module_specs
from animat.tasks import OracleController, Scene, Task, make_task
from controllers import Controller, FixedController, RandomController, architectures
from controllers.architectures import Architecture, Monolithic
from robot.config import ConfigError, override, to_dict
from robot.interface import RobotInterface
from robot.sensors import message_text
from robot.sim import SimRobot


def _make_lcs(cfg: RunConfig, rng: np.random.Generator) -> Controller:
    """The preset's architecture of classifier systems, fresh."""
    return architectures.build(
        cfg.arch.name,
        module_specs(cfg, cfg.arch.name),
        cfg.lcs,
        rng,
        coordinator=cfg.coordinator,
        params={
            "stay_below": cfg.arch.stay_below,
            "excitation_levels": list(cfg.arch.excitation_levels),
        },
    )


#: Controller registry: spec name -> factory(cfg, rng, argument).
CONTROLLERS: dict[str, Callable[[RunConfig, np.random.Generator, str], Controller]] = {
    "random": lambda cfg, rng, arg: RandomController(rng),
    "oracle": lambda cfg, rng, arg: OracleController(),
    "fixed": lambda cfg, rng, arg: FixedController(arg),
    "lcs": lambda cfg, rng, arg: _make_lcs(cfg, rng),
}


def make_controller(spec: str, cfg: RunConfig, rng: np.random.Generator) -> Controller:
    """Build a controller from its spec: ``lcs``, ``random``, ``oracle`` or ``fixed:BITS``."""
    name, _, arg = spec.partition(":")
    if name not in CONTROLLERS:
        raise ValueError(
            f"unknown controller {spec!r}; use one of lcs, random, oracle, fixed:BITS "
            "(e.g. fixed:0101 moves east)"
        )
    if name == "fixed" and not arg:
        raise ValueError("fixed takes a 4-bit motor message, e.g. --controller fixed:0101")
    return CONTROLLERS[name](cfg, rng, arg)


def resolve_config(preset: str, overrides: Sequence[str] = ()) -> RunConfig:
    """The preset's config with ``key=value`` overrides applied and validated."""
    return override(get_preset(preset).config(), overrides)


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
    os.replace(tmp, path)


class Progress:
    """A one-line progress bar on stderr, shown only on a terminal."""

    def __init__(self, total: int, label: str, enabled: bool | None = None):
        self.total = max(1, total)
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.next = 0
        self.t0 = time.perf_counter()

    def update(self, done: int, extra: str = "") -> None:
        if not self.enabled or done < self.next:
            return
        self.next = done + max(1, self.total // 100)
        frac = done / self.total
        bar = "#" * int(30 * frac)
        rate = done / max(1e-9, time.perf_counter() - self.t0)
        sys.stderr.write(
            f"\r{self.label} [{bar:<30}] {done}/{self.total} {rate:,.0f} cycles/s {extra}"
        )
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


@dataclass
class EpisodeResult:
    """What one episode produced."""

    metrics: dict[str, Any]
    correct: np.ndarray
    behaviour: list[str]
    distance: np.ndarray
    ruleset: dict[str, Any] | None = None
    files: dict[str, str] = field(default_factory=dict)


def csv_header(robot: SimRobot, message_names: Sequence[str]) -> list[str]:
    cols = ["cycle", "robot_x", "robot_y", "motor", "correct", "reward", "behaviour"]
    for name in robot.sources:
        cols += [f"{name}_x", f"{name}_y", f"dist_{name}"]
    cols += [f"msg_{m}" for m in message_names]
    return cols


def run_episode(
    preset: str,
    cycles: int | None = None,
    seed: int = 0,
    overrides: Sequence[str] = (),
    controller: str | Controller = "lcs",
    out_dir: str | None = None,
    progress: bool | None = None,
    config: RunConfig | None = None,
    hooks: Sequence[Any] = (),
    interface: Callable[[SimRobot], RobotInterface] | None = None,
) -> EpisodeResult:
    """Run one headless episode of a preset and write its files to ``out_dir`` (if given).

    Args:
        preset: a preset name (``animat experiments``).
        cycles: episode length (default: the preset's).
        seed: seeds the world and the controller.
        overrides: ``key=value`` config overrides.
        controller: a spec (``lcs``, ``random``, ``oracle``, ``fixed:BITS``) or a controller.
        out_dir: where to write ``metrics.json``, ``episode.csv`` (and ``ruleset.json``).
        progress: show a progress bar (default: when stderr is a terminal).
        config: a resolved config to use instead of ``preset`` + ``overrides``.
        hooks: observers of the episode (recorders): each may have
            ``on_start(robot, controller, task, cfg)``, then gets
            ``on_cycle(cycle, robot, obs, motor, (correct, reward, behaviour))`` after every
            cycle and ``close()`` at the end, also when the run is interrupted.
        interface: wraps the simulated robot in the body the controller talks to (for
            hardware-in-the-loop: a CAN robot whose node serves the SimRobot); the task
            still judges from the SimRobot's ground truth. The body is closed at the end.
    """
    p = get_preset(preset)
    cfg = config if config is not None else resolve_config(preset, overrides)
    n = p.cycles if cycles is None else cycles
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--cycles takes a whole number >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed takes a whole number >= 0, got {seed!r}")
    rng = np.random.default_rng([seed, 1])
    ctrl = (
        controller if isinstance(controller, Controller) else make_controller(controller, cfg, rng)
    )
    task = make_task(cfg, cfg.task)
    t_start = time.perf_counter()
    events: dict[int, Callable[[], None]] = {}
    tr = cfg.training
    if tr.freeze_at:
        events[tr.freeze_at] = lambda: setattr(ctrl, "learning", False)
    offset, phase1 = 0, None
    if tr.phase1_cycles:
        if not isinstance(ctrl, Architecture) or isinstance(ctrl, Monolithic):
            raise ConfigError("two-phase training (training.phase1_cycles) needs the lcs modules")
        offset = tr.phase1_cycles
        if n <= offset:
            raise ConfigError(
                f"--cycles ({n}) must exceed training.phase1_cycles ({offset}): the cycles "
                "after phase 1 are the switch's"
            )
        phase1 = _phase_one(p.name, cfg, ctrl, seed, out_dir, progress)
        ctrl.set_learning([s.name for s in ctrl.specs], False)
        if tr.phase2_cycles:
            events[offset + tr.phase2_cycles + 1] = lambda: setattr(ctrl, "learning", False)
    with SimRobot(cfg, seed=seed) as robot:
        body = interface(robot) if interface is not None else robot
        try:
            result = _loop(
                p.name, cfg, robot, ctrl, task, n - offset, seed, out_dir, progress, hooks,
                body, offset=offset, events=events,
            )  # fmt: skip
        finally:
            if body is not robot:
                body.close()
    if phase1 is not None:
        result.metrics["phase1"] = phase1
        result.metrics["cycles"] = n
    result.metrics["timing"]["wall_s"] = round(time.perf_counter() - t_start, 4)
    if out_dir is not None:
        write_atomic(
            os.path.join(out_dir, "metrics.json"), json.dumps(result.metrics, indent=2) + "\n"
        )
        result.files["metrics"] = os.path.join(out_dir, "metrics.json")
    return result


def single_stimulus_world(cfg: RunConfig, stimulus: str) -> RunConfig:
    """The world of two-phase training's first phase for one module: only its stimulus.

    The food world keeps the robot always hungry (``food.hunger_threshold=0``) and in the
    predator's world the predator always hunts (its chase radius spans the arena), so each
    module has something to learn from most of the time.
    """
    off = {
        "light": replace(cfg.light, enabled=stimulus == "light"),
        "light_b": replace(cfg.light_b, enabled=False),
        "heat": replace(cfg.heat, enabled=stimulus == "heat"),
        "food": replace(cfg.food, enabled=stimulus == "food", hunger_threshold=0.0),
        "predator": replace(
            cfg.predator,
            enabled=stimulus == "predator",
            chase_radius=max(cfg.predator.chase_radius, 3 * cfg.arena.half_size),
        ),
    }
    training = replace(cfg.training, rewards="modules", phase1_cycles=0, phase2_cycles=0)
    # The controller is the preset's; this world's own arch entry only has to be valid.
    return replace(cfg, training=training, arch=replace(cfg.arch, name="vectorial"), **off)


def _phase_one(name, cfg, ctrl, seed, out_dir, progress) -> dict[str, Any]:
    """Two-phase training, phase 1: each module learns alone in its own world."""
    fill = {m: 0 for s in ctrl.specs for m, _ in s.inputs}
    out = {}
    for spec in ctrl.specs:
        world = single_stimulus_world(cfg, spec.behaviour)
        with SimRobot(world, seed=seed) as robot:
            res = _loop(
                f"{name} phase 1: {spec.name}", world, robot, ctrl, make_task(world, world.task),
                cfg.training.phase1_cycles, seed, out_dir, progress, (),
                csv_name=f"phase1_{spec.name}.csv", fill=fill,
            )  # fmt: skip
        out[spec.name] = {
            "performance": res.metrics["performance"],
            "cycles": cfg.training.phase1_cycles,
            "curve": curve(res.correct, 1000),
        }
    return out


def curve(correct: np.ndarray, window: int) -> list[float]:
    """Performance per consecutive block of ``window`` cycles (the last may be shorter)."""
    return [
        round(float(np.mean(correct[i : i + window])), 4) for i in range(0, len(correct), window)
    ]


def _loop(
    name: str,
    cfg: RunConfig,
    robot: SimRobot,
    ctrl: Controller,
    task: Task,
    n: int,
    seed: int,
    out_dir: str | None,
    progress: bool | None,
    hooks: Sequence[Any],
    body: RobotInterface | None = None,
    offset: int = 0,
    csv_name: str = "episode.csv",
    fill: dict[str, int] | None = None,
    events: dict[int, Callable[[], None]] | None = None,
) -> EpisodeResult:
    """The episode loop; ``offset`` numbers the cycles from ``offset + 1``, ``fill`` gives
    messages for modalities this world lacks (single-stimulus worlds of two-phase training)
    and ``events`` maps a cycle number to an action run before that cycle's decision
    (freezing learning)."""
    body = robot if body is None else body
    sources = robot.sources
    obs = body.observe()
    msg_names = list(obs.messages)
    events = dict(events or {})
    module_rewards = (
        cfg.training.rewards == "modules"
        and isinstance(ctrl, Architecture)
        and not isinstance(ctrl, Monolithic)
    )
    specs = {s.name: s for s in ctrl.specs} if isinstance(ctrl, Architecture) else {}
    step_len = cfg.robot.speed * cfg.sim.control_period
    module_log: dict[str, list[tuple[int, bool]]] = {m: [] for m in specs}
    widths = obs.widths
    header = csv_header(robot, msg_names)
    lines = [",".join(header)]
    correct = np.zeros(n, dtype=bool)
    governed = [""] * n
    target = "light" if "light" in sources else (sources[0] if sources else "")
    distance = np.full(n, np.nan)
    danger = np.zeros(n, dtype=bool)
    danger_r = cfg.heat.danger_radius if cfg.heat.enabled else None
    bar = Progress(n, name, progress)
    pos = robot.get_position
    rpos = robot.robot_position
    hungry = False
    for h in hooks:
        if hasattr(h, "on_start"):
            h.on_start(robot, ctrl, task, cfg)
    t0 = time.perf_counter()
    interrupted: BaseException | None = None
    done = 0
    try:
        before = {s: pos(s) for s in sources}
        r_before = rpos()
        for t in range(n):
            cycle = offset + t + 1
            if cycle in events:
                events[cycle]()
            motor = ctrl.act(obs.messages if fill is None else {**fill, **obs.messages})
            obs = body.step(motor)
            after = {s: pos(s) for s in sources}
            r_after = rpos()
            scene = Scene(r_before, r_after, before, after, hungry)
            beh, ok, reward = task.judge(motor, scene)
            if module_rewards:
                pay = {}
                for m in ctrl.acted:
                    spec = specs.get(m)
                    if spec is None:  # coordinator or switch: judged by the performed move
                        pay[m] = reward
                    else:
                        prop = ctrl.proposals[m]
                        right, pay[m] = task.judge_proposal(spec.behaviour, prop, scene, step_len)
                        module_log[m].append((t, right))
                ctrl.reward(pay)
            else:
                ctrl.reward(reward)
            correct[t] = ok
            governed[t] = beh
            parts = [
                f"{cycle},{r_after[0]:.4f},{r_after[1]:.4f},{motor:04b},{int(ok)},{reward:g},{beh}"
            ]
            for s in sources:
                sx, sy = after[s]
                d = math.hypot(sx - r_after[0], sy - r_after[1])
                parts.append(f"{sx:.4f},{sy:.4f},{d:.4f}")
                if s == target:
                    distance[t] = d
                if danger_r is not None and s == "heat":
                    danger[t] = d < danger_r
            msgs = obs.messages
            parts.append(",".join(message_text(msgs[m], widths[m]) for m in msg_names))
            lines.append(",".join(parts))
            for h in hooks:
                h.on_cycle(cycle, robot, obs, motor, (ok, reward, beh))
            before, r_before = after, r_after
            hungry = robot.hungry
            done = t + 1
            bar.update(done)
    except BaseException as exc:  # Ctrl-C or an error: keep what was done, then re-raise
        interrupted = exc
        n = done  # cycles completed
        correct, governed, distance, danger = correct[:n], governed[:n], distance[:n], danger[:n]
        lines = lines[: n + 1]
    finally:
        bar.close()
        for h in hooks:
            h.close()
    elapsed = time.perf_counter() - t0
    metrics = _metrics(name, cfg, robot, ctrl, task, n, seed, correct, governed, distance, danger)
    if module_rewards:
        start = metrics["eval_window"][0] - 1  # (loop-local index)
        metrics["modules"] = {
            m: (round(float(np.mean([ok for t, ok in log if t >= start])), 6)
                if any(t >= start for t, _ in log) else None)
            for m, log in module_log.items()
        }  # fmt: skip
    metrics["eval_window"] = [
        offset + metrics["eval_window"][0],
        offset + metrics["eval_window"][1],
    ]
    metrics["timing"] = {
        "loop_s": round(elapsed, 4),
        "cycles_per_s": round(n / elapsed, 1) if elapsed > 0 else None,
    }
    if interrupted is not None:
        metrics["interrupted"] = type(interrupted).__name__
    ruleset = ctrl.to_dict()
    result = EpisodeResult(metrics, correct, governed, distance, ruleset)
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        path = os.path.join(out_dir, csv_name)
        write_atomic(path, "\n".join(lines) + "\n")
        result.files[csv_name.removesuffix(".csv")] = path
        if ruleset is not None:
            path = os.path.join(out_dir, "ruleset.json")
            write_atomic(path, json.dumps(ruleset, indent=1) + "\n")
            result.files["ruleset"] = path
    if interrupted is not None:
        if out_dir is not None:
            write_atomic(
                os.path.join(out_dir, "metrics.json"), json.dumps(metrics, indent=2) + "\n"
            )
        raise interrupted
    return result


def window_performance(correct: np.ndarray, governed: list[str], start: int, name: str | None):
    """Proportion of correct moves over ``[start:]`` among cycles governed by ``name``
    (any behaviour when None); None when there are no such cycles."""
    sel = [
        i
        for i in range(start, len(correct))
        if governed[i] and (name is None or governed[i] == name)
    ]
    if not sel:
        return None
    return round(float(np.mean(correct[sel])), 6)


def _metrics(name, cfg, robot, ctrl, task, n, seed, correct, governed, distance, danger):
    start = n - max(1, int(math.ceil(cfg.task.eval_fraction * n))) if n else 0
    behaviours = {b: window_performance(correct, governed, start, b) for b in task.names}
    metrics: dict[str, Any] = {
        "preset": name,
        "seed": seed,
        "cycles": n,
        "controller": ctrl.name,
        "config": to_dict(cfg),
        "performance": window_performance(correct, governed, start, None),
        "behaviours": behaviours,
        "eval_window": [start + 1, n],
        "model": robot.model_path,
        "control_period_s": robot.control_period,
        "physics_timestep_s": robot.timestep,
    }
    if n and not np.all(np.isnan(distance)):
        k = min(100, n)
        metrics["mean_distance_first_100"] = round(float(np.nanmean(distance[:k])), 6)
        metrics["mean_distance_last_100"] = round(float(np.nanmean(distance[-k:])), 6)
    if cfg.heat.enabled and n:
        metrics["danger_rate"] = round(float(np.mean(danger[start:])), 6)
    if cfg.food.enabled:
        metrics["meals"] = robot.meals
    return metrics
