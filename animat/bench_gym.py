"""What a Gymnasium step costs against a cycle of ``animat run`` (medians of interleaved
repeats), and what building and resetting an environment cost.

    python -m animat.bench_gym [--cycles 3000] [--repeats 5]

Needs gymnasium (``pip install -e ".[gym]"``).
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from animat.cliparse import OneLineParser


def _env_steps(eid: str, n: int, wrapped: bool) -> float:
    import gymnasium

    import animat.gym as ag

    env = gymnasium.make(eid, cycles=n) if wrapped else ag.AnimatEnv(ag.ENV_IDS[eid], cycles=n)
    actions = np.random.default_rng(0).integers(16, size=n).tolist()
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    dt = time.perf_counter() - t0
    env.close()
    return n / dt


def _runner(preset: str, n: int) -> float:
    from animat.runner import run_episode

    r = run_episode(preset, cycles=n, seed=0, controller="random", progress=False)
    return r.metrics["timing"]["cycles_per_s"]


def _build_reset(eid: str) -> tuple[float, float]:
    import animat.gym as ag

    t0 = time.perf_counter()
    env = ag.AnimatEnv(ag.ENV_IDS[eid])
    t1 = time.perf_counter()
    for s in range(100):
        env.reset(seed=s)
    t2 = time.perf_counter()
    env.close()
    return (t1 - t0) * 1e3, (t2 - t1) / 100 * 1e3


def _lcs_pair(seed: int) -> tuple[float, float]:
    import gymnasium

    import animat.gym as ag
    from animat.runner import build_controller, run_episode

    r = run_episode("light-circle", seed=seed, controller="lcs", progress=False)
    env = gymnasium.make("animat/LightCircle-v0")
    ctrl = build_controller(env.unwrapped.config, np.random.default_rng([seed, 1]))
    obs, info = env.reset(seed=seed)
    truncated, n = False, 0
    t0 = time.perf_counter()
    while not truncated:
        d = ctrl.decide(ag.messages(obs))
        obs, reward, _, truncated, info = env.step(d.motor)
        ctrl.reward(ag.payoff(d, reward, info))
        n += 1
    dt = time.perf_counter() - t0
    env.close()
    return r.metrics["timing"]["cycles_per_s"], n / dt


def _line(name: str, rate: float) -> str:
    return f"  {name:<18} {rate:8,.0f} cycles/s  {1e6 / rate:6.1f} us/cycle"


def main(argv=None) -> int:
    ap = OneLineParser(prog="python -m animat.bench_gym", description=__doc__)
    ap.add_argument("--cycles", type=int, default=3000, help="cycles per repeat (3000)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats; medians reported (5)")
    args = ap.parse_args(argv)
    if args.cycles < 1 or args.repeats < 1:
        ap.error("--cycles and --repeats take whole numbers >= 1")
    n, reps = args.cycles, args.repeats
    worlds = (("light-circle", "animat/LightCircle-v0"), ("heat-light", "animat/HeatLight-v0"))
    for preset, eid in worlds:
        rows: dict[str, list[float]] = {"animat run loop": [], "env (make)": [],
                                        "env (unwrapped)": []}  # fmt: skip
        for _ in range(reps):  # interleaved
            rows["animat run loop"].append(_runner(preset, n))
            rows["env (make)"].append(_env_steps(eid, n, True))
            rows["env (unwrapped)"].append(_env_steps(eid, n, False))
        br = [_build_reset(eid) for _ in range(reps)]
        print(f"{preset}: {n} cycles x {reps} repeats, random actions (medians)")
        for k, v in rows.items():
            print(_line(k, statistics.median(v)))
        print(f"  build {statistics.median(b for b, _ in br):.1f} ms, "
              f"reset {statistics.median(r for _, r in br):.3f} ms")  # fmt: skip
    pairs = [_lcs_pair(s) for s in range(reps)]
    print(f"light-circle with the LCS, its preset's cycles x {reps} seeds (medians)")
    print(_line("animat run loop", statistics.median(p[0] for p in pairs)))
    print(_line("env + LCS", statistics.median(p[1] for p in pairs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
