"""The ``animat`` command line.

User mistakes (unknown preset or key, bad values, malformed files) end with one line on
stderr and exit code 2, never a traceback; set ``ANIMAT_DEBUG=1`` to see the traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import sys
from collections.abc import Sequence

from animat.cliparse import OneLineParser, UserError, user_errors


def _parse_place(items: Sequence[str]) -> list[tuple[str, float, float]]:
    out = []
    for item in items:
        name, eq, rest = item.partition("=")
        parts = rest.split(",")
        try:
            if not eq or not name or len(parts) != 2:
                raise ValueError
            x, y = float(parts[0]), float(parts[1])
        except ValueError:
            raise UserError(
                "--place takes NAME=X,Y in metres (for example robot=0,0 or light=1,0), "
                f"got {item!r}"
            ) from None
        out.append((name.strip(), x, y))
    return out


def compact_json(obj) -> str:
    """JSON with indentation, but lists of numbers or strings on one line."""
    text = json.dumps(obj, indent=2)
    return re.sub(
        r"\[\s*([^\[\]{}]*?)\s*\]",
        lambda m: "[" + ", ".join(p.strip() for p in m.group(1).split(",")) + "]",
        text,
    )


def cmd_experiments(args) -> int:
    from animat.presets import PRESETS

    width = max(len(n) for n in PRESETS)
    for p in PRESETS.values():
        print(f"{p.name:<{width}}  {p.cycles:>6} cycles  {p.description}")
    return 0


def cmd_config(args) -> int:
    from animat.runner import resolve_config
    from robot.config import keys, to_dict

    cfg = resolve_config(args.preset, args.set)
    flat = to_dict(cfg)
    if args.format == "toml":
        from animat.configfile import to_toml

        sys.stdout.write(to_toml(flat, args.preset))
        return 0
    if args.format == "json":
        print(json.dumps(flat, indent=2))
        return 0
    for key in keys(cfg):
        value = flat
        for part in key.split("."):
            value = value[part]
        print(f"{key} = {json.dumps(value)}")
    return 0


def cmd_run(args) -> int:
    from animat.interrupts import check
    from animat.runner import check_run_folder, run_episode

    check()  # a signal during the imports stops the run here (signals wait: hold_signals)

    out = args.out or os.path.join("runs", f"{args.preset}-seed{args.seed}")
    hooks = []
    if args.record and args.no_record:
        raise UserError("--record FILE.rrd and --no-record exclude each other; pick one")
    check_run_folder(out)  # before any work: a folder it may write (a run owns its folder)
    if not args.no_record:
        from animat.presets import get_preset
        from animat.recording import Recorder

        n = get_preset(args.preset).cycles if args.cycles is None else args.cycles
        path = args.record or os.path.join(out, "episode.rrd")
        spec = args.controller or "lcs"
        hooks.append(Recorder(path, name=args.preset, cycles=n, controller=spec))
    if args.frozen and args.ruleset is None:
        raise UserError("--frozen evaluates a rule set: add --ruleset FILE")
    if args.force and args.ruleset is None:
        raise UserError("--force is for --ruleset (run a rule set made for another world)")
    if args.ruleset is not None and args.controller not in (None, "lcs"):
        raise UserError("--ruleset is the controller's start: leave out --controller")
    result = run_episode(
        args.preset,
        cycles=args.cycles,
        seed=args.seed,
        overrides=args.set,
        controller=args.controller or "lcs",
        out_dir=out,
        progress=None if not args.quiet else False,
        hooks=hooks,
        ruleset=args.ruleset,
        frozen=args.frozen,
        force=args.force,
    )
    if hooks:
        result.files["recording"] = hooks[0].path
    from animat.runner import performance_ratio

    m = result.metrics
    perf = m["performance"]
    parts = [f"{m['preset']} seed {m['seed']}: {m['cycles']} cycles, controller {m['controller']}"]
    if "started_from" in m:
        how = "frozen" if m["started_from"]["frozen"] else "training on"
        parts[0] += f" ({how} from {m['started_from'].get('path', 'a rule set')})"
    parts.append(f"performance {perf:.3f}" if perf is not None else "performance n/a")
    ratio = performance_ratio(m)
    if ratio is not None:
        parts.append(f"ceiling {m['ceiling']:.3f} (performance / ceiling {ratio:.3f})")
    beh = ", ".join(
        f"{k} {v:.3f}"
        for k, v in m["behaviours"].items()
        if v is not None and len(m["behaviours"]) > 1
    )
    if beh:
        parts.append(beh)
    if "mean_distance_first_100" in m:
        parts.append(
            f"distance first/last 100: {m['mean_distance_first_100']:.3f}/"
            f"{m['mean_distance_last_100']:.3f} m"
        )
    if "danger_rate" in m:
        parts.append(f"danger rate {m['danger_rate']:.3f}")
    parts.append(f"{m['timing']['cycles_per_s']:,.0f} cycles/s")
    print("; ".join(parts))
    print(f"wrote {', '.join(sorted(result.files.values()))}")
    return 0


def cmd_view(args) -> int:
    import warnings

    # the reader's warnings about an old or damaged file would add lines to the one line
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=r"rerun(\.|$)")
        return _view(args)


def _view(args) -> int:
    from animat import viewer

    if args.web:
        return viewer.serve_web(
            args.recording,
            port=viewer.WEB_PORT if args.port is None else args.port,
            grpc_port=viewer.GRPC_PORT if args.grpc_port is None else args.grpc_port,
            bind=args.bind,
        )
    if args.port is not None or args.bind != viewer.LOOPBACK:
        raise UserError("--port and --bind are for the web viewer: add --web")
    return viewer.view_native(args.recording, port=args.grpc_port)


def cmd_replay(args) -> int:
    from animat.recording import replay

    path, n = replay(args.run_dir, args.out)
    print(f"replayed {n} cycles of {args.run_dir}; wrote {path}")
    return 0


def cmd_sense(args) -> int:
    from animat.runner import resolve_config
    from robot.sim import SimRobot

    cfg = resolve_config(args.preset, args.set)
    places = _parse_place(args.place)
    with SimRobot(cfg, seed=args.seed) as robot:
        obs = robot.observe()
        for name, x, y in places:
            obs = robot.set_position(name, x, y)
        report = {
            "preset": args.preset,
            "positions": {n: [round(v, 4) for v in robot.get_position(n)] for n in robot.names()},
            "raw": {k: [round(float(v), 6) for v in vals] for k, vals in obs.raw.items()},
            "messages": {k: obs.message_text(k) for k in obs.messages},
        }
        if obs.internal:
            report["internal"] = obs.internal
    print(compact_json(report))
    return 0


def cmd_reproduce(args) -> int:
    from animat.reproduce import reproduce

    only = [k for part in args.only for k in part.split(",") if k] or None
    res = reproduce(
        args.seeds, args.out, args.jobs, args.scale, only,
        executor=args.executor, address=args.address, heartbeat_s=args.heartbeat,
    )  # fmt: skip
    ok = sum(1 for c in res["claims"] if c["reproduces"])
    print(
        f"{ok}/{len(res['claims'])} claims reproduce; wrote {args.out}/report.md, "
        f"{args.out}/results.json and figures ({res['meta']['wall_s']:.0f} s)"
    )
    for c in res["claims"]:
        print(f"  {c['verdict']:<12}  {c['id']}: {c['ours']}")
    return 0


def cmd_sweep(args) -> int:
    from animat.sweep import sweep

    if any(not g.strip() for g in args.grid):
        raise UserError('an empty --grid: give it "KEY=V1,V2", e.g. "lcs.population_size=200,300"')
    res = sweep(
        args.preset, ";".join(args.grid), args.seeds, args.out, first_seed=args.first_seed,
        cycles=args.cycles, overrides=args.set, executor=args.executor, address=args.address,
        jobs=args.jobs, heartbeat_s=args.heartbeat,
    )  # fmt: skip
    print(
        f"{len(res['runs'])} runs in {res['meta']['wall_s']:.0f} s; wrote {args.out}/results.json, "
        f"{args.out}/table.md and {args.out}/sweep.png"
    )
    return 0


def cmd_transfer(args) -> int:
    from animat.transfer import against_line, load_grid, summary_line, transfer

    if args.show_grid:
        print(json.dumps(load_grid(args.grid), indent=1))
        return 0
    if args.ruleset is None or args.preset is None:
        raise UserError("transfer takes RULESET --preset PRESET (or --show-grid)")
    res = transfer(
        args.ruleset, args.preset, args.grid, args.seeds, args.out, first_seed=args.first_seed,
        cycles=args.cycles, overrides=args.set, jobs=args.jobs, executor=args.executor,
        address=args.address, heartbeat_s=args.heartbeat, against=args.against,
    )  # fmt: skip
    print(summary_line(res))
    if "against" in res:
        print(against_line(res))
    print(f"wrote {args.out}/report.md, {args.out}/results.json and {args.out}/transfer.png")
    return 0


def cmd_bench(args) -> int:
    if args.what == "sim":
        from animat.bench import bench_sim, print_sim
        from animat.cliparse import check_output_file

        check_output_file(args.json)  # before the runs (lcs and learners check their own)
        res = bench_sim(cycles=args.cycles, repeats=args.repeats)
        print_sim(res)
        if args.json:
            from animat.files import write_json

            write_json(args.json, res)
            print(f"wrote {args.json}")
        return 0
    if args.what == "lcs":
        try:
            from animat.bench_lcs import main as lcs_main
        except ImportError:
            raise UserError("the LCS benchmark is not available in this build") from None
        return lcs_main([*(["--quick"] if args.quick else []),
                         *(["--json", args.json] if args.json else [])])  # fmt: skip
    if args.what == "learners":
        from animat.bench_learners import run_cli

        return run_cli(args)
    raise UserError(f"unknown benchmark {args.what!r}")


def add_executor_args(p) -> None:
    """``--executor``, ``--address`` and ``--heartbeat`` (``reproduce`` and ``sweep``)."""
    p.add_argument(
        "--executor",
        choices=["local", "ray"],
        default="local",
        help="local: a process pool on this machine (default); ray: Ray workers (pip install "
        '-e ".[ray]"), a local Ray or the cluster at --address',
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --executor ray: the cluster to join (e.g. ray://head:10001; default "
        "RAY_ADDRESS, else a local Ray on this machine's cores)",
    )
    p.add_argument(
        "--heartbeat",
        type=float,
        default=30.0,
        metavar="S",
        help="seconds between two progress lines while runs go on (cycles done; 0: none)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="animat",
        description="Learning classifier systems on a simulated MuJoCo robot "
        "(Dorigo & Schnepf 1993), with a CAN path to hardware.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    parser.commands = sub.choices  # name -> the command's parser

    p = sub.add_parser("experiments", help="list the presets")
    p.set_defaults(func=cmd_experiments)

    def add_common(p, seed=True):
        p.add_argument("preset", help="a preset name (see `animat experiments`)")
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override a config field, e.g. --set light.radius=0.8 (repeatable; "
            "`animat config PRESET` lists the keys)",
        )
        p.add_argument(
            "--config",
            default=None,
            metavar="FILE",
            help="a config file (.toml or .json, e.g. from `animat config PRESET --format "
            "toml`, or a run's metrics.json): its keys replace the preset's; --set wins",
        )
        if seed:
            p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")

    p = sub.add_parser("config", help="print a preset's resolved config, key by key")
    add_common(p, seed=False)
    p.add_argument(
        "--format",
        choices=["keys", "toml", "json"],
        default="keys",
        help="keys: one `key = value` line each (default); toml or json: a config file for "
        "--config",
    )
    p.set_defaults(func=cmd_config)

    p = sub.add_parser("run", help="run one headless episode and write its files")
    add_common(p)
    p.add_argument("--cycles", type=int, default=None, help="episode length (default: preset's)")
    p.add_argument(
        "--controller",
        default=None,
        help="lcs (the preset's learning classifier systems; default), random, oracle "
        "(hand-written reference policy) or fixed:BITS (e.g. fixed:0101 moves east)",
    )
    p.add_argument(
        "--ruleset",
        default=None,
        metavar="FILE",
        help="start from this rule set (a run's ruleset.json, or a binary) and go on "
        "training it; with --frozen only evaluate it",
    )
    p.add_argument(
        "--frozen", action="store_true", help="with --ruleset: no learning (evaluate the rules)"
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="with --ruleset: run a rule set made for another world with the same inputs",
    )
    p.add_argument("--out", default=None, help="output folder (default runs/PRESET-seedS)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE.rrd",
        help="write the rerun recording here (default: OUT/episode.rrd)",
    )
    p.add_argument("--no-record", action="store_true", help="do not write a rerun recording")
    # Signals wait for the run's safe points: between two cycles, after the files.
    p.set_defaults(func=cmd_run, hold_signals=True)

    p = sub.add_parser("view", help="open a rerun recording (native viewer, or --web)")
    p.add_argument("recording", metavar="FILE.rrd", help="a recording, e.g. runs/X/episode.rrd")
    p.add_argument(
        "--web", action="store_true", help="serve the web viewer instead (prints the address)"
    )
    p.add_argument("--port", type=int, default=None, help="web viewer HTTP port (default 9090)")
    p.add_argument(
        "--grpc-port", type=int, default=None, help="the viewer's gRPC port (default 9876)"
    )
    p.add_argument(
        "--bind",
        default="127.0.0.1",
        metavar="ADDR",
        help="address the web viewer and its gRPC server listen on (default 127.0.0.1: this "
        "machine only; 0.0.0.0 exposes them on every interface)",
    )
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("replay", help="re-create a rerun recording from a finished run's files")
    p.add_argument("run_dir", metavar="RUN_DIR", help="the folder `animat run` wrote")
    p.add_argument(
        "-o", "--out", default=None, metavar="FILE.rrd", help="default RUN_DIR/replay.rrd"
    )
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("sense", help="print what the robot senses (raw readings and messages)")
    add_common(p)
    p.add_argument(
        "--place",
        action="append",
        default=[],
        metavar="NAME=X,Y",
        help="place the robot or a source first, e.g. --place robot=0,0 --place light=1,0",
    )
    p.set_defaults(func=cmd_sense)

    p = sub.add_parser(
        "reproduce", help="run every experiment of the paper over several seeds; write a report"
    )
    p.add_argument("--seeds", type=int, default=5, help="seeds per experiment (default 5)")
    p.add_argument("--out", default="reproduce", help="output folder (default reproduce/)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="shorten every experiment to this fraction of its cycles (quick looks, CI)",
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="KEYS",
        help="run only these experiments (comma-separated keys, e.g. light-circle,heat-light)",
    )
    add_executor_args(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser(
        "sweep", help="run a preset over a grid of settings and seeds; write a table and a plot"
    )
    add_common(p, seed=False)
    p.add_argument(
        "--grid",
        required=True,
        action="append",
        metavar="GRID",
        help='KEY=V1,V2;KEY=V1,V2: every combination runs, e.g. "lcs.population_size=200,300" '
        "(a list value in brackets: arch.excitation_levels=[0,0.3,0.6,1],[0,0.5,0.8,1]); "
        "repeatable: the axes of every --grid are combined",
    )
    p.add_argument("--seeds", type=int, default=2, help="seeds per grid point (default 2)")
    p.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    p.add_argument("--cycles", type=int, default=None, help="episode length (default: preset's)")
    p.add_argument("--out", default="sweep", help="output folder (default sweep/)")
    p.add_argument("--jobs", type=int, default=None, help="workers (default: cores, or cluster)")
    add_executor_args(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser(
        "transfer",
        help="evaluate a frozen rule set over a grid of perturbed worlds and both bodies",
    )
    p.add_argument("ruleset", nargs="?", metavar="RULESET", help="a rule set (JSON or binary)")
    p.add_argument("--preset", default=None, help="the preset to evaluate it on")
    p.add_argument(
        "--grid",
        default="default",
        metavar="default|FILE.json",
        help="the perturbation grid (default: the built-in one; --show-grid prints it)",
    )
    p.add_argument("--show-grid", action="store_true", help="print the grid as JSON and stop")
    p.add_argument("--seeds", type=int, default=5, help="seeds per grid point (default 5)")
    p.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    p.add_argument("--cycles", type=int, default=None, help="episode length (default: preset's)")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a config field for every point (repeatable)",
    )  # fmt: skip
    p.add_argument("--jobs", type=int, default=None, help="workers (default: cores)")
    p.add_argument("--out", default="transfer", help="output folder (default transfer/)")
    p.add_argument(
        "--against", default=None, metavar="RESULTS",
        help="another rule set's results.json (or its folder) over the same grid, seeds and "
        "cycles: count the points where this one scores at least as well",
    )  # fmt: skip
    add_executor_args(p)
    p.set_defaults(func=cmd_transfer)

    p = sub.add_parser(
        "bench",
        help="benchmarks: sim (cycle overhead), lcs (the learners on the multiplexer), "
        "learners (both kinds in every architecture beside xcsf)",
    )
    p.add_argument("what", choices=["sim", "lcs", "learners"], help="what to benchmark")
    p.add_argument("--cycles", type=int, default=3000, help="cycles per repeat (sim)")
    p.add_argument("--repeats", type=int, default=5, help="repeats; medians are reported (sim)")
    p.add_argument("--quick", action="store_true", help="short run (lcs)")
    from animat.bench_learners import add_arguments

    add_arguments(p)
    p.set_defaults(func=cmd_bench)

    from animat.decide import add_decide_parser
    from animat.export import add_export_parser
    from animat.hil import add_hil_parser
    from animat.plot import add_plot_parser

    add_export_parser(sub)
    add_decide_parser(sub)
    add_hil_parser(sub, add_common)
    add_plot_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns its exit status (0, 2 for a user's mistake, 130 after a
    Ctrl-C, 143 after SIGTERM).

    SIGINT and SIGTERM stop the command at a safe point (:mod:`animat.interrupts`); a signal
    that arrives after the command's work is done still makes the status 130 or 143, never
    0. Called as the program (``argv`` None), the last instants, after the status is known,
    leave a signal its default action (the process ends by it: the shell says 130 or 143).
    """
    from animat.interrupts import Guard, exit_status

    guard = Guard()
    guard.install()
    guard.depth += 1  # until the command runs: no import is interrupted halfway
    code, stopped = 1, False
    try:
        try:
            code = _command(argv, guard)
        finally:
            guard.depth += 1  # from here a signal is only noted; the status tells it
    except KeyboardInterrupt as exc:  # a Ctrl-C or SIGTERM (interrupts.Terminated)
        code, stopped = exit_status(exc), True
    except BrokenPipeError:  # stdout's reader went away (`animat sense ... | head`)
        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # the final flush must not fail again
        code = 141  # 128 + SIGPIPE, what a shell reports for a writer whose pipe closed
    except BaseException:
        if guard.signum is None:
            raise
        # what the interrupt broke on its way (an extension module's import turns it into
        # an ImportError): the interrupt is the news
        code, stopped = 128 + int(guard.signum), True
    finally:
        if argv is None:
            with contextlib.suppress(OSError, ValueError):
                sys.stdout.flush()
                sys.stderr.flush()
        guard.uninstall(default=argv is None)
    if guard.signum is not None:  # raised above, or noted after the command's work
        code, stopped = 128 + int(guard.signum), True
    if stopped:
        what = "terminated (SIGTERM)" if code == 143 else "interrupted"
        print(f"animat: {what}; the files written so far are complete", file=sys.stderr)
    return code


def _command(argv: Sequence[str] | None, guard) -> int:
    """Parse ``argv`` and run the command; a user's mistake becomes one line and 2.

    Signals wait while the arguments are parsed (and the modules that takes imported); a
    command that ``hold_signals`` (``run``) keeps them waiting for its own safe points, the
    others take them at once."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # named by the command's parser, whose help lists what it takes
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    if not getattr(args, "hold_signals", False):
        guard.depth -= 1
        guard.check()

    def run() -> int:
        if getattr(args, "config", None) is not None:  # a config file's keys, then --set's
            from animat.configfile import config_file_assignments

            args.set = [*config_file_assignments(args.config), *args.set]
        return int(args.func(args) or 0)

    return user_errors("animat", run)


if __name__ == "__main__":
    sys.exit(main())
