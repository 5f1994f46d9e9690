"""``animat bench lcs``: the learners' speed and accuracy on the multiplexer, beside xcsf.

Three figures, each the median of several repeats, for every available backend (numba and
numpy; both compute identical results, see :mod:`controllers._kernels` and
:mod:`controllers._xcs_kernels`):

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

(c) The accuracy learner (XCS, :mod:`controllers.xcs`) beside the GPL-3 library xcsf
    (Preen et al., ``pip install xcsf``; optional, imported only inside
    :func:`bench_xcs`) on the 6-multiplexer (population 400, 20,000 learning steps) and the
    11-multiplexer (population 800, 30,000 learning steps): learning steps per second
    (one ``step`` + one ``reward`` from Python on a random input, payoff 1000 for the right
    action and 0 otherwise, the loop included; single-threaded) and the accuracy with
    learning off on 2,000 fresh random inputs after the learning steps, per system. When
    xcsf is not importable the output says so and its column is skipped.

xcsf is configured as the same plain XCS (:func:`xcsf_params`): ternary conditions (one bit
per input, ``p_dontcare`` = ``p_hash`` = 0.33), integer actions, constant predictions,
``pop_size`` = N, ``e0`` = ``epsilon_0 * payoff_range`` = 10, ``alpha`` 0.1, ``nu`` 5,
``beta`` 0.2, ``delta`` 0.1, ``theta_del`` 20, ``theta_sub`` 20, set (action-set) and EA
(GA) subsumption on, ``init_fitness`` 0.01, ``init_error`` 0, tournament selection with
``select_size`` 0.4, ``theta_ea`` 25, ``lambda`` 2, ``p_crossover`` 0.8, ``err_reduc`` 0.25,
``fit_reduc`` 0.1, ``p_explore`` = ``p_explr`` = 1.0, ``omp_num_threads`` 1, no initial
population, compaction off and ``m_probation`` out of reach (so nothing but the vote deletes).
Every learning step is an xcsf explore step (``decision(state, True)``,
``update(reward, True)``: the EA may run on every step, as ours); the test uses
``decision(state, False)``. Ours uses :data:`XCS_MUX6` / :data:`XCS_MUX11`: the
:class:`~controllers.xcs_config.XCSConfig` defaults (uniform crossover, like xcsf's only
ternary crossover) with the problem's widths and N. Differences that remain: xcsf's
ternary mutation rate self-adapts (there is no fixed-rate option) and is not restricted to
the niche, its covering classifiers start with the match set's size as their action-set
estimate, and its GA subsumption falls back to any subsumer in the set (B&W and ours: the
parents only).

Run ``python -m animat.bench_lcs`` (``--quick`` for a short run, ``--json FILE`` to write the
result, ``--curve`` / ``--xcs-curve`` for the learning curves).
"""

from __future__ import annotations

import importlib.metadata
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from animat.cliparse import OneLineParser
from animat.files import save_figure, write_json
from controllers import _kernels, _xcs_kernels
from controllers.lcs import ClassifierSystem
from controllers.lcs_config import LCSConfig
from controllers.xcs import XCSClassifierSystem
from controllers.xcs_config import XCSConfig


def multiplexer(address_bits: int) -> Callable[[int], int]:
    """The ``k + 2**k``-multiplexer on an int (MSB first): the ``k`` high bits address one
    of the ``2**k`` low bits. ``multiplexer(2)`` is the 6-, ``multiplexer(3)`` the
    11-multiplexer."""
    width = 1 << address_bits

    def mux(x: int) -> int:
        return (x >> (width - 1 - (x >> width))) & 1

    return mux


#: The 6-multiplexer: the two high bits address one of the four low bits (MSB first).
multiplexer6 = multiplexer(2)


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


# ----------------------------------------------------------------------------------------
# (c) the accuracy learner beside xcsf
# ----------------------------------------------------------------------------------------


