"""``animat bench sim``: the cost of everything a control cycle does around the physics.

Measured side by side in one process, interleaved over several repeats (medians):

- **cycle**: a whole cycle of a ``light-circle`` episode with the ``random`` controller
  (scenario, physics, sensing, motor layer, task judgement, controller, the episode's CSV
  row and metrics);
- **physics**: the physics part of those same cycles (``SimRobot.physics_s`` with
  ``profile`` on: the substeps with sensors off and the final ``mj_forward`` that computes
  the sensors), timed inside the episode so that it sees the same states and contacts;
- **mj_step**: raw ``mujoco.mj_step`` calls of the same compiled model with sensors on, on
  copies of the episode's state taken every 10th cycle by a hook (its time is excluded
  from the cycle's).

``overhead = (cycle - physics) / mj_step``, in raw ``mj_step`` calls; the target is <= 15.
"""

from __future__ import annotations

import statistics
import tempfile
import time

import mujoco
import numpy as np

from animat.episode import CycleRecord, EpisodeInfo, Hook
from animat.episode_csv import EpisodeCsv
from animat.metrics import EpisodeMetrics
from animat.runner import controller_reads, episode_loop, resolve_config
from animat.tasks import make_task
from controllers import RandomController
from robot.sim import SimRobot


class _RawSteps(Hook):
    """Every 10th cycle, time 10 raw ``mj_step`` calls on a copy of the robot's state."""

    def __init__(self) -> None:
        self.raw_s = 0.0
        self.raw_n = 0
        self.side_s = 0.0  # this hook's own time, excluded from the cycle's

    def on_start(self, info: EpisodeInfo) -> None:
        self.robot = info.robot
        self.scratch = mujoco.MjData(info.robot.model)

    def on_cycle(self, record: CycleRecord) -> None:
        if (record.index + 1) % 10:
            return
        t1 = time.perf_counter()
        m = self.robot.model
        mujoco.mj_copyData(self.scratch, m, self.robot.data)
        t2 = time.perf_counter()
        for _ in range(10):
            mujoco.mj_step(m, self.scratch)
        t3 = time.perf_counter()
        self.raw_s += t3 - t2
        self.raw_n += 10
        self.side_s += t3 - t1


def bench_sim(preset: str = "light-circle", cycles: int = 3000, repeats: int = 5) -> dict:
    """Run the interleaved measurement; returns medians in microseconds and the ratio."""
    cfg = resolve_config(preset)
    task = make_task(cfg)
    reads = controller_reads(cfg)
    cyc, phys, raw = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            with SimRobot(cfg, seed=rep) as robot:
                robot.profile = True
                side = _RawSteps()
                hooks = [EpisodeMetrics(cycles, reads), EpisodeCsv(f"{tmp}/e.csv"), side]
                ctrl = RandomController(np.random.default_rng(rep))
                t0 = time.perf_counter()
                episode_loop(preset, cfg, robot, ctrl, task, cycles, rep, hooks)
                total = time.perf_counter() - t0 - side.side_s
                cyc.append(total / cycles)
                phys.append(robot.physics_s / cycles)
                raw.append(side.raw_s / side.raw_n)
    c, p, s = (statistics.median(v) * 1e6 for v in (cyc, phys, raw))
    return {
        "preset": preset,
        "cycles": cycles,
        "repeats": repeats,
        "cycle_us": round(c, 2),
        "physics_us": round(p, 2),
        "mj_step_us": round(s, 3),
        "substeps": cfg.sim.substeps,
        "overhead_us": round(c - p, 2),
        "overhead_in_mj_steps": round((c - p) / s, 2),
        "cycles_per_s": round(1e6 / c, 1),
        "target_mj_steps": 15,
    }


def print_sim(r: dict) -> None:
    """Print a :func:`bench_sim` result as a small table."""
    ok = "meets" if r["overhead_in_mj_steps"] <= r["target_mj_steps"] else "MISSES"
    print(
        f"animat bench sim: {r['preset']}, {r['cycles']} cycles x {r['repeats']} repeats (medians)"
    )
    print(f"  full cycle          {r['cycle_us']:9.1f} us   ({r['cycles_per_s']:,.0f} cycles/s)")
    print(
        f"  physics part        {r['physics_us']:9.1f} us   ({r['substeps']} substeps + mj_forward)"
    )
    print(f"  raw mj_step         {r['mj_step_us']:9.2f} us")
    print(
        f"  around the physics  {r['overhead_us']:9.1f} us = {r['overhead_in_mj_steps']:.1f} "
        f"mj_step calls ({ok} the <= {r['target_mj_steps']} target)"
    )
