"""``animat plot``: one run's files drawn as stacked panels over the cycles, as a PNG.

The panels share the x axis (the cycle) and are read from the folder ``animat run`` wrote
(``episode.csv``, ``metrics.json`` and, for two-phase training, ``phase1_MODULE.csv``):

- ``performance``: the proportion of correct moves per block of :func:`window` cycles
  (among the governed cycles, as the run's performance counts them), the evaluation window
  shaded, the run's performance and ceiling as horizontal lines;
- ``behaviours`` (several behaviours, or modules judged by their own behaviour): the same
  block means per governing behaviour, and each module's performance over the evaluation
  window (``metrics.json``'s ``modules``);
- ``phase1`` (two-phase training): each module's curve in its own world;
- ``distance``: the distance to the governing behaviour's target and to every source;
- ``governing``: which behaviour governs each cycle, one row per behaviour.

Long runs are block-averaged (at most :data:`MAX_POINTS` points a line), so a 60,000-cycle
run plots in a few seconds. The PNG is written through a temporary name and a rename.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from animat.episode_csv import read_episode, read_text
from animat.files import save_figure
from animat.metrics import eval_start

#: The file ``animat plot RUN_DIR`` writes by default, in RUN_DIR.
PLOT_FILE = "plot.png"
#: Most points a distance line or the governing strip draws (longer runs are averaged).
MAX_POINTS = 2000
#: Colours of the behaviours, modules and sources (those of ``animat reproduce``'s figures).
COLORS = {
    "light": "C1",
    "lights": "C5",
    "light_a": "C1",
    "light_b": "C4",
    "food": "C2",
    "predator": "C3",
    "heat": "C0",
    "danger": "C0",
}
_SPARE = ("C6", "C8", "C9", "C7")
_PHASE1 = re.compile(r"phase1_([\w.-]+)\.csv")
_NONE = "(none)"  # the governing strip's row for the cycles no behaviour governs


def window(n: int) -> int:
    """The performance curves' block length for ``n`` cycles: ``max(10, n // 50)``."""
    return max(10, n // 50)


def block_means(
    values: np.ndarray, size: int, select: np.ndarray | None = None, least: int = 1
) -> np.ndarray:
    """Mean of ``values`` per consecutive block of ``size`` (the last may be shorter),
    counting only the entries where ``select`` is true (NaN for a block with fewer than
    ``least`` of them)."""
    values = np.asarray(values, dtype=float)
    keep = np.ones(len(values), bool) if select is None else np.asarray(select, bool)
    starts = np.arange(0, len(values), size)
    if not len(starts):
        return np.zeros(0)
    sums = np.add.reduceat(np.where(keep, values, 0.0), starts)
    counts = np.add.reduceat(keep.astype(float), starts)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts >= max(1, least), sums / np.maximum(counts, 1), np.nan)


def block_centres(cycles: np.ndarray, size: int) -> np.ndarray:
    """The mean cycle of each block of :func:`block_means` (where its point is drawn)."""
    return block_means(cycles, size)


@dataclass
class Curve:
    """One episode file's per-cycle columns (``episode.csv`` or a ``phase1_MODULE.csv``)."""

    cycle: np.ndarray
    correct: np.ndarray
    behaviour: np.ndarray
    distance: dict[str, np.ndarray]

    @property
    def governed(self) -> np.ndarray:
        """Whether a behaviour governs each cycle (the cycles performance counts)."""
        return self.behaviour != ""


@dataclass
class Run:
    """What :func:`load_run` read from a run folder."""

    folder: str
    metrics: dict[str, Any]
    episode: Curve
    phase1: dict[str, Curve] = field(default_factory=dict)


def _curve(path: str) -> Curve:
    ep = read_episode(path)
    if not ep.rows:
        raise ValueError(f"{path} has no cycles (only its header); plot a run that ran")
    rows = ep.rows
    robot = np.array([r.robot for r in rows], dtype=float)
    distance = {}
    for s in ep.sources:
        pos = np.array([r.sources[s] for r in rows], dtype=float)
        distance[s] = np.hypot(pos[:, 0] - robot[:, 0], pos[:, 1] - robot[:, 1])
    return Curve(
        cycle=np.array([r.cycle for r in rows], dtype=np.int64),
        correct=np.array([r.correct for r in rows], dtype=bool),
        behaviour=np.array([r.behaviour for r in rows], dtype=object),
        distance=distance,
    )


