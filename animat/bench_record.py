"""Benchmark: what recording an episode to rerun costs (time and bytes), side by side.

Runs the same episode (preset, seed, controller, cycles) with and without a
:class:`animat.recording.Recorder`, interleaved in one process, and reports medians of the
whole ``run_episode`` call (world build, loop, final flush and file finish), the overhead,
and the recording's size per cycle::

    python -m animat.bench_record                      # light-circle, 10,000 cycles
    python -m animat.bench_record --cycles 2000 --repeats 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Sequence
from typing import Any

from animat.recording import Recorder
from animat.runner import run_episode


def bench_record(
    preset: str = "light-circle",
    cycles: int = 10_000,
    repeats: int = 3,
    controller: str = "oracle",
    seed: int = 0,
) -> dict[str, Any]:
    """Time episodes with and without recording, interleaved; medians of ``repeats``.

    Args:
        preset: the preset to run.
        cycles: cycles per episode.
        repeats: pairs of runs (plain, recorded); medians are reported.
        controller: the controller spec.
        seed: the seed of every run (all runs are the same episode).

    Returns:
        ``plain_s``, ``recorded_s`` (medians of whole episodes), ``plain_loop_s``,
        ``recorded_loop_s`` (the loops alone), ``overhead`` (recorded / plain - 1),
        ``us_per_cycle`` (the recording's added time per cycle), ``bytes``,
        ``bytes_per_cycle`` and the settings.
    """
    if repeats < 1 or cycles < 1:
        raise ValueError("cycles and repeats must be >= 1")
    plain, recorded, plain_loop, rec_loop = [], [], [], []
    size = 0
    with tempfile.TemporaryDirectory(prefix="animat-bench-record-") as tmp:
        path = os.path.join(tmp, "episode.rrd")
        # One short warm-up of each, so imports and caches do not count.
        run_episode(preset, cycles=50, seed=seed, controller=controller, progress=False)
        run_episode(
            preset,
            cycles=50,
            seed=seed,
            controller=controller,
            progress=False,
            hooks=[Recorder(path, name=preset, cycles=50)],
        )
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = run_episode(preset, cycles=cycles, seed=seed, controller=controller, progress=False)
            plain.append(time.perf_counter() - t0)
            plain_loop.append(r.metrics["timing"]["loop_s"])
            rec = Recorder(path, name=preset, cycles=cycles, controller=controller)
            t0 = time.perf_counter()
            r = run_episode(
                preset, cycles=cycles, seed=seed, controller=controller, progress=False, hooks=[rec]
            )
            recorded.append(time.perf_counter() - t0)
            rec_loop.append(r.metrics["timing"]["loop_s"])
            size = os.path.getsize(path)
    p, q = statistics.median(plain), statistics.median(recorded)
    return {
        "preset": preset,
        "controller": controller,
        "cycles": cycles,
        "repeats": repeats,
        "plain_s": p,
        "recorded_s": q,
        "plain_loop_s": statistics.median(plain_loop),
        "recorded_loop_s": statistics.median(rec_loop),
        "overhead": q / p - 1.0,
        "us_per_cycle": (q - p) / cycles * 1e6,
        "bytes": size,
        "bytes_per_cycle": size / cycles,
    }


def print_record(r: dict[str, Any]) -> None:
    """Print :func:`bench_record`'s result as a few aligned lines."""
    n = r["cycles"]
    print(
        f"animat bench record: {r['preset']}, controller {r['controller']}, {n:,} cycles "
        f"x {r['repeats']} repeats (medians, interleaved)"
    )
    print(
        f"  episode without recording  {r['plain_s']:7.3f} s   "
        f"({r['plain_s'] / n * 1e6:6.1f} us/cycle; loop {r['plain_loop_s']:.3f} s)"
    )
    print(
        f"  episode with recording     {r['recorded_s']:7.3f} s   "
        f"({r['recorded_s'] / n * 1e6:6.1f} us/cycle; loop {r['recorded_loop_s']:.3f} s)"
    )
    verdict = "meets" if r["overhead"] <= 0.25 else "exceeds"
    print(
        f"  overhead                   {100 * r['overhead']:+6.1f} %   "
        f"({r['us_per_cycle']:.1f} us/cycle; {verdict} the <= 25 % target)"
    )
    print(
        f"  recording size             {r['bytes'] / 1e6:7.2f} MB  "
        f"({r['bytes_per_cycle']:.0f} bytes/cycle)"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m animat.bench_record [--preset P] [--cycles N] ...``."""
    parser = argparse.ArgumentParser(prog="python -m animat.bench_record", description=__doc__)
    parser.add_argument("--preset", default="light-circle")
    parser.add_argument("--cycles", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--controller", default="oracle")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print_record(bench_record(args.preset, args.cycles, args.repeats, args.controller, args.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
