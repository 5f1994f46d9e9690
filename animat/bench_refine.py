"""The paper's loop: train in the nominal world, deploy, refine onboard in a changed world, pull.

For each seed: train a rule set with :func:`animat.runner.run_episode` in the preset's
nominal world (its own learner, or the accuracy kind with ``--kind accuracy``; its default
length); deploy it to the node twin over a
virtual CAN bus in a changed world (default ``sensors.flip_prob=0.05``, ``robot.speed=0.15``)
with onboard learning on for ``--cycles`` cycles (:func:`animat.hil.run_hil`); read the
refined rule set back (``--pull``: ``PullBegin`` over ISO-TP, CRC checked). Then both the
deployed and the pulled rule set are evaluated frozen in the changed world
(``run_episode(..., ruleset=..., frozen=True)``) on held-out evaluation seeds, and the table
gives deployed vs pulled (mean over seeds, 95% t interval) and their paired difference.

    python -m animat.bench_refine [--preset light-circle] [--kind strength|accuracy]
        [--seeds 5] [--cycles 2000] [--eval-seeds 3] [--eval-cycles 1000] [--json FILE]
"""

from __future__ import annotations

import json
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

from animat.cliparse import OneLineParser, user_errors

#: The changed world of the refinement (the issue's example).
CHANGED = ("sensors.flip_prob=0.05", "robot.speed=0.15")
#: Held-out evaluation seeds start here (training uses the seeds 0.., refinement 1000..).
EVAL_SEED_BASE = 100_000
REFINE_SEED_BASE = 1000
#: The learner kinds a rule set can be trained with (``lcs.kind``, and ``coordinator.kind``).
KINDS = ("strength", "accuracy")


