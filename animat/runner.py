"""The episode runner: sense -> decide -> act -> judge -> learn, once per cycle.

:func:`run_episode` builds the world, the controller and the task of a preset, runs the
loop (:func:`episode_loop`) and writes the run's files to ``out_dir`` (see
``docs/architecture.md``, "Files a run leaves"): ``metrics.json``, ``episode.csv`` and,
when the controller learns, ``ruleset.json``, each through a temporary name and a rename,
also when the run is interrupted. The loop knows only the controller's decision, the
task's judgement and its hooks (:mod:`animat.episode`).

Interrupts (:mod:`animat.interrupts`): from the hooks' start to the last file written, a
Ctrl-C or SIGTERM is held back and stops the loop at the next cycle's start, so every hook
and file holds the same whole cycles; then the files are written and the interrupt is
raised again. A run stopped before its first cycle leaves no files.

A run owns its folder (:func:`check_run_folder`): it writes into a missing, empty or
previous run's folder, replaces the previous run's files and removes those it does not
write again; it refuses any other folder.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from animat import interrupts
from animat.episode import CycleRecord, EpisodeInfo, Hook
from animat.episode_csv import EpisodeCsv
from animat.files import check_folder, write_json
from animat.metrics import EpisodeMetrics
from animat.oracle import OracleController
from animat.presets import (
    RunConfig,
    arch_params,
    get_preset,
    module_specs,
    randomized,
    resolve,
)
from animat.progress import ProgressBar
from animat.tasks import Scene, Task, make_task
from controllers import Controller, FixedController, RandomController, architectures
from controllers.tinbergen import Tinbergen
from robot.config import ConfigError
from robot.interface import RobotInterface
from robot.sim import SimRobot


def build_controller(cfg: RunConfig, rng: np.random.Generator) -> Controller:
    """The preset's architecture of classifier systems, fresh."""
    params = arch_params(cfg)
    return architectures.build(
        cfg.arch.name,
        module_specs(cfg, cfg.arch.name),
        cfg.lcs.learner_config(),
        rng,
        coordinator=cfg.coordinator.learner_config(),
        params=params,
    )


