"""An episode's numbers: performance over the evaluation window, per behaviour, per module,
the ceiling, distances and danger, collected by a hook.

- **performance**: the proportion of correct moves among the governed cycles of the
  evaluation window (the last ``task.eval_fraction`` of the cycles); a behaviour's
  performance counts the cycles it governs; a module's (per-module rewards) the cycles in
  which it proposed, judged by its own behaviour.
- **ceiling**: the performance of the best policy that sees only the messages, on the same
  window of the same trajectory. Every window cycle the task judges all 16 motor messages
  counterfactually (:meth:`animat.tasks.Task.correct_moves`); for each distinct tuple of
  the messages the preset's controllers read, the best single motor message's count of
  correct judgements is summed, and the sum is divided by the window's governed cycles.
  ``performance / ceiling`` is how close a learner came to what its inputs allow. Where the
  controllers read distance codes (two lights), ``ceiling_without_distance`` is the same
  over the direction messages alone: what the distance codes are worth.
- **switches_per_100**: for a controller that names the module in control each cycle
  (switch, tinbergen), the changes of the module in control (the governing behaviour of the
  controller; "none in control" counts as one) per 100 cycles of the evaluation window.
- **centers** (tinbergen): every center, its ``name``, ``level``, ``parents`` and the
  cycle it was ``created_at`` (0: given by the preset).
- **novel** (a predator that appears late, ``predator.appear_at``): the ``first_cycle`` it
  is in the arena (None: not within the run), the cycle its stimulus first reached the
  sensors (``first_sensed``), and each behaviour's performance ``before`` it (over as many
  cycles as the evaluation window, ending at its appearance) and ``after`` (the evaluation
  window, or its part after the appearance when it starts before).
- **moved** (a light that changes its path, ``light.switch_cycle``): the ``first_cycle``
  of its new path, ``first_new`` (the first cycle with a light message it never gave
  before the change; None: none), each behaviour's performance ``before`` and ``after``
  the change (as for ``novel``), and the light behaviour's performance in that window
  on the messages it gave before the change (``light_old``) and on the new ones
  (``light_new``; None where none governed a cycle).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from animat.episode import CycleRecord, EpisodeInfo, Hook
from robot.config import to_dict

#: Cycles at each end of the episode over which the mean distance is reported.
DISTANCE_CYCLES = 100


def eval_start(n: int, fraction: float) -> int:
    """Index of the first cycle of the evaluation window of ``n`` cycles."""
    return n - max(1, int(math.ceil(fraction * n))) if n else 0


def window_performance(
    correct: np.ndarray, governed: Sequence[str], start: int, name: str | None
) -> float | None:
    """Proportion of correct moves over ``[start:]`` among cycles governed by ``name``
    (any behaviour when None); None when there are no such cycles."""
    sel = [
        i
        for i in range(start, len(correct))
        if governed[i] and (name is None or governed[i] == name)
    ]
    if not sel:
        return None
    return round(float(np.mean(correct[sel])), 6)


def ceiling(tuples: Sequence[tuple[int, ...]], masks: Sequence[int]) -> float | None:
    """The best message-only policy's performance: for each distinct message tuple, the
    count of its cycles on which its best motor message was correct; summed, over cycles.

    Args:
        tuples: per cycle, the messages the controllers read.
        masks: per cycle, the 16-bit mask of the correct motor messages.
    """
    if not masks:
        return None
    counts: dict[tuple[int, ...], np.ndarray] = {}
    bits = np.arange(16)
    for key, mask in zip(tuples, masks, strict=True):
        c = counts.get(key)
        if c is None:
            c = counts[key] = np.zeros(16, np.int64)
        c += (mask >> bits) & 1
    best = sum(int(c.max()) for c in counts.values())
    return round(best / len(masks), 6)


def switches_per_100(in_control: Sequence[str | None]) -> float:
    """Changes of the module in control between consecutive cycles, per 100 cycles."""
    changes = sum(a != b for a, b in zip(in_control, in_control[1:], strict=False))
    return round(100.0 * changes / len(in_control), 4)


class EpisodeMetrics(Hook):
    """Collects the per-cycle judgements and computes the run's metrics.

    Args:
        cycles: the planned number of cycles (the counterfactual judgements of the
            ceiling are computed for the planned evaluation window only).
        reads: the modalities whose messages the preset's controllers read (the ceiling's
            message tuples).
    """

    def __init__(self, cycles: int, reads: Sequence[str]):
        self.n = cycles
        self.reads = tuple(reads)
        self.correct = np.zeros(cycles, dtype=bool)
        self.governed = [""] * cycles
        self.distance = np.full(cycles, np.nan)
        self.danger = np.zeros(cycles, dtype=bool)
        self.modules: dict[str, list[tuple[int, bool]]] = {}
        self.tuples: list[tuple[int, ...]] = []
        self.masks: list[int] = []
        self.in_control: list[str | None] = [None] * cycles
        self.first_sensed: int | None = None  # a late predator's first cycle on the sensors
        self.light = np.zeros(cycles, dtype=np.int64)  # the light's message (``moved``)
        self.names_control = False
        self.done = 0

    def on_start(self, info: EpisodeInfo) -> None:
        self.info = info
        cfg = info.cfg
        sources = info.sources
        self.target = "light" if "light" in sources else (sources[0] if sources else "")
        self.danger_r = cfg.heat.danger_radius if cfg.heat.enabled else None
        self.start = eval_start(self.n, cfg.task.eval_fraction)
        self.task = info.task
        self.light_moves = bool(cfg.light.enabled and cfg.light.switch_to)  # ``moved``
        for m in info.controller.modules:
            if m.behaviour:
                self.modules[m.name] = []

    def on_cycle(self, record: CycleRecord) -> None:
        t = record.index
        j = record.judgement
        self.correct[t] = j.correct
        self.governed[t] = j.behaviour
        if self.first_sensed is None and record.seen.get("predator"):
            self.first_sensed = record.cycle
        if self.light_moves:
            self.light[t] = record.seen.get("light", 0)
        self.in_control[t] = ic = record.decision.in_control
        if ic is not None:
            self.names_control = True
        scene = record.scene
        rx, ry = scene.robot_after
        after = scene.sources_after
        if self.target:
            sx, sy = after[self.target]
            self.distance[t] = math.hypot(sx - rx, sy - ry)
        if self.danger_r is not None:
            hx, hy = after["heat"]
            self.danger[t] = math.hypot(hx - rx, hy - ry) < self.danger_r
        for name, ok in j.modules.items():  # modules (and the complete model's centers)
            self.modules.setdefault(name, []).append((t, ok))
        if t >= self.start and j.behaviour:
            seen = record.seen
            self.tuples.append(tuple(seen[m] for m in self.reads))
            self.masks.append(self.task.correct_moves(scene))
        self.done = t + 1

    def _moved(self, change: int, start: int, correct, governed) -> dict[str, Any]:
        """The ``moved`` metrics of a light that changed its path after cycle ``change``."""
        info, n = self.info, self.done
        w = n - start
        after = max(start, change)
        light = self.light[:n]
        old = np.isin(light, np.unique(light[:change]))
        new_at = np.flatnonzero(~old[change:])
        light_gov = np.array([g == "light" for g in governed[after:n]], dtype=bool)

        def share(mask: np.ndarray) -> float | None:
            sel = light_gov & mask[after:n]
            return round(float(np.mean(correct[after:n][sel])), 6) if sel.any() else None

        return {
            "stimulus": "light",
            "first_cycle": info.offset + change + 1,
            "first_new": None if not new_at.size else info.offset + change + int(new_at[0]) + 1,
            "before": {b: window_performance(correct[:change], governed[:change],
                                             max(0, change - w), b)
                       for b in info.task.names},
            "after": {b: window_performance(correct, governed, after, b)
                      for b in info.task.names},
            "light_old": share(old),
            "light_new": share(~old),
        }  # fmt: skip

    def result(self) -> dict[str, Any]:
        """The metrics of the cycles done (all of them, or those before an interruption)."""
        info, n = self.info, self.done
        cfg = info.cfg
        correct, governed = self.correct[:n], self.governed[:n]
        start = eval_start(n, cfg.task.eval_fraction)
        complete = n == self.n  # the counterfactuals cover the planned window only
        m: dict[str, Any] = {
            "preset": info.name,
            "seed": info.seed,
            "cycles": n,
            "controller": info.controller.name,
            "config": to_dict(cfg),
            "performance": window_performance(correct, governed, start, None),
            "ceiling": ceiling(self.tuples, self.masks) if complete else None,
            "behaviours": {
                b: window_performance(correct, governed, start, b) for b in info.task.names
            },
            "eval_window": [info.offset + start + 1, info.offset + n],
            "model": info.robot.model_path,
            "control_period_s": info.robot.control_period,
            "physics_timestep_s": info.robot.timestep,
        }
        directions = [k for k, m in enumerate(self.reads) if not m.endswith("_dist")]
        if complete and len(directions) < len(self.reads):  # two lights: the codes' worth
            m["ceiling_without_distance"] = ceiling(
                [tuple(t[k] for k in directions) for t in self.tuples], self.masks
            )
        distance = self.distance[:n]
        if n and not np.all(np.isnan(distance)):
            k = min(DISTANCE_CYCLES, n)
            m["mean_distance_first_100"] = round(float(np.nanmean(distance[:k])), 6)
            m["mean_distance_last_100"] = round(float(np.nanmean(distance[-k:])), 6)
        if cfg.heat.enabled and n:
            m["danger_rate"] = round(float(np.mean(self.danger[start:n])), 6)
        if cfg.food.enabled:
            m["meals"] = info.robot.meals
        if self.names_control and n - start >= 2:
            m["switches_per_100"] = switches_per_100(self.in_control[start:n])
        describe = getattr(info.controller, "describe_centers", None)
        if describe is not None:
            m["centers"] = describe()
        appear = cfg.predator.appear_at if cfg.predator.enabled else 0
        if appear and n > appear:  # a novel stimulus: the behaviours before and after it
            w = n - start
            after = max(start, appear)  # the evaluation window, from its appearance on
            m["novel"] = {
                "stimulus": "predator",
                "first_cycle": info.offset + appear + 1,
                "first_sensed": self.first_sensed,
                "before": {b: window_performance(correct[:appear], governed[:appear],
                                                 max(0, appear - w), b)
                           for b in info.task.names},
                "after": {b: window_performance(correct, governed, after, b)
                          for b in info.task.names},
            }  # fmt: skip
        elif appear:
            m["novel"] = {"stimulus": "predator", "first_cycle": None}  # not within the run
        change = cfg.light.switch_cycle if cfg.light.enabled and cfg.light.switch_to else 0
        if change and n > change:
            m["moved"] = self._moved(change, start, correct, governed)
        if self.modules and cfg.training.rewards == "modules":
            m["modules"] = {
                name: (
                    round(float(np.mean([ok for t, ok in log if t >= start])), 6)
                    if any(t >= start for t, _ in log)
                    else None
                )
                for name, log in self.modules.items()
            }
        return m