def interval(values: Sequence[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95% t interval (0 for a single value):
    :func:`animat.reproduce.ci95`."""
    from animat.reproduce import ci95

    m, h = ci95(values)
    return m, 0.0 if math.isnan(h) else h


def evaluate(
    preset: str, ruleset: str, overrides: Sequence[str], seeds: Sequence[int], cycles: int | None
) -> float:
    """Mean performance of ``ruleset`` frozen in the world ``overrides`` over ``seeds``."""
    from animat.runner import run_episode

    perf = [
        run_episode(
            preset, cycles=cycles, seed=s, overrides=overrides, ruleset=ruleset, frozen=True,
            progress=False,
        ).metrics["performance"]
        for s in seeds
    ]  # fmt: skip
    return statistics.fmean(perf)


def refine_loop(
    preset: str = "light-circle",
    seeds: int = 5,
    cycles: int = 2000,
    *,
    train_cycles: int | None = None,
    eval_seeds: int = 3,
    eval_cycles: int | None = 1000,
    overrides: Sequence[str] = CHANGED,
    firmware: bool = False,
    workdir: str | None = None,
    kind: str = "strength",
    learner_sets: Sequence[str] = (),
) -> dict[str, Any]:
    """Run the loop for ``seeds`` seeds; returns the per-seed rows and the summary.

    ``kind``: the learner kind of the rule set trained (every module's and the
    coordinator's). ``learner_sets``: ``KEY=VALUE`` settings of the deployed rule set's
    learners, for the refinement (e.g. ``beta=0.05``; :func:`with_learner_settings`)."""
    if kind not in KINDS:
        raise ValueError(f"kind: use one of {', '.join(KINDS)}, got {kind!r}")
    settings = parse_learner_sets(learner_sets)
    from animat.hil import run_hil
    from animat.runner import run_episode

    t0 = time.perf_counter()
    rows = []
    held_out = [EVAL_SEED_BASE + k for k in range(eval_seeds)]
    with tempfile.TemporaryDirectory(prefix="animat-refine-", dir=workdir) as tmp:
        for s in range(seeds):
            trained = run_episode(preset, cycles=train_cycles, seed=s, progress=False,
                                  overrides=_kind_sets(kind))  # fmt: skip
            deployed = os.path.join(tmp, f"deployed-{s}.json")
            with open(deployed, "w", encoding="utf-8") as fh:
                json.dump(with_learner_settings(trained.ruleset, settings), fh)
            pulled = os.path.join(tmp, f"pulled-{s}.json")
            hil = run_hil(
                preset, cycles=cycles, seed=REFINE_SEED_BASE + s, overrides=overrides,
                ruleset=deployed, learning=True, pull=pulled, progress=False,
                firmware=firmware,
            )  # fmt: skip
            rows.append(
                {
                    "seed": s,
                    "train_performance": trained.metrics["performance"],
                    "refine_performance": hil.metrics["performance"],
                    "pulled_crc": hil.metrics["hil"]["pulled_crc"],
                    "deployed": evaluate(preset, deployed, overrides, held_out, eval_cycles),
                    "pulled": evaluate(preset, pulled, overrides, held_out, eval_cycles),
                }
            )
    dep = [r["deployed"] for r in rows]
    pul = [r["pulled"] for r in rows]
    diff = [p - d for p, d in zip(pul, dep, strict=True)]
    summary = {}
    for name, vals in (("deployed", dep), ("pulled", pul), ("difference", diff)):
        m, h = interval(vals)
        summary[name] = {"mean": round(m, 4), "ci95": round(h, 4)}
    summary["pulled_better"] = sum(d > 0 for d in diff)
    return {
        "preset": preset,
        "changed_world": list(overrides),
        "seeds": seeds,
        "refine_cycles": cycles,
        "train_cycles": train_cycles,
        "eval_seeds": held_out,
        "eval_cycles": eval_cycles,
        "engine": "firmware" if firmware else "python",
        "kind": kind,
        "learner_sets": dict(settings),
        "rows": rows,
        "summary": summary,
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def parse_learner_sets(items: Sequence[str]) -> dict[str, Any]:
    """``["KEY=VALUE", ...]`` as a mapping, each value read as JSON (``0.05``, ``false``)
    or else kept as text; ``ValueError`` naming a malformed item."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or not text.strip():
            raise ValueError(f"learner setting {item!r}: use KEY=VALUE, e.g. beta=0.05")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text.strip()
    return out


def with_learner_settings(ruleset: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``ruleset`` whose learners have ``settings`` in their configs: each key
    goes to every module whose config has it (the deployed learners' settings for the
    refinement; frozen, they decide as before). ``ValueError`` when no module has a key."""
    rs = json.loads(json.dumps(ruleset))
    for key, value in settings.items():
        mods = [m for m in rs["modules"].values() if key in m["config"]]
        if not mods:
            raise ValueError(
                f"learner setting {key!r}: no module of this rule set has it (its kinds: "
                f"{', '.join(sorted({m.get('kind', 'strength') for m in rs['modules'].values()}))})"
            )
        for m in mods:
            m["config"][key] = value
    return rs


def _kind_sets(kind: str) -> list[str]:
    """The training's overrides for a learner kind (none for the paper's strength LCS)."""
    return [] if kind == "strength" else [f"lcs.kind={kind}", f"coordinator.kind={kind}"]


def print_table(r: dict[str, Any], file: Any = None) -> None:
    """The per-seed rows and the summary, as text."""
    out = file or sys.stdout
    print(
        f"{r['preset']} ({r['kind']}): trained nominal, refined onboard ({r['engine']}) for "
        f"{r['refine_cycles']} cycles in {' '.join(r['changed_world'])}, evaluated frozen "
        f"there on {len(r['eval_seeds'])} held-out seeds x {r['eval_cycles']} cycles",
        file=out,
    )
    print(f"{'seed':>4}  {'deployed':>8}  {'pulled':>8}  {'diff':>7}", file=out)
    for row in r["rows"]:
        d = row["pulled"] - row["deployed"]
        print(
            f"{row['seed']:>4}  {row['deployed']:>8.3f}  {row['pulled']:>8.3f}  {d:>+7.3f}",
            file=out,
        )
    s = r["summary"]
    for name in ("deployed", "pulled", "difference"):
        print(f"{name:>10}: {s[name]['mean']:+.3f} +/- {s[name]['ci95']:.3f} (95% t)", file=out)
    print(
        f"pulled better on {s['pulled_better']} of {r['seeds']} seeds; {r['wall_s']:.0f} s",
        file=out,
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = OneLineParser(prog="python -m animat.bench_refine", description=__doc__.split("\n")[0])
    p.add_argument("--preset", default="light-circle")
    p.add_argument(
        "--kind", choices=KINDS, default="strength",
        help="the learner kind trained, deployed and refined (default strength)",
    )  # fmt: skip
    p.add_argument("--seeds", type=int, default=5, help="training seeds (default 5)")
    p.add_argument("--cycles", type=int, default=2000, help="onboard refinement cycles")
    p.add_argument("--train-cycles", type=int, default=None, help="default: the preset's")
    p.add_argument("--eval-seeds", type=int, default=3, help="held-out evaluation seeds")
    p.add_argument("--eval-cycles", type=int, default=1000, help="cycles per evaluation")
    p.add_argument(
        "--set", action="append", default=None, metavar="KEY=VALUE",
        help=f"the changed world (default: {' '.join(CHANGED)})",
    )  # fmt: skip
    p.add_argument("--firmware", action="store_true", help="refine in the C runtime")
    p.add_argument(
        "--learner-set", action="append", default=[], metavar="KEY=VALUE",
        help="a setting of the deployed learners for the refinement, e.g. beta=0.05 "
        "(repeatable; each goes to every module whose config has it)",
    )  # fmt: skip
    p.add_argument("--json", default=None, metavar="FILE", help="write the results here")
    args = p.parse_args(argv)
    for name in ("seeds", "cycles", "eval_seeds", "eval_cycles"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} takes a whole number >= 1")
    try:
        parse_learner_sets(args.learner_set)
    except ValueError as exc:
        p.error(str(exc))
    p.check_output(args.json)  # before the runs, not after them

    def run() -> int:
        # a setting no learner has, or one its config refuses: one line (user_errors)
        r = refine_loop(
            args.preset, args.seeds, args.cycles, train_cycles=args.train_cycles,
            eval_seeds=args.eval_seeds, eval_cycles=args.eval_cycles,
            overrides=tuple(args.set) if args.set else CHANGED, firmware=args.firmware,
            kind=args.kind, learner_sets=args.learner_set,
        )  # fmt: skip
        print_table(r)
        if args.json:
            from animat.files import write_json

            write_json(args.json, r)
            print(f"wrote {args.json}")
        return 0

    return user_errors(p.prog, run)


if __name__ == "__main__":
    raise SystemExit(main())
