"""The hierarchical architecture's own ceiling: the best any coordinator could do.

The hierarchical architecture's move is the weighted average of the modules' proposals
(weight = the proposer's ``weight()`` x the excitation the coordinator sends), so it can
only ever perform a move between what the modules proposed. :func:`fusion_ceiling` runs an
episode of a hierarchical preset and, over its evaluation window, tries every one of the
coordinator's answers (every excitation code) on every cycle against the task's
counterfactual judgement of all 16 moves; the best single answer per tuple of proposals
(what the coordinator sees), summed over the window and divided by its cycles, is the best
any coordinator policy could reach on that trajectory with those modules (their weights
read after each cycle's payoff). ``fusion_any_input`` counts the cycles on which *some*
code makes a correct move: the bound of a coordinator that saw anything at all (the lights'
distances, the ground truth) and answered each cycle apart, what the modules' proposals
themselves allow. Compare both with ``metrics.json``'s ``ceiling`` (the best message-only
policy)::

    python -m animat.fusion two-lights-hierarchical --seed 0 --set lcs.kind=accuracy
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from animat.cliparse import OneLineParser, user_errors
from animat.episode import CycleRecord, EpisodeInfo, Hook
from animat.metrics import eval_start
from contract import STAY
from controllers.architectures import Hierarchical


class _FusionProbe(Hook):
    """Per evaluation-window cycle: the proposals, their weights and the correct moves."""

    def on_start(self, info: EpisodeInfo) -> None:
        if not isinstance(info.controller, Hierarchical):
            raise ValueError("fusion_ceiling needs a hierarchical preset (arch.name=hierarchical)")
        self.ctrl = info.controller
        self.task = info.task
        self.names = tuple(s.name for s in self.ctrl.specs)
        self.start = eval_start(info.cycles, info.cfg.task.eval_fraction)
        self.rows: list[tuple[tuple[int | None, ...], tuple[float, ...], int]] = []

    def on_cycle(self, record: CycleRecord) -> None:
        if record.index < self.start or not record.judgement.behaviour:
            return
        names = self.names
        props = tuple(
            (p.motor if (p := record.decision.proposals.get(n)) is not None else None)
            for n in names
        )
        weights = tuple(self.ctrl.learners[n].weight() if props[k] is not None else 0.0
                        for k, n in enumerate(names))  # fmt: skip
        self.rows.append((props, weights, self.task.correct_moves(record.scene)))


def _fused(ctrl: Hierarchical, props, weights, code: int) -> int:
    """The move ``ctrl`` makes of the proposals ``props`` (module order; None: none) when
    its coordinator answers ``code`` (2 bits per module, the first module's highest)."""
    present = [m for m in props if m is not None]
    if len(present) < 2:  # the coordinator is not asked
        return present[0] if present else STAY
    n = len(props)
    levels = [ctrl.levels[(code >> (2 * (n - 1 - k))) & 3] for k in range(n)]
    return ctrl.fuse(props, weights, levels)


def fusion_ceiling(
    preset: str, seed: int = 0, overrides: Sequence[str] = (), cycles: int | None = None
) -> dict[str, Any]:
    """Run one episode; returns its ``performance`` and ``ceiling``, the ``fusion``
    ceiling (the best coordinator policy over the same window) and ``fusion_any_input``
    (the share of the window's cycles on which some coordinator answer is right)."""
    from animat.runner import run_episode

    probe = _FusionProbe()
    res = run_episode(preset, cycles=cycles, seed=seed, overrides=overrides, hooks=[probe],
                      progress=False)  # fmt: skip
    ctrl = probe.ctrl
    n = len(ctrl.specs)
    counts: dict[tuple, np.ndarray] = {}
    any_code = 0  # cycles on which some code makes a correct move
    for props, weights, mask in probe.rows:
        row = counts.setdefault(props, np.zeros(4**n))
        right = [(mask >> _fused(ctrl, props, weights, code)) & 1 for code in range(4**n)]
        row += right
        any_code += max(right)
    best = sum(row.max() for row in counts.values())
    m = res.metrics
    return {
        "preset": preset,
        "seed": seed,
        "performance": m["performance"],
        "ceiling": m["ceiling"],
        "ceiling_without_distance": m.get("ceiling_without_distance"),
        "fusion": round(best / len(probe.rows), 6) if probe.rows else None,
        "fusion_any_input": round(any_code / len(probe.rows), 6) if probe.rows else None,
        "proposal_tuples": len(counts),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m animat.fusion PRESET [--seed S] [--cycles N] [--set K=V ...]``."""
    ap = OneLineParser(prog="python -m animat.fusion", description=__doc__.split("\n")[0])
    ap.add_argument("preset", help="a hierarchical preset, e.g. two-lights-hierarchical")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cycles", type=int, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)

    def run() -> int:
        r = fusion_ceiling(args.preset, args.seed, args.set, args.cycles)
        for key, value in r.items():
            print(f"{key:26s} {value}")
        return 0

    return user_errors(ap.prog, run)


if __name__ == "__main__":
    raise SystemExit(main())
