"""``animat sweep``: one preset over a grid of settings and several seeds, on any executor.

``--grid "lcs.population_size=200,300;task.punishment=1,2"`` is the Cartesian product of
every key's values (a key's values are split at commas outside brackets, so a list value is
written in brackets: ``arch.excitation_levels=[0,0.3,0.6,1],[0,0.5,0.8,1]``). Each grid
point runs with each seed (``--first-seed``, ``--first-seed`` + 1, ...) on the executor
(:mod:`animat.executors`), and the sweep writes to ``--out``:

- ``results.json``: ``{"meta": ..., "runs": [...]}``, each run with its ``settings`` (the
  grid's keys and values), ``seed``, ``metrics`` (its ``metrics.json``) and
  ``episode_sha256``, the sha256 of its ``episode.csv``: the run is exactly
  ``animat run PRESET --seed SEED --set KEY=VALUE ...`` (with the sweep's ``--set`` and
  ``--cycles``), whose ``episode.csv`` has that hash, whichever executor ran it;
- ``table.md``: per grid point the mean and 95 % confidence interval (Student's t) over
  seeds of the performance, performance / ceiling and each behaviour's performance;
- ``sweep.png``: the performance of every grid point (mean, 95 % interval, each seed).

Interrupted (Ctrl-C, SIGTERM), or when a run fails, it stops the runs still going and writes
the runs finished so far (``meta.interrupted``, or ``meta.error``), then raises it.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from animat.executors import Task, heartbeat_hooks, make_executor, run_logged
from animat.files import check_folder, save_figure, write_atomic, write_json
from animat.reproduce import ci95
from animat.runner import performance_ratio

#: At most this many runs in one sweep (a typo in a grid should not start a million runs).
MAX_RUNS = 100_000


def _split(text: str, sep: str, what: str) -> list[str]:
    """``text`` split at ``sep`` outside brackets (brackets kept)."""
    out, depth, cur = [], 0, []
    for ch in text:
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
            if depth < 0:
                raise ValueError(f"--grid: unbalanced ']' in {what}: {text!r}")
        if ch == sep and depth == 0:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    if depth:
        raise ValueError(f"--grid: unbalanced '[' in {what}: {text!r}")
    out.append("".join(cur))
    return out


def _split_values(key: str, text: str) -> list[str]:
    """``"1,2"`` -> ``["1", "2"]``; ``"[1,2],[3,4]"`` -> ``["1,2", "3,4"]``; ``[]`` is the
    empty value (a value wrapped whole in brackets loses them)."""
    out = []
    for raw in _split(text, ",", f"the values of {key}"):
        v = raw.strip()
        if v.startswith("[") and v.endswith("]"):
            v = v[1:-1].strip()
        elif v == "":
            raise ValueError(f"--grid: an empty value for {key} in {text!r} (write KEY=V1,V2; "
                             "[] is the empty value)")  # fmt: skip
        out.append(v)
    if len(set(out)) != len(out):
        twice = sorted({v for v in out if out.count(v) > 1})
        raise ValueError(f"--grid gives {key} the value {twice[0]!r} twice; give each once")
    return out


def parse_grid(text: str) -> list[tuple[str, list[str]]]:
    """``"K=V1,V2;K2=V1"`` -> ``[("K", ["V1", "V2"]), ("K2", ["V1"])]`` (checked only for
    its form here; :func:`grid_points` checks every key and value against the preset). A
    value in brackets may hold commas and semicolons: ``arena.obstacles=[0.5,0.5,0.1,0.1;
    1,1,0.1,0.1],[]``."""
    usage = '--grid takes "KEY=V1,V2;KEY=V1,V2", e.g. "lcs.population_size=200,300"'
    if not isinstance(text, str) or not text.strip():
        raise ValueError(usage)
    axes: list[tuple[str, list[str]]] = []
    for part in _split(text, ";", "the grid"):
        if not part.strip():
            continue
        key, eq, values = part.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ValueError(f"--grid: {part.strip()!r} is not KEY=V1,V2 (keys are separated by ;)")
        if key in (k for k, _ in axes):
            raise ValueError(f"--grid names {key} twice; give all its values once: {key}=V1,V2")
        axes.append((key, _split_values(key, values)))
    if not axes:
        raise ValueError(usage)
    return axes


def grid_points(
    preset: str,
    grid: str | Sequence[tuple[str, Sequence[str]]],
    base: Sequence[str] = (),
    cycles: int | None = None,
) -> list[dict[str, str]]:
    """Every point of the grid (``{key: value}``, in the grid's order), each checked by
    resolving the preset's config with ``base`` then the point (a bad key or value, or
    ``cycles`` not beyond a point's two-phase ``training.phase1_cycles``, is a
    ``ValueError`` naming it, before anything runs)."""
    from animat.presets import get_preset
    from animat.runner import resolve_config

    n = get_preset(preset).cycles if cycles is None else cycles

    axes = parse_grid(grid) if isinstance(grid, str) else [(k, list(v)) for k, v in grid]
    points = [dict(zip([k for k, _ in axes], combo, strict=True))
              for combo in itertools.product(*[v for _, v in axes])]  # fmt: skip
    for point in points:
        try:
            cfg = resolve_config(preset, [*base, *(f"{k}={v}" for k, v in point.items())])
            if cfg.training.phase1_cycles and n <= cfg.training.phase1_cycles:
                raise ValueError(
                    f"--cycles ({n}) must exceed training.phase1_cycles "
                    f"({cfg.training.phase1_cycles}): the cycles after phase 1 are the switch's"
                )
        except ValueError as exc:
            shown = ", ".join(f"{k}={v}" for k, v in point.items())
            raise ValueError(f"--grid point {shown}: {exc}") from None
    return points


def sweep_one(
    preset: str, point: dict[str, str], base: Sequence[str], seed: int, cycles: int | None
) -> dict[str, Any]:
    """One run of the sweep (in a worker): its settings, seed, metrics and the sha256 of its
    ``episode.csv`` (written to a temporary folder, which is removed)."""
    from animat.runner import run_episode

    folder = tempfile.mkdtemp(prefix="animat-sweep-")
    try:
        res = run_episode(
            preset, cycles=cycles, seed=seed,
            overrides=[*base, *(f"{k}={v}" for k, v in point.items())],
            out_dir=folder, progress=False, monitors=heartbeat_hooks(),
        )  # fmt: skip
        with open(res.files["episode"], "rb") as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {"settings": dict(point), "seed": seed, "metrics": res.metrics,
            "episode_sha256": digest}  # fmt: skip


def _label(point: dict[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items())


def _cell(values: Sequence[float | None]) -> str:
    mean, half = ci95(values)
    if math.isnan(mean):
        return "n/a"
    return f"{mean:.3f}" if math.isnan(half) else f"{mean:.3f} ± {half:.3f}"


def table(points: list[dict[str, str]], runs: list[dict[str, Any]]) -> str:
    """``table.md``: one row per grid point, mean ± 95 % CI over its seeds."""
    keys = list(points[0]) if points else []
    behaviours = sorted({b for r in runs for b in r["metrics"].get("behaviours", {})})
    if len(behaviours) < 2:
        behaviours = []
    head = [*keys, "seeds", "performance", "performance / ceiling", *behaviours]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for point in points:
        mine = [r for r in runs if r["settings"] == point]
        perf = [r["metrics"]["performance"] for r in mine]
        ratio = [performance_ratio(r["metrics"]) for r in mine]
        beh = [_cell([r["metrics"]["behaviours"].get(b) for r in mine]) for b in behaviours]
        row = [*(point[k] for k in keys), str(len(mine)), _cell(perf), _cell(ratio), *beh]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def figure(points: list[dict[str, str]], runs: list[dict[str, Any]], path: str, title: str):
    """``sweep.png``: every grid point's performance (mean with its 95 % interval; a dot per
    seed), written atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(6.0, 0.9 * len(points) + 2), 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x = np.arange(len(points))
    for i, point in enumerate(points):
        perf = [r["metrics"]["performance"] for r in runs if r["settings"] == point]
        perf = [p for p in perf if p is not None]
        mean, half = ci95(perf)
        if perf:
            ax.scatter([i] * len(perf), perf, s=12, color="0.55", zorder=2)
        if not math.isnan(mean):
            ax.errorbar(i, mean, yerr=0 if math.isnan(half) else half, fmt="o", color="C0",
                        capsize=5, zorder=3)  # fmt: skip
    ax.set_xticks(x, [_label(p).replace(", ", "\n") for p in points], fontsize=8)
    ax.set_ylim(-0.02, 1.05)
    ax.set_ylabel("performance (evaluation window)")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def check_counts(seeds: int, first_seed: int, cycles: int | None) -> None:
    """``--seeds`` >= 1, ``--first-seed`` >= 0 and ``--cycles`` (None: the preset's) >= 1,
    whole numbers; ``ValueError`` naming the first that is not."""
    for name, value, low in (("--seeds", seeds, 1), ("--first-seed", first_seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} takes a whole number >= {low}, got {value!r}")
    if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, int)
                               or cycles < 1):  # fmt: skip
        raise ValueError(f"--cycles takes a whole number >= 1, got {cycles!r}")


