"""``animat hil``: a whole episode through a virtual CAN bus (hardware in the loop).

controller -> ``sim2real.CanRobot`` -> python-can ``virtual`` bus -> ``sim2real.RobotNode``
-> ``SimRobot``. The runner's ``interface`` hook puts the CAN robot between the controller
and the simulated robot; the task still judges from the SimRobot's ground truth, so the run
writes the same ``metrics.json``/``episode.csv`` as ``animat run`` (plus a ``hil`` section
and the bus statistics under ``timing.bus``) and a log of every frame (``bus.blf`` or
``.asc``). In lockstep without latency or drops the episode is the one ``animat run`` gives
for the same preset, seed and controller; lost frames are retransmitted and never change
the trajectory in lockstep.

With ``ruleset`` the rule set is deployed over ISO-TP first and runs *on the node*
(``sim2real.OnboardController``: the node decides every move, learning frozen unless
``learning``). With ``autonomous`` as well (realtime mode) the node decides by itself every
control period on its own clock (``AutonomousControl``) and the host only observes:
``sim2real.autonomous.NodeDecides`` reads each period's ``Decision`` and publication, the
task judges it and, learning on, the payoff goes back for that period's ``Seq``; the
``hil`` section says ``clock: node`` and an ``autonomous`` section counts the node's periods,
its decisions, missed periods (overruns) and late judgements or rewards.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

from animat.rulesets import check_ruleset_fits
from robot.config import ConfigError

__all__ = ["check_ruleset_fits", "run_hil"]


def _check(name: str, value: float, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{name} takes a number, got {value!r}")
    if not lo <= value < hi:
        raise ConfigError(f"{name} must lie in [{lo:g}, {hi:g}), got {value}")
    return float(value)


def run_hil(
    preset: str,
    *,
    cycles: int | None = None,
    seed: int = 0,
    overrides: Sequence[str] = (),
    controller: str | None = None,
    ruleset: str | os.PathLike | None = None,
    learning: bool = False,
    mode: str | None = None,
    latency_ms: float = 0.0,
    drop: float = 0.0,
    log: str | os.PathLike | None = None,
    out_dir: str | None = None,
    progress: bool | None = None,
    force: bool = False,
    firmware: bool = False,
    pull: str | os.PathLike | None = None,
    autonomous: bool = False,
) -> Any:
    """Run one episode of ``preset`` over a virtual CAN bus; returns the runner's result.

    Args:
        preset: A preset name.
        cycles: Episode length (default: the preset's).
        seed: Seeds the world, the controller, the onboard rule set and the drops.
        overrides: ``key=value`` config overrides.
        controller: A controller spec as for ``animat run`` (default: run's default); not
            with ``ruleset``.
        ruleset: Deploy this rule set (JSON or binary) and run it onboard.
        learning: Let the onboard rule set learn from the rewards (default: frozen).
        mode: The node's timing, ``lockstep`` (fast) or ``realtime`` (0.1 s a cycle); default
            ``lockstep``, ``realtime`` with ``autonomous``.
        latency_ms: Delay of every frame, each way, in milliseconds.
        drop: Probability that a frame is lost, each way.
        log: The bus log (``.blf`` or ``.asc``; default ``OUT/bus.blf`` when ``out_dir``).
        out_dir: Where to write the files.
        progress: Show the runner's progress bar.
        force: Deploy a rule set made for another world or other inputs anyway (see
            :func:`check_ruleset_fits`).
        firmware: With ``ruleset``: the node runs it in the compiled C runtime
            (``make -C firmware host``) instead of the Python learners, frozen; the same
            decisions, so the same ``episode.csv``.
        pull: With ``ruleset``: at the end of the episode read the node's rule set back
            over ISO-TP (``PullBegin``; learned strengths included) and write it to this
            JSON file, atomically (``result.files["pulled"]``; its sha256 in the ``hil``
            section of ``metrics.json``). A transfer that fails a check writes nothing.
        autonomous: With ``ruleset`` and ``mode`` ``realtime``: the node decides by itself
            every control period, the host observes (no ``--drop``: every period must be
            seen). ``cycles`` is the number of the node's periods observed.

    Raises:
        ConfigError/ValueError: For bad arguments, or a rule set that does not fit the
            preset (:func:`check_ruleset_fits`); ``sim2real.DeployError`` when the node
            rejects the rule set; ``sim2real.PullError`` when reading it back fails.
    """
    from animat.episode import Hook
    from animat.runner import run_episode
    from sim2real import OnboardController, load_ruleset, virtual_rig
    from sim2real.node import MODES

    if mode is None:
        mode = "realtime" if autonomous else "lockstep"
    if mode not in MODES:
        raise ConfigError(f"--mode takes one of {', '.join(MODES)}, got {mode!r}")
    latency_ms = _check("--latency-ms", latency_ms, 0.0, 10_000.0)
    drop = _check("--drop", drop, 0.0, 0.9)
    if ruleset is not None and controller is not None:
        raise ConfigError("--ruleset runs the deployed rule set onboard; leave out --controller")
    if force and ruleset is None:
        raise ConfigError("--force is for --ruleset (deploy a rule set made for another preset)")
    if firmware and ruleset is None:
        raise ConfigError("--firmware runs a deployed rule set in the C runtime: give --ruleset")
    if pull is not None and ruleset is None:
        raise ConfigError("--pull reads a deployed rule set back from the node: give --ruleset")
    if autonomous and ruleset is None:
        raise ConfigError("--autonomous has a deployed rule set decide on the node: give --ruleset")
    if autonomous and mode != "realtime":
        raise ConfigError(
            "--autonomous runs on the node's own clock: it needs --mode realtime (in lockstep "
            "the host's commands are the clock)"
        )
    if autonomous and drop:
        raise ConfigError(
            "--autonomous: the host observes every period the node decides; leave out --drop"
        )
    if pull is not None:
        pull = os.fspath(pull)
        folder = os.path.dirname(os.path.abspath(pull))
        if not os.path.isdir(folder):
            raise ConfigError(f"--pull {pull}: no folder {folder}")
    if firmware:
        from sim2real.firmware import load_library

        load_library()  # not built: one clear line before any bus exists
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= 0xFFFFFFFF:
        raise ConfigError(f"--seed takes a whole number 0..4294967295, got {seed!r}")
    if log is None and out_dir is not None:
        log = os.path.join(out_dir, "bus.blf")
    if log is not None:
        os.makedirs(os.path.dirname(os.path.abspath(log)), exist_ok=True)
    kwargs: dict[str, Any] = {}
    onboard = None
    modules: list[str] = []
    if ruleset is not None:
        rs = load_ruleset(ruleset)  # fails here, clearly, before any bus exists
        check_ruleset_fits(rs, preset, overrides, force=force, name=os.fspath(ruleset))
        if firmware and learning:  # the C runtime learns the strength kind only (yet)
            from sim2real.firmware import UnsupportedOnboard, check_onboard_learning

            try:
                check_onboard_learning(rs)
            except UnsupportedOnboard as exc:
                raise ConfigError(f"--firmware --learning: {exc}") from None
        modules = list(rs["modules"])
        if autonomous:
            from sim2real.autonomous import NodeDecides

            onboard = NodeDecides(learning=learning, seed=seed, modules=modules)
        else:
            onboard = OnboardController(learning=learning, seed=seed, modules=modules)
        kwargs["controller"] = onboard
    elif controller is not None:
        kwargs["controller"] = controller
    rigs: list[Any] = []
    pulled: list[Any] = []  # the rule set read back at the end of the episode

    def interface(sim):
        served = sim
        if autonomous:  # the node's steps counted: was one under way when the host judged?
            from sim2real.autonomous import StepCounter

            served = onboard.counter = StepCounter(sim)
        rig = virtual_rig(
            served,
            mode=mode,
            latency_s=latency_ms / 1000.0,
            drop=drop,
            seed=seed,
            log=log,
            ruleset=ruleset,
            engine="firmware" if firmware else "python",
        )
        rigs.append(rig)
        if onboard is not None:
            onboard.attach(rig.robot)
        return onboard.body() if autonomous else rig.robot

    class _HilMetrics(Hook):
        """Adds the run's ``hil`` section and the bus statistics to ``metrics.json``."""

        def on_start(self, info: Any) -> None:
            self.t0 = time.perf_counter()
            self.cycles: list[int] = []

        def on_cycle(self, record: Any) -> None:
            if autonomous:  # judged and rewarded: had the node begun its next step already?
                onboard.judged()
                self.cycles.append(record.obs.cycle)

        def close(self) -> None:
            self.loop_s = time.perf_counter() - self.t0
            if autonomous:  # the node stops deciding (and learning) before anything is read
                from sim2real import CanTimeoutError, NodeError

                with contextlib.suppress(NodeError, CanTimeoutError):  # e.g. after an e-stop
                    onboard.stop()
            if pull is not None:  # the episode's last reward is in: read the rule set back
                pulled.append(rigs[0].robot.pull())

        def abort(self) -> None:  # stopped before its first cycle: nothing to read back
            self.loop_s = time.perf_counter() - self.t0

        def metrics(self) -> dict[str, Any]:
            rig = rigs[0]
            bus = rig.bus_stats()
            loop_s = getattr(self, "loop_s", 0.0)
            bus["frames_per_s_episode"] = round(bus["frames"] / loop_s, 1) if loop_s else None
            return {
                "hil": {
                    "mode": mode,
                    "clock": "node" if autonomous else "host",
                    "autonomous": bool(autonomous),
                    "latency_ms": latency_ms,
                    "drop": drop,
                    "node_id": rig.node.node_id,
                    "onboard": onboard is not None,
                    "engine": ("firmware" if firmware else "python") if onboard else None,
                    "learning": bool(learning) if onboard is not None else None,
                    "ruleset": os.fspath(ruleset) if ruleset is not None else None,
                    "deployed_crc": (
                        f"0x{rig.deployed_crc:08x}" if rig.deployed_crc is not None else None
                    ),
                    "log": os.fspath(log) if log is not None else None,
                    **(
                        {
                            "pulled": pull,
                            "pulled_crc": f"0x{pulled[0].crc:08x}",
                            "pulled_sha256": hashlib.sha256(_pulled_json(pulled[0])).hexdigest(),
                        }
                        if pulled
                        else {}
                    ),
                },
                "timing": {"bus": bus},
                **({"autonomous": self._autonomous(rig, bus["node"])} if autonomous else {}),
            }

        def _autonomous(self, rig: Any, node: dict[str, int]) -> dict[str, Any]:
            """The node's own periods: counts, and the intervals between its steps."""
            seen = set(self.cycles)
            times = [t for t, cycle, _m, _s in rig.node.trace() if cycle in seen]
            gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
            return {
                "periods": node["autonomous_periods"],
                "decisions": node["decisions"],
                "observed": onboard.counts["observed"],
                "unobserved": onboard.counts["unobserved"],
                "busy_at_start": onboard.counts["busy"],
                "overruns": node["overruns"],
                "late_judgements": onboard.counts["late_judgements"],
                "rewards_sent": onboard.counts["rewards_sent"],
                "rewards_taken": node["rewards"],
                "late_rewards": node["late_rewards"],
                "period_s": rig.node.period_s,
                "period_median_s": round(statistics.median(gaps), 5) if gaps else None,
                "period_min_s": round(min(gaps), 5) if gaps else None,
                "period_max_s": round(max(gaps), 5) if gaps else None,
            }

    result = run_episode(
        preset,
        cycles=cycles,
        seed=seed,
        overrides=overrides,
        out_dir=out_dir,
        progress=progress,
        interface=interface,
        hooks=[_HilMetrics()],
        **kwargs,
    )
    if out_dir is not None and log is not None:
        result.files["bus_log"] = os.fspath(log)
    if pull is not None:
        if not pulled:  # the episode stopped before its end
            raise ConfigError("--pull: the episode did not end, nothing was read back")
        from animat.files import write_atomic

        write_atomic(pull, _pulled_json(pulled[0]))
        result.files["pulled"] = pull
    return result


def _pulled_json(p: Any) -> bytes:
    """The pulled rule set as the JSON file ``--pull`` writes (what its sha256 is of)."""
    return (json.dumps(p.ruleset, indent=1) + "\n").encode("utf-8")


def protocol_rates(n: int = 20000) -> dict[str, float]:
    """Frames per second of the protocol alone: cantools encode and strict decode."""
    from sim2real import Protocol

    p = Protocol(1)
    t = time.perf_counter()
    for i in range(n):
        msg = p.encode("MotorCmd", Motor=i & 15, Seq=i & 0xFF, Speed=0)
    enc = n / (time.perf_counter() - t)
    t = time.perf_counter()
    for _ in range(n):
        p.decode(msg)
    dec = n / (time.perf_counter() - t)
    return {"encode_per_s": enc, "decode_per_s": dec}


def deploy_rate(population: int = 300, repeats: int = 5) -> dict[str, float]:
    """Median time to deploy a ``population``-classifier LCS rule set over ISO-TP (lockstep)."""
    import numpy as np

    import robot
    from controllers import LCSConfig, ModuleSpec, build
    from sim2real import deploy, pack_ruleset, virtual_rig

    cfg = LCSConfig(population_size=population)
    light = ModuleSpec("lcs", (("light", 4),))
    rs = build("monolithic", [light], cfg, np.random.default_rng(0)).to_dict()
    blob = pack_ruleset(rs)
    times = []
    with robot.make("light-circle", seed=0) as sim:
        rig = virtual_rig(sim)
        try:
            for _ in range(repeats):
                t = time.perf_counter()
                deploy(blob, rig.host_bus)
                times.append(time.perf_counter() - t)
        finally:
            rig.close()
    t = statistics.median(times)
    return {"deploy_bytes": len(blob), "deploy_s": t}


def bench_hil(
    preset: str = "light-circle",
    cycles: int = 1000,
    repeats: int = 3,
    controller: str = "random",
) -> dict[str, Any]:
    """Interleaved ``animat run`` and ``animat hil`` (lockstep) episodes; medians.

    Returns:
        ``run_cycles_per_s``, ``hil_cycles_per_s``, ``hil_frames_per_s`` (all frames on the
        bus over the episode loop, each logged to a BLF file), ``frames_per_cycle``, the
        slowdown, and the protocol's encode/decode rates.
    """
    from animat.runner import run_episode

    run_rates, hil_rates, frame_rates, per_cycle = [], [], [], []
    for _ in range(repeats):
        r = run_episode(preset, cycles=cycles, seed=0, controller=controller, progress=False)
        run_rates.append(r.metrics["timing"]["cycles_per_s"])
        with tempfile.TemporaryDirectory() as tmp:  # log every frame, as `animat hil` does
            log = os.path.join(tmp, "bus.blf")
            h = run_hil(
                preset, cycles=cycles, seed=0, controller=controller, log=log, progress=False
            )
        hil_rates.append(h.metrics["timing"]["cycles_per_s"])
        bus = h.metrics["timing"]["bus"]
        frame_rates.append(bus["frames_per_s_episode"])
        per_cycle.append(bus["frames"] / cycles)
    rates = protocol_rates()
    rates.update(deploy_rate())
    run_m, hil_m = statistics.median(run_rates), statistics.median(hil_rates)
    return {
        "preset": preset,
        "cycles": cycles,
        "repeats": repeats,
        "controller": controller,
        "run_cycles_per_s": run_m,
        "hil_cycles_per_s": hil_m,
        "slowdown": run_m / hil_m,
        "hil_frames_per_s": statistics.median(frame_rates),
        "frames_per_cycle": statistics.median(per_cycle),
        **rates,
    }


def print_bench(b: dict[str, Any], file: Any = None) -> None:
    """The benchmark as a few lines (on ``file``, default stdout)."""
    file = sys.stdout if file is None else file
    print(
        f"animat hil bench: {b['preset']}, {b['cycles']} cycles x {b['repeats']} repeats "
        f"(medians, controller {b['controller']}, lockstep, virtual bus)",
        file=file,
    )
    print(f"  animat run            {b['run_cycles_per_s']:>9,.0f} cycles/s", file=file)
    print(
        f"  animat hil            {b['hil_cycles_per_s']:>9,.0f} cycles/s   "
        f"({b['slowdown']:.1f}x slower)",
        file=file,
    )
    print(
        f"  bus during hil        {b['hil_frames_per_s']:>9,.0f} frames/s   "
        f"({b['frames_per_cycle']:.2f} frames a cycle, logged)",
        file=file,
    )
    print(
        f"  deploy over ISO-TP    {b['deploy_s'] * 1000:>9,.1f} ms for {b['deploy_bytes']:,} bytes "
        f"({b['deploy_bytes'] / b['deploy_s'] / 1000:,.0f} kB/s, node checks included)",
        file=file,
    )
    print(
        f"  protocol (cantools)   {b['encode_per_s']:>9,.0f} encodes/s, "
        f"{b['decode_per_s']:,.0f} strict decodes/s",
        file=file,
    )


# ----------------------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------------------


def add_hil_parser(sub: Any, add_common: Any) -> None:
    """Register ``animat hil`` on the CLI's subparsers (``add_common``: PRESET, --set, --seed)."""
    p = sub.add_parser(
        "hil",
        help="run an episode through a virtual CAN bus (controller -> CanRobot -> RobotNode -> "
        "SimRobot), logging every frame",
    )
    add_common(p)
    p.add_argument("--cycles", type=int, default=None, help="episode length (default: preset's)")
    p.add_argument(
        "--ruleset",
        default=None,
        metavar="FILE",
        help="deploy this rule set (JSON or binary) over ISO-TP and run it on the node",
    )
    p.add_argument(
        "--learning",
        action="store_true",
        help="with --ruleset: the onboard rule set learns from the rewards (default frozen)",
    )
    p.add_argument(
        "--firmware",
        action="store_true",
        help="with --ruleset: the node runs it in the compiled C runtime (make -C firmware "
        "host), frozen; the same decisions as the Python node",
    )
    p.add_argument(
        "--pull",
        default=None,
        metavar="OUT.json",
        help="with --ruleset: at the end of the episode read the node's rule set back over "
        "ISO-TP (learned strengths included) and write it to OUT.json",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="with --ruleset: deploy a rule set made for another world, inputs or modules "
        "(refused by default; one that reads a message the robot does not send never runs)",
    )
    p.add_argument(
        "--autonomous",
        action="store_true",
        help="with --ruleset, realtime mode (the default then): the node decides by itself "
        "every control period on its own clock; the host only observes, judges and (with "
        "--learning) sends the rewards; --cycles counts the node's periods",
    )
    p.add_argument(
        "--controller",
        default=None,
        help="host-side controller as for `animat run` (default: run's); not with --ruleset",
    )
    p.add_argument(
        "--mode",
        default=None,
        choices=["lockstep", "realtime"],
        help="node timing: lockstep (one period per command, fast; the default) or realtime "
        "(0.1 s a cycle; the default with --autonomous)",
    )
    p.add_argument("--latency-ms", type=float, default=0.0, help="delay of every frame, each way")
    p.add_argument(
        "--drop", type=float, default=0.0, help="probability a frame is lost, each way (seeded)"
    )
    p.add_argument(
        "--log", default=None, metavar="FILE", help="bus log, .blf or .asc (default OUT/bus.blf)"
    )
    p.add_argument("--out", default=None, help="output folder (default runs/PRESET-seedS-hil)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--bench",
        action="store_true",
        help="instead of one episode: time `animat run` against `animat hil` (interleaved)",
    )
    p.add_argument("--repeats", type=int, default=3, help="--bench: repeats (medians)")
    p.set_defaults(func=cmd_hil)


def cmd_hil(args: Any) -> int:
    """``animat hil``: one episode (or ``--bench``); prints a summary line and the files."""
    if args.bench:
        if args.autonomous:
            raise ConfigError("--bench times lockstep episodes; leave out --autonomous")
        if args.repeats < 1:
            raise ConfigError(f"--repeats takes a whole number >= 1, got {args.repeats}")
        print_bench(
            bench_hil(
                args.preset,
                cycles=args.cycles or 1000,
                repeats=args.repeats,
                controller=args.controller or "random",
            )
        )
        return 0
    from sim2real import DeployError, NodeError, PullError

    out = args.out or os.path.join("runs", f"{args.preset}-seed{args.seed}-hil")
    try:
        result = _run_cli(args, out)
    except (DeployError, PullError, NodeError) as exc:
        raise ValueError(str(exc)) from None  # the node's reason, as one line (exit 2)
    return _summary(result)


def _run_cli(args: Any, out: str) -> Any:
    return run_hil(
        args.preset,
        cycles=args.cycles,
        seed=args.seed,
        overrides=args.set,
        controller=args.controller,
        ruleset=args.ruleset,
        learning=args.learning,
        mode=args.mode,
        latency_ms=args.latency_ms,
        drop=args.drop,
        log=args.log,
        out_dir=out,
        progress=None if not args.quiet else False,
        force=args.force,
        firmware=args.firmware,
        pull=args.pull,
        autonomous=args.autonomous,
    )


def _summary(result: Any) -> int:
    m = result.metrics
    perf = m["performance"]
    bus = m["timing"]["bus"]
    hil = m["hil"]
    parts = [
        f"{m['preset']} seed {m['seed']} over CAN ({hil['mode']}, latency {hil['latency_ms']:g} "
        f"ms, drop {hil['drop']:g}): {m['cycles']} cycles, controller {m['controller']}"
    ]
    if hil["onboard"]:
        parts.append(
            f"rule set {hil['deployed_crc']} onboard ({hil['engine']}), learning "
            f"{'on' if hil['learning'] else 'off'}"
        )
    parts.append(f"performance {perf:.3f}" if perf is not None else "performance n/a")
    parts.append(
        f"{m['timing']['cycles_per_s']:,.0f} cycles/s, {bus['frames']} frames "
        f"({bus['host_dropped'] + bus['node_dropped']} dropped, {bus['retries']} retransmitted)"
    )
    print("; ".join(parts))
    if hil.get("autonomous"):
        a = m["autonomous"]
        period = (
            f", period median {a['period_median_s'] * 1000:.1f} ms (max "
            f"{a['period_max_s'] * 1000:.1f} ms)"
            if a["period_median_s"] is not None
            else ""
        )
        print(
            f"timing: the node's clock: {a['periods']} periods decided by the node, "
            f"{a['decisions']} decisions ok, {a['observed']} observed by the host, "
            f"{a['overruns']} missed (overruns), {a['late_judgements']} judged late{period}; "
            f"rewards {a['rewards_taken']} taken, {a['late_rewards']} late"
        )
    if "pulled" in result.files:
        print(f"pulled rule set {hil['pulled_crc']} from the node into {result.files['pulled']}")
    print(f"wrote {', '.join(sorted(result.files.values()))}")
    return 0
