"""``animat bench sim``: the cost of everything a control cycle does around the physics.

Measured side by side in one process, interleaved over several repeats (medians):

- **cycle**: a whole cycle of a ``light-circle`` episode with the ``random`` controller
  (scenario, physics, sensing, motor layer, task judgement, controller, episode row);
- **physics**: the physics part of those same cycles (``SimRobot._physics``: the substeps
  with sensors off and the final ``mj_forward`` that computes the sensors), timed inside
  the episode so that it sees the same states and contacts;
- **mj_step**: raw ``mujoco.mj_step`` calls of the same compiled model with sensors on, on
  copies of the episode's state taken every 10th cycle (their time is excluded from the
  cycle's).

``overhead = (cycle - physics) / mj_step``, in raw ``mj_step`` calls; the target is <= 15.
"""

from __future__ import annotations

import statistics
import tempfile
import time

import mujoco
import numpy as np

from animat.runner import _loop, resolve_config
from animat.tasks import make_task
from controllers import RandomController
from robot.sim import SimRobot


def bench_sim(preset: str = "light-circle", cycles: int = 3000, repeats: int = 5) -> dict:
    """Run the interleaved measurement; returns medians in microseconds and the ratio."""
    cfg = resolve_config(preset)
    task = make_task(cfg, cfg.task)
    cyc, phys, raw = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            with SimRobot(cfg, seed=rep) as robot:
                m = robot.model
                scratch = mujoco.MjData(m)
                timed = {"physics": 0.0, "raw": 0.0, "raw_n": 0, "calls": 0}
                inner = robot._physics

                def physics(robot=robot, inner=inner, timed=timed, scratch=scratch, m=m):
                    # Time the real physics of this cycle; every 10th cycle also time 10
                    # raw mj_step calls on a copy of the same state (not part of the cycle).
                    t0 = time.perf_counter()
                    inner()
                    t1 = time.perf_counter()
                    timed["physics"] += t1 - t0
                    timed["calls"] += 1
                    if timed["calls"] % 10 == 0:
                        mujoco.mj_copyData(scratch, m, robot.data)
                        t2 = time.perf_counter()
                        for _ in range(10):
                            mujoco.mj_step(m, scratch)
                        t3 = time.perf_counter()
                        timed["raw"] += t3 - t2
                        timed["raw_n"] += 10
                        timed["side"] = timed.get("side", 0.0) + (t3 - t1)

                robot._physics = physics
                ctrl = RandomController(np.random.default_rng(rep))
                t0 = time.perf_counter()
                _loop(preset, cfg, robot, ctrl, task, cycles, rep, tmp, False, ())
                total = time.perf_counter() - t0 - timed.get("side", 0.0)
                cyc.append(total / cycles)
                phys.append(timed["physics"] / cycles)
                raw.append(timed["raw"] / timed["raw_n"])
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