def sweep(
    preset: str,
    grid: str,
    seeds: int = 2,
    out_dir: str = "sweep",
    *,
    first_seed: int = 0,
    cycles: int | None = None,
    overrides: Sequence[str] = (),
    executor: str = "local",
    address: str | None = None,
    jobs: int | None = None,
    heartbeat_s: float = 30.0,
    log: Any = "stderr",
) -> dict[str, Any]:
    """Run the sweep and write ``results.json``, ``table.md`` and ``sweep.png`` to
    ``out_dir``; returns what ``results.json`` holds. ``log`` (default: stderr; None: quiet)
    gets the start line, a line per finished run and the heartbeats."""
    from animat.presets import get_preset

    log = sys.stderr if log == "stderr" else log  # this moment's (a test may capture it)
    p = get_preset(preset)
    check_counts(seeds, first_seed, cycles)
    base = list(overrides)
    points = grid_points(preset, grid, base, cycles)
    seed_list = list(range(first_seed, first_seed + seeds))
    if len(points) * len(seed_list) > MAX_RUNS:
        raise ValueError(
            f"the sweep would run {len(points) * len(seed_list):,} runs (more than "
            f"{MAX_RUNS:,}); give fewer grid values or seeds"
        )
    folder = check_folder(out_dir, "give --out a folder the sweep may write")
    make_executor(executor, jobs, address, heartbeat_s)  # its errors before any work
    os.makedirs(folder, exist_ok=True)
    pairs = [(point, s) for point in points for s in seed_list]
    tasks = [
        Task(sweep_one, (preset, point, base, s, cycles), f"{_label(point)} seed {s}")
        for point, s in pairs
    ]
    n = cycles or p.cycles
    t0 = time.perf_counter()

    def say(text: str) -> None:
        if log is not None:
            log.write(text + "\n")
            log.flush()

    done: dict[int, dict[str, Any]] = {}
    interrupted = None
    meta: dict[str, Any] = {"preset": preset, "grid": grid if isinstance(grid, str) else None,
                            "seeds": seed_list, "cycles": n, "overrides": base,
                            "executor": executor}  # fmt: skip

    def start(ex) -> str:
        return (f"sweep {preset}: {len(points)} grid point(s) x {len(seed_list)} seed(s) = "
                f"{len(tasks)} runs of {n:,} cycles on {ex.describe()}")  # fmt: skip

    try:
        for k, i, r, elapsed in run_logged(
            tasks, start, executor=executor, jobs=jobs, address=address,
            heartbeat_s=heartbeat_s, log=log, meta=meta,
        ):  # fmt: skip
            done[i] = r
            perf = r["metrics"]["performance"]
            shown = "n/a" if perf is None else f"{perf:.3f}"
            say(f"[{k}/{len(tasks)}] {tasks[i].label}: performance {shown} "
                f"({elapsed:.0f} s elapsed)")  # fmt: skip
    except (KeyboardInterrupt, Exception) as exc:  # keep the finished runs, then raise it
        interrupted = exc
    meta["wall_s"] = round(time.perf_counter() - t0, 3)
    if isinstance(interrupted, Exception) and not done:
        raise interrupted  # nothing ran: nothing to keep
    runs = [done[i] for i in sorted(done)]
    if isinstance(interrupted, KeyboardInterrupt):
        meta["interrupted"] = type(interrupted).__name__
    elif interrupted is not None:
        meta["error"] = f"{type(interrupted).__name__}: {interrupted}"
    result = {"meta": meta, "runs": runs}
    write_json(os.path.join(folder, "results.json"), result, indent=1)
    write_atomic(os.path.join(folder, "table.md"), table(points, runs))
    title = f"{preset}: {len(seed_list)} seed(s), {n:,} cycles"
    figure(points, runs, os.path.join(folder, "sweep.png"), title)
    if interrupted is not None:
        raise interrupted
    return result