#: The XCS multiplexer problems: address bits, population size N, learning steps.
MUX_PROBLEMS: dict[str, tuple[int, int, int]] = {
    "mux6": (2, 400, 20_000),
    "mux11": (3, 800, 30_000),
}
#: Payoff for the right and for the wrong action.
MUX_PAYOFF = (1000.0, 0.0)
#: Fresh random inputs of the accuracy test (learning off).
TEST_INPUTS = 2_000


def xcs_mux_config(problem: str, **overrides: Any) -> XCSConfig:
    """The XCS of a multiplexer problem: the :class:`XCSConfig` defaults, the problem's
    widths and N, and any field overrides."""
    k, n, _ = MUX_PROBLEMS[problem]
    return XCSConfig(
        **{"condition_bits": k + (1 << k), "action_bits": 1, "population_size": n, **overrides}
    )


#: The benchmark's XCS on the 6- and the 11-multiplexer (the defaults, widths, N).
XCS_MUX6 = xcs_mux_config("mux6")
XCS_MUX11 = xcs_mux_config("mux11")


def xcsf_params(cfg: XCSConfig, seed: int) -> dict[str, Any]:
    """xcsf's parameters for the same plain XCS as ``cfg`` (see the module docstring)."""
    return {
        "x_dim": cfg.condition_bits,
        "y_dim": 1,
        "n_actions": cfg.actions_used,
        "omp_num_threads": 1,
        "random_state": seed,
        "pop_size": cfg.population_size,
        "pop_init": False,
        "loss_func": "mae",
        "gamma": cfg.gamma,
        "teletransportation": 1,
        "p_explore": cfg.p_explr,
        "set_subsumption": cfg.do_as_subsumption,
        "theta_sub": cfg.theta_sub,
        "e0": cfg.error_threshold,
        "alpha": cfg.alpha,
        "nu": cfg.nu,
        "beta": cfg.beta,
        "delta": cfg.delta,
        "theta_del": cfg.theta_del,
        "init_fitness": cfg.fitness_init,
        "init_error": cfg.error_init,
        "m_probation": 2**31 - 1,
        "stateful": False,
        "compaction": False,
        "ea": {
            "select_type": cfg.selection,
            "select_size": cfg.tau,
            "theta_ea": cfg.theta_ga,
            "lambda": 2,
            "p_crossover": cfg.chi,
            "err_reduc": 0.25,
            "fit_reduc": 0.1,
            "subsumption": cfg.do_ga_subsumption,
            "pred_reset": False,
        },
        "condition": {"type": "ternary", "args": {"bits": 1, "p_dontcare": cfg.p_hash}},
        "action": {"type": "integer"},
        "prediction": {"type": "constant"},
    }


def _mux_inputs(
    cfg: XCSConfig, seed: int, steps: int
) -> tuple[list[int], list[int], list[int], list[int]]:
    """Learning inputs and answers, test inputs and answers, of one repeat."""
    mux = multiplexer(next(k for k in range(1, 6) if k + (1 << k) == cfg.condition_bits))
    top = 1 << cfg.condition_bits
    xs = np.random.default_rng(seed + 10_000).integers(top, size=steps).tolist()
    ts = np.random.default_rng(seed + 20_000).integers(top, size=TEST_INPUTS).tolist()
    return xs, [mux(x) for x in xs], ts, [mux(x) for x in ts]


def _xcs_run(cfg: XCSConfig, backend: str, seed: int, steps: int) -> tuple[float, float]:
    """Learning steps/s and test accuracy of our XCS."""
    xcs = XCSClassifierSystem(cfg, np.random.default_rng(seed), backend=backend)
    xs, answers, ts, test_answers = _mux_inputs(cfg, seed, steps)
    hi, lo = MUX_PAYOFF
    step, reward = xcs.step, xcs.reward
    t0 = time.perf_counter()
    for k in range(steps):
        reward(hi if step(xs[k]) == answers[k] else lo)
    dt = time.perf_counter() - t0
    xcs.learning = False
    right = sum(step(x) == a for x, a in zip(ts, test_answers, strict=True))
    return steps / dt, right / len(ts)


