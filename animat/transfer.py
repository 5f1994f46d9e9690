"""``animat transfer``: how a frozen rule set holds up in worlds that differ from its own.

A *perturbation grid* is a set of axes (config keys, each with several strengths), a few
combinations of them, and the bodies to try them on. Every grid point runs the rule set
frozen (``animat run PRESET --ruleset FILE --frozen`` with the point's ``--set``) for
every seed; the *nominal* point is the preset's own world on the holonomic body. The
command writes to ``--out``:

- ``results.json``: ``meta``, ``nominal`` and ``points``, each with its ``body``, ``axis``
  (a key, ``"body"`` for the body alone, or ``"combination"``), ``level``, ``settings``
  (every ``--set``), the per-seed performances, their mean and 95 % interval, the mean's
  ratio to the nominal mean, and the point's ``ceiling`` and ``of_ceiling``
  (:func:`ceiling_of`: how much of what the perturbed messages allow the rules reach);
- ``report.md``: the table, the worst point, the grid's mean and the point farthest from
  its ceiling;
- ``transfer.png``: per axis the performance against the perturbation's strength, one line
  per body with its ceiling dotted, the nominal performance as a horizontal line.

``--against OTHER`` (another rule set's ``results.json``, or its folder, over the same grid,
preset, seeds and cycles) compares the two point by point: ``results.json`` gains
``against`` (the points where this rule set scores at least as well, of those both judged,
the mean difference and the points where it is lower), ``report.md`` a line and a column,
and the command prints the line (:func:`against_line`): how a randomisation-trained rule set
fares against the nominal-trained one.

The default grid (:data:`DEFAULT_AXES`, :data:`DEFAULT_COMBINATIONS`, on both bodies) is
listed by ``animat transfer --show-grid``; ``--grid FILE.json`` takes another one:
``{"axes": {"KEY": [V1, V2, ...]}, "combinations": [{"KEY": V, ...}], "bodies": ["holonomic",
"diff"]}``.
"""

from __future__ import annotations

import collections
import json
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

from animat.configfile import value_text
from animat.executors import Task, heartbeat_hooks, make_executor, run_logged
from animat.files import check_folder, save_figure, write_atomic, write_json
from animat.reproduce import ci95

BODIES = ("holonomic", "diff")

#: The default grid's axes: each alone at these strengths (the nominal value is the
#: preset's, the 0 of every realism key).
DEFAULT_AXES: dict[str, list[Any]] = {
    "sensors.noise_std": [0.1, 0.3],
    "sensors.light_noise_floor": [0.002, 0.005],
    "sensors.dropout_prob": [0.02, 0.05, 0.1],
    "sensors.flip_prob": [0.01, 0.02, 0.05],
    "sensors.latency": [1, 2],
    "sensors.delay_steps": [10, 25],
    "motors.time_constant": [0.02, 0.05],
    "motors.gain_left": [0.05, 0.1],
    "motors.friction": [0.6, 0.4],
    "robot.speed": [0.15, 0.25],
    "light.speed": [0.05, 0.15],
}
#: A few combinations of the axes.
DEFAULT_COMBINATIONS: list[dict[str, Any]] = [
    {"sensors.noise_std": 0.1, "sensors.flip_prob": 0.02, "sensors.latency": 1},
    {"motors.time_constant": 0.05, "motors.gain_left": 0.1, "sensors.dropout_prob": 0.05},
    {"sensors.noise_std": 0.1, "sensors.light_noise_floor": 0.002, "sensors.delay_steps": 10,
     "motors.time_constant": 0.02, "motors.friction": 0.6},
]  # fmt: skip


def default_grid() -> dict[str, Any]:
    """The default perturbation grid."""
    return {"axes": {k: list(v) for k, v in DEFAULT_AXES.items()},
            "combinations": [dict(c) for c in DEFAULT_COMBINATIONS],
            "bodies": list(BODIES)}  # fmt: skip


