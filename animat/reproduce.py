"""``animat reproduce``: every experiment of the paper's section VI, over several seeds.

Runs each experiment with N seeds in parallel worker processes, then writes to ``--out``:

- ``report.md``: claim by claim, the paper's statement, our numbers (means with 95 %
  intervals over seeds) and the verdict; then every experiment's performance, ceiling and
  their ratio;
- ``results.json``: every number, per run and aggregated;
- ``fig11.png`` ... ``fig22.png``: the paper's figures redrawn from our runs (mean and a
  95 % bootstrap band over seeds, which stays within the quantity's bounds).

Verdicts (:data:`CLAIMS`, one row each): a claim that one result is *higher* than another
reproduces only when the 95 % confidence interval (Student's t) of the paired difference
over seeds lies above 0; one that says there is *no difference* only when the 90 % interval
lies inside ``+-EQUIVALENCE`` (two one-sided tests). A tie is not a reproduction, and
neither is an interval too wide to tell (the verdict then says "inconclusive").

Everything except the timings is a deterministic function of the seeds and ``--scale``.
Stopped early (Ctrl-C, SIGTERM, a failing run), it keeps the runs finished in
``results.partial.json`` (beside an earlier whole run's ``results.json``, which stays).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from animat.executors import Task, heartbeat_hooks, heartbeat_line, make_executor
from animat.files import save_figure, write_atomic, write_json
from animat.metrics import eval_start
from animat.presets import TWO_LIGHTS, get_preset

# Student's t quantiles for 1..30 degrees of freedom (1.96 / 1.645 beyond).
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # fmt: skip
_T95 = (6.314, 2.920, 2.353, 2.132, 2.015, 1.943, 1.895, 1.860, 1.833, 1.812, 1.796, 1.782,
        1.771, 1.761, 1.753, 1.746, 1.740, 1.734, 1.729, 1.725, 1.721, 1.717, 1.714, 1.711,
        1.708, 1.706, 1.703, 1.701, 1.699, 1.697)  # fmt: skip
#: Half-width of the "no difference" band of equivalence claims (performance units).
EQUIVALENCE = 0.05
#: Bootstrap resamples of the figures' bands and the intervals of bounded quantities.
BOOTSTRAP = 4000


def _clean(values: Sequence[float | None]) -> np.ndarray:
    return np.asarray([x for x in values if x is not None and not math.isnan(x)], float)


def _t(df: int, table: Sequence[float], beyond: float) -> float:
    return table[df - 1] if 1 <= df <= len(table) else beyond


def ci95(values: Sequence[float | None]) -> tuple[float, float]:
    """Mean and half-width of the 95 % confidence interval (Student's t) of ``values``."""
    v = _clean(values)
    if v.size == 0:
        return math.nan, math.nan
    if v.size == 1:
        return float(v[0]), math.nan
    return float(v.mean()), float(_t(v.size - 1, _T975, 1.96) * v.std(ddof=1) / math.sqrt(v.size))


def bootstrap(values: Sequence[float | None], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the percentile bootstrap interval of the mean (seeded: deterministic).

    The interval lies within the values' range, so it respects the quantity's bounds
    (a performance stays in [0, 1], a distance above 0).
    """
    v = _clean(values)
    if v.size == 0:
        return math.nan, math.nan, math.nan
    if v.size == 1:
        return float(v[0]), float(v[0]), float(v[0])
    rng = np.random.default_rng(12345)
    means = v[rng.integers(v.size, size=(BOOTSTRAP, v.size))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(v.mean()), float(lo), float(hi)


def paired(a: Sequence[float | None], b: Sequence[float | None]) -> np.ndarray:
    """The per-seed differences ``a - b`` (seeds where both exist)."""
    return _clean([x - y for x, y in zip(a, b, strict=True) if x is not None and y is not None])


def higher(diff: np.ndarray) -> str:
    """Verdict of "the first is higher": ``yes`` when the 95 % t-interval of the paired
    differences lies above 0, ``no`` when its mean is <= 0 or the interval lies below 0 or
    inside the equivalence band, else ``inconclusive``."""
    if diff.size < 2:
        return "inconclusive"
    mean, half = ci95(diff)
    if mean - half > 0:
        return "yes"
    if mean <= 0 or mean + half < 0:
        return "no"
    if _inside_band(diff):
        return "no"  # equal within the band
    return "inconclusive"


def equivalent(diff: np.ndarray) -> str:
    """Verdict of "no difference": ``yes`` when the 90 % t-interval of the paired differences
    lies inside +-:data:`EQUIVALENCE` (two one-sided tests at 5 %), ``no`` when the 95 %
    interval excludes 0, else ``inconclusive``."""
    if diff.size < 2:
        return "inconclusive"
    if _inside_band(diff):
        return "yes"
    mean = float(diff.mean())
    _, half = ci95(diff)
    if mean - half > 0 or mean + half < 0:
        return "no"
    return "inconclusive"


def _inside_band(diff: np.ndarray) -> bool:
    """Whether the 90 % t-interval of the paired differences (at least 2) lies inside
    +-:data:`EQUIVALENCE` (two one-sided tests at 5 %)."""
    mean = float(diff.mean())
    t90 = _t(diff.size - 1, _T95, 1.645) * float(diff.std(ddof=1)) / math.sqrt(diff.size)
    return -EQUIVALENCE < mean - t90 and mean + t90 < EQUIVALENCE


# ---------------------------------------------------------------------------------------
# experiments
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Experiment:
    """One experiment: a preset with overrides, run once per seed."""

    key: str
    preset: str
    sets: tuple[str, ...] = ()
    block: int = 100
    cycles: int | None = None
    controller: str = "lcs"


#: The two readings of the two-lights task (``task.two_lights``), both reported; the
#: presets' default first (its figure is ``fig18.png``).
TWO_LIGHTS_READINGS = (TWO_LIGHTS, *(r for r in ("sum", "nearest") if r != TWO_LIGHTS))
TWO_LIGHTS_ARCHS = ("monolithic", "vectorial", "hierarchical")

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
    *(
        Experiment(
            f"two-lights-{arch}-{reading}",
            f"two-lights-{arch}",
            (f"task.two_lights={reading}",),
            block=1000,
        )
        for reading in TWO_LIGHTS_READINGS
        for arch in TWO_LIGHTS_ARCHS
    ),
    Experiment("three-monolithic", "three-monolithic", block=1000),
    Experiment("three-switch", "three-switch", block=1000),
    Experiment("three-switch-two-phase", "three-switch-two-phase", block=1000),
    Experiment(
        "three-switch-two-phase-short",
        "three-switch-two-phase",
        ("training.phase1_cycles=3000",),
        block=1000,
    ),
    # the complete model (section IV-A), beyond the paper's experiments
    Experiment("three-tinbergen", "three-tinbergen", block=1000),
    Experiment(
        "three-tinbergen-norelease", "three-tinbergen", ("arch.release_threshold=0",), block=1000
    ),  # fmt: skip
    Experiment("three-tinbergen-given", "three-tinbergen", ("arch.centers=default",), block=1000),
    Experiment("novel-tinbergen", "novel-tinbergen", block=500),
    Experiment("moved-tinbergen", "moved-tinbergen", block=500),
    Experiment("moved-tinbergen-nosplit", "moved-tinbergen", ("arch.novelty=0",), block=500),
    Experiment("four-tinbergen", "four-tinbergen", block=1000),
    Experiment("four-switch", "four-tinbergen", ("arch.name=switch",), block=1000),
)
_BY_KEY = {e.key: e for e in EXPERIMENTS}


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


#: Config keys counted in cycles, scaled with ``--scale``.
SCALED_KEYS = (
    "training.freeze_at",
    "training.phase1_cycles",
    "light.switch_cycle",
    "predator.appear_at",
    "arch.novelty",
)


def scaled_sets(exp: Experiment, scale: float) -> tuple[list[str], int, int]:
    """The experiment's overrides, cycles and curve block at ``scale``."""
    p = get_preset(exp.preset)
    sets = list(exp.sets)
    cycles = exp.cycles or p.cycles
    block = exp.block
    if scale == 1.0:
        return sets, cycles, block
    cfg = p.config()
    cycles = max(50, int(round(cycles * scale)))
    block = max(5, int(round(block * scale)))
    defaults = {
        "training.freeze_at": cfg.training.freeze_at,
        "training.phase1_cycles": cfg.training.phase1_cycles,
        "light.switch_cycle": cfg.light.switch_cycle,
        "predator.appear_at": cfg.predator.appear_at,
        "arch.novelty": cfg.arch.novelty,
    }
    given = {x.split("=")[0]: int(x.split("=")[1]) for x in sets if x.split("=")[0] in defaults}
    sets = [x for x in sets if x.split("=")[0] not in defaults]
    for key in SCALED_KEYS:
        value = given.get(key, defaults[key])
        if value:
            sets.append(f"{key}={max(1, int(round(value * scale)))}")
        elif key in given:  # an experiment's own 0 (moved-tinbergen-nosplit) stays 0
            sets.append(f"{key}=0")
    return sets, cycles, block


def run_one(exp: Experiment, seed: int, scale: float) -> dict[str, Any]:
    """Run one experiment for one seed (in a worker process); returns its numbers."""
    from animat.runner import resolve_config, run_episode

    sets, cycles, block = scaled_sets(exp, scale)
    cfg = resolve_config(exp.preset, sets)
    t0 = time.perf_counter()
    res = run_episode(
        exp.preset, cycles=cycles, seed=seed, config=cfg, controller=exp.controller,
        progress=False, monitors=heartbeat_hooks(),
    )  # fmt: skip
    m = res.metrics
    n = len(res.correct)
    start = eval_start(n, cfg.task.eval_fraction)
    out: dict[str, Any] = {
        "experiment": exp.key,
        "seed": seed,
        "cycles": m["cycles"],
        "sets": sets,
        "performance": m["performance"],
        "ceiling": m["ceiling"],
        "behaviours": m["behaviours"],
        "eval_window": m["eval_window"],
        "ceiling_without_distance": m.get("ceiling_without_distance"),
        "block": block,
        "perf_curve": _blocks(res.correct.astype(float), block),
        "dist_curve": _blocks(res.distance, block),
        "dist_eval": round(float(np.nanmean(res.distance[start:])), 5),
        "wall_s": round(time.perf_counter() - t0, 3),
    }
    for k in ("mean_distance_first_100", "mean_distance_last_100", "danger_rate", "meals",
              "switches_per_100", "novel", "moved", "centers"):  # fmt: skip
        if k in m:
            out[k] = m[k]
    names = sorted({g for g in res.behaviour if g})
    if len(names) > 1:
        out["behaviour_curves"] = {
            b: _behaviour_blocks(res.correct, res.behaviour, b, block) for b in names
        }
    if "phase1" in m:
        out["phase1"] = m["phase1"]
        out["offset"] = m["cycles"] - n
    if cfg.light.switch_to:
        change = cfg.light.switch_cycle
        out["switch_cycle"] = change
        out["perf_after_change"] = round(float(np.mean(res.correct[change:])), 5)
        out["perf_before_change"] = round(float(np.mean(res.correct[:change])), 5)
    return out


@dataclass
class Runs:
    """All runs, by experiment key, in seed order."""

    by_exp: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    #: The workers they ran on.
    workers: int = 0

    def values(self, key: str, field_: str) -> list[Any]:
        return [r.get(field_) for r in self.by_exp.get(key, [])]

    def behaviour(self, key: str, name: str) -> list[float | None]:
        return [r["behaviours"].get(name) for r in self.by_exp.get(key, [])]


def with_companions(only: Sequence[str]) -> tuple[list[str], dict[str, list[str]]]:
    """``only`` plus every experiment a claim about one of them also needs.

    Returns:
        The keys to run, and for each added key the claims that asked for it.
    """
    unknown = sorted(set(only) - set(_BY_KEY))
    if unknown:
        raise ValueError(
            f"unknown experiment(s) {unknown}; known: " + ", ".join(e.key for e in EXPERIMENTS)
        )
    keys = list(dict.fromkeys(only))
    added: dict[str, list[str]] = {}
    for claim in CLAIMS:
        if not any(k in only for k in claim.needs):
            continue
        for k in claim.needs:
            if k not in only:
                added.setdefault(k, []).append(claim.id)
                if k not in keys:
                    keys.append(k)
    return keys, added


def run_all(
    seeds: Sequence[int],
    jobs: int | None,
    scale: float = 1.0,
    only: Sequence[str] | None = None,
    log: Any = "stderr",
    executor: str = "local",
    address: str | None = None,
    heartbeat_s: float = 30.0,
    on_stop: Callable[[dict, BaseException, str], None] | None = None,
) -> Runs:
    """Run every (selected) experiment for every seed on ``executor`` (:mod:`animat.executors`:
    ``local``, a pool of ``jobs`` worker processes, or ``ray``, joining ``address``).

    With ``only``, the experiments that the claims about the selected ones compare them
    with are run too (and said so on ``log``). ``log`` gets a start line, a line per
    finished run and, every ``heartbeat_s`` seconds, what is running (cycles done).
    Interrupted, or when a run fails, the runs still going stop; ``on_stop`` is told the
    finished runs (by experiment), the exception and ``"N of M"`` runs, before it is raised.
    """
    log = sys.stderr if log == "stderr" else log  # this moment's (a test may capture it)
    keys = [e.key for e in EXPERIMENTS]
    if only:
        keys, added = with_companions(only)
        for k, ids in added.items():
            _say(log, f"also running {k}: claim(s) {', '.join(ids)} compare with it")
    exps = [_BY_KEY[k] for k in keys]
    pairs = [(e, s) for e in exps for s in seeds]
    # Longest first keeps the workers busy to the end.
    pairs.sort(key=lambda t: -(t[0].cycles or get_preset(t[0].preset).cycles))
    tasks = [Task(run_one, (e, s, scale), f"{e.key} seed {s}") for e, s in pairs]
    results: dict[tuple[str, int], dict] = {}
    t0 = time.perf_counter()

    def beat(running, finished, elapsed):
        _say(log, heartbeat_line(running, finished, len(tasks), elapsed))

    try:
        with make_executor(executor, jobs, address, heartbeat_s, beat) as ex:
            _say(log, f"running {len(exps)} experiments x {len(seeds)} seeds = {len(tasks)} "
                      f"runs on {ex.describe()}, scale {scale:g}")  # fmt: skip
            for k, (i, r) in enumerate(ex.map(tasks), 1):
                results[(pairs[i][0].key, pairs[i][1])] = r
                _log(log, k, len(tasks), r, t0)
            workers = ex.workers
    except (KeyboardInterrupt, Exception) as exc:  # the finished runs are kept, then it goes on
        if on_stop is not None and results:
            finished = {e.key: [results[(e.key, s)] for s in seeds if (e.key, s) in results]
                        for e in exps}  # fmt: skip
            on_stop(finished, exc, f"{len(results)} of {len(tasks)}")
        raise
    runs = Runs(workers=workers)
    for e in exps:
        runs.by_exp[e.key] = [results[(e.key, s)] for s in seeds]
    return runs


def _say(log, text: str) -> None:
    if log is not None:
        log.write(text + "\n")
        log.flush()


def _log(log, k, n, r, t0):
    perf = r["performance"]
    _say(
        log,
        f"[{k}/{n}] {r['experiment']} seed {r['seed']}: performance "
        f"{perf if perf is None else round(perf, 3)}, ceiling {r['ceiling']} "
        f"({r['wall_s']:.1f} s; {time.perf_counter() - t0:.0f} s elapsed)",
    )


# ---------------------------------------------------------------------------------------
# claims: one row each
# ---------------------------------------------------------------------------------------


def _fmt(values: Sequence[float | None], digits: int = 3) -> str:
    """Mean and 95 % bootstrap interval of a bounded quantity: ``0.912 [0.880, 0.940]``."""
    mean, lo, hi = bootstrap(values)
    if math.isnan(mean):
        return "n/a"
    if lo == hi:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _fmt_diff(diff: np.ndarray, digits: int = 3) -> str:
    """Mean ± 95 % t half-width of paired differences."""
    mean, half = ci95(diff)
    if math.isnan(mean):
        return "n/a"
    if math.isnan(half):
        return f"{mean:+.{digits}f}"
    return f"{mean:+.{digits}f} ± {half:.{digits}f}"


def _frac(flags: Sequence[bool]) -> str:
    flags = [bool(f) for f in flags]
    return f"{sum(flags)}/{len(flags)} seeds"


def _reach(curve: Sequence[float | None], level: float, block: int, offset: int = 0) -> float:
    """First cycle (block end) at which a performance curve reaches ``level`` (nan: never)."""
    for k, v in enumerate(curve):
        if v is not None and v >= level:
            return offset + (k + 1) * block
    return math.nan


def _window(runs: Runs, key: str) -> str:
    a, b = runs.by_exp[key][0]["eval_window"]
    return f"cycles {a:,}-{b:,}"


@dataclass(frozen=True)
class Outcome:
    """A claim's numbers and verdict (``yes``, ``no`` or ``inconclusive``)."""

    ours: str
    verdict: str
    note: str = ""


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: its text, our target, the experiments it needs, its judge."""

    id: str
    paper: str
    target: str
    needs: tuple[str, ...]
    judge: Callable[[Runs], Outcome]


def _light_circle(runs: Runs) -> Outcome:
    rs = runs.by_exp["light-circle"]
    perf = [r["performance"] for r in rs]
    ratio = [r["mean_distance_last_100"] / r["mean_distance_first_100"] for r in rs]
    ok = [p >= 0.85 for p in perf]
    okd = [x < 1 / 3 for x in ratio]
    return Outcome(
        f"performance over {_window(runs, 'light-circle')} {_fmt(perf)} ({_frac(ok)} >= 0.85); "
        f"distance over the last 100 cycles / first 100: {_fmt(ratio)} ({_frac(okd)} below 1/3)",
        "yes" if all(ok) and all(okd) else "no",
    )


def _light_fast(runs: Runs) -> Outcome:
    d = runs.values("light-fast", "dist_eval")
    do = runs.values("light-fast-oracle", "dist_eval")
    half = [r["dist_curve"][len(r["dist_curve"]) // 2 - 1] for r in runs.by_exp["light-fast"]]
    ok = [x <= 1.25 * y for x, y in zip(d, do, strict=True)]
    grows = np.mean(d) > np.mean(half)
    return Outcome(
        f"mean distance over {_window(runs, 'light-fast')} {_fmt(d)} m ({_frac(ok)} within "
        f"1.25x the oracle's); oracle {_fmt(do)} m; at mid-run {_fmt(half)} m "
        + ("(it grows)" if grows else "(it does not grow)"),
        "yes" if all(ok) and not grows else "no",
    )


def _compare(key_a: str, key_b: str, field_: str, names: tuple[str, str], test) -> Callable:
    def judge(runs: Runs) -> Outcome:
        a, b = runs.values(key_a, field_), runs.values(key_b, field_)
        diff = paired(a, b)
        return Outcome(
            f"{names[0]} {_fmt(a)}, {names[1]} {_fmt(b)}, paired difference {_fmt_diff(diff)}",
            test(diff),
        )

    return judge


def _heat_light(runs: Runs) -> Outcome:
    dr = runs.values("heat-light", "danger_rate")
    lp = runs.behaviour("heat-light", "light")
    ok = [x <= 0.05 and (y or 0) >= 0.7 for x, y in zip(dr, lp, strict=True)]
    return Outcome(
        f"danger rate {_fmt(dr)}, light performance {_fmt(lp)} ({_frac(ok)})",
        "yes" if all(ok) else "no",
    )


def _two_lights(reading: str) -> list[Claim]:
    keys = {a: f"two-lights-{a}-{reading}" for a in TWO_LIGHTS_ARCHS}
    needs = tuple(keys.values())
    sense = f" ({reading} reading)"

    def worst(runs: Runs) -> Outcome:
        final = {a: runs.values(k, "performance") for a, k in keys.items()}
        v = higher(paired(final["vectorial"], final["monolithic"]))
        h = higher(paired(final["hierarchical"], final["monolithic"]))
        verdict = "yes" if v == h == "yes" else ("no" if "no" in (v, h) else "inconclusive")
        return Outcome(", ".join(f"{a} {_fmt(x)}" for a, x in final.items()), verdict)

    def early(runs: Runs) -> Outcome:
        first = {
            a: [float(np.mean(r["perf_curve"][: max(1, len(r["perf_curve"]) // 6)]))
                for r in runs.by_exp[k]]
            for a, k in keys.items()
        }  # fmt: skip
        diff = paired(first["vectorial"], first["hierarchical"])
        return Outcome(
            ", ".join(f"{a} {_fmt(x)}" for a, x in first.items())
            + f"; vectorial - hierarchical {_fmt_diff(diff)}",
            higher(diff),
        )

    def late(runs: Runs) -> Outcome:
        diff = paired(runs.values(keys["hierarchical"], "performance"),
                      runs.values(keys["vectorial"], "performance"))  # fmt: skip
        return Outcome(f"hierarchical - vectorial {_fmt_diff(diff)}", higher(diff))

    return [
        Claim(f"two-lights-monolithic-{reading}",
              "Fig. 18: the monolithic architecture performs worst (3^60 vs 3^30 search space)",
              "monolithic below both vectorial and hierarchical (paired)" + sense, needs, worst),
        Claim(f"two-lights-early-{reading}", "Fig. 18: the vectorial architecture learns quicker",
              "vectorial above hierarchical over the first sixth of the cycles" + sense,
              needs, early),
        Claim(f"two-lights-late-{reading}",
              "Fig. 18: after 60,000 cycles the hierarchical coordination is slightly better",
              "hierarchical above vectorial at the end (paired)" + sense, needs, late),
    ]  # fmt: skip


def _order(key: str) -> Callable[[Runs], Outcome]:
    def judge(runs: Runs) -> Outcome:
        b = {n: runs.behaviour(key, n) for n in ("predator", "light", "food")}
        order = [
            (p or 0) >= (li or 0) >= (f or 0)
            for p, li, f in zip(b["predator"], b["light"], b["food"], strict=True)
        ]
        means = {n: float(np.mean(v)) if (v := _clean(vals)).size else math.nan
                 for n, vals in b.items()}  # fmt: skip
        ok = means["predator"] >= means["light"] >= means["food"]  # False when one is missing
        return Outcome(
            ", ".join(f"{n} {_fmt(v)}" for n, v in b.items())
            + f" (order per seed: {_frac(order)})",
            "yes" if ok else "no",
        )

    return judge


def _two_phase_speed(runs: Runs) -> Outcome:
    bb = runs.values("three-switch", "performance")
    level = float(np.mean(bb))
    reach_bb = [_reach(r["perf_curve"], level, r["block"]) for r in runs.by_exp["three-switch"]]
    tp = runs.by_exp["three-switch-two-phase"]
    reach_tp = [_reach(r["perf_curve"], level, r["block"], r.get("offset", 0)) for r in tp]
    offset = float(np.mean([r.get("offset", 0) for r in tp]))
    note = (
        f"of which phase 1 (the paper's 30,000-cycle schedule, scaled) is {offset:.0f}; "
        f"counting the full-world cycles only, two-phase needs "
        f"{_fmt([x - offset for x in reach_tp], 0)}"
    )
    short = runs.by_exp.get("three-switch-two-phase-short")
    if short:
        reach = [_reach(r["perf_curve"], level, r["block"], r.get("offset", 0)) for r in short]
        note += (
            f"; with a phase 1 of {short[0].get('offset', 0)} cycles it ends at "
            f"{_fmt([r['performance'] for r in short])} and reaches {level:.3f} at cycle "
            f"{_fmt(reach, 0)}"
        )
    faster = bool(np.nanmean(reach_tp) < np.nanmean(reach_bb))
    return Outcome(
        f"cycle reaching {level:.3f}: two-phase {_fmt(reach_tp, 0)}, black box {_fmt(reach_bb, 0)}",
        "yes" if faster else "no",
        note,
    )


def _switch_vs_monolithic(runs: Runs) -> Outcome:
    a = runs.values("three-monolithic", "performance")
    b = runs.values("three-switch", "performance")
    diff = paired(a, b)
    return Outcome(
        f"monolithic {_fmt(a)}, switch {_fmt(b)}, monolithic - switch {_fmt_diff(diff)}",
        higher(diff),
    )


def _means(runs: Runs, key: str, field_: str = "performance") -> float:
    return ci95(runs.values(key, field_))[0]


def _complete_vs_two_phase(runs: Runs) -> Outcome:
    a = runs.values("three-tinbergen", "performance")
    b = runs.values("three-switch-two-phase", "performance")
    ok = _means(runs, "three-tinbergen") >= _means(runs, "three-switch-two-phase")
    return Outcome(
        f"complete model {_fmt(a)}, two-phase switch {_fmt(b)}, complete - two-phase "
        f"{_fmt_diff(paired(a, b))}",
        "yes" if ok else "no",
    )


def _release(runs: Runs) -> Outcome:
    on, off = "three-tinbergen", "three-tinbergen-norelease"
    s_on, s_off = runs.values(on, "switches_per_100"), runs.values(off, "switches_per_100")
    p_on, p_off = runs.values(on, "performance"), runs.values(off, "performance")
    without = _means(runs, off, "switches_per_100")
    # without a switch to cut (a short run at a small --scale) there is no cut to claim
    cut = None if without == 0 else 1 - _means(runs, on, "switches_per_100") / without
    loss = _means(runs, off) - _means(runs, on)
    cut_text = "no switch without them to cut" if cut is None else f"cut {100 * cut:.0f} %"
    return Outcome(
        f"switches per 100 cycles: with the releasing mechanisms {_fmt(s_on, 2)}, without "
        f"{_fmt(s_off, 2)} ({cut_text}); performance {_fmt(p_on)} against {_fmt(p_off)}",
        "yes" if cut is not None and cut >= 0.5 and loss <= 0.01 else "no",
    )


def _novel(runs: Runs) -> Outcome:
    rs = runs.by_exp["novel-tinbergen"]
    delay, new, lost = [], [], []
    for r in rs:
        nv, grown = r.get("novel") or {}, {c["name"]: c for c in r.get("centers") or []}
        sensed = nv.get("first_sensed")
        made = grown.get(nv.get("stimulus", ""), {}).get("created_at")
        delay.append(None if sensed is None or not made else made - sensed)
        new.append(nv.get("after", {}).get("predator"))
        before, after = nv.get("before", {}), nv.get("after", {})
        drops = [before[b] - after[b] for b in ("light", "food")
                 if before.get(b) is not None and after.get(b) is not None]  # fmt: skip
        lost.append(max(drops) if drops else None)
    new_mean, lost_mean = ci95(new)[0], ci95(lost)[0]
    ok = (all(d is not None and 0 <= d <= 100 for d in delay)  # every seed
          and new_mean >= 0.8 and lost_mean <= 0.05)  # the means over seeds  # fmt: skip
    return Outcome(
        f"cycles from the predator's first sensing to its center: {_fmt(delay, 0)}; predator "
        f"performance in the evaluation window {_fmt(new)}; the largest loss of light or food "
        f"against the window before it appeared {_fmt(lost)}",
        "yes" if ok else "no",
    )


def _moved(runs: Runs) -> Outcome:
    rs = runs.by_exp["moved-tinbergen"]
    delay, new, lost = [], [], []
    for r in rs:
        mv = r.get("moved") or {}
        split = [c["created_at"] for c in r.get("centers") or [] if c.get("split_from") == "light"]
        first = mv.get("first_new")
        # a split before the light moved (on a rare message then) stands ready: 0 cycles
        delay.append(None if first is None or not split else max(0, split[0] - first))
        new.append(mv.get("light_new"))
        before, after = mv.get("before", {}), mv.get("after", {})
        drops = [before[b] - after[b] for b in ("food", "predator")
                 if before.get(b) is not None and after.get(b) is not None]  # fmt: skip
        if before.get("light") is not None and mv.get("light_old") is not None:
            drops.append(before["light"] - mv["light_old"])
        lost.append(max(drops) if drops else None)
    new_mean, lost_mean = ci95(new)[0], ci95(lost)[0]
    ok = (all(d is not None and d <= 100 for d in delay)
          and new_mean >= 0.8 and lost_mean <= 0.05)  # fmt: skip
    without = ""
    if "moved-tinbergen-nosplit" in runs.by_exp:
        rn = runs.by_exp["moved-tinbergen-nosplit"]
        nn = [(r.get("moved") or {}).get("light_new") for r in rn]
        without = f" (without the split {_fmt(nn)})"
    return Outcome(
        f"cycles from the light's first new message to the leaf split off it: "
        f"{', '.join('never' if d is None else str(d) for d in delay)}; the light on its new "
        f"messages in the evaluation window {_fmt(new)}{without}; the largest loss of food, "
        f"predator or the light on its old messages against the window before the move "
        f"{_fmt(lost)}",
        "yes" if ok else "no",
    )


#: The claims, in the report's order.
CLAIMS: tuple[Claim, ...] = (
    Claim("light-circle", "Fig. 11: good after 250 cycles, learned after 900",
          "performance >= 0.85 over the evaluation window; distance over the last 100 cycles "
          "< 1/3 of the first 100", ("light-circle",), _light_circle),
    Claim("light-fast", "Fig. 12: a light faster than the robot is still followed, by shortcuts",
          "bounded mean distance over the evaluation window: within 1.25x the oracle's, and "
          "not growing after mid-run", ("light-fast", "light-fast-oracle"), _light_fast),
    Claim("circle-vs-random",
          "Fig. 13: performance is higher on the circular path than on the random path",
          "circle above random (paired)", ("light-circle", "light-random"),
          _compare("light-circle", "light-random", "performance", ("circle", "random"), higher)),
    Claim("rectangle",
          "after the change to a rectangle, continued learning performs better than frozen",
          "continued above frozen after the path change (paired)",
          ("light-rectangle-continued", "light-rectangle-frozen"),
          _compare("light-rectangle-continued", "light-rectangle-frozen", "perf_after_change",
                   ("continued", "frozen"), higher)),
    Claim("message-list", "message list 1 (stimulus-response) vs longer: no significant difference",
          f"the paired difference is within +-{EQUIVALENCE} (90 % interval)",
          ("light-circle-ml1", "light-circle-ml8"),
          _compare("light-circle-ml1", "light-circle-ml8", "performance", ("list 1", "list 8"),
                   equivalent)),
    Claim("heat-light", "Figs. 14-16: follows the light and avoids the hot object on its path",
          "every seed: danger rate <= 0.05 in the evaluation window, light performance >= 0.7",
          ("heat-light",), _heat_light),
    *(c for reading in TWO_LIGHTS_READINGS for c in _two_lights(reading)),
    Claim("three-monolithic-order",
          "Fig. 20: escaping the predator is easiest, finding food hardest",
          "mean per-behaviour performance predator >= light >= food", ("three-monolithic",),
          _order("three-monolithic")),
    Claim("three-switch-order", "Fig. 21: the switch architecture keeps that order",
          "mean per-behaviour performance predator >= light >= food", ("three-switch",),
          _order("three-switch")),
    Claim("two-phase-level",
          "Fig. 22: the two-phase reward policy reaches a higher performance level",
          "two-phase above the black-box switch (paired)",
          ("three-switch", "three-switch-two-phase"),
          _compare("three-switch-two-phase", "three-switch", "performance",
                   ("two-phase", "black box"), higher)),
    Claim("two-phase-speed", "Fig. 22: ... and needs fewer cycles to get there",
          "two-phase reaches the black-box switch's final level in fewer cycles (counting its "
          "phase-1 cycles, as Fig. 22's axis does)",
          ("three-switch", "three-switch-two-phase", "three-switch-two-phase-short"),
          _two_phase_speed),
    Claim("switch-vs-monolithic",
          "Figs. 20-21: the switch (black box) is a little lower than the monolithic",
          "monolithic above the black-box switch (paired)",
          ("three-monolithic", "three-switch"), _switch_vs_monolithic),
    Claim("complete-vs-two-phase",
          "IV-A: the complete model (characteristics 4-6, 9, 11 added to the 1993 system's)",
          "three-tinbergen's mean performance >= three-switch-two-phase's, same cycles",
          ("three-tinbergen", "three-switch-two-phase"), _complete_vs_two_phase),
    Claim("complete-release",
          "IV-A, 5: innate releasing mechanisms serve \"to eliminate chaotic behavior\"",
          "switches of the module in control per 100 cycles cut by >= 50 % against "
          "arch.release_threshold=0, performance not lower by more than 0.01",
          ("three-tinbergen", "three-tinbergen-norelease"), _release),
    Claim("complete-novel",
          "IV-A, extendibility: a new classifier system for a novel situation",
          "a center for the late predator within 100 cycles of its first sensing (every seed); "
          "predator >= 0.8 in the evaluation window, light and food lose <= 0.05 (means)",
          ("novel-tinbergen",), _novel),
    Claim("complete-moved",
          "IV-A, extendibility: a new classifier system where no center's rules match well",
          "a leaf split off the light within 100 cycles of its first new message (every seed); "
          "the light on its new messages >= 0.8 in the evaluation window, food, predator and "
          "the light on its old messages lose <= 0.05 (means)",
          ("moved-tinbergen", "moved-tinbergen-nosplit"), _moved),
    Claim("complete-four", "IV-A: a second level of coordination over four behaviours",
          "four-tinbergen above the switch over the same four behaviours (paired)",
          ("four-tinbergen", "four-switch"),
          _compare("four-tinbergen", "four-switch", "performance", ("complete model", "switch"),
                   higher)),
)  # fmt: skip


def claims(runs: Runs) -> list[dict[str, Any]]:
    """Judge every claim whose experiments ran; a claim missing one is listed as skipped."""
    out = []
    for c in CLAIMS:
        missing = [k for k in c.needs if k not in runs.by_exp]
        if len(missing) == len(c.needs):
            continue
        row = {"id": c.id, "paper": c.paper, "target": c.target}
        if missing:
            row.update(ours=f"skipped: {', '.join(missing)} did not run", verdict="skipped",
                       reproduces=False, note="")  # fmt: skip
        else:
            o = c.judge(runs)
            row.update(ours=o.ours, verdict=o.verdict, reproduces=o.verdict == "yes", note=o.note)
        out.append(row)
    return out


# ---------------------------------------------------------------------------------------
# figures and report
# ---------------------------------------------------------------------------------------


def _band(ax, runs: list[dict], key: str, label: str, offset_key: str | None = None, **kw):
    """Mean curve over seeds with its 95 % bootstrap band (within the values' bounds)."""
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
        lo, hi = np.full(n, np.nan), np.full(n, np.nan)
        for i in range(n):
            _, lo[i], hi[i] = bootstrap(arr[:, i])
        ax.fill_between(x, lo, hi, alpha=0.25, **kw)
    ax.plot(x, mean, label=label, **kw)


def _behaviour_runs(runs: list[dict], name: str) -> list[dict]:
    out = []
    for r in runs:
        c = r.get("behaviour_curves", {}).get(name)
        if c is not None:
            out.append({**r, "bc": c})
    return out


def figures(runs: Runs, out_dir: str) -> list[str]:
    """Redraw Figs. 11, 13, 18 (both two-lights readings), 20, 21 and 22 as PNG files, and
    the complete model's (``complete_three.png``, ``complete_novel.png``,
    ``complete_moved.png``)."""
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
        save_figure(fig, path)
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
    for reading in TWO_LIGHTS_READINGS:
        keys = [f"two-lights-{a}-{reading}" for a in TWO_LIGHTS_ARCHS]
        if set(keys) <= set(by):
            fig, ax = plt.subplots(figsize=(6, 3.6))
            for a, k, c in zip(TWO_LIGHTS_ARCHS, keys, ("C3", "C0", "C2"), strict=True):
                _band(ax, by[k], "perf_curve", a, color=c)
            name = "fig18.png" if reading == TWO_LIGHTS_READINGS[0] else f"fig18_{reading}.png"
            save(fig, name, f"Fig. 18: two lights, {reading}", "cycle", "performance")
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
    if "three-tinbergen" in by:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        _band(ax, by["three-tinbergen"], "perf_curve", "complete model", color="k")
        if "three-tinbergen-norelease" in by:
            _band(ax, by["three-tinbergen-norelease"], "perf_curve",
                  "complete model, releasing off", color="C7")  # fmt: skip
        if "three-switch-two-phase" in by:
            _band(ax, by["three-switch-two-phase"], "perf_curve", "two-phase switch", "offset",
                  color="C0")  # fmt: skip
        save(fig, "complete_three.png", "The complete model, three behaviours", "cycle",
             "performance")  # fmt: skip
    if "novel-tinbergen" in by:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        rs = by["novel-tinbergen"]
        for beh, c in (("predator", "C3"), ("light", "C1"), ("food", "C2")):
            br = _behaviour_runs(rs, beh)
            if br:
                _band(ax, br, "bc", beh, color=c)
        first = (rs[0].get("novel") or {}).get("first_cycle")
        if first:
            ax.axvline(first, color="k", linestyle=":", label="the predator enters")
        save(fig, "complete_novel.png", "The complete model meets a predator", "cycle",
             "performance")  # fmt: skip
    if "moved-tinbergen" in by:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        for key, label, c in (("moved-tinbergen", "light, a leaf split off", "C1"),
                              ("moved-tinbergen-nosplit", "light, no split", "C7")):  # fmt: skip
            br = _behaviour_runs(by.get(key, []), "light")
            if br:
                _band(ax, br, "bc", label, color=c)
        first = (by["moved-tinbergen"][0].get("moved") or {}).get("first_cycle")
        if first:
            ax.axvline(first, color="k", linestyle=":", label="the light moves")
        save(fig, "complete_moved.png", "The complete model: the light moves", "cycle",
             "performance")  # fmt: skip
    return made


def report(runs: Runs, cl: list[dict], figs: list[str], meta: dict) -> str:
    """The markdown report."""
    from animat.runner import performance_ratio

    lines = [
        "# animat: results against the paper",
        "",
        f"Seeds {meta['seeds']}, scale {meta['scale']}, {meta['jobs']} worker(s), "
        f"{meta['wall_s']:.0f} s in all. A number is the mean over seeds with its 95 % "
        "bootstrap interval in brackets; a paired difference is the mean ± the half-width of "
        "its 95 % confidence interval (Student's t). Performance is the proportion of "
        "correct moves over the evaluation window (the last 20 % of the cycles). A claim "
        "that one result is higher reproduces only when the interval of the paired "
        f"difference lies above 0; one of no difference only when its 90 % interval lies "
        f"within ±{EQUIVALENCE}.",
        "",
        "| claim | the paper | target | ours | reproduces |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in cl:
        verdict = {"yes": "yes", "no": "**no**"}.get(c["verdict"], f"**{c['verdict']}**")
        ours = c["ours"] + (f"; {c['note']}" if c.get("note") else "")
        lines.append(f"| {c['id']} | {c['paper']} | {c['target']} | {ours} | {verdict} |")
    lines += [
        "",
        "## Runs",
        "",
        "The ceiling is the performance of the best policy that sees only the messages, on "
        "the same window of the same trajectory (`metrics.json`'s `ceiling`).",
        "",
        "| experiment | performance | ceiling | performance / ceiling | wall s (median) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for key, rs in runs.by_exp.items():
        perf = [r["performance"] for r in rs]
        ceil = [r["ceiling"] for r in rs]
        ratio = [performance_ratio(r) for r in rs]
        wall = float(np.median([r["wall_s"] for r in rs]))
        lines.append(f"| {key} | {_fmt(perf)} | {_fmt(ceil)} | {_fmt(ratio)} | {wall:.1f} |")
    if figs:
        lines += ["", "## Figures", ""]
        lines += [f"![{os.path.basename(f)}]({os.path.basename(f)})" for f in figs]
    return "\n".join(lines) + "\n"


#: Where ``reproduce`` keeps the finished runs when it is stopped early (not ``results.json``,
#: which an earlier whole run may have written).
PARTIAL = "results.partial.json"


def reproduce(
    seeds: int = 5,
    out_dir: str = "reproduce",
    jobs: int | None = None,
    scale: float = 1.0,
    only: Sequence[str] | None = None,
    log: Any = "stderr",
    executor: str = "local",
    address: str | None = None,
    heartbeat_s: float = 30.0,
) -> dict[str, Any]:
    """Run the experiments and write ``report.md``, ``results.json`` and the figures
    (``executor``, ``address``, ``heartbeat_s``: :func:`run_all`)."""
    log = sys.stderr if log == "stderr" else log
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"--seeds takes a whole number >= 1, got {seeds!r}")
    if not (0 < scale <= 1.0):
        raise ValueError(f"--scale takes a number in (0, 1], got {scale!r}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"--jobs takes a whole number >= 1, got {jobs!r}")
    make_executor(executor, jobs, address, heartbeat_s)  # its errors before any work
    os.makedirs(out_dir, exist_ok=True)
    t0 = time.perf_counter()
    seed_list = list(range(1000, 1000 + seeds))

    def keep(finished, exc, done) -> None:
        what = "interrupted" if isinstance(exc, KeyboardInterrupt) else "error"
        meta = {"seeds": seed_list, "scale": scale, "executor": executor, "runs_done": done,
                what: type(exc).__name__ if what == "interrupted" else f"{type(exc).__name__}: "
                f"{exc}"}  # fmt: skip
        # beside, not over, the results of an earlier whole run
        write_json(os.path.join(out_dir, PARTIAL), {"meta": meta, "runs": finished}, indent=1)
        _say(log, f"kept the {done} runs finished in {os.path.join(out_dir, PARTIAL)}")

    runs = run_all(seed_list, jobs, scale, only, log, executor, address, heartbeat_s, keep)
    meta = {"seeds": seed_list, "scale": scale, "jobs": runs.workers, "executor": executor,
            "wall_s": time.perf_counter() - t0}  # fmt: skip
    cl = claims(runs)
    figs = figures(runs, out_dir)
    write_atomic(os.path.join(out_dir, "report.md"), report(runs, cl, figs, meta))
    results = {"meta": meta, "claims": cl, "runs": runs.by_exp}
    write_json(os.path.join(out_dir, "results.json"), results, indent=1)
    with contextlib.suppress(FileNotFoundError):  # an earlier stopped run's, now replaced
        os.remove(os.path.join(out_dir, PARTIAL))
    return results