def _xcsf_run(xcsf: Any, cfg: XCSConfig, seed: int, steps: int) -> tuple[float, float]:
    """Learning steps/s and test accuracy of xcsf through its reinforcement-learning API."""
    xc = xcsf.XCS(**xcsf_params(cfg, seed))
    xs, answers, ts, test_answers = _mux_inputs(cfg, seed, steps)
    bits = np.arange(cfg.condition_bits - 1, -1, -1)
    states = [((x >> bits) & 1).astype(np.float64) for x in range(1 << cfg.condition_bits)]
    hi, lo = MUX_PAYOFF
    init_trial, init_step, decision = xc.init_trial, xc.init_step, xc.decision
    update, end_step, end_trial = xc.update, xc.end_step, xc.end_trial
    t0 = time.perf_counter()
    for k in range(steps):
        init_trial()
        init_step()
        a = decision(states[xs[k]], True)
        update(hi if a == answers[k] else lo, True)
        end_step()
        end_trial()
    dt = time.perf_counter() - t0
    right = 0
    for x, ans in zip(ts, test_answers, strict=True):
        init_trial()
        init_step()
        right += decision(states[x], False) == ans
        end_step()
        end_trial()
    return steps / dt, right / len(ts)


def _import_xcsf() -> tuple[Any, str]:
    """xcsf (GPL-3, an optional benchmark extra) and its version, or None and why not."""
    try:
        import xcsf  # noqa: PLC0415 - only here, never at module import time
    except ImportError as exc:
        return None, f"xcsf is not importable ({exc}); pip install xcsf to compare"
    try:
        version = importlib.metadata.version("xcsf")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    return xcsf, version


def bench_xcs(quick: bool = False, backends: tuple[str, ...] | None = None) -> dict[str, Any]:
    """(c) Our XCS per backend and xcsf on the 6- and 11-multiplexer, in one run.

    Args:
        quick: Fewer and shorter repeats (a smoke run, noisier figures, lower accuracies).
        backends: Our backends to measure; default every available one (numba first).

    Returns:
        ``{"problems": {"mux6" | "mux11": {"population_size", "systems": {"numba" |
        "numpy" | "xcsf": {"steps_per_s", "steps_per_s_runs", "accuracy", "learning_steps"}}}},
        "xcsf": version or None, "xcsf_note": why it is missing ("" when present),
        "repeats", "quick"}``; ``steps_per_s`` is the median over the repeats, ``accuracy``
        the test accuracy (learning off, 2,000 fresh inputs) of each repeat.
    """
    if backends is None:
        backends = ("numba", "numpy") if _xcs_kernels.numba_available() else ("numpy",)
    xcsf, version = _import_xcsf()
    repeats = 3 if quick else 5
    problems: dict[str, Any] = {}
    for problem, (_, n, full_steps) in MUX_PROBLEMS.items():
        cfg = xcs_mux_config(problem)
        systems: dict[str, Any] = {}
        names = list(backends) + (["xcsf"] if xcsf is not None else [])
        for name in names:
            steps = full_steps
            if quick:
                steps = 1_000 if name == "numpy" else full_steps // 5

            def run(seed: int, k: int, name: str = name, cfg: XCSConfig = cfg) -> tuple:
                if name == "xcsf":
                    return _xcsf_run(xcsf, cfg, seed, k)
                return _xcs_run(cfg, name, seed, k)

            run(999, 300)  # warm-up: compile / load the kernels, fill caches
            runs = [run(seed, steps) for seed in range(repeats)]
            systems[name] = {
                "steps_per_s": statistics.median(r[0] for r in runs),
                "steps_per_s_runs": [r[0] for r in runs],
                "accuracy": [r[1] for r in runs],
                "learning_steps": steps,
            }
        problems[problem] = {"population_size": n, "systems": systems}
    return {
        "problems": problems,
        "xcsf": version if xcsf is not None else None,
        "xcsf_note": "" if xcsf is not None else version,
        "repeats": repeats,
        "quick": quick,
    }


