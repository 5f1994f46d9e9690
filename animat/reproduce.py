"""``animat reproduce``: every experiment of the paper's section VI, over several seeds.

Runs each experiment with N seeds in parallel worker processes, then writes to ``--out``:

- ``report.md``: claim by claim, the paper's statement, our numbers (mean and 95 %
  confidence interval over seeds, and the fraction of seeds that reach the target), and
  whether it reproduces;
- ``results.json``: every number, per run and aggregated;
- ``fig11.png`` ... ``fig22.png``: the paper's figures redrawn from our runs (mean and a
  95 % band over seeds).

Everything except the timings is a deterministic function of the seeds and ``--scale``.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from animat.presets import get_preset
from animat.runner import write_atomic

# Student's t quantiles (0.975) for 1..30 degrees of freedom; 1.96 beyond.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # fmt: skip


def ci95(values: Sequence[float]) -> tuple[float, float]:
    """Mean and half-width of the 95 % confidence interval (Student's t) of ``values``."""
    v = np.asarray([x for x in values if x is not None and not math.isnan(x)], float)
    if v.size == 0:
        return math.nan, math.nan
    if v.size == 1:
        return float(v[0]), math.nan
    t = _T975[v.size - 2] if v.size - 1 <= len(_T975) else 1.96
    return float(v.mean()), float(t * v.std(ddof=1) / math.sqrt(v.size))


@dataclass(frozen=True)
class Experiment:
    """One experiment: a preset with overrides, run once per seed."""

    key: str
    preset: str
    sets: tuple[str, ...] = ()
    block: int = 100
    cycles: int | None = None
    controller: str = "lcs"


EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment("light-circle", "light-circle", block=25),
    Experiment("light-circle-ml1", "light-circle", ("lcs.message_list_size=1",), block=25),
    Experiment("light-circle-ml8", "light-circle", ("lcs.message_list_size=8",), block=25),
    Experiment("light-fast", "light-fast", block=25),
    Experiment("light-fast-oracle", "light-fast", block=25, controller="oracle"),
    Experiment("light-random", "light-random", block=25),
    Experiment("light-rectangle-continued", "light-rectangle", block=50),
    Experiment("light-rectangle-frozen", "light-rectangle", ("training.freeze_at=1000",), 50),
    Experiment("heat-light", "heat-light", block=100),
    Experiment("two-lights-monolithic", "two-lights-monolithic", block=1000),
    Experiment("two-lights-vectorial", "two-lights-vectorial", block=1000),
    Experiment("two-lights-hierarchical", "two-lights-hierarchical", block=1000),
    Experiment("three-monolithic", "three-monolithic", block=1000),
    Experiment("three-switch", "three-switch", block=1000),
    Experiment("three-switch-two-phase", "three-switch-two-phase", block=1000),
    Experiment(
        "three-switch-two-phase-short",
        "three-switch-two-phase",
        ("training.phase1_cycles=3000",),
        block=1000,
    ),
)


def _blocks(x: np.ndarray, block: int) -> list[float | None]:
    out = []
    for i in range(0, len(x), block):
        seg = x[i : i + block]
        seg = seg[~np.isnan(seg)]
        out.append(round(float(seg.mean()), 5) if seg.size else None)
    return out


def _behaviour_blocks(correct, governed, name, block) -> list[float | None]:
    out = []
    for i in range(0, len(correct), block):
        sel = [j for j in range(i, min(i + block, len(correct))) if governed[j] == name]
        out.append(round(float(np.mean(correct[sel])), 5) if sel else None)
    return out