def _metrics(path: str) -> dict[str, Any]:
    try:
        m = json.loads(read_text(path, "metrics"))
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{path} is not JSON ({exc}); it must be the file animat run wrote"
        ) from None
    if not isinstance(m, dict):
        raise ValueError(f"{path} is not a JSON object; it must be the file animat run wrote")
    return m


def load_run(run_dir: str | os.PathLike) -> Run:
    """Read a run folder: ``episode.csv``, ``metrics.json`` and any ``phase1_MODULE.csv``.

    Raises:
        FileNotFoundError: the folder, its ``episode.csv`` or its ``metrics.json`` is missing.
        ValueError: ``run_dir`` is not a folder, or a file is damaged (the message names it).
    """
    folder = os.fspath(run_dir)
    hint = "give the folder `animat run --out` wrote"
    if not os.path.exists(folder):
        raise FileNotFoundError(f"{folder}: no such folder; {hint}")
    if not os.path.isdir(folder):
        raise ValueError(f"{folder} is not a folder; {hint}")
    for name in ("episode.csv", "metrics.json"):
        if not os.path.exists(os.path.join(folder, name)):
            raise FileNotFoundError(f"{folder} has no {name}, so it is not a run's folder; {hint}")
    metrics = _metrics(os.path.join(folder, "metrics.json"))
    episode = _curve(os.path.join(folder, "episode.csv"))
    found = {}
    for name in sorted(os.listdir(folder)):
        m = _PHASE1.fullmatch(name)
        if m is not None and os.path.isfile(os.path.join(folder, name)):
            found[m.group(1)] = os.path.join(folder, name)
    order = list(_dict(metrics.get("phase1")))
    names = [n for n in order if n in found] + [n for n in found if n not in order]
    return Run(folder, metrics, episode, {n: _curve(found[n]) for n in names})


def _dict(value: Any) -> dict:
    return value if isinstance(value, dict) else {}


def _num(value: Any) -> float | None:
    """A finite number from ``metrics.json`` (None for anything else)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _int(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _color(name: str, used: dict[str, str]) -> str:
    if name not in used:
        used[name] = COLORS.get(name) or _SPARE[len(used) % len(_SPARE)]
    return used[name]


def _eval_window(run: Run) -> tuple[int, int]:
    """The evaluation window's first and last cycle (``metrics.json``'s ``eval_window``, else
    the last ``task.eval_fraction`` of the episode's cycles)."""
    ew = run.metrics.get("eval_window")
    if isinstance(ew, list) and len(ew) == 2 and all(_int(v) is not None for v in ew):
        return ew[0], ew[1]
    task = _dict(_dict(run.metrics.get("config")).get("task"))
    fraction = _num(task.get("eval_fraction"))
    cycles = run.episode.cycle
    start = eval_start(len(cycles), fraction if fraction is not None else 0.2)
    return int(cycles[start]), int(cycles[-1])


def _target_distance(run: Run) -> tuple[np.ndarray, bool]:
    """Per cycle, the distance to the governing behaviour's target (NaN when none governs
    or its target is not a source of the CSV); and whether any cycle has one. A behaviour's
    target is the source of its name (the two lights' ``lights``: the nearer light)."""
    ep = run.episode
    out = np.full(len(ep.cycle), np.nan)
    lights = [s for s in ("light", "light_b") if s in ep.distance]
    for b in {str(b) for b in ep.behaviour}:
        sel = ep.behaviour == b
        if b in ep.distance:
            out[sel] = ep.distance[b][sel]
        elif b == "lights" and lights:
            out[sel] = np.min([ep.distance[s][sel] for s in lights], axis=0)
    return out, bool(np.any(~np.isnan(out)))


