"""Speed of the learning classifier system (``animat bench lcs``).

Two figures, each the median of several repeats, for every available backend (numba and
numpy; both compute identical results, see :mod:`controllers._kernels`):

(a) 6-multiplexer learning steps per second, population 400, stimulus-response
    (``message_list_size=1``), GA every 50 steps: one step is ``step`` + ``reward`` on a
    random 6-bit input, the loop included. The accuracy over the last 2,000 steps of each
    run is reported with it.
(b) Full cycles per second, population 300, 4-bit conditions and actions, message list 8
    (internal messages on), GA every 50 cycles: match, auction, effector choice, internal
    winners, bucket brigade, reward, GA, covering when it fires. The environment posts one
    random 4-bit message per cycle and pays +1 when the action equals it, -1 otherwise.

numba's compile time is excluded: every backend is warmed up (a short run that compiles or
loads the cached kernels) before the timed runs, and only the step loop is timed.

Run ``python -m animat.bench_lcs`` (``--quick`` for a short run).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

from controllers import _kernels
from controllers.lcs import ClassifierSystem, LCSConfig


def multiplexer6(x: int) -> int:
    """The 6-multiplexer: the two high bits address one of the four low bits (MSB first)."""
    return (x >> (3 - (x >> 4))) & 1


#: The 6-multiplexer LCS of the benchmark and the acceptance tests (Wilson's test bed).
MUX_CONFIG = LCSConfig(
    condition_bits=6,
    action_bits=1,
    population_size=400,
    message_list_size=1,
    n_conditions=2,
    ga_period=50,
    ga_replace=10,
)


def _mux_run(backend: str, seed: int, steps: int) -> tuple[float, float]:
    lcs = ClassifierSystem(MUX_CONFIG, rng=np.random.default_rng(seed), backend=backend)
    xs = np.random.default_rng(seed + 10_000).integers(64, size=steps).tolist()
    answers = [multiplexer6(x) for x in xs]
    right = 0
    tail = max(0, steps - 2000)
    step, reward = lcs.step, lcs.reward
    t0 = time.perf_counter()
    for k in range(steps):
        ok = step([xs[k]]) == answers[k]
        reward(1.0 if ok else 0.0)
        if ok and k >= tail:
            right += 1
    dt = time.perf_counter() - t0
    return steps / dt, right / (steps - tail)


def _cycle_run(backend: str, seed: int, cycles: int) -> tuple[float, float]:
    cfg = LCSConfig(
        condition_bits=4,
        action_bits=4,
        population_size=300,
        message_list_size=8,
        ga_period=50,
        ga_replace=10,
    )
    lcs = ClassifierSystem(cfg, rng=np.random.default_rng(seed), backend=backend)
    msgs = np.random.default_rng(seed + 20_000).integers(16, size=cycles).tolist()
    step, reward = lcs.step, lcs.reward
    covers0 = lcs.n_covered
    t0 = time.perf_counter()
    for k in range(cycles):
        m = msgs[k]
        reward(1.0 if step([m]) == m else -1.0)
    dt = time.perf_counter() - t0
    return cycles / dt, (lcs.n_covered - covers0) / cycles


def bench_lcs(quick: bool = False, backends: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Measure (a) multiplexer learning steps/s and (b) full cycles/s, per backend.

    Args:
        quick: Fewer and shorter repeats (a smoke run, noisier figures).
        backends: Backends to measure; default every available one (numba first).

    Returns:
        ``{backend: {"mux_steps_per_s", "mux_steps_per_s_runs", "mux_accuracy_last2000",
        "cycles_per_s", "cycles_per_s_runs", "cover_rate"}, "settings": {...}}``; the
        ``*_per_s`` figures are medians over the repeats.
    """
    if backends is None:
        backends = ("numba", "numpy") if _kernels.numba_available() else ("numpy",)
    out: dict[str, Any] = {}
    repeats = 3 if quick else 5
    for backend in backends:
        # quick: short runs (the numpy backend shorter still); full: the same length for both
        fast = backend == "numba"
        mux_steps = (5_000 if fast else 2_000) if quick else 20_000
        cyc = (5_000 if fast else 1_000) if quick else 20_000
        _mux_run(backend, 999, 500)  # warm-up: compile / load the kernels, fill caches
        _cycle_run(backend, 999, 500)
        mux = [_mux_run(backend, seed, mux_steps) for seed in range(repeats)]
        cyc_runs = [_cycle_run(backend, seed, cyc) for seed in range(repeats)]
        out[backend] = {
            "mux_steps_per_s": statistics.median(r[0] for r in mux),
            "mux_steps_per_s_runs": [r[0] for r in mux],
            "mux_accuracy_last2000": [r[1] for r in mux],
            "mux_steps": mux_steps,
            "cycles_per_s": statistics.median(r[0] for r in cyc_runs),
            "cycles_per_s_runs": [r[0] for r in cyc_runs],
            "cover_rate": statistics.median(r[1] for r in cyc_runs),
            "cycles": cyc,
        }
    out["settings"] = {"repeats": repeats, "quick": quick}
    return out