def run_one(exp: Experiment, seed: int, scale: float) -> dict[str, Any]:
    """Run one experiment for one seed (in a worker process); returns its numbers."""
    from animat.runner import run_episode

    p = get_preset(exp.preset)
    sets = list(exp.sets)
    cycles = exp.cycles or p.cycles
    block = exp.block
    cfg = p.config()
    if scale != 1.0:
        cycles = max(50, int(round(cycles * scale)))
        block = max(5, int(round(block * scale)))
        scaled = {
            "training.freeze_at": cfg.training.freeze_at,
            "training.phase1_cycles": cfg.training.phase1_cycles,
            "light.switch_cycle": cfg.light.switch_cycle,
        }
        given = {x.split("=")[0]: int(x.split("=")[1]) for x in sets if x.split("=")[0] in scaled}
        sets = [x for x in sets if x.split("=")[0] not in scaled]
        for key, default in scaled.items():
            value = given.get(key, default)
            if value:
                sets.append(f"{key}={max(1, int(round(value * scale)))}")
    t0 = time.perf_counter()
    res = run_episode(
        exp.preset,
        cycles=cycles,
        seed=seed,
        overrides=sets,
        controller=exp.controller,
        progress=False,
    )
    m = res.metrics
    out: dict[str, Any] = {
        "experiment": exp.key,
        "seed": seed,
        "cycles": m["cycles"],
        "sets": sets,
        "performance": m["performance"],
        "behaviours": m["behaviours"],
        "block": block,
        "perf_curve": _blocks(res.correct.astype(float), block),
        "dist_curve": _blocks(res.distance, block),
        "wall_s": round(time.perf_counter() - t0, 3),
    }
    for k in ("mean_distance_first_100", "mean_distance_last_100", "danger_rate", "meals"):
        if k in m:
            out[k] = m[k]
    names = sorted({g for g in res.behaviour if g})
    if len(names) > 1:
        out["behaviour_curves"] = {
            n: _behaviour_blocks(res.correct, res.behaviour, n, block) for n in names
        }
    n = len(res.correct)
    out["perf_last_20pct"] = m["performance"]
    out["dist_last_20pct"] = round(float(np.nanmean(res.distance[n - max(1, n // 5) :])), 5)
    if "phase1" in m:
        out["phase1"] = m["phase1"]
        out["offset"] = cycles - n
    if p.config().light.switch_to:
        change = next(
            (int(s.split("=")[1]) for s in sets if s.startswith("light.switch_cycle=")),
            cfg.light.switch_cycle,
        )
        out["perf_after_change"] = round(float(np.mean(res.correct[change:])), 5)
        out["perf_before_change"] = round(float(np.mean(res.correct[:change])), 5)
    return out


@dataclass
class Runs:
    """All runs, by experiment key, in seed order."""

    by_exp: dict[str, list[dict[str, Any]]] = field(default_factory=dict)

    def values(self, key: str, field_: str) -> list[float]:
        return [r.get(field_) for r in self.by_exp.get(key, [])]

    def behaviour(self, key: str, name: str) -> list[float]:
        return [r["behaviours"].get(name) for r in self.by_exp.get(key, [])]


def run_all(
    seeds: Sequence[int],
    jobs: int,
    scale: float = 1.0,
    only: Sequence[str] | None = None,
    log=sys.stderr,
) -> Runs:
    """Run every (selected) experiment for every seed in ``jobs`` worker processes."""
    exps = [e for e in EXPERIMENTS if not only or e.key in only]
    if only:
        unknown = set(only) - {e.key for e in EXPERIMENTS}
        if unknown:
            raise ValueError(
                f"unknown experiment(s) {sorted(unknown)}; known: "
                + ", ".join(e.key for e in EXPERIMENTS)
            )
    tasks = [(e, s) for e in exps for s in seeds]
    # Longest first keeps the workers busy to the end.
    tasks.sort(key=lambda t: -(t[0].cycles or get_preset(t[0].preset).cycles))
    results: dict[tuple[str, int], dict] = {}
    t0 = time.perf_counter()
    if jobs <= 1:
        for k, (e, s) in enumerate(tasks, 1):
            results[(e.key, s)] = r = run_one(e, s, scale)
            _log(log, k, len(tasks), r, t0)
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            futs = {pool.submit(run_one, e, s, scale): (e.key, s) for e, s in tasks}
            for k, fut in enumerate(as_completed(futs), 1):
                results[futs[fut]] = r = fut.result()
                _log(log, k, len(tasks), r, t0)
    runs = Runs()
    for e in exps:
        runs.by_exp[e.key] = [results[(e.key, s)] for s in seeds]
    return runs


def _log(log, k, n, r, t0):
    if log is None:
        return
    perf = r["performance"]
    log.write(
        f"[{k}/{n}] {r['experiment']} seed {r['seed']}: performance "
        f"{perf if perf is None else round(perf, 3)} ({r['wall_s']:.1f} s; "
        f"{time.perf_counter() - t0:.0f} s elapsed)\n"
    )
    log.flush()


# ---------------------------------------------------------------------------------------
# claims
# ---------------------------------------------------------------------------------------


def _fmt(mean: float, half: float, digits: int = 3) -> str:
    if math.isnan(mean):
        return "n/a"
    if math.isnan(half):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def _frac(flags: Sequence[bool]) -> str:
    flags = [bool(f) for f in flags]
    return f"{sum(flags)}/{len(flags)} seeds"


def _paired(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    return ci95([x - y for x, y in zip(a, b, strict=True) if x is not None and y is not None])


def _reach(curve: Sequence[float | None], level: float, block: int, offset: int = 0) -> float:
    """First cycle (block end) at which a performance curve reaches ``level`` (nan: never)."""
    for k, v in enumerate(curve):
        if v is not None and v >= level:
            return offset + (k + 1) * block
    return math.nan


def claims(runs: Runs) -> list[dict[str, Any]]:
    """Evaluate the paper's claims (and our acceptance targets) on the runs."""
    out: list[dict[str, Any]] = []

    def add(cid, paper, target, numbers, ok, note=""):
        out.append({"id": cid, "paper": paper, "target": target, "ours": numbers,
                    "reproduces": ok, "note": note})  # fmt: skip

    if "light-circle" in runs.by_exp:
        rs = runs.by_exp["light-circle"]
        win = []
        for r in rs:  # cycles 800-1000 of 1000, whatever the scale
            c = r["perf_curve"]
            win.append(float(np.mean(c[int(len(c) * 0.8) :])))
        ratio = [r["mean_distance_last_100"] / r["mean_distance_first_100"] for r in rs]
        ok = [w >= 0.85 for w in win]
        okd = [x < 1 / 3 for x in ratio]
        add(
            "light-circle",
            "Fig. 11: good after 250 cycles, learned after 900",
            "performance >= 0.85 over cycles 800-1000; distance last 100 < 1/3 of first 100",
            f"performance {_fmt(*ci95(win))} ({_frac(ok)}); distance ratio "
            f"{_fmt(*ci95(ratio))} ({_frac(okd)})",
            all(ok) and all(okd),
        )
    if {"light-fast", "light-fast-oracle"} <= set(runs.by_exp):
        d = runs.values("light-fast", "dist_last_20pct")
        do = runs.values("light-fast-oracle", "dist_last_20pct")
        half = [r["dist_curve"][len(r["dist_curve"]) // 2 - 1] for r in runs.by_exp["light-fast"]]
        ok = [x <= 1.25 * y for x, y in zip(d, do, strict=True)]
        add(
            "light-fast",
            "Fig. 12: a light faster than the robot is still followed, by shortcuts",
            "bounded mean distance over the last 20 %: within 1.25x that of the oracle "
            "(the best message-driven policy, which cannot catch the light either)",
            f"mean distance {_fmt(*ci95(d))} m ({_frac(ok)}); oracle {_fmt(*ci95(do))} m; "
            f"at mid-run {_fmt(*ci95(half))} m"
            + (" (it does not grow)" if np.mean(d) <= np.mean(half) else " (it grows)"),
            all(ok),
        )
    if {"light-circle", "light-random"} <= set(runs.by_exp):
        a = runs.values("light-circle", "perf_last_20pct")
        b = runs.values("light-random", "perf_last_20pct")
        diff = _paired(a, b)
        add(
            "circle-vs-random",
            "Fig. 13: performance is higher on the circular path than on the random path",
            "light-circle performs at least as well as light-random",
            f"circle {_fmt(*ci95(a))}, random {_fmt(*ci95(b))}, difference {_fmt(*diff)}",
            diff[0] >= 0,
        )
    if {"light-rectangle-continued", "light-rectangle-frozen"} <= set(runs.by_exp):
        a = runs.values("light-rectangle-continued", "perf_after_change")
        b = runs.values("light-rectangle-frozen", "perf_after_change")
        diff = _paired(a, b)
        not_worse = diff[0] >= 0 or (not math.isnan(diff[1]) and diff[0] + diff[1] >= 0)
        add(
            "rectangle",
            "after the change to a rectangle, continued learning performs better than frozen",
            "continued >= frozen after the path change (not significantly worse: the 95 % "
            "CI of the paired difference reaches 0)",
            f"continued {_fmt(*ci95(a))}, frozen {_fmt(*ci95(b))}, difference {_fmt(*diff)}",
            not_worse,
            "a learned stimulus-response mapping from light message to move does not depend "
            "on the path, so freezing costs nothing here"
            if abs(diff[0]) < 0.02
            else "",
        )
    if {"light-circle-ml1", "light-circle-ml8"} <= set(runs.by_exp):
        a = runs.values("light-circle-ml1", "perf_last_20pct")
        b = runs.values("light-circle-ml8", "perf_last_20pct")
        diff = _paired(a, b)
        no_sig = math.isnan(diff[1]) or abs(diff[0]) <= diff[1]
        add(
            "message-list",
            "message list 1 (stimulus-response) vs longer: no significant difference",
            "report the difference with its 95 % CI",
            f"list 1 {_fmt(*ci95(a))}, list 8 {_fmt(*ci95(b))}, difference {_fmt(*diff)}",
            no_sig,
        )
    if "heat-light" in runs.by_exp:
        dr = runs.values("heat-light", "danger_rate")
        lp = runs.behaviour("heat-light", "light")
        ok = [x <= 0.05 and (y or 0) >= 0.7 for x, y in zip(dr, lp, strict=True)]
        add(
            "heat-light",
            "Figs. 14-16: follows the light and avoids the hot object on its path",
            "danger_rate <= 0.05 in the evaluation window, light performance >= 0.7",
            f"danger rate {_fmt(*ci95(dr))}, light performance {_fmt(*ci95(lp))} ({_frac(ok)})",
            all(ok),
        )
    tl = {a: f"two-lights-{a}" for a in ("monolithic", "vectorial", "hierarchical")}
    if set(tl.values()) <= set(runs.by_exp):
        final = {a: runs.values(k, "perf_last_20pct") for a, k in tl.items()}
        early = {
            a: [float(np.mean(r["perf_curve"][: max(1, len(r["perf_curve"]) // 6)]))
                for r in runs.by_exp[k]]
            for a, k in tl.items()
        }  # fmt: skip
        mono_low = np.mean(final["monolithic"]) < min(
            np.mean(final["vectorial"]), np.mean(final["hierarchical"])
        )
        add(
            "two-lights-monolithic",
            "Fig. 18: the monolithic architecture performs worst (3^60 vs 3^30 search space)",
            "monolithic below both vectorial and hierarchical at 60,000 cycles",
            ", ".join(f"{a} {_fmt(*ci95(v))}" for a, v in final.items()),
            bool(mono_low),
        )
        add(
            "two-lights-early",
            "Fig. 18: the vectorial architecture learns quicker",
            "report: performance over the first sixth of the cycles",
            ", ".join(f"{a} {_fmt(*ci95(v))}" for a, v in early.items()),
            bool(np.mean(early["vectorial"]) > np.mean(early["hierarchical"])),
        )
        add(
            "two-lights-late",
            "Fig. 18: after 60,000 cycles the hierarchical coordination is slightly better",
            "report: hierarchical vs vectorial at the end",
            f"difference {_fmt(*_paired(final['hierarchical'], final['vectorial']))}",
            bool(np.mean(final["hierarchical"]) > np.mean(final["vectorial"])),
        )
    for key, fig in (("three-monolithic", "Fig. 20"), ("three-switch", "Fig. 21")):
        if key in runs.by_exp:
            b = {n: runs.behaviour(key, n) for n in ("predator", "light", "food")}
            order = [
                (p or 0) >= (li or 0) >= (f or 0)
                for p, li, f in zip(b["predator"], b["light"], b["food"], strict=True)
            ]
            means = {n: ci95(v)[0] for n, v in b.items()}
            add(
                f"{key}-order",
                f"{fig}: escaping the predator is easiest, finding food hardest",
                "per-behaviour performance predator >= light >= food",
                ", ".join(f"{n} {_fmt(*ci95(v))}" for n, v in b.items()) + f" ({_frac(order)})",
                means["predator"] >= means["light"] >= means["food"],
            )

    def short_note(level: float) -> str:
        rs = runs.by_exp.get("three-switch-two-phase-short")
        if not rs:
            return ""
        reach = [_reach(r["perf_curve"], level, r["block"], r.get("offset", 0)) for r in rs]
        final = [r["perf_last_20pct"] for r in rs]
        return (
            f"; with a phase 1 of {rs[0].get('offset', 0)} cycles it ends at "
            f"{_fmt(*ci95(final))} and reaches {level:.3f} at cycle {_fmt(*ci95(reach), 0)}"
        )

    if {"three-switch", "three-switch-two-phase"} <= set(runs.by_exp):
        bb = runs.values("three-switch", "perf_last_20pct")
        tp = runs.values("three-switch-two-phase", "perf_last_20pct")
        level = float(np.mean(bb))
        reach_bb = [_reach(r["perf_curve"], level, r["block"]) for r in runs.by_exp["three-switch"]]
        reach_tp = [
            _reach(r["perf_curve"], level, r["block"], r.get("offset", 0))
            for r in runs.by_exp["three-switch-two-phase"]
        ]
        offset = float(np.mean([r.get("offset", 0) for r in runs.by_exp["three-switch-two-phase"]]))
        add(
            "two-phase-level",
            "Fig. 22: the two-phase reward policy reaches a higher performance level",
            "two-phase ends higher than the black-box switch",
            f"two-phase {_fmt(*ci95(tp))}, black box {_fmt(*ci95(bb))}, difference "
            f"{_fmt(*_paired(tp, bb))}",
            bool(np.mean(tp) > level),
        )
        add(
            "two-phase-speed",
            "Fig. 22: ... and needs fewer cycles to get there",
            "two-phase reaches the black-box switch's final level in fewer cycles (counting "
            "its phase-1 cycles, as Fig. 22's axis does)",
            f"cycle reaching {level:.3f}: two-phase {_fmt(*ci95(reach_tp), 0)}, black box "
            f"{_fmt(*ci95(reach_bb), 0)}",
            bool(np.nanmean(reach_tp) < np.nanmean(reach_bb)),
            f"of which phase 1 (the paper's 30,000-cycle schedule, scaled) is {offset:.0f}; "
            f"counting the full-world cycles only, two-phase needs "
            f"{_fmt(*ci95([x - offset for x in reach_tp]), 0)}" + short_note(level),
        )
    if {"three-monolithic", "three-switch"} <= set(runs.by_exp):
        a = runs.values("three-monolithic", "perf_last_20pct")
        b = runs.values("three-switch", "perf_last_20pct")
        add(
            "switch-vs-monolithic",
            "Figs. 20-21: the switch (black box) is a little lower than the monolithic",
            "report",
            f"monolithic {_fmt(*ci95(a))}, switch {_fmt(*ci95(b))}",
            bool(np.mean(b) <= np.mean(a)),
        )
    return out


# ---------------------------------------------------------------------------------------
# figures and report
# ---------------------------------------------------------------------------------------


def _band(ax, runs: list[dict], key: str, label: str, offset_key: str | None = None, **kw):
    curves = [r[key] for r in runs]
    n = min(len(c) for c in curves)
    arr = np.array([[np.nan if v is None else v for v in c[:n]] for c in curves], float)
    block = runs[0]["block"]
    off = runs[0].get(offset_key, 0) if offset_key else 0
    x = off + block * (np.arange(n) + 1)
    with warnings.catch_warnings():  # blocks where a behaviour never governed are nan
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(arr, axis=0)
        if arr.shape[0] > 1:
            t = _T975[arr.shape[0] - 2] if arr.shape[0] - 1 <= len(_T975) else 1.96
            half = t * np.nanstd(arr, axis=0, ddof=1) / math.sqrt(arr.shape[0])
            ax.fill_between(x, mean - half, mean + half, alpha=0.25, **kw)
    ax.plot(x, mean, label=label, **kw)


def _behaviour_runs(runs: list[dict], name: str) -> list[dict]:
    out = []
    for r in runs:
        c = r.get("behaviour_curves", {}).get(name)
        if c is not None:
            out.append({**r, "bc": c})
    return out


def figures(runs: Runs, out_dir: str) -> list[str]:
    """Redraw Figs. 11, 13, 18, 20, 21 and 22 as PNG files; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    n_seeds = max((len(v) for v in runs.by_exp.values()), default=0)

    def save(fig, name, title, xlabel, ylabel):
        ax = fig.axes[0]
        ax.set_title(f"{title} (mean and 95 % band, {n_seeds} seeds)", fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        path = os.path.join(out_dir, name)
        fig.tight_layout()
        fig.savefig(path + ".tmp.png", dpi=110)
        os.replace(path + ".tmp.png", path)
        plt.close(fig)
        made.append(path)

    by = runs.by_exp
    if "light-circle" in by:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        _band(ax, by["light-circle"], "dist_curve", "light-circle", color="C0")
        save(fig, "fig11.png", "Fig. 11: distance to the moving light", "cycle", "distance (m)")
    if {"light-circle", "light-random"} <= set(by):
        fig, ax = plt.subplots(figsize=(6, 3.6))
        _band(ax, by["light-circle"], "dist_curve", "circular path", color="C0")
        _band(ax, by["light-random"], "dist_curve", "random path", color="C3")
        save(fig, "fig13.png", "Fig. 13: circular vs random path", "cycle", "distance (m)")
    keys = [f"two-lights-{a}" for a in ("monolithic", "vectorial", "hierarchical")]
    if set(keys) <= set(by):
        fig, ax = plt.subplots(figsize=(6, 3.6))
        for k, c in zip(keys, ("C3", "C0", "C2"), strict=True):
            _band(ax, by[k], "perf_curve", k.removeprefix("two-lights-"), color=c)
        save(fig, "fig18.png", "Fig. 18: two lights", "cycle", "performance")
    for key, name, title in (
        ("three-monolithic", "fig20.png", "Fig. 20: monolithic, three behaviours"),
        ("three-switch", "fig21.png", "Fig. 21: switch architecture"),
    ):
        if key in by:
            fig, ax = plt.subplots(figsize=(6, 3.6))
            _band(ax, by[key], "perf_curve", "global", color="k")
            for beh, c in (("predator", "C3"), ("light", "C1"), ("food", "C2")):
                rs = _behaviour_runs(by[key], beh)
                if rs:
                    _band(ax, rs, "bc", beh, color=c)
            save(fig, name, title, "cycle", "performance")
    if "three-switch-two-phase" in by:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        rs = by["three-switch-two-phase"]
        for m, c in (("light", "C1"), ("food", "C2"), ("predator", "C3")):
            if all(m in r.get("phase1", {}) for r in rs):
                p1 = [{**r, "p1": r["phase1"][m]["curve"], "block": 1000} for r in rs]
                if p1[0]["p1"]:
                    _band(ax, p1, "p1", f"phase 1: {m} (own world)", color=c, linestyle="--")
        _band(ax, rs, "perf_curve", "two-phase: global", "offset", color="k")
        if "three-switch" in by:
            _band(ax, by["three-switch"], "perf_curve", "black-box switch", color="C7")
        save(fig, "fig22.png", "Fig. 22: two-phase reward policy", "cycle", "performance")
    return made


def report(runs: Runs, cl: list[dict], figs: list[str], meta: dict) -> str:
    """The markdown report."""
    lines = [
        "# animat: results against the paper",
        "",
        f"Seeds {meta['seeds']}, scale {meta['scale']}, {meta['jobs']} worker(s), "
        f"{meta['wall_s']:.0f} s in all. Each number is the mean over seeds ± the half-width "
        "of its 95 % confidence interval (Student's t); performance is the proportion of "
        "correct moves over the evaluation window (the last 20 % of the cycles) unless said.",
        "",
        "| claim | the paper | target | ours | reproduces |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in cl:
        verdict = "yes" if c["reproduces"] else "**no**"
        ours = c["ours"] + (f"; {c['note']}" if c.get("note") else "")
        lines.append(f"| {c['id']} | {c['paper']} | {c['target']} | {ours} | {verdict} |")
    lines += ["", "## Runs", "", "| experiment | performance | wall s (median) |",
              "| --- | --- | --- |"]  # fmt: skip
    for key, rs in runs.by_exp.items():
        perf = ci95([r["performance"] for r in rs])
        wall = float(np.median([r["wall_s"] for r in rs]))
        lines.append(f"| {key} | {_fmt(*perf)} | {wall:.1f} |")
    if figs:
        lines += ["", "## Figures", ""]
        lines += [f"![{os.path.basename(f)}]({os.path.basename(f)})" for f in figs]
    return "\n".join(lines) + "\n"


def reproduce(
    seeds: int = 5,
    out_dir: str = "reproduce",
    jobs: int | None = None,
    scale: float = 1.0,
    only: Sequence[str] | None = None,
    log=sys.stderr,
) -> dict[str, Any]:
    """Run the experiments and write ``report.md``, ``results.json`` and the figures."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"--seeds takes a whole number >= 1, got {seeds!r}")
    if not (0 < scale <= 1.0):
        raise ValueError(f"--scale takes a number in (0, 1], got {scale!r}")
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1:
        raise ValueError(f"--jobs takes a whole number >= 1, got {jobs!r}")
    os.makedirs(out_dir, exist_ok=True)
    t0 = time.perf_counter()
    seed_list = list(range(1000, 1000 + seeds))
    runs = run_all(seed_list, jobs, scale, only, log)
    meta = {"seeds": seed_list, "scale": scale, "jobs": jobs,
            "wall_s": time.perf_counter() - t0}  # fmt: skip
    cl = claims(runs)
    figs = figures(runs, out_dir)
    write_atomic(os.path.join(out_dir, "report.md"), report(runs, cl, figs, meta))
    results = {"meta": meta, "claims": cl, "runs": runs.by_exp}
    write_atomic(os.path.join(out_dir, "results.json"), json.dumps(results, indent=1) + "\n")
    return results