#: Controller registry: spec name -> factory(cfg, rng, argument).
CONTROLLERS: dict[str, Callable[[RunConfig, np.random.Generator, str], Controller]] = {
    "random": lambda cfg, rng, arg: RandomController(rng),
    "oracle": lambda cfg, rng, arg: OracleController(cfg.task.two_lights),
    "fixed": lambda cfg, rng, arg: FixedController(arg),
    "lcs": lambda cfg, rng, arg: build_controller(cfg, rng),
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
    """The preset's config (for the learner kinds the overrides choose) with ``key=value``
    overrides applied and validated."""
    return resolve(get_preset(preset), overrides)


@dataclass
class EpisodeResult:
    """What one episode produced."""

    metrics: dict[str, Any]
    correct: np.ndarray
    behaviour: list[str]
    distance: np.ndarray
    ruleset: dict[str, Any] | None = None
    files: dict[str, str] = field(default_factory=dict)


def controller_reads(cfg: RunConfig) -> tuple[str, ...]:
    """Every modality the preset's controllers read (the monolithic LCS reads them all;
    the complete model its motivations too, e.g. ``hunger``)."""
    reads = tuple(m for m, _ in module_specs(cfg, "monolithic")[0].inputs)
    motivations = arch_params(cfg).get("motivations", {})
    return reads + tuple(dict.fromkeys(m for m, _ in motivations.values() if m not in reads))


def ruleset_made_for(preset: str, cfg: RunConfig) -> dict[str, Any]:
    """What a rule set trained by this run was made for, its envelope's ``made_for``: the
    preset, its world and the inputs its controllers read (``[[modality, bits], ...]``)."""
    inputs = module_specs(cfg, "monolithic")[0].inputs
    return {"preset": preset, "world": get_preset(preset).world,
            "inputs": [[m, b] for m, b in inputs]}  # fmt: skip


def _progress(total: int, label: str, enabled: bool | None) -> list[Hook]:
    """A :class:`ProgressBar` hook when it draws (``enabled``; None: on a terminal), else none."""
    bar = ProgressBar(total, label, enabled)
    return [bar] if bar.enabled else []


class _Ground:
    """Ground truth of the simulated robot's world: positions and hunger, read publicly."""

    def __init__(self, robot: SimRobot):
        self.robot = robot
        self.sources = tuple(robot.sources)

    def now(self) -> tuple[tuple[float, float], dict[str, tuple[float, float]], bool]:
        pos = self.robot.get_position
        return self.robot.robot_position(), {s: pos(s) for s in self.sources}, self.robot.hungry


def episode_loop(
    name: str,
    cfg: RunConfig,
    robot: SimRobot,
    ctrl: Controller,
    task: Task,
    n: int,
    seed: int,
    hooks: Sequence[Hook] = (),
    *,
    body: RobotInterface | None = None,
    offset: int = 0,
    fill: Mapping[str, int] | None = None,
    events: Mapping[int, Callable[[], None]] | None = None,
) -> tuple[int, BaseException | None]:
    """Run ``n`` cycles; returns the cycles completed and the exception that stopped the
    loop early (a Ctrl-C, SIGTERM or an error), if any; the hooks are closed either way
    (aborted when it stopped before its first cycle, :meth:`Hook.abort`).

    Signals are held back from the hooks' start to their end (:func:`interrupts.deferred`):
    one stops the loop at the start of the next cycle, so every hook saw the same whole
    cycles.

    Args:
        body: the body the controller talks to (default: ``robot``; a CAN robot whose node
            serves ``robot`` for hardware in the loop). The task judges from ``robot``.
        offset: number the cycles ``offset + 1 ...``.
        fill: messages for modalities this world lacks (two-phase training's
            single-stimulus worlds).
        events: cycle number -> an action run before that cycle's decision (freezing).
    """
    body = robot if body is None else body
    events = events or {}
    done, stopped = 0, None
    started: list[Hook] = []
    with interrupts.deferred():
        try:
            interrupts.check()
            obs = body.observe()
            info = EpisodeInfo(name, cfg, seed, n, offset, robot, ctrl, task,
                               tuple(robot.sources), tuple(obs.messages),
                               dict(obs.widths))  # fmt: skip
            for h in hooks:
                started.append(h)  # one whose start failed is aborted too
                h.on_start(info)
            ground = _Ground(robot)
            r_before, before, hungry = ground.now()
            guard = interrupts.current()  # the one holding signals back (main thread)
            for t in range(n):
                if guard is not None and guard.signum is not None:
                    guard.stop()  # a held-back Ctrl-C or SIGTERM stops the loop here
                cycle = offset + t + 1
                if cycle in events:
                    events[cycle]()
                seen = obs.messages if fill is None else {**fill, **obs.messages}
                decision = ctrl.decide(seen)
                obs = body.step(decision.motor)
                r_after, after, hungry_after = ground.now()
                scene = Scene(r_before, r_after, before, after, hungry, turning=robot.turning)
                judgement = task.judge(decision, scene)
                # per learner when the task judged each module, else one payoff for all
                ctrl.reward(judgement.payoffs or judgement.reward)
                record = CycleRecord(cycle, t, seen, decision, obs, scene, judgement)
                for h in hooks:
                    h.on_cycle(record)
                r_before, before, hungry = r_after, after, hungry_after
                done = t + 1
        except BaseException as exc:  # Ctrl-C, SIGTERM or an error: keep what was done
            stopped = exc
        finally:
            for h in started:  # each one, whatever another one's close raised
                try:
                    if done or stopped is None:
                        h.close()
                    else:
                        getattr(h, "abort", h.close)()
                except BaseException as exc:
                    stopped = stopped if stopped is not None else exc
    return done, stopped


def run_episode(
    preset: str,
    cycles: int | None = None,
    seed: int = 0,
    overrides: Sequence[str] = (),
    controller: str | Controller = "lcs",
    out_dir: str | None = None,
    progress: bool | None = None,
    config: RunConfig | None = None,
    hooks: Sequence[Hook] = (),
    interface: Callable[[SimRobot], RobotInterface] | None = None,
    *,
    ruleset: Mapping[str, Any] | str | os.PathLike | None = None,
    frozen: bool = False,
    force: bool = False,
    monitors: Sequence[Hook] = (),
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
        hooks: observers of the episode (:class:`animat.episode.Hook`, e.g. a recorder);
            their ``metrics()`` are added to ``metrics.json``.
        interface: wraps the simulated robot in the body the controller talks to (for
            hardware-in-the-loop: a CAN robot whose node serves the SimRobot); the task
            still judges from the SimRobot's ground truth. The body is closed at the end.
        ruleset: start from this rule set (a path to a JSON or binary rule set, or its
            dict) instead of fresh classifier systems: training goes on from it, or with
            ``frozen`` it is only evaluated. It must fit the preset
            (:func:`animat.rulesets.check_ruleset_fits`; ``force`` runs one made for another
            world anyway). Its random draws (bid noise, exploration) come from the run's seed.
        frozen: with ``ruleset``: no learning (the rule set is evaluated as it is).
        monitors: hooks that watch every loop of the run (two-phase training's phase 1 too)
            and add nothing to its files (progress reports).
    """
    p = get_preset(preset)
    cfg = config if config is not None else resolve_config(preset, overrides)
    n = p.cycles if cycles is None else cycles
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--cycles takes a whole number >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed takes a whole number >= 0, got {seed!r}")
    if out_dir is not None:
        check_run_folder(out_dir)
    interrupts.check()  # start-up's safe points, where signals wait (`animat run`)
    # domain randomisation: its own generator, so that the world's and the controller's
    # draws are the same with or without it
    rand_rng = np.random.default_rng([seed, 2])
    cfg, drawn = randomized(cfg, rand_rng)
    rng = np.random.default_rng([seed, 1])
    started_from = None
    if ruleset is not None:
        if controller != "lcs":
            raise ConfigError("--ruleset is the controller's start: leave out --controller")
        if tr_phase1 := cfg.training.phase1_cycles:
            raise ConfigError(
                f"{p.name} trains its modules alone first (training.phase1_cycles={tr_phase1}), "
                "which would retrain the rule set's: add --set training.phase1_cycles=0"
            )
        check_learner_sections(p, cfg, overrides if config is None else None)
        ctrl, started_from = _from_ruleset(ruleset, p.name, cfg, rng, frozen, force)
    elif frozen:
        raise ConfigError("--frozen evaluates a rule set: add --ruleset FILE")
    else:
        ctrl = (
            controller
            if isinstance(controller, Controller)
            else make_controller(controller, cfg, rng)
        )
    task = make_task(cfg, per_module=cfg.training.rewards == "modules")
    interrupts.check()
    t_start = time.perf_counter()
    events: dict[int, Callable[[], None]] = {}
    tr = cfg.training
    if tr.freeze_at:
        events[tr.freeze_at] = lambda: setattr(ctrl, "learning", False)
    offset, phase1 = 0, None
    held: list[Hook] = []  # file hooks whose files are written with the run's others
    if tr.phase1_cycles:
        if not ctrl.modules or ctrl.coordinator is None:
            raise ConfigError(
                "two-phase training (training.phase1_cycles) needs the lcs modules and a switch "
                "or coordinator (--controller lcs)"
            )
        offset = tr.phase1_cycles
        if n <= offset:
            raise ConfigError(
                f"--cycles ({n}) must exceed training.phase1_cycles ({offset}): the cycles "
                "after phase 1 are the switch's"
            )
        phase1, held = _phase_one(p.name, cfg, ctrl, seed, out_dir, progress, monitors)
        ctrl.set_learning([s.name for s in ctrl.modules], False)
        if tr.phase2_cycles:
            events[offset + tr.phase2_cycles + 1] = lambda: setattr(ctrl, "learning", False)
    n_loop = n - offset
    draws = {k: [v] for k, v in drawn.items()}
    redraw = _redraws(cfg, rand_rng, draws, offset, n, events, task)
    metrics_hook = EpisodeMetrics(n_loop, controller_reads(cfg))
    own: list[Hook] = [metrics_hook, *_progress(n_loop, p.name, progress)]
    if out_dir is not None:
        held.insert(0, EpisodeCsv(os.path.join(out_dir, "episode.csv")))
        own.append(_HeldBack(held[0]))
    # From the world's start to the last file written a Ctrl-C or SIGTERM waits for the next
    # cycle's start (or the end of the writes), and is raised again after them.
    with interrupts.deferred():
        with SimRobot(cfg, seed=seed) as robot:
            redraw.append(robot)
            body = interface(robot) if interface is not None else robot
            t0 = time.perf_counter()
            try:
                done, stopped = episode_loop(
                    p.name, cfg, robot, ctrl, task, n_loop, seed, [*own, *hooks, *monitors],
                    body=body, offset=offset, events=events,
                )  # fmt: skip
            finally:
                if body is not robot:
                    body.close()
            elapsed = time.perf_counter() - t0
        if stopped is not None and done == 0:
            raise stopped  # stopped before its first cycle: no files (the hooks left none)
        metrics = metrics_hook.result()
        metrics["timing"] = {
            "loop_s": round(elapsed, 4),
            "cycles_per_s": round(done / elapsed, 1) if elapsed > 0 else None,
        }
        if phase1 is not None:
            metrics["phase1"] = phase1
            metrics["cycles"] = offset + done
        for h in hooks:  # hooks add entries (merged into a section that is already there)
            for key, value in h.metrics().items():
                if isinstance(value, dict) and isinstance(metrics.get(key), dict):
                    metrics[key].update(value)
                else:
                    metrics[key] = value
        if stopped is not None:
            metrics["interrupted"] = type(stopped).__name__
        if started_from is not None:
            metrics["started_from"] = started_from
        if draws:
            metrics["randomized"] = draws
        out_rules = ctrl.to_dict()
        if isinstance(out_rules, dict) and "made_for" not in out_rules:  # what it was made for
            out_rules = {**out_rules, "made_for": ruleset_made_for(p.name, cfg)}
        result = EpisodeResult(
            metrics,
            metrics_hook.correct[:done],
            metrics_hook.governed[:done],
            metrics_hook.distance[:done],
            out_rules,
        )
        if out_dir is not None:
            os.makedirs(out_dir, exist_ok=True)
            result.files["episode"] = os.path.join(out_dir, "episode.csv")
            for h in held:  # episode.csv, then phase 1's files
                h.close()
            if out_rules is not None:
                result.files["ruleset"] = os.path.join(out_dir, "ruleset.json")
                write_json(result.files["ruleset"], out_rules, indent=1)
        metrics["timing"]["wall_s"] = round(time.perf_counter() - t_start, 4)
        if out_dir is not None:
            result.files["metrics"] = os.path.join(out_dir, "metrics.json")
            write_json(result.files["metrics"], metrics)  # last: a run's files are all there
            written = (f for h in [*held, *hooks] for f in getattr(h, "outputs", list)())
            keep = [*result.files.values(), *written]
            _tidy_run_folder(out_dir, keep, bus_logs=interface is None)
        if stopped is not None:
            raise stopped
        return result


def check_redraw_keys(cfg: RunConfig) -> None:
    """With ``randomize.every``, every randomised key must be one the running world takes
    (``robot.sim.LIVE_KEYS``); ``ConfigError`` naming the first that is not."""
    from robot.sim import LIVE_KEYS

    if not cfg.randomize.every:
        return
    for key, _, _ in cfg.randomize.ranges:
        if not any(key == k or key.startswith(k + ".") for k in LIVE_KEYS):
            raise ConfigError(
                f"randomize.every draws again during the run only keys the running world "
                f"takes ({', '.join(LIVE_KEYS)}); {key} is set when the run starts (leave out "
                "randomize.every to draw it once per episode)"
            )


def _redraws(cfg, rng, draws, offset, n, events, task) -> list:
    """With ``randomize.every``: events that draw the ranges again every that many cycles
    and give the running world the new values (``SimRobot.reconfigure``; the task its new
    step, from ``robot.speed``), the draws appended to ``draws``; an event already due at
    such a cycle (freezing) still runs, first. Returns a list the runner appends the
    SimRobot to.

    Raises:
        ConfigError: a randomised key the running world cannot take (before anything runs).
    """
    holder: list = []
    every = cfg.randomize.every
    if not every or not cfg.randomize.ranges:
        return holder
    check_redraw_keys(cfg)

    def redraw() -> None:
        new, values = randomized(cfg, rng)
        holder[0].reconfigure(new)
        task.step = new.robot.speed * new.sim.control_period
        for k, v in values.items():
            draws[k].append(v)

    for cycle in range(offset + every + 1, n + 1, every):
        before = events.get(cycle)
        if before is None:
            events[cycle] = redraw
        else:
            events[cycle] = lambda before=before: (before(), redraw())
    return holder


def checked_ruleset(
    ruleset, preset: str, cfg: RunConfig, force: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """A rule set (a path to a JSON or binary rule set, or its dict) that fits the preset
    (:func:`animat.rulesets.check_ruleset_fits`, ``force``: another world with the same
    inputs), and what ``metrics.json`` says of it (``started_from``: its path and sha256).

    Raises:
        ValueError: a file that is not a rule set, or one that does not fit.
        FileNotFoundError, PermissionError: a file that cannot be read.
    """
    import hashlib
    import json

    from animat.rulesets import check_ruleset_fits
    from sim2real import load_ruleset
    from sim2real.packing import read_regular_file, ruleset_from_bytes

    info: dict[str, Any] = {}
    if isinstance(ruleset, Mapping):
        rs, name = load_ruleset(ruleset), "the rule set"
        text = json.dumps(rs, sort_keys=True).encode()
    else:  # read once: the hash is of the bytes loaded
        name = os.fspath(ruleset)
        text = read_regular_file(ruleset, "rule set")
        rs = ruleset_from_bytes(text, name)
        info["path"] = name
    info["sha256"] = hashlib.sha256(text).hexdigest()
    known = architectures.ARCHITECTURES
    if not isinstance(rs.get("architecture"), str) or rs["architecture"] not in known:
        raise ConfigError(f"{name} is not a rule set of the architectures {', '.join(known)}")
    check_ruleset_fits(rs, preset, config=cfg, force=force, name=name, action="run")
    return rs, info


def check_learner_sections(p, cfg: RunConfig, overrides) -> None:
    """A run from a rule set takes its learners and architecture from it: settings of
    ``lcs``, ``coordinator`` or ``arch`` other than the preset's would be ignored, so they
    are refused (the same values, as a run's own metrics.json gives them, pass)."""
    default = resolve(p, [o for o in (overrides or ()) if o.split("=")[0].strip()
                          in ("lcs.kind", "coordinator.kind")])  # fmt: skip
    for section in ("lcs", "coordinator", "arch"):
        if getattr(cfg, section) != getattr(default, section):
            raise ConfigError(
                f"--ruleset brings its own learners and architecture: the {section}.* settings "
                f"given (--set or --config) would be ignored; leave them out"
            )


def _from_ruleset(ruleset, preset, cfg, rng, frozen, force) -> tuple[Controller, dict[str, Any]]:
    """The controller a run starts from (``run --ruleset``), and what ``metrics.json`` says
    of it (``started_from``: its path and sha256 when read from a file, frozen or not)."""
    rs, info = checked_ruleset(ruleset, preset, cfg, force)
    ctrl = architectures.from_dict(rs, rng)
    ctrl.learning = not frozen
    if not frozen and isinstance(ctrl, Tinbergen):  # it goes on growing, as a fresh one would
        ctrl.allow_growth(rng.spawn(1)[0], coordinator=cfg.coordinator.learner_config())
    return ctrl, {"frozen": bool(frozen), **info}


#: Two-phase training's single-stimulus worlds: cycles between two respawns of the robot.
RESPAWN_EVERY = 50


def single_stimulus_world(cfg: RunConfig, stimulus: str) -> RunConfig:
    """The world of two-phase training's first phase for one module: only its stimulus.

    The food world keeps the robot always hungry (``food.hunger_threshold=0``) and in the
    predator's world the predator always hunts (its chase radius spans the arena), so each
    module has something to learn from most of the time. In every such world the robot is
    put at a random place every :data:`RESPAWN_EVERY` cycles, so that it meets its stimulus
    from every direction and distance (without it a chasing predator soon pins the robot in
    a corner, always from the same side, and a module learns only what one trajectory shows
    it, which its frozen rules then carry into the full world).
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
    off["robot"] = replace(cfg.robot, respawn_every=cfg.robot.respawn_every or RESPAWN_EVERY)
    training = replace(cfg.training, rewards="modules", phase1_cycles=0, phase2_cycles=0)
    # The controller is the preset's; this world's own arch entry only has to be valid.
    return replace(cfg, training=training, arch=replace(cfg.arch, name="vectorial"), **off)


def _phase_one(
    name, cfg, ctrl, seed, out_dir, progress, monitors=()
) -> tuple[dict[str, Any], list[Hook]]:
    """Two-phase training, phase 1: each module learns alone in its own world. Returns its
    metrics and the hooks of its files (``phase1_MODULE.csv``), written with the run's."""
    fill = {m: 0 for s in ctrl.modules for m, _ in s.inputs}
    n = cfg.training.phase1_cycles
    out = {}
    held: list[Hook] = []
    for spec in ctrl.modules:
        world = single_stimulus_world(cfg, spec.behaviour)
        label = f"{name} phase 1: {spec.name}"
        metrics_hook = EpisodeMetrics(n, controller_reads(world))
        hooks: list[Hook] = [metrics_hook, *_progress(n, label, progress), *monitors]
        if out_dir is not None:
            held.append(EpisodeCsv(os.path.join(out_dir, f"phase1_{spec.name}.csv")))
            hooks.append(_HeldBack(held[-1]))
        with SimRobot(world, seed=seed) as robot:
            task = make_task(world, per_module=True)
            done, stopped = episode_loop(label, world, robot, ctrl, task, n, seed, hooks, fill=fill)
        if stopped is not None:
            raise stopped
        m = metrics_hook.result()
        out[spec.name] = {
            "performance": m["performance"],
            "ceiling": m["ceiling"],
            "cycles": n,
            "curve": curve(metrics_hook.correct, 1000),
        }
    return out, held


class _HeldBack(Hook):
    """Passes the loop's events on to a file's hook but holds back its ``close()``: the
    runner writes that file with the run's others, and none when the run stops before its
    first cycle."""

    def __init__(self, hook: Hook):
        self.hook = hook

    def on_start(self, info: EpisodeInfo) -> None:
        self.hook.on_start(info)

    def on_cycle(self, record: CycleRecord) -> None:
        self.hook.on_cycle(record)

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass


#: Files of a run folder: what ``animat run`` writes (``phase1_MODULE.csv`` in two-phase
#: training), ``animat replay``'s ``replay.rrd``, ``animat plot``'s ``plot.png`` and
#: ``animat hil``'s bus log, and the
#: temporary names they are written under (``NAME.tmpPID``).
RUN_FILE = re.compile(
    r"(metrics\.json|episode\.csv|episode\.rrd|ruleset\.json|replay\.rrd|phase1_[\w.-]+\.csv"
    r"|plot\.png|bus\.blf|bus\.asc)(\.tmp(\d+))?"
)
BUS_LOGS = ("bus.blf", "bus.asc")
_FOLDER_HINT = "give --out a new or empty folder, or an earlier run's"


def check_run_folder(out_dir: str | os.PathLike) -> str:
    """Check that a run may write into ``out_dir``; returns its absolute path.

    A run owns its folder: it may be missing (it is created), empty, or an earlier run's
    (one that holds any of :data:`RUN_FILE`'s files), whose run files the new run replaces
    or removes once its own are written (other files there stay). Nothing is changed here.

    Raises:
        ValueError: when ``out_dir`` is a file or lies below one, cannot take new files, or
            is a folder with other content and no run's files.
    """
    folder = check_folder(out_dir, _FOLDER_HINT)
    if os.path.isdir(folder):
        names = sorted(os.listdir(folder))
        if names and not any(RUN_FILE.fullmatch(f) for f in names):
            shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
            raise ValueError(
                f"{os.fspath(out_dir)} is not empty ({shown}) and holds no run's files; a run "
                f"replaces only an earlier run's files: {_FOLDER_HINT}"
            )
    return folder


def _alive(pid: int) -> bool:
    """Whether another process ``pid`` exists (its temporary files are its own)."""
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # it exists, owned by someone else
    return True


def _tidy_run_folder(folder: str, keep: Sequence[str], bus_logs: bool) -> None:
    """Remove the earlier run's files that this run did not write again (its bus log only
    when ``bus_logs``: a hil run writes its own), and temporary files of finished processes."""
    kept = {os.path.abspath(f) for f in keep}
    for name in os.listdir(folder):
        m = RUN_FILE.fullmatch(name)
        path = os.path.abspath(os.path.join(folder, name))
        if m is None or path in kept or not os.path.isfile(path):
            continue
        if m.group(3) is not None and _alive(int(m.group(3))):
            continue  # another process is writing it
        if m.group(3) is None and m.group(1) in BUS_LOGS and not bus_logs:
            continue
        with contextlib.suppress(OSError):
            os.remove(path)


def curve(correct: np.ndarray, window: int) -> list[float]:
    """Performance per consecutive block of ``window`` cycles (the last may be shorter)."""
    return [
        round(float(np.mean(correct[i : i + window])), 4) for i in range(0, len(correct), window)
    ]


def performance_ratio(metrics: Mapping[str, Any]) -> float | None:
    """``performance / ceiling`` of a run's metrics (None when either is missing or 0)."""
    perf, ceil = metrics.get("performance"), metrics.get("ceiling")
    if perf is None or not ceil or not math.isfinite(ceil):
        return None
    return perf / ceil
