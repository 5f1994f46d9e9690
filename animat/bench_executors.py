"""What the executors cost: ``animat reproduce --scale S --seeds N`` on one local worker, on
two local workers, and on Ray with two workers, both with a local Ray started and shut down
inside the timing (as ``--executor ray`` without ``--address`` pays for it) and on a Ray
already running (as a cluster is); interleaved, repeated; medians.

    python -m animat.bench_executors [--scale 0.1] [--seeds 2] [--repeats 3] [--json FILE]
                                     [--overhead-only]

It prints each repeat, then the medians, the speed-up of two local workers over one, and
the Ray executor's overheads against the local pool (``ray / local - 1`` at equal workers).
The speed-up and the overheads are medians of the ratios of runs timed back to back in one
repeat. It checks that every executor gave the same results.
"""

from __future__ import annotations

import importlib.util
import statistics
import sys
import tempfile
import time

from animat.cliparse import OneLineParser, user_errors


def _results(res: dict) -> dict:
    """A run's numbers without its timings (which differ from run to run)."""
    return {k: [{f: v for f, v in r.items() if f != "wall_s"} for r in runs]
            for k, runs in res["runs"].items()}  # fmt: skip


def bench(
    scale: float = 0.1,
    seeds: int = 2,
    repeats: int = 3,
    log=sys.stderr,
    overhead_only: bool = False,
) -> dict:
    """Time ``reproduce`` on each executor ``repeats`` times; returns every time and the
    medians (seconds), the speed-up and Ray's overheads.

    Two rounds. First, cold: one local worker, two local workers, and Ray with two workers
    started and shut down inside the timing. Then, with a local Ray already running in this
    process (as a cluster is, once started): two local workers and two Ray workers, so
    that both pay the same running Ray's daemons. ``overhead_only``: two local workers and
    the cold Ray alone, in turn (the overhead target's pair, in less than half the time).
    """
    from animat.executors import wait_for_ray_shutdown
    from animat.reproduce import reproduce

    has_ray = importlib.util.find_spec("ray") is not None
    cold = [("local, 1 worker", "local", 1), ("local, 2 workers", "local", 2)]
    if overhead_only:
        if not has_ray:
            raise ValueError('--overhead-only measures Ray: pip install -e ".[ray]"')
        cold = cold[1:]
    if has_ray:
        cold.append(("ray, 2 workers, started and stopped", "ray", 2))
    warm = [("local, 2 workers, Ray running", "local", 2),
            ("ray, 2 workers, Ray running", "ray", 2)]  # fmt: skip
    times: dict[str, list[float]] = {}
    reference: list[dict] = []
    same = True

    def one_round(systems):
        nonlocal same
        for rep in range(repeats):
            for name, executor, jobs in systems:
                with tempfile.TemporaryDirectory() as out:
                    t0 = time.perf_counter()
                    res = reproduce(seeds, out, jobs, scale, executor=executor, log=None,
                                    heartbeat_s=0)  # fmt: skip
                    # as `animat reproduce` exits: once a Ray it started has shut down
                    # (which it does in the background while the report is written)
                    wait_for_ray_shutdown()
                    wall = time.perf_counter() - t0
                times.setdefault(name, []).append(wall)
                numbers = _results(res)
                if not reference:
                    reference.append(numbers)
                same = same and numbers == reference[0]
                if log is not None:
                    log.write(f"repeat {rep + 1}/{repeats}: {name}: {wall:.1f} s\n")
                    log.flush()

    one_round(cold)
    if has_ray and not overhead_only:
        import ray

        ray.init(address="local", num_cpus=2, include_dashboard=False, configure_logging=False)
        try:
            one_round(warm)
        finally:
            ray.shutdown()
    med = {name: statistics.median(t) for name, t in times.items()}

    def ratios(a: str, b: str) -> list[float]:
        """``a / b`` of each repeat, the two timed back to back."""
        return [x / y for x, y in zip(times[a], times[b], strict=True)]

    def paired(a: str, b: str) -> float:
        """The median of :func:`ratios` (this shared machine's speed drifts by 10-20 % over
        minutes: a ratio of medians mixes those drifts in, a median of paired ratios mostly
        cancels them)."""
        return statistics.median(ratios(a, b))

    out = {"scale": scale, "seeds": seeds, "repeats": repeats, "times_s": times,
           "median_s": med, "identical_results": same}  # fmt: skip
    if not overhead_only:
        out["speedup_2_over_1"] = paired("local, 1 worker", "local, 2 workers")
    if has_ray:
        out["ray_overhead_cold"] = paired(cold[-1][0], "local, 2 workers") - 1
        out["ray_overhead_cold_each"] = [r - 1 for r in ratios(cold[-1][0], "local, 2 workers")]
    if has_ray and not overhead_only:
        out["ray_overhead_running"] = paired(warm[1][0], warm[0][0]) - 1
    return out


def main(argv=None) -> int:
    ap = OneLineParser(prog="python -m animat.bench_executors", description=__doc__)
    ap.add_argument("--scale", type=float, default=0.1, help="reproduce's --scale (0.1)")
    ap.add_argument("--seeds", type=int, default=2, help="reproduce's --seeds (2)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats; medians reported (3)")
    ap.add_argument("--json", default=None, metavar="FILE", help="write every number here")
    ap.add_argument(
        "--overhead-only", action="store_true",
        help="only 2 local workers against a Ray started and stopped, in turn",
    )  # fmt: skip
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats takes a whole number >= 1")
    ap.check_output(args.json)  # before the runs, not after them

    def run() -> int:
        res = bench(args.scale, args.seeds, args.repeats, overhead_only=args.overhead_only)
        print(f"animat reproduce --scale {args.scale:g} --seeds {args.seeds}, median of "
              f"{args.repeats}:")  # fmt: skip
        for name, t in res["median_s"].items():
            print(f"  {name:<36} {t:7.1f} s")
        if "speedup_2_over_1" in res:
            print(f"  speed-up, 2 local workers over 1 (median of paired ratios): "
                  f"{res['speedup_2_over_1']:.2f}x")  # fmt: skip
        if "ray_overhead_cold" in res:
            each = ", ".join(f"{x:+.1%}" for x in res["ray_overhead_cold_each"])
            running = res.get("ray_overhead_running")
            print(
                "  Ray's overhead against the local pool (2 workers, median of paired ratios): "
                f"{res['ray_overhead_cold']:+.1%} starting and stopping a local Ray ({each})"
                + (f", {running:+.1%} on a running one" if running is not None else "")
            )
        else:
            print('  Ray is not installed (pip install -e ".[ray]"): no Ray figure')
        print(
            f"  identical results on every executor: {'yes' if res['identical_results'] else 'NO'}"
        )
        if args.json:
            from animat.files import write_json

            write_json(args.json, res)
        return 0 if res["identical_results"] else 1

    return user_errors(ap.prog, run)


if __name__ == "__main__":
    sys.exit(main())
