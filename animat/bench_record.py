"""``python -m animat.bench_record``: what recording an episode to rerun costs, side by side.

Runs the same episode (preset, seed, controller, cycles) with and without a
:class:`animat.recording.Recorder`, in interleaved pairs in one process, and reports the
whole ``run_episode`` call (world build, loop, final flush and file finish): medians of the
times, the overhead as the median over the pairs of recorded / plain (robust against the
load of a shared machine drifting), in wall-clock and in process CPU time (which includes
rerun's encoder and writer threads), the recording's size per cycle and, when the
controller reports telemetry, how long its ``telemetry()`` calls took (the controller's
cost, not the recorder's)::

    python -m animat.bench_record                      # light-circle, oracle, 10,000 cycles
    python -m animat.bench_record --controller lcs     # the LCS, with its telemetry
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from collections.abc import Sequence
from typing import Any

from animat.cliparse import OneLineParser, user_errors
from animat.recording import Recorder
from animat.runner import run_episode


class _TimedRecorder(Recorder):
    """A Recorder that also times the controller's ``telemetry()`` calls."""

    telemetry_s = 0.0

    def on_start(self, info) -> None:
        super().on_start(info)
        inner = self._telemetry
        if inner is None:
            return

        def timed():
            t0 = time.perf_counter()
            try:
                return inner()
            finally:
                self.telemetry_s += time.perf_counter() - t0

        self._telemetry = timed


def bench_record(
    preset: str = "light-circle",
    cycles: int = 10_000,
    repeats: int = 7,
    controller: str = "oracle",
    seed: int = 0,
    telemetry: bool = True,
) -> dict[str, Any]:
    """Time episodes with and without recording, interleaved; medians of ``repeats``.

    Args:
        preset: the preset to run.
        cycles: cycles per episode.
        repeats: pairs of runs (plain, recorded); medians are reported.
        controller: the controller spec.
        seed: the seed of every run (all runs are the same episode).
        telemetry: record the controller's telemetry (when it has any).

    Returns:
        ``plain_s``, ``recorded_s`` (medians of whole episodes), ``plain_loop_s``,
        ``recorded_loop_s`` (the loops alone), ``plain_cpu_s``, ``recorded_cpu_s`` (process
        CPU time), ``overhead`` (the median over the pairs of recorded / plain - 1,
        wall-clock), ``cpu_overhead`` (the same in CPU time),
        ``overhead_best`` (the same from the fastest run of each), ``us_per_cycle`` (that
        overhead in microseconds per cycle), ``telemetry_s`` (the
        controller's ``telemetry()`` calls in the recorded run), ``bytes``,
        ``bytes_per_cycle`` and the settings.
    """
    if repeats < 1 or cycles < 1:
        raise ValueError("cycles and repeats must be >= 1")
    plain, recorded, plain_loop, rec_loop, plain_cpu, rec_cpu, tel = [], [], [], [], [], [], []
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
            hooks=[Recorder(path, name=preset, cycles=50, telemetry=telemetry)],
        )
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            r = run_episode(preset, cycles=cycles, seed=seed, controller=controller, progress=False)
            plain.append(time.perf_counter() - t0)
            plain_cpu.append(time.process_time() - c0)
            plain_loop.append(r.metrics["timing"]["loop_s"])
            rec = _TimedRecorder(
                path, name=preset, cycles=cycles, controller=controller, telemetry=telemetry
            )
            c0, t0 = time.process_time(), time.perf_counter()
            r = run_episode(
                preset, cycles=cycles, seed=seed, controller=controller, progress=False, hooks=[rec]
            )
            recorded.append(time.perf_counter() - t0)
            rec_cpu.append(time.process_time() - c0)
            rec_loop.append(r.metrics["timing"]["loop_s"])
            tel.append(rec.telemetry_s)
            size = os.path.getsize(path)
    p, q = statistics.median(plain), statistics.median(recorded)
    pc, qc = statistics.median(plain_cpu), statistics.median(rec_cpu)
    over = statistics.median(b / a for a, b in zip(plain, recorded, strict=True)) - 1.0
    return {
        "preset": preset,
        "controller": controller,
        "cycles": cycles,
        "repeats": repeats,
        "plain_s": p,
        "recorded_s": q,
        "plain_loop_s": statistics.median(plain_loop),
        "recorded_loop_s": statistics.median(rec_loop),
        "plain_cpu_s": pc,
        "recorded_cpu_s": qc,
        "overhead": over,
        "overhead_best": min(recorded) / min(plain) - 1.0,
        "cpu_overhead": statistics.median(b / a for a, b in zip(plain_cpu, rec_cpu, strict=True))
        - 1.0,
        "us_per_cycle": over * p / cycles * 1e6,
        "telemetry_s": statistics.median(tel),
        "bytes": size,
        "bytes_per_cycle": size / cycles,
    }


def print_record(r: dict[str, Any]) -> None:
    """Print :func:`bench_record`'s result as a few aligned lines."""
    n = r["cycles"]
    print(
        f"animat bench record: {r['preset']}, controller {r['controller']}, {n:,} cycles "
        f"x {r['repeats']} pairs (interleaved; medians)"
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
        f"  overhead (median of pairs) {100 * r['overhead']:+6.1f} %   "
        f"({r['us_per_cycle']:.1f} us/cycle; {verdict} the <= 25 % target; best of "
        f"{r['repeats']} each: {100 * r['overhead_best']:+.1f} %)"
    )
    print(
        f"  CPU time                   {r['plain_cpu_s']:7.3f} s -> {r['recorded_cpu_s']:.3f} s "
        f"({100 * r['cpu_overhead']:+.1f} % median of pairs; rerun's writer threads included)"
    )
    if r["telemetry_s"] > 0:
        print(
            f"  of which telemetry()       {r['telemetry_s']:7.3f} s   "
            f"({r['telemetry_s'] / n * 1e6:.1f} us/cycle, the controller's own cost)"
        )
    print(
        f"  recording size             {r['bytes'] / 1e6:7.2f} MB  "
        f"({r['bytes_per_cycle']:.0f} bytes/cycle)"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m animat.bench_record [--preset P] [--cycles N] ...``."""
    parser = OneLineParser(prog="python -m animat.bench_record", description=__doc__)
    parser.add_argument("--preset", default="light-circle")
    parser.add_argument("--cycles", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--controller", default="oracle")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--no-telemetry", action="store_true", help="do not record the controller's telemetry"
    )
    args = parser.parse_args(argv)

    def run() -> int:
        r = bench_record(
            args.preset,
            args.cycles,
            args.repeats,
            args.controller,
            args.seed,
            telemetry=not args.no_telemetry,
        )
        print_record(r)
        return 0

    return user_errors(parser.prog, run)


if __name__ == "__main__":
    raise SystemExit(main())
