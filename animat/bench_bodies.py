"""The two bodies' speed side by side: ``animat run light-circle --no-record`` cycles per
second (the loop's ``timing.cycles_per_s``: scenario, physics, sensing, motor layer, task,
controller, metrics; no files) on the holonomic and the differential-drive body,
interleaved over repeats, medians; with the preset's LCS and with the random controller.

    python -m animat.bench_bodies [--preset light-circle] [--cycles 3000] [--repeats 5]
"""

from __future__ import annotations

import statistics
import sys

from animat.cliparse import OneLineParser, user_errors


def bench(preset: str = "light-circle", cycles: int = 3000, repeats: int = 5) -> dict:
    """Medians of ``cycles_per_s`` per (body, controller)."""
    from animat.runner import run_episode

    rows: dict[str, list[float]] = {}
    for rep in range(repeats):
        for controller in ("lcs", "random"):
            for body in ("holonomic", "diff"):
                r = run_episode(preset, cycles=cycles, seed=rep, controller=controller,
                                overrides=[f"robot.body={body}"], progress=False)  # fmt: skip
                rows.setdefault(f"{body}, {controller}", []).append(
                    r.metrics["timing"]["cycles_per_s"]
                )
    return {"preset": preset, "cycles": cycles, "repeats": repeats,
            "cycles_per_s": {k: statistics.median(v) for k, v in rows.items()},
            "all": rows}  # fmt: skip


def main(argv=None) -> int:
    ap = OneLineParser(prog="python -m animat.bench_bodies", description=__doc__)
    ap.add_argument("--preset", default="light-circle")
    ap.add_argument("--cycles", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    if args.cycles < 1 or args.repeats < 1:
        ap.error("--cycles and --repeats take whole numbers >= 1")

    def run() -> int:
        res = bench(args.preset, args.cycles, args.repeats)
        print(f"{res['preset']}: {res['cycles']} cycles x {res['repeats']} repeats, one "
              "process, recording off (medians, cycles/s)")  # fmt: skip
        for k, v in res["cycles_per_s"].items():
            print(f"  {k:<20} {v:8,.0f}")
        return 0

    return user_errors(ap.prog, run)


if __name__ == "__main__":
    sys.exit(main())