def xcs_learning_curve(
    problem: str = "mux6",
    seeds: int = 5,
    steps: int | None = None,
    every: int = 1_000,
    tests: int = 1_000,
    backend: str | None = None,
    **overrides: Any,
) -> np.ndarray:
    """XCS test accuracy along learning, one row per seed.

    Every ``every`` learning steps a copy of the system (``from_dict(to_dict())``, so the
    run itself is undisturbed) is frozen and tested on ``tests`` fresh random inputs.

    Args:
        problem: ``"mux6"`` or ``"mux11"``.
        seeds: Seeds 0..seeds-1.
        steps: Learning steps (default the problem's benchmark length).
        every: Steps between two tests.
        tests: Inputs per test.
        backend: Our backend (default numba when available).
        **overrides: XCSConfig fields other than the defaults.

    Returns:
        Array of shape ``(seeds, steps // every)``.
    """
    cfg = xcs_mux_config(problem, **overrides)
    steps = MUX_PROBLEMS[problem][2] if steps is None else steps
    mux = multiplexer(MUX_PROBLEMS[problem][0])
    hi, lo = MUX_PAYOFF
    rows = []
    for seed in range(seeds):
        xcs = XCSClassifierSystem(cfg, np.random.default_rng(seed), backend=backend)
        top = 1 << cfg.condition_bits
        xs = np.random.default_rng(seed + 10_000).integers(top, size=steps).tolist()
        probe = np.random.default_rng(seed + 30_000)
        row = []
        for k, x in enumerate(xs):
            xcs.reward(hi if xcs.step(x) == mux(x) else lo)
            if (k + 1) % every == 0:
                frozen = XCSClassifierSystem.from_dict(
                    xcs.to_dict(), np.random.default_rng(0), backend=backend
                )
                frozen.learning = False
                ts = probe.integers(top, size=tests).tolist()
                row.append(sum(frozen.step(t) == mux(t) for t in ts) / tests)
        rows.append(row)
    return np.array(rows)


# ----------------------------------------------------------------------------------------
# the run
# ----------------------------------------------------------------------------------------


def bench_lcs(
    quick: bool = False, backends: tuple[str, ...] | None = None, xcs: bool = True
) -> dict[str, Any]:
    """Measure (a) multiplexer learning steps/s and (b) full cycles/s of the strength LCS per
    backend, and (c) the accuracy learner beside xcsf (:func:`bench_xcs`).

    Args:
        quick: Fewer and shorter repeats (a smoke run, noisier figures).
        backends: Backends to measure; default every available one (numba first).
        xcs: Also run (c).

    Returns:
        ``{backend: {"mux_steps_per_s", "mux_steps_per_s_runs", "mux_accuracy_last2000",
        "cycles_per_s", "cycles_per_s_runs", "cover_rate"}, "settings": {...}, "xcs":
        bench_xcs(...)}``; the ``*_per_s`` figures are medians over the repeats.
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
    if xcs:
        out["xcs"] = bench_xcs(quick=quick, backends=backends)
    return out


def learning_curve(seeds: int = 5, steps: int = 20_000, window: int = 1_000) -> np.ndarray:
    """Strength-LCS multiplexer accuracy per window of steps, one row per seed (the
    acceptance run).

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