def learning_curve(seeds: int = 5, steps: int = 20_000, window: int = 1_000) -> np.ndarray:
    """Multiplexer accuracy per window of steps, one row per seed (the acceptance run).

    Returns:
        Array of shape ``(seeds, steps // window)``.
    """
    rows = []
    for seed in range(seeds):
        lcs = ClassifierSystem(MUX_CONFIG, rng=np.random.default_rng(seed))
        xs = np.random.default_rng(seed + 10_000).integers(64, size=steps).tolist()
        right = np.zeros(steps)
        for k, x in enumerate(xs):
            ok = lcs.step([x]) == multiplexer6(x)
            lcs.reward(1.0 if ok else 0.0)
            right[k] = ok
        rows.append(right[: steps // window * window].reshape(-1, window).mean(axis=1))
    return np.array(rows)


def main(argv: list[str] | None = None, *, quick: bool | None = None) -> int:
    """Print the speed table (and, with ``--curve``, the multiplexer learning curve).

    Args:
        argv: Command-line arguments (``--quick``, ``--curve``, ``--png FILE``); None reads
            ``sys.argv`` unless ``quick`` is given.
        quick: When given (the ``animat bench lcs`` CLI), run with this setting and parse no
            command line.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer, shorter repeats")
    ap.add_argument("--curve", action="store_true", help="also print the 5-seed learning curve")
    ap.add_argument("--png", default=None, help="write the learning curve to this PNG file")
    args = ap.parse_args([] if argv is None and quick is not None else argv)
    if quick is not None:
        args.quick = quick
    res = bench_lcs(quick=args.quick)
    print(f"LCS speed (medians of {res['settings']['repeats']} repeats)")
    print(f"{'backend':8s} {'(a) mux steps/s':>16s} {'mux acc':>8s} {'(b) cycles/s':>13s}"
          f" {'cover/cycle':>12s}")  # fmt: skip
    for name, r in res.items():
        if name == "settings":
            continue
        acc = statistics.mean(r["mux_accuracy_last2000"])
        print(f"{name:8s} {r['mux_steps_per_s']:16,.0f} {acc:8.3f} {r['cycles_per_s']:13,.0f}"
              f" {r['cover_rate']:12.4f}")  # fmt: skip
    if args.curve or args.png:
        curve = learning_curve()
        print("\n6-multiplexer accuracy per 1,000 steps (rows: seeds 0-4)")
        for seed, row in enumerate(curve):
            print(f"seed {seed}: " + " ".join(f"{v:.2f}" for v in row))
        print("mean:   " + " ".join(f"{v:.2f}" for v in curve.mean(axis=0)))
        print("last 2,000 steps per seed:", [f"{v:.4f}" for v in curve[:, -2:].mean(axis=1)])
        if args.png:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(6, 3.5))
            x = (np.arange(curve.shape[1]) + 1) * 1000
            for seed, row in enumerate(curve):
                ax.plot(x, row, lw=0.8, alpha=0.6, label=f"seed {seed}")
            ax.plot(x, curve.mean(axis=0), "k", lw=2, label="mean")
            ax.set_xlabel("step")
            ax.set_ylabel("accuracy per 1,000 steps")
            ax.set_title("LCS on the 6-multiplexer (population 400)")
            ax.set_ylim(0.4, 1.01)
            ax.legend(fontsize=7)
            fig.tight_layout()
            fig.savefig(args.png, dpi=120)
            print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
