"""``animat bench learners``: both learner kinds in every architecture, beside xcsf's XCS.

For each world -- ``light-circle``, ``heat-light``, two lights and three behaviours -- the
benchmark runs the world's presets (its architectures) with the strength learner (the
paper's LCS) and with the accuracy learner (XCS), and, when the GPL-3 library ``xcsf`` is
installed (``pip install -e ".[bench]"``), xcsf's XCS as a *monolithic* controller: ternary
conditions over the monolithic learner's concatenated input bits, the 16 motor messages as
integer actions, population 2,000, 10 % random exploration (epsilon-greedy), rewarded by
the task's payoff every cycle, otherwise xcsf's defaults. Every system runs the same seeds
in one run (a process pool); the table reports, as the mean over seeds (95 % bootstrap
interval), the performance over the evaluation window, ``performance / ceiling``, the
cycles to reach 90 % of the final performance (the first curve block at or above it,
phase 1 of two-phase training counted), and cycles per second (median; the machine's load
moves it).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

import numpy as np

from animat.cliparse import OneLineParser, check_output_file, user_errors
from animat.files import write_json
from animat.reproduce import _reach as _reach_level
from animat.reproduce import _say
from controllers import Controller, Decision

#: xcsf's settings beside ours (the issue's measurement): population, exploration.
XCSF_POPULATION = 2000
XCSF_EXPLORE = 0.1


def xcsf_available() -> bool:
    """Whether the optional benchmark library xcsf can be imported."""
    try:
        import xcsf  # noqa: F401
    except ImportError:
        return False
    return True


class XcsfController(Controller):
    """xcsf's XCS as a monolithic controller (benchmarks only; xcsf is GPL-3).

    The inputs' messages are concatenated MSB first into one bit vector (the monolithic
    learner's message), each bit a 0.0/1.0 input of ternary conditions; the action is the
    motor message. While learning it explores with probability ``explore`` and every
    payoff updates it (single-step); frozen, it exploits and is not updated.

    Args:
        inputs: ``(modality, bits)`` pairs, as the monolithic module reads them.
        seed: xcsf's ``random_state``.
        population: xcsf's ``pop_size``.
        explore: xcsf's ``p_explore``.
    """

    name = "xcsf"
    learning = True

    def __init__(
        self,
        inputs: Sequence[tuple[str, int]],
        seed: int,
        population: int = XCSF_POPULATION,
        explore: float = XCSF_EXPLORE,
    ):
        import xcsf

        self.inputs = tuple(inputs)
        self.bits = sum(b for _, b in self.inputs)
        self.xcs = xcsf.XCS(
            x_dim=self.bits,
            y_dim=1,
            n_actions=16,
            omp_num_threads=1,
            random_state=int(seed),
            pop_size=int(population),
            p_explore=float(explore),
            pop_init=False,
            condition={"type": "ternary", "args": {"bits": 1}},
            action={"type": "integer"},
            prediction={"type": "constant"},
        )
        self._state = np.zeros(self.bits)
        self._weights = 1 << np.arange(self.bits - 1, -1, -1)
        self._open = False

    def decide(self, messages: Mapping[str, int]) -> Decision:
        msg = 0
        for name, bits in self.inputs:
            msg = (msg << bits) | int(messages[name])
        self._state[:] = (msg & self._weights) != 0
        xcs = self.xcs
        xcs.init_trial()
        xcs.init_step()
        motor = int(xcs.decision(self._state, bool(self.learning)))
        self._open = True
        if not self.learning:
            self._close()
        return Decision(motor)

    def reward(self, payoff: float | Mapping[str, float]) -> None:
        if not self._open or isinstance(payoff, Mapping):
            return
        self.xcs.update(float(payoff), True)
        self._close()

    def _close(self) -> None:
        self.xcs.end_step()
        self.xcs.end_trial()
        self._open = False


@dataclass(frozen=True)
class System:
    """One column of the benchmark: an architecture preset with a learner kind, or xcsf."""

    world: str
    label: str
    preset: str
    sets: tuple[str, ...] = ()
    kind: str = "strength"  # "strength", "accuracy" or "xcsf"

    @property
    def name(self) -> str:
        return f"{self.label}, {self.kind}" if self.kind != "xcsf" else "xcsf XCS, monolithic"


def _systems(world: str, archs: Sequence[tuple[str, str, tuple[str, ...]]], mono: str,
             mono_sets: tuple[str, ...] = ()) -> list[System]:  # fmt: skip
    out = [
        System(world, label, preset, sets, kind)
        for label, preset, sets in archs
        for kind in ("strength", "accuracy")
    ]
    out.append(System(world, "monolithic", mono, mono_sets, "xcsf"))
    return out


_HEAT_MONO = ("arch.name=monolithic", "training.rewards=blackbox")
#: The complete model on heat-light: its centers feel the heat pain (README, "Learners side
#: by side").
_HEAT_COMPLETE = ("arch.name=tinbergen", "task.center_pain=true", "task.heat_pain=1.25")

#: The benchmark, world by world.
SYSTEMS: tuple[System, ...] = (
    *_systems("light-circle", [("monolithic", "light-circle", ())], "light-circle"),
    *_systems(
        "heat-light",
        [
            ("hierarchical", "heat-light", ()),
            ("monolithic", "heat-light", _HEAT_MONO),
            ("complete model", "heat-light", _HEAT_COMPLETE),
        ],
        "heat-light",
        _HEAT_MONO,
    ),
    *_systems(
        "two-lights",
        [(a, f"two-lights-{a}", ()) for a in ("monolithic", "vectorial", "hierarchical")],
        "two-lights-monolithic",
    ),
    *_systems(
        "three",
        [
            ("monolithic", "three-monolithic", ()),
            ("switch", "three-switch", ()),
            ("two-phase", "three-switch-two-phase", ()),
            ("complete model", "three-tinbergen", ()),
        ],
        "three-monolithic",
    ),  # fmt: skip
)
WORLDS = tuple(dict.fromkeys(s.world for s in SYSTEMS))


def warm_up() -> None:
    """Compile (or load from numba's cache) both learners' kernels once per process, so
    that no run's cycles per second counts it."""
    from controllers import LCSConfig, make_learner
    from controllers.xcs_config import XCSConfig

    for cfg in (LCSConfig(population_size=20), XCSConfig(population_size=40)):
        learner = make_learner(cfg, np.random.default_rng(0))
        for m in range(40):
            learner.step([m % 16])
            learner.reward(1.0)


def _reach(curve: Sequence[float], final: float, block: int, offset: int) -> float:
    """First cycle (block end, ``offset`` added) whose block reaches 90 % of ``final``."""
    return _reach_level(curve, 0.9 * final, block, offset)


def run_one(system: System, seed: int, scale: float = 1.0) -> dict[str, Any]:
    """Run one system on one seed (in a worker process); returns its numbers."""
    from animat.presets import module_specs
    from animat.reproduce import Experiment, scaled_sets
    from animat.runner import curve, performance_ratio, resolve_config, run_episode

    kind_sets = () if system.kind in ("strength", "xcsf") else (
        "lcs.kind=accuracy", "coordinator.kind=accuracy")  # fmt: skip
    exp = Experiment(system.name, system.preset, (*system.sets, *kind_sets))
    sets, cycles, _ = scaled_sets(exp, scale)
    cfg = resolve_config(system.preset, sets)
    controller: Any = "lcs"
    if system.kind == "xcsf":
        controller = XcsfController(module_specs(cfg, "monolithic")[0].inputs, seed)
    t0 = time.perf_counter()
    res = run_episode(
        system.preset, cycles=cycles, seed=seed, config=cfg, controller=controller,
        progress=False,
    )  # fmt: skip
    m = res.metrics
    offset = m["cycles"] - len(res.correct)
    block = max(10, (cycles - offset) // 60)
    perf = m["performance"]
    c = curve(res.correct, block)
    return {
        "world": system.world,
        "system": system.name,
        "seed": seed,
        "cycles": m["cycles"],
        "sets": sets,
        "performance": perf,
        "ceiling": m["ceiling"],
        "ceiling_without_distance": m.get("ceiling_without_distance"),
        "ratio": performance_ratio(m),
        "behaviours": m["behaviours"],
        "danger_rate": m.get("danger_rate"),
        "reach_90": _reach(c, perf or 0.0, block, offset),
        "cycles_per_s": m["timing"]["cycles_per_s"],
        "wall_s": round(time.perf_counter() - t0, 2),
        "block": block,
        "curve": c,
        "phase1": {k: v["performance"] for k, v in m.get("phase1", {}).items()},
    }


def bench_learners(
    seeds: int = 5,
    jobs: int | None = None,
    worlds: Sequence[str] | None = None,
    scale: float = 1.0,
    first_seed: int = 1000,
    log=sys.stderr,
) -> dict[str, Any]:
    """Run the benchmark; returns ``{"meta", "systems": [aggregates], "runs": [...]}``."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"--seeds takes a whole number >= 1, got {seeds!r}")
    if not 0 < scale <= 1:
        raise ValueError(f"--scale takes a number in (0, 1], got {scale!r}")
    if isinstance(first_seed, bool) or not isinstance(first_seed, int) or first_seed < 0:
        raise ValueError(f"--first-seed takes a whole number >= 0, got {first_seed!r}")
    worlds = list(worlds or WORLDS)
    unknown = sorted(set(worlds) - set(WORLDS))
    if unknown:
        raise ValueError(f"unknown world(s) {unknown}; use some of {', '.join(WORLDS)}")
    have_xcsf = xcsf_available()
    systems = [s for s in SYSTEMS if s.world in worlds and (have_xcsf or s.kind != "xcsf")]
    seed_list = list(range(first_seed, first_seed + seeds))
    tasks = [(s, k) for s in systems for k in seed_list]
    tasks.sort(key=lambda t: -_length(t[0]))
    jobs = jobs or os.cpu_count() or 1
    _say(log, f"bench learners: {len(systems)} systems x {seeds} seeds = {len(tasks)} runs on "
              f"{jobs} worker(s)" + ("" if have_xcsf else "; xcsf is not installed: its column "
              "is skipped (pip install -e '.[bench]')"))  # fmt: skip
    t0 = time.perf_counter()
    runs = []
    if jobs <= 1:
        warm_up()
        for i, (s, k) in enumerate(tasks, 1):
            runs.append(run_one(s, k, scale))
            _progress(log, i, len(tasks), runs[-1], t0)
    else:
        with ProcessPoolExecutor(
            max_workers=jobs, mp_context=get_context("spawn"), initializer=warm_up
        ) as pool:
            futs = [pool.submit(run_one, s, k, scale) for s, k in tasks]
            for i, fut in enumerate(as_completed(futs), 1):
                runs.append(fut.result())
                _progress(log, i, len(tasks), runs[-1], t0)
    order = {(s.world, s.name): i for i, s in enumerate(SYSTEMS)}
    runs.sort(key=lambda r: (order[(r["world"], r["system"])], r["seed"]))
    return {
        "meta": {
            "seeds": seed_list,
            "scale": scale,
            "jobs": jobs,
            "xcsf": have_xcsf,
            "wall_s": round(time.perf_counter() - t0, 1),
        },  # fmt: skip
        "systems": aggregate(runs),
        "runs": runs,
    }


def _length(s: System) -> int:
    from animat.presets import get_preset

    return get_preset(s.preset).cycles


def aggregate(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (world, system): means and 95 % bootstrap intervals over seeds."""
    from animat.reproduce import bootstrap

    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in runs:
        groups.setdefault((r["world"], r["system"]), []).append(r)
    out = []
    for (world, system), rs in groups.items():
        row: dict[str, Any] = {"world": world, "system": system, "seeds": len(rs)}
        for key in ("performance", "ratio", "reach_90", "danger_rate"):
            vals = [r[key] for r in rs if r.get(key) is not None]
            if vals:
                row[key] = bootstrap(vals)
        names = sorted({b for r in rs for b in r["behaviours"]})
        if len(names) > 1:
            row["behaviours"] = {
                b: bootstrap([r["behaviours"][b] for r in rs if r["behaviours"].get(b) is not None])
                for b in names
            }
        row["cycles_per_s"] = statistics.median(r["cycles_per_s"] for r in rs)
        out.append(row)
    return out


def _progress(log, i, n, r, t0) -> None:
    _say(log, f"[{i}/{n}] {r['world']}: {r['system']} seed {r['seed']}: performance "
              f"{r['performance']:.3f}, ceiling {r['ceiling']:.3f} ({r['wall_s']:.0f} s; "
              f"{time.perf_counter() - t0:.0f} s elapsed)")  # fmt: skip


def _cell(v: Any, digits: int = 3) -> str:
    if v is None:
        return "n/a"
    mean, lo, hi = v
    if math.isnan(mean):
        return "never"
    if digits == 0:
        return f"{mean:,.0f}"
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def table(result: Mapping[str, Any]) -> str:
    """The benchmark as a markdown table."""
    lines = [
        "| world | system | performance | performance / ceiling | cycles to 90 % | cycles/s |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in result["systems"]:
        lines.append(
            f"| {row['world']} | {row['system']} | {_cell(row.get('performance'))} | "
            f"{_cell(row.get('ratio'))} | {_cell(row.get('reach_90'), 0)} | "
            f"{row['cycles_per_s']:,.0f} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``animat bench learners`` / ``python -m animat.bench_learners``."""
    ap = OneLineParser(prog="animat bench learners", description=__doc__.split("\n")[0])
    add_arguments(ap)
    args = ap.parse_args(argv)
    return user_errors(ap.prog, lambda: run_cli(args))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``animat bench learners``."""
    ap.add_argument("--seeds", type=int, default=5, help="seeds per system (default 5)")
    ap.add_argument("--first-seed", type=int, default=1000,
                    help="the first seed (default 1000, the reproduction's)")  # fmt: skip
    ap.add_argument("--json", default=None, metavar="FILE", help="write every number here")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores)")
    ap.add_argument(
        "--worlds",
        default=",".join(WORLDS),
        help=f"comma-separated worlds (default all: {','.join(WORLDS)})",
    )
    ap.add_argument("--scale", type=float, default=1.0,
                    help="shorten every run to this fraction of its cycles")  # fmt: skip


def run_cli(args: argparse.Namespace) -> int:
    """Run with parsed options; print the table (and write the JSON)."""
    worlds = [w for w in args.worlds.split(",") if w]
    check_output_file(args.json)  # before the runs, not after them
    res = bench_learners(args.seeds, args.jobs, worlds, args.scale, first_seed=args.first_seed)
    seeds = res["meta"]["seeds"]
    missing = "" if res["meta"]["xcsf"] else " (xcsf not installed: its rows are missing)"
    print(f"animat bench learners: seeds {seeds[0]}-{seeds[-1]}, scale {args.scale:g}, "
          f"{res['meta']['wall_s']:.0f} s{missing}")  # fmt: skip
    print(table(res))
    if args.json:
        write_json(args.json, res)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