def print_xcs(res: dict[str, Any]) -> None:
    """The table of (c)."""
    print(
        f"\nXCS vs xcsf on the multiplexer (steps/s: medians of {res['repeats']} repeats, "
        f"single thread; accuracy: learning off, {TEST_INPUTS:,} fresh inputs)"
    )
    if res["xcsf"] is None:
        print(f"  {res['xcsf_note']}: its column is skipped")
    else:
        print(f"  xcsf {res['xcsf']} (GPL-3), configured as the same plain XCS")
    print(f"{'problem':8s} {'N':>4s} {'system':7s} {'steps':>7s} {'steps/s':>10s} "
          f"{'accuracy per repeat'}")  # fmt: skip
    for problem, p in res["problems"].items():
        for name, r in p["systems"].items():
            accs = " ".join(f"{a:.3f}" for a in r["accuracy"])
            print(f"{problem:8s} {p['population_size']:4d} {name:7s} {r['learning_steps']:7,d} "
                  f"{r['steps_per_s']:10,.0f} {accs}")  # fmt: skip


def _print_curve(title: str, curve: np.ndarray, every: int) -> None:
    print(f"\n{title} (rows: seeds 0-{curve.shape[0] - 1}; a column per {every:,} steps)")
    for seed, row in enumerate(curve):
        print(f"seed {seed}: " + " ".join(f"{v:.2f}" for v in row))
    print("mean:   " + " ".join(f"{v:.2f}" for v in curve.mean(axis=0)))


def main(argv: list[str] | None = None, *, quick: bool | None = None) -> int:
    """Print the speed tables (and, with ``--curve`` / ``--xcs-curve``, learning curves).

    Args:
        argv: Command-line arguments (``--quick``, ``--json FILE``, ``--no-xcs``,
            ``--curve``, ``--xcs-curve``, ``--png FILE``); None reads ``sys.argv`` unless
            ``quick`` is given.
        quick: When given (the ``animat bench lcs`` CLI), run with this setting and parse no
            command line.
    """
    ap = OneLineParser(prog="python -m animat.bench_lcs", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer, shorter repeats")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the result here")
    ap.add_argument("--no-xcs", action="store_true", help="skip (c), XCS beside xcsf")
    ap.add_argument("--curve", action="store_true", help="also print the 5-seed learning curve")
    ap.add_argument(
        "--xcs-curve", action="store_true", help="also print XCS's 6- and 11-mux test curves"
    )
    ap.add_argument("--png", default=None, help="write the learning curve to this PNG file")
    args = ap.parse_args([] if argv is None and quick is not None else argv)
    if quick is not None:
        args.quick = quick
    ap.check_output(args.json)  # before the runs, not after them
    ap.check_output(args.png, "--png")
    res = bench_lcs(quick=args.quick, xcs=not args.no_xcs)
    print(f"LCS speed (medians of {res['settings']['repeats']} repeats)")
    print(f"{'backend':8s} {'(a) mux steps/s':>16s} {'mux acc':>8s} {'(b) cycles/s':>13s}"
          f" {'cover/cycle':>12s}")  # fmt: skip
    for name, r in res.items():
        if name in ("settings", "xcs"):
            continue
        acc = statistics.mean(r["mux_accuracy_last2000"])
        print(f"{name:8s} {r['mux_steps_per_s']:16,.0f} {acc:8.3f} {r['cycles_per_s']:13,.0f}"
              f" {r['cover_rate']:12.4f}")  # fmt: skip
    if "xcs" in res:
        print_xcs(res["xcs"])
    if args.xcs_curve:
        for problem in MUX_PROBLEMS:
            curve = xcs_learning_curve(problem)
            res.setdefault("xcs_curves", {})[problem] = curve.tolist()
            _print_curve(f"XCS {problem} test accuracy (learning off, 1,000 inputs)", curve, 1000)
    if args.curve or args.png:
        curve = learning_curve()
        _print_curve("6-multiplexer accuracy per 1,000 steps", curve, 1000)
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
            save_figure(fig, args.png, dpi=120)
            print(f"wrote {args.png}")
    if args.json:
        write_json(args.json, res, indent=1)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