def load_grid(spec: str | Mapping[str, Any] = "default") -> dict[str, Any]:
    """``"default"``, a path to a JSON grid, or a grid dict, checked for its form.

    Raises:
        ValueError: naming what is wrong and the expected form.
    """
    form = ('a grid is {"axes": {"KEY": [V1, V2]}, "combinations": [{"KEY": V}], '
            '"bodies": ["holonomic", "diff"]}')  # fmt: skip
    if isinstance(spec, str):
        if spec == "default":
            return default_grid()
        from sim2real.packing import read_regular_file

        if not spec.endswith(".json"):
            raise ValueError(f"--grid takes default or a .json file, got {spec!r}")
        try:
            data = json.loads(read_regular_file(spec, "grid").decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            raise ValueError(f"{spec} is not valid JSON: {exc}") from None
        name = spec
    else:
        data, name = spec, "the grid"
    if not isinstance(data, dict) or set(data) - {"axes", "combinations", "bodies"}:
        raise ValueError(f"{name}: {form}")
    axes = data.get("axes", {})
    combos = data.get("combinations", [])
    bodies = data.get("bodies", ["holonomic"])
    if not isinstance(axes, dict) or not all(
        isinstance(k, str) and isinstance(v, list) and v for k, v in axes.items()
    ):
        raise ValueError(f"{name}: axes must map keys to non-empty lists of values; {form}")
    if not isinstance(combos, list) or not all(isinstance(c, dict) and c for c in combos):
        raise ValueError(f"{name}: combinations must be a list of non-empty objects; {form}")
    if (not isinstance(bodies, list) or not bodies
            or any(b not in BODIES for b in bodies)):  # fmt: skip
        raise ValueError(f"{name}: bodies must be a list of {', '.join(BODIES)}")
    if not axes and not combos and bodies == ["holonomic"]:
        raise ValueError(f"{name} has no point besides the nominal one; {form}")
    for k in [*axes, *(k for c in combos for k in c)]:
        if k == "robot.body":
            raise ValueError(f'{name}: the bodies are given by "bodies", not robot.body')
    return {"axes": axes, "combinations": combos, "bodies": list(dict.fromkeys(bodies))}


#: Keys that act on the differential-drive body only: their axes are left out on the
#: holonomic body (its points would be the nominal one again).
DIFF_ONLY = (
    "motors.gain_left",
    "motors.gain_right",
    "motors.friction",
    "motors.heading_gain",
    "motors.turn_rate",
    "motors.turn_threshold",
    "motors.wheel_radius",
    "motors.track",
)


def grid_points(grid: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every point of a grid: for each body its nominal point (the diff body's is the axis
    ``"body"``), each axis at each strength (the :data:`DIFF_ONLY` axes on the diff body
    only), each combination. The holonomic body's nominal point comes first."""
    points = []
    for body in grid["bodies"]:
        base = {} if body == "holonomic" else {"robot.body": body}
        axis = "nominal" if body == "holonomic" else "body"
        points.append({"body": body, "axis": axis, "level": None, "settings": dict(base)})
        for key, levels in grid["axes"].items():
            if body == "holonomic" and key in DIFF_ONLY:
                continue
            for level in levels:
                points.append({"body": body, "axis": key, "level": level,
                               "settings": {**base, key: level}})  # fmt: skip
        for combo in grid["combinations"]:
            points.append({"body": body, "axis": "combination", "level": None,
                           "settings": {**base, **combo}})  # fmt: skip
    return points


def point_label(point: Mapping[str, Any]) -> str:
    s = point["settings"]
    shown = ", ".join(f"{k}={value_text(k, v)}" for k, v in s.items() if k != "robot.body")
    return f"{point['body']}: {shown or 'nominal'}"


#: Keys whose config value 0 stands for another nominal value (``motors.friction``: 0
#: keeps the model's wheel friction, 1.0).
NOMINAL_OF_ZERO = {"motors.friction": 1.0}


def nominal_values(cfg: Any, grid: Mapping[str, Any]) -> dict[str, Any]:
    """Each axis key's value in the nominal world (``cfg``), for the plot's x axes."""
    out = {}
    for key in grid["axes"]:
        value: Any = cfg
        for part in key.split("."):
            value = getattr(value, part, None)
        if value == 0 and key in NOMINAL_OF_ZERO:
            value = NOMINAL_OF_ZERO[key]
        out[key] = value if isinstance(value, int | float) else 0.0
    return out


#: ``--against``: means closer than this are a tie (the same performances averaged in
#: another order differ in the last bits).
TIE = 1e-9


def point_key(point: Mapping[str, Any]) -> str:
    """A grid point's identity across two results: its body, axis, level and settings."""
    return json.dumps([point["body"], point["axis"], point["level"], point["settings"]],
                      sort_keys=True)  # fmt: skip


def _a_mean(v: Any) -> bool:
    """A point's mean as ``results.json`` holds it: a finite number, or None (no cycle
    judged)."""
    if v is None:
        return True
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def load_against(
    path: str | os.PathLike,
    preset: str,
    points: Sequence[Mapping[str, Any]],
    seeds: Sequence[int],
    cycles: int,
    overrides: Sequence[str] = (),
    out_dir: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """The other rule set's transfer results to compare with (``--against``), checked to be
    a complete transfer over the same preset, ``--set`` overrides, grid points, seeds and
    cycles, and not in the folder this transfer writes.

    Raises:
        ValueError: no such file; not a transfer's ``results.json`` (or a point's mean that
            is not a number); one that stopped early; another preset, overrides, seeds,
            cycles or grid; the ``--out`` folder's own results.
    """
    name = os.fspath(path)
    if os.path.isdir(name):
        name = os.path.join(name, "results.json")
    fix = "give --against the results.json of a transfer over the same grid"
    bad = f"--against {name}: not the results.json of animat transfer; {fix}"
    here = os.path.realpath(os.path.dirname(name) or ".")
    if out_dir is not None and here == os.path.realpath(out_dir):
        raise ValueError(
            f"--against {name}: that is the --out folder, which this transfer overwrites; "
            "give --out another folder"
        )
    try:
        with open(name, encoding="utf-8") as f:
            other = json.load(f)
    except FileNotFoundError:
        raise ValueError(f"--against {name}: no such file; {fix}") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ValueError(f"--against {name}: cannot read it ({exc}); {fix}") from None
    if (not isinstance(other, dict) or not isinstance(other.get("points"), list)
            or not isinstance(other.get("meta"), dict)):  # fmt: skip
        raise ValueError(bad)
    meta = other["meta"]
    if "interrupted" in meta or "error" in meta or "runs_done" in meta:
        raise ValueError(
            f"--against {name}: that transfer stopped early ({meta.get('runs_done')} runs "
            "done); run it again to the end"
        )
    if meta.get("preset") != preset:
        raise ValueError(f"--against {name}: made on {meta.get('preset')!r}, not {preset!r}")
    if meta.get("seeds") != list(seeds) or meta.get("cycles") != cycles:
        raise ValueError(
            f"--against {name}: made with seeds {meta.get('seeds')} and {meta.get('cycles')} "
            f"cycles a run, not seeds {list(seeds)} and {cycles}; give the same --seeds, "
            "--first-seed and --cycles"
        )
    if meta.get("overrides", []) != list(overrides):
        raise ValueError(
            f"--against {name}: made with --set {meta.get('overrides')}, not {list(overrides)}; "
            "give the same --set"
        )
    try:
        theirs = collections.Counter(point_key(q) for q in other["points"])
        means_ok = all(_a_mean(q["mean"]) for q in other["points"])
    except (KeyError, TypeError, ValueError):
        raise ValueError(bad) from None
    if not means_ok:
        raise ValueError(f"{bad} (a point's mean is not a number)")
    ours = collections.Counter(point_key(q) for q in points)
    missing = [point_label(q) for q in points if point_key(q) not in theirs]
    if missing or theirs != ours:
        what = f"point {missing[0]} is not in it" if missing else "its points differ"
        raise ValueError(f"--against {name}: made over another grid ({what}); {fix}")
    return other


def compare(
    points: Sequence[dict[str, Any]], other: Mapping[str, Any], path: str
) -> dict[str, Any]:
    """``results.json``'s ``against``: this rule set's points against ``other``'s; each
    point gains ``against``, the other rule set's mean there."""
    theirs = {point_key(q): q["mean"] for q in other["points"]}
    for q in points:
        q["against"] = theirs[point_key(q)]
    both = [(q, q["against"]) for q in points if q["mean"] is not None and q["against"] is not None]
    lower = [{"point": point_label(q), "mean": q["mean"], "against": t}
             for q, t in both if q["mean"] < t - TIE]  # fmt: skip
    diffs = [q["mean"] - t for q, t in both]
    return {
        "results": path,
        "ruleset": other["meta"].get("ruleset"),
        "points": len(both),
        "at_least": len(both) - len(lower),
        "mean_difference": sum(diffs) / len(diffs) if diffs else None,
        "lower": lower,
    }


def against_line(result: Mapping[str, Any]) -> str:
    """``against R: at least as good at 37 of 52 points (71 %); mean difference -0.002``."""
    a = result["against"]
    n, k = a["points"], a["at_least"]
    share = f" ({100 * k / n:.0f} %)" if n else ""
    diff = "n/a" if a["mean_difference"] is None else f"{a['mean_difference']:+.3f}"
    return (f"against {a['ruleset']}: at least as good at {k} of {n} points{share}; "
            f"mean difference {diff}")  # fmt: skip


def transfer_one(preset: str, ruleset: dict, sets: list[str], seed: int, cycles: int | None):
    """One frozen evaluation (in a worker): the run's performance and what it drew."""
    from animat.runner import run_episode

    res = run_episode(
        preset, cycles=cycles, seed=seed, overrides=sets, ruleset=ruleset, frozen=True,
        progress=False, monitors=heartbeat_hooks(),
    )  # fmt: skip
    return {"performance": res.metrics["performance"], "ceiling": res.metrics["ceiling"]}


def ceiling_of(runs: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    """A grid point's ``ceiling`` (the mean over its seeds of each run's ceiling: what a
    policy that sees only the messages could score on that run's trajectory, README "Tasks
    and performance") and ``of_ceiling`` (the mean performance over the mean ceiling, both
    over the seeds where cycles were judged); None where no run judged a cycle."""
    both = [(r["performance"], r["ceiling"]) for r in runs
            if r["performance"] is not None and r.get("ceiling") is not None]  # fmt: skip
    if not both:
        return {"ceiling": None, "of_ceiling": None}
    perf = sum(p for p, _ in both) / len(both)
    ceil = sum(c for _, c in both) / len(both)
    return {"ceiling": ceil, "of_ceiling": perf / ceil if ceil > 0 else None}


def transfer(
    ruleset: str | os.PathLike,
    preset: str,
    grid: str | Mapping[str, Any] = "default",
    seeds: int = 5,
    out_dir: str = "transfer",
    *,
    first_seed: int = 0,
    cycles: int | None = None,
    overrides: Sequence[str] = (),
    jobs: int | None = None,
    executor: str = "local",
    address: str | None = None,
    heartbeat_s: float = 30.0,
    log: Any = "stderr",
    against: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Evaluate a frozen rule set over a perturbation grid; write ``results.json``,
    ``report.md`` and ``transfer.png`` to ``out_dir``; returns what ``results.json`` holds.
    ``against``: another rule set's ``results.json`` (or its folder) over the same grid,
    seeds and cycles, compared point by point (the result's ``against``).

    Interrupted, or when a run fails, it stops the runs still going, writes its files over
    the runs finished (``meta.interrupted`` or ``meta.error``, ``meta.runs_done``) and raises
    it again.

    Raises:
        ValueError: a rule set that does not fit the preset, a bad grid, a bad value, an
            ``against`` that :func:`load_against` refuses.
    """
    from animat.presets import get_preset
    from animat.runner import (
        check_learner_sections,
        check_redraw_keys,
        checked_ruleset,
        resolve_config,
    )
    from animat.sweep import check_counts

    log = sys.stderr if log == "stderr" else log
    p = get_preset(preset)
    check_counts(seeds, first_seed, cycles)
    g = load_grid(grid)
    points = grid_points(g)
    base = list(overrides)
    if any(o.partition("=")[0].strip() == "robot.body" for o in base):
        raise ValueError('the bodies are the grid\'s ("bodies"): leave robot.body out of --set')
    base_cfg = resolve_config(preset, base)
    keys = {k for pt in points for k in pt["settings"]}
    both = sorted(keys & {k for k, _, _ in base_cfg.randomize.ranges})
    if both:
        k = both[0]
        raise ValueError(
            f"{k} is both randomised (--set randomize.{k}=...) and a grid axis: the draw "
            "would replace the grid's value; drop one"
        )
    rs, _ = checked_ruleset(ruleset, preset, base_cfg)
    for point in points:  # every point's keys and values, before anything runs
        try:
            sets = [*base, *(f"{k}={value_text(k, v)}" for k, v in point["settings"].items())]
            cfg = resolve_config(preset, sets)
            check_learner_sections(p, cfg, sets)
            check_redraw_keys(cfg)
        except ValueError as exc:
            raise ValueError(f"grid point {point_label(point)}: {exc}") from None
        point["sets"] = sets
    seed_list = list(range(first_seed, first_seed + seeds))
    folder = check_folder(out_dir, "give --out a folder the command may write")
    other = (None if against is None else
             load_against(against, preset, points, seed_list, cycles or p.cycles, base,
                          folder))  # fmt: skip
    make_executor(executor, jobs, address, heartbeat_s)
    os.makedirs(folder, exist_ok=True)
    tasks = [
        Task(transfer_one, (preset, rs, pt["sets"], s, cycles), f"{point_label(pt)} seed {s}")
        for pt in points
        for s in seed_list
    ]
    t0 = time.perf_counter()

    def start(ex) -> str:
        return (f"transfer {os.fspath(ruleset)} on {preset}: {len(points)} grid points x "
                f"{len(seed_list)} seeds = {len(tasks)} frozen runs of {cycles or p.cycles:,} "
                f"cycles on {ex.describe()}")  # fmt: skip

    got: dict[int, dict] = {}
    stopped: BaseException | None = None
    try:
        for k, i, r, elapsed in run_logged(
            tasks, start, executor=executor, jobs=jobs, address=address,
            heartbeat_s=heartbeat_s, log=log,
        ):  # fmt: skip
            got[i] = r
            if log is not None and (k % max(1, len(tasks) // 20) == 0 or k == len(tasks)):
                log.write(f"[{k}/{len(tasks)}] {elapsed:.0f} s elapsed\n")
                log.flush()
    except (KeyboardInterrupt, Exception) as exc:  # keep the finished runs, then raise it
        if not got:
            raise
        stopped = exc
    out_points = []
    for j, pt in enumerate(points):
        idx = [j * len(seed_list) + i for i in range(len(seed_list))]
        perf = [got[x]["performance"] for x in idx if x in got]  # the seeds that ran
        mean, half = ci95(perf)  # over the seeds with a performance (some cycles judged)
        valid = sum(1 for v in perf if v is not None)
        out_points.append({k: pt[k] for k in ("body", "axis", "level", "settings")}
                          | {"performance": perf, "seeds_run": len(perf), "seeds_judged": valid,
                             "mean": None if math.isnan(mean) else mean,
                             "ci95": None if math.isnan(half) else half}
                          | ceiling_of([got[x] for x in idx if x in got]))  # fmt: skip
    nominal = out_points[0]
    nm = nominal["mean"]
    for pt in out_points:
        pt["ratio"] = pt["mean"] / nm if nm and pt["mean"] is not None else None
    others = [q for q in out_points[1:] if q["mean"] is not None]
    worst = min(others, key=lambda q: q["mean"]) if others else nominal
    judged = [q for q in out_points if q["of_ceiling"] is not None]
    farthest = min(judged, key=lambda q: q["of_ceiling"]) if judged else None
    summary = {
        "nominal": nm,
        "worst": {"point": point_label(worst), "mean": worst["mean"], "ratio": worst["ratio"]},
        "grid_mean": sum(q["mean"] for q in others) / len(others) if others else nm,
        "points_without_judged_cycles": len(out_points) - 1 - len(others),
        "farthest_from_ceiling": None if farthest is None else {
            "point": point_label(farthest), "mean": farthest["mean"],
            "ceiling": farthest["ceiling"], "of_ceiling": farthest["of_ceiling"]},
    }  # fmt: skip
    result = {
        "meta": {"ruleset": os.fspath(ruleset), "preset": preset, "seeds": seed_list,
                 "cycles": cycles or p.cycles, "overrides": base, "grid": g,
                 "nominal_values": nominal_values(base_cfg, g),
                 "wall_s": round(time.perf_counter() - t0, 2)},
        "summary": summary, "nominal": nominal, "points": out_points,
    }  # fmt: skip
    if other is not None:
        result["against"] = compare(out_points, other, os.fspath(against))
    if isinstance(stopped, KeyboardInterrupt):
        result["meta"]["interrupted"] = type(stopped).__name__
    elif stopped is not None:
        result["meta"]["error"] = f"{type(stopped).__name__}: {stopped}"
    if stopped is not None:
        result["meta"]["runs_done"] = f"{len(got)} of {len(tasks)}"
    write_json(os.path.join(folder, "results.json"), result, indent=1)  # no NaN: null
    write_atomic(os.path.join(folder, "report.md"), report(result))
    figure(result, os.path.join(folder, "transfer.png"))
    if stopped is not None:
        raise stopped
    return result


def summary_line(result: Mapping[str, Any]) -> str:
    """``robustness: nominal 0.98; worst 0.71 (x0.72) at diff: sensors.noise_std=0.3; mean
    over the grid 0.90 (x0.92)``."""
    s = result["summary"]
    nm = s["nominal"]
    w = s["worst"]
    ratio = f" (x{w['ratio']:.2f})" if w["ratio"] is not None else ""
    gm = s["grid_mean"]
    mean_ratio = f" (x{gm / nm:.2f})" if nm and gm is not None else ""
    return (f"robustness: nominal {_num(nm)}; worst {_num(w['mean'])}{ratio} at {w['point']}; "
            f"mean over the grid {_num(gm)}{mean_ratio}")  # fmt: skip


def ceiling_line(result: Mapping[str, Any]) -> str:
    """``farthest from the ceiling: diff: sensors.latency=2, 0.850 of a ceiling of 0.940
    (0.904)``: where the frozen rules leave most of what their messages allow."""
    f = result["summary"]["farthest_from_ceiling"]
    return (f"farthest from the ceiling: {f['point']}, {_num(f['mean'])} of a ceiling of "
            f"{_num(f['ceiling'])} ({f['of_ceiling']:.3f})")  # fmt: skip


def _num(v: float | None) -> str:
    """A performance, or ``n/a`` where no cycle was judged."""
    return "n/a" if v is None else f"{v:.3f}"


def report(result: Mapping[str, Any]) -> str:
    """``report.md``: the summary and one row per grid point (with ``against``: the other
    rule set's mean too)."""
    m = result["meta"]
    vs = "against" in result
    lines = [
        f"# Transfer of {m['ruleset']} on {m['preset']}",
        "",
        f"Frozen, {len(m['seeds'])} seeds ({m['seeds'][0]}-{m['seeds'][-1]}), "
        f"{m['cycles']:,} cycles a run. Performance over the evaluation window: mean and "
        "95 % interval over seeds; ratio: to the nominal mean.",
        "",
        *(
            [
                f"**Stopped early** ({m.get('interrupted') or m.get('error')}): {m['runs_done']} "
                "runs done; each point's figures are over the seeds that ran.",
                "",
            ]
            if "runs_done" in m
            else []
        ),
        summary_line(result),
        "",
        *([ceiling_line(result), ""] if result["summary"].get("farthest_from_ceiling") else []),
        *([against_line(result), ""] if vs else []),
        "| body | axis | level | performance | ratio to nominal | ceiling | of ceiling |"
        + (" against |" if vs else ""),
        "| --- | --- | --- | --- | --- | --- | --- |" + (" --- |" if vs else ""),
    ]
    for pt in result["points"]:
        level = "" if pt["level"] is None else value_text(pt["axis"], pt["level"])
        axis = pt["axis"]
        if axis == "combination":
            axis = "combination: " + ", ".join(
                f"{k}={value_text(k, v)}" for k, v in pt["settings"].items() if k != "robot.body"
            )
        half = "" if pt["ci95"] is None else f" ± {pt['ci95']:.3f}"
        ratio = "" if pt["ratio"] is None else f"{pt['ratio']:.3f}"
        of = "" if pt.get("of_ceiling") is None else f"{pt['of_ceiling']:.3f}"
        row = (f"| {pt['body']} | {axis} | {level} | {_num(pt['mean'])}{half} | {ratio} | "
               f"{_num(pt.get('ceiling'))} | {of} |")  # fmt: skip
        if vs:
            row += f" {_num(pt.get('against'))} |"
        lines.append(row)
    return "\n".join(lines) + "\n"


def _short(body: str) -> str:
    return "holo." if body == "holonomic" else body


def figure(result: Mapping[str, Any], path: str) -> None:
    """``transfer.png``: per axis the performance against the strength, a line per body,
    the nominal performance as a horizontal line; written atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pts = result["points"]
    axes_keys = list(dict.fromkeys(p["axis"] for p in pts if p["level"] is not None))
    extra = [p for p in pts if p["level"] is None and p["axis"] != "nominal"]
    n = len(axes_keys) + (1 if extra else 0)
    cols = min(3, max(1, n))
    rows = max(1, math.ceil(n / cols))
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows))
    FigureCanvasAgg(fig)
    grid = fig.subplots(rows, cols, squeeze=False)
    nominal = result["nominal"]["mean"]
    nominal = math.nan if nominal is None else nominal
    bodies = list(dict.fromkeys(p["body"] for p in pts))
    base = {b: next(p for p in pts if p["body"] == b and p["level"] is None
                    and p["axis"] in ("nominal", "body")) for b in bodies}  # fmt: skip
    nominal_x = result["meta"].get("nominal_values", {})
    for ax, key in zip(grid.flat, axes_keys, strict=False):
        x0 = nominal_x.get(key, 0.0)
        for k, body in enumerate(bodies):
            mine = [p for p in pts if p["axis"] == key and p["body"] == body]
            try:
                xs = [float(x0), *(float(p["level"]) for p in mine)]
            except (TypeError, ValueError):
                xs = list(range(len(mine) + 1))
            ys = [base[body]["mean"], *(p["mean"] for p in mine)]
            ys = [math.nan if y is None else y for y in ys]
            es = [base[body]["ci95"], *(p["ci95"] for p in mine)]
            es = [0 if e is None or math.isnan(e) else e for e in es]
            order = sorted(range(len(xs)), key=lambda i: xs[i])
            ax.errorbar([xs[i] for i in order], [ys[i] for i in order],
                        yerr=[es[i] for i in order], marker="o", capsize=3, color=f"C{k}",
                        label=body)  # fmt: skip
            ax.plot([x0], [ys[0]], marker="s", ms=8, mfc="none", color=f"C{k}")
            cs = [base[body].get("ceiling"), *(p.get("ceiling") for p in mine)]
            if any(c is not None for c in cs):  # what the messages allow, on those runs
                cs = [math.nan if c is None else c for c in cs]
                ax.plot([xs[i] for i in order], [cs[i] for i in order], ls=":", lw=1,
                        color=f"C{k}", label=f"{body}: ceiling")  # fmt: skip
        ax.axhline(nominal, color="0.4", ls="--", lw=1, label="nominal")
        ax.set_title(key, fontsize=9)
        ax.set_ylim(-0.02, 1.05)
        ax.set_xlabel(f"value (square: the nominal {value_text(key, x0)})", fontsize=8)
        ax.grid(alpha=0.3)
    if extra:
        ax = grid.flat[len(axes_keys)]
        combos = list(dict.fromkeys(
            json.dumps({k: v for k, v in p["settings"].items() if k != "robot.body"})
            for p in extra if p["axis"] == "combination"))  # fmt: skip
        labels, notes = [], []
        for p in extra:
            if p["axis"] == "combination":
                c = json.dumps({k: v for k, v in p["settings"].items() if k != "robot.body"})
                labels.append(f"{_short(p['body'])}\nC{combos.index(c) + 1}")
            else:
                labels.append(f"{_short(p['body'])}\nalone")
        for i, c in enumerate(combos, 1):
            shown = ", ".join(f"{k}={value_text(k, v)}" for k, v in json.loads(c).items())
            notes.append(f"C{i}: {shown}")
        ax.bar(range(len(extra)), [p["mean"] or 0.0 for p in extra],
               color=[f"C{bodies.index(p['body'])}" for p in extra])  # fmt: skip
        ax.axhline(nominal, color="0.4", ls="--", lw=1)
        ax.set_xticks(range(len(extra)), labels, fontsize=7)
        ax.set_ylim(0, 1.05)
        ax.set_title("the body alone, and the combinations", fontsize=9)
        if notes:
            fig.text(0.01, 0.003, "\n".join(notes), fontsize=7, va="bottom")
    for ax in list(grid.flat)[n:]:
        ax.axis("off")
    grid.flat[0].legend(fontsize=7)
    m = result["meta"]
    fig.suptitle(f"{m['ruleset']} on {m['preset']}, frozen: {summary_line(result)}",
                 fontsize=8)  # fmt: skip
    n_notes = len([p for p in pts if p["axis"] == "combination"]) // max(1, len(bodies))
    fig.tight_layout(rect=(0, 0.012 * n_notes + 0.005, 1, 0.98))
    save_figure(fig, path, dpi=100)