def _behaviour_names(run: Run) -> list[str]:
    """The behaviours in the task's order (``metrics.json``), then any others of the CSV."""
    seen = [str(b) for b in dict.fromkeys(run.episode.behaviour)]
    names = [b for b in _dict(run.metrics.get("behaviours")) if isinstance(b, str)]
    names += [b for b in seen if b and b not in names]
    if "" in seen:
        names.append(_NONE)
    return names


def _runs(mask: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> list[tuple[float, float]]:
    """The ``(start, width)`` spans, in cycles, of consecutive true entries of ``mask``
    (entry ``i`` covers cycles ``starts[i]`` to ``ends[i]``), for ``broken_barh``."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [
        (float(starts[a]) - 0.5, float(ends[e - 1] - starts[a] + 1))
        for a, e in zip(edges[::2], edges[1::2], strict=True)
    ]


def _title(m: dict[str, Any]) -> str:
    def show(key: str) -> str:
        v = m.get(key)
        return str(v) if isinstance(v, (str, int)) and not isinstance(v, bool) else "?"

    perf, ceil = _num(m.get("performance")), _num(m.get("ceiling"))
    text = (
        f"{show('preset')}, seed {show('seed')}: controller {show('controller')}, "
        f"{show('cycles')} cycles, performance " + (f"{perf:.3f}" if perf is not None else "n/a")
    )
    if ceil is not None:
        text += f" (ceiling {ceil:.3f})"
    if "interrupted" in m:
        text += f", interrupted ({m['interrupted']})"
    return text


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0)


def build_figure(run: Run):
    """The figure of a run (a :class:`matplotlib.figure.Figure` on the Agg canvas).

    Each panel's axes has a ``gid`` naming it: ``performance``, ``behaviours`` (when there
    are several behaviours or per-module performances), ``phase1`` (two-phase training),
    ``distance`` and ``governing``, in this order from the top.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    m, ep = run.metrics, run.episode
    n = len(ep.cycle)
    w = window(n)
    colors: dict[str, str] = {}
    names = _behaviour_names(run)
    modules = {k: _num(v) for k, v in _dict(m.get("modules")).items() if isinstance(k, str)}
    real = [b for b in names if b != _NONE]
    panels = ["performance"]
    if len(real) > 1 or modules:
        panels.append("behaviours")
    if run.phase1:
        panels.append("phase1")
    panels += ["distance", "governing"]
    rows = max(1, len(names))
    heights = {"governing": 0.35 + 0.3 * rows}
    ratios = [heights.get(p, 1.6) for p in panels]
    fig = Figure(figsize=(11, 1.0 + sum(ratios) * 1.45), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    axes = dict(zip(panels, np.atleast_1d(axes), strict=True))
    for key, ax in axes.items():
        ax.set_gid(key)
        ax.grid(alpha=0.3)
    fig.suptitle(_title(m), fontsize=11)

    lo, hi = _eval_window(run)
    training = _dict(_dict(m.get("config")).get("training"))
    offset = _int(training.get("phase1_cycles")) or 0
    freeze = _int(training.get("freeze_at")) or 0
    phase2 = _int(training.get("phase2_cycles")) or 0
    if offset and phase2:
        freeze = offset + phase2 + 1
    for key, ax in axes.items():
        first = key == "performance"
        ax.axvspan(
            lo - 0.5,
            hi + 0.5,
            color="0.85",
            zorder=0,
            label=f"evaluation window (cycles {lo}-{hi})" if first else None,
        )
        if offset and run.phase1:
            ax.axvline(
                offset + 0.5,
                color="k",
                ls=":",
                lw=1,
                label=f"phase 2 from cycle {offset + 1}" if first else None,
            )
        if freeze:
            ax.axvline(
                freeze - 0.5,
                color="0.3",
                ls="-.",
                lw=1,
                label=f"learning frozen from cycle {freeze}" if first else None,
            )

    # performance
    ax = axes["performance"]
    x = block_centres(ep.cycle, w)
    ax.plot(
        x,
        block_means(ep.correct, w, ep.governed),
        color="k",
        lw=1.2,
        label=f"correct moves, mean per {w} cycles",
        gid="performance",
    )
    perf, ceil = _num(m.get("performance")), _num(m.get("ceiling"))
    if perf is not None:
        ax.axhline(perf, color="C0", ls="--", lw=1, label=f"performance {perf:.3f}")
    if ceil is not None:
        ax.axhline(ceil, color="C3", ls=":", lw=1.2, label=f"ceiling {ceil:.3f}")
    ax.set_ylim(-0.03, 1.03)
    ax.set_ylabel("performance")
    ax.set_title(
        f"performance: correct moves among the governed cycles, mean per block of {w} cycles",
        fontsize=9,
    )

    # per behaviour and module
    if "behaviours" in axes:
        ax = axes["behaviours"]
        finals = _dict(m.get("behaviours"))
        least = max(1, w // 20)
        for b in real:
            sel = ep.behaviour == b
            if not sel.any():
                continue
            final = _num(finals.get(b))
            share = f"{100 * sel.mean():.0f} % of cycles"
            label = f"{b} ({share}, final " + (f"{final:.3f})" if final is not None else "n/a)")
            ax.plot(
                x,
                block_means(ep.correct, w, sel, least),
                color=_color(b, colors),
                lw=1,
                marker=".",
                ms=3,
                label=label,
                gid=f"behaviour:{b}",
            )
        for name, value in modules.items():
            if value is None:
                continue
            ax.hlines(
                value,
                lo - 0.5,
                hi + 0.5,
                color=_color(name, colors),
                ls="--",
                lw=2,
                label=f"module {name}: {value:.3f} (evaluation window)",
                gid=f"module:{name}",
            )
        ax.set_ylim(-0.03, 1.03)
        ax.set_ylabel("performance")
        title = f"performance per governing behaviour, mean per block of {w} cycles"
        if least > 1:
            title += f" (blocks where it governs at least {least})"
        if modules:
            title += "\ndashed: each module's proposals judged by its own behaviour"
        ax.set_title(title, fontsize=9)

    # phase 1
    if "phase1" in axes:
        ax = axes["phase1"]
        p1 = _dict(m.get("phase1"))
        for name, c in run.phase1.items():
            w1 = window(len(c.cycle))
            final = _num(_dict(p1.get(name)).get("performance"))
            label = f"{name}, mean per {w1} cycles" + (
                f" (final {final:.3f})" if final is not None else ""
            )
            if not c.governed.any():
                label = f"{name}: its behaviour never governs"
            ax.plot(
                block_centres(c.cycle, w1),
                block_means(c.correct, w1, c.governed),
                color=_color(name, colors),
                lw=1,
                label=label,
                gid=f"phase1:{name}",
            )
        ax.set_ylim(-0.03, 1.03)
        ax.set_ylabel("performance")
        ax.set_title("phase 1: each module learning alone in its own world", fontsize=9)

    # distance
    ax = axes["distance"]
    k = max(1, math.ceil(n / MAX_POINTS))
    xd = block_centres(ep.cycle, k)
    for s, d in ep.distance.items():
        ax.plot(
            xd,
            block_means(d, k),
            color=_color(s, colors),
            lw=0.8,
            alpha=0.6,
            label=f"to {s}",
            gid=f"distance:{s}",
        )
    # the governing behaviour per point (a block's most frequent when a point is a block)
    behaviour, starts = ep.behaviour, ep.cycle
    if k > 1:
        behaviour, starts = _block_mode(ep.behaviour, k), ep.cycle[::k]
    same = ep.behaviour == np.repeat(behaviour, k)[:n]  # the cycles of a point's behaviour
    target, any_target = _target_distance(run)
    if any_target:  # dots, not a line: the target jumps when another behaviour governs
        ax.scatter(
            xd,
            block_means(np.nan_to_num(target), k, ~np.isnan(target) & same),
            s=3,
            c=[_color(str(b), colors) if b else "0.5" for b in behaviour],
            linewidths=0,
            zorder=3,
            gid="distance:target",
        )
        ax.plot([], [], "k.", label="to the governing behaviour's target\n(dots in its colour)")
    ax.set_ylim(bottom=0)
    ax.set_ylabel("distance (m)")
    each = f", mean per {k} cycles" if k > 1 else ""
    ax.set_title(f"distance from the robot to each source{each}", fontsize=9)

    # governing behaviour
    ax = axes["governing"]
    ends = np.append(starts[1:] - 1, ep.cycle[-1])
    for i, b in enumerate(names):
        value = "" if b == _NONE else b
        share = float(np.mean(ep.behaviour == value))
        ax.broken_barh(
            _runs(behaviour == value, starts, ends),
            (i - 0.4, 0.8),
            color=_color(b, colors) if b != _NONE else "0.5",
            gid=f"governing:{b}",
            label=f"{b}: {100 * share:.0f} % of cycles",
        )
    ax.set_yticks(range(len(names)), names)
    ax.set_ylim(len(names) - 0.5, -0.5)
    ax.grid(False)
    each = f" (per block of {k} cycles: the most frequent)" if k > 1 else ""
    ax.set_title(f"governing behaviour{each}", fontsize=9)
    ax.set_xlabel("cycle")
    first = int(min([ep.cycle[0]] + [int(c.cycle[0]) for c in run.phase1.values()]))
    ax.set_xlim(first - 0.5, int(ep.cycle[-1]) + 0.5)
    for ax in axes.values():
        _legend(ax)
    return fig


def _block_mode(behaviour: np.ndarray, size: int) -> np.ndarray:
    """The most frequent behaviour of each block of ``size`` cycles."""
    labels, codes = np.unique(behaviour.astype(str), return_inverse=True)
    starts = np.arange(0, len(codes), size)
    counts = np.stack(
        [np.add.reduceat((codes == j).astype(int), starts) for j in range(len(labels))]
    )
    return labels[np.argmax(counts, axis=0)].astype(object)


def check_output(out: str) -> str:
    """Refuse an output path that cannot take the PNG, before anything is read.

    Raises:
        ValueError: ``out`` does not end in ``.png`` or is a folder, or its folder is a file.
        FileNotFoundError: its folder does not exist.
    """
    if os.path.isdir(out) or out.endswith(("/", os.sep)):
        raise ValueError(f"-o {out!r} is a folder; -o takes the PNG to write, e.g. plot.png")
    if not out.lower().endswith(".png"):
        raise ValueError(f"-o {out!r} does not end in .png; animat plot writes a PNG")
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.exists(parent):
        raise FileNotFoundError(f"cannot write {out}: no folder {parent}; create it first")
    if not os.path.isdir(parent):
        raise ValueError(f"cannot write {out}: {parent} is not a folder")
    return out


def plot_run(run_dir: str | os.PathLike, out: str | os.PathLike | None = None) -> str:
    """Draw the run in ``run_dir`` (:func:`build_figure`) and write it as a PNG to ``out``
    (default ``RUN_DIR/plot.png``), atomically; returns the path written.

    Raises:
        FileNotFoundError: the folder, one of its files, or the output's folder is missing.
        ValueError: a damaged file, or an output that is not a ``.png`` in a folder.
    """
    path = os.path.join(os.fspath(run_dir), PLOT_FILE) if out is None else os.fspath(out)
    if out is not None:
        check_output(path)
    run = load_run(run_dir)
    fig = build_figure(run)
    try:
        save_figure(fig, path)
    except OSError as exc:
        raise ValueError(f"cannot write {path} ({exc.strerror or exc})") from None
    return path


def cmd_plot(args) -> int:
    """``animat plot RUN_DIR [-o FILE.png]``."""
    print(f"wrote {plot_run(args.run_dir, args.out)}")
    return 0


def add_plot_parser(sub: Any) -> None:
    """Register ``animat plot`` on the command line's subparsers."""
    p = sub.add_parser(
        "plot",
        help="draw one run (performance, behaviours, distances, governing behaviour) as a PNG",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="the folder `animat run` wrote")
    p.add_argument("-o", "--out", default=None, metavar="FILE.png", help="default RUN_DIR/plot.png")
    p.set_defaults(func=cmd_plot)
