"""The classifier system learns: the 6-multiplexer, credit along chains (through the
environment and through internal messages), and light following with the default config."""

import math

import numpy as np
import pytest

from animat.bench_lcs import MUX_CONFIG, learning_curve, multiplexer6
from contract import DIRECTION_VECTORS, decode_motor
from controllers import ClassifierSystem, LCSConfig, ModuleSpec, build


def test_multiplexer_function():
    # address 10 (= 2) selects data bit 2 counted from the left of the 4 data bits
    assert multiplexer6(0b10_0010) == 1
    assert multiplexer6(0b10_1101) == 0
    assert multiplexer6(0b00_1000) == 1 and multiplexer6(0b00_0111) == 0
    assert multiplexer6(0b11_0001) == 1 and multiplexer6(0b11_1110) == 0
    assert sum(multiplexer6(x) for x in range(64)) == 32


def mux_run(seed: int, steps: int = 20_000) -> np.ndarray:
    lcs = ClassifierSystem(MUX_CONFIG, rng=np.random.default_rng(seed))
    xs = np.random.default_rng(seed + 10_000).integers(64, size=steps).tolist()
    right = np.zeros(steps, bool)
    for k, x in enumerate(xs):
        right[k] = lcs.step([x]) == multiplexer6(x)
        lcs.reward(1.0 if right[k] else 0.0)
    return right


def test_multiplexer_one_seed():
    """CI version: one seed, the full 20,000 steps (a second or two with numba)."""
    right = mux_run(0)
    assert right[:2000].mean() < 0.95  # it did have to learn
    assert right[-2000:].mean() >= 0.95


@pytest.mark.slow
def test_multiplexer_five_seeds():
    """Acceptance: >= 98 % right in the last 2,000 of 20,000 steps, mean over 5 seeds (what
    it reaches here: 0.994; the aim was 0.99), and every seed >= 95 %."""
    curve = learning_curve(seeds=5, steps=20_000, window=1000)
    last = curve[:, -2:].mean(axis=1)
    print("last 2,000 steps per seed:", np.round(last, 4), "mean", last.mean())
    assert last.mean() >= 0.98 and last.min() >= 0.95, last


# ----------------------------------------------------------------- chains

START, STAGE, DEAD = 0b00, 0b01, 0b10


def stage_lcs(env_chain: bool, payment: str = "winner") -> ClassifierSystem:
    """Six hand-written classifiers for the two-step task, all at strength 1."""
    rules = ["00;00 -> 1", "00;00 -> 0", "01;01 -> 1", "01;01 -> 0", "10;10 -> 1", "10;10 -> 0"]
    cfg = LCSConfig(
        condition_bits=2,
        action_bits=1,
        population_size=6,
        ga_replace=0,
        cover_threshold=0.0,
        initial_strength=1.0,
        bid_noise=0.1,
        env_chain=env_chain,
        payment=payment,
    )
    d = {"config": cfg.to_dict(), "classifiers": [{"rule": r, "strength": 1.0} for r in rules]}
    return ClassifierSystem.from_dict(d, rng=np.random.default_rng(0))


def stage_episode(lcs: ClassifierSystem) -> bool:
    """Step 1 in START earns nothing; action 1 leads to STAGE, action 0 to a dead end. In
    STAGE action 1 earns 1; nothing in the dead end ever earns anything."""
    a = lcs.step([START])
    lcs.reward(0.0)
    state = STAGE if a == 1 else DEAD
    b = lcs.step([state])
    lcs.reward(1.0 if state == STAGE and b == 1 else 0.0)
    lcs.reset()  # episode end: no chain payment into the next episode
    return a == 1


@pytest.mark.parametrize("payment", ["winner", "action_set"])
def test_credit_flows_back_through_the_environment(payment):
    lcs = stage_lcs(env_chain=True, payment=payment)
    firsts = [stage_episode(lcs) for _ in range(600)]
    s = lcs.strength
    first_good, first_bad, stage_good, stage_bad, dead1, dead0 = s
    # the stage-setting classifier earned nothing directly, yet rose well above its start
    # and above every classifier that is never followed by reward
    assert first_good > 5.0 * 1.0
    assert first_good > max(first_bad, stage_bad, dead1, dead0) * 4
    assert stage_good > first_good  # the chain passes on part of the payoff
    assert np.mean(firsts[-100:]) > 0.9


def test_without_the_chain_the_first_step_earns_nothing():
    lcs = stage_lcs(env_chain=False)
    for _ in range(600):
        stage_episode(lcs)
    assert lcs.strength[0] < 1.0  # the stage setter only paid its bids
    assert lcs.strength[2] > 5.0  # the rewarded second step still learned


def test_credit_flows_back_through_internal_messages():
    # step 1 (detector 00): an internal classifier posts 11 (useful) or 10 (useless); a third
    # one acts. Step 2 (detector 01): "01;@11 -> 01" can act only if 11 was posted, and earns
    # 1; "01;01 -> 00" always matches and earns nothing.
    rules = ["00;00 => 11", "00;00 => 10", "00;00 -> 00", "01;@11 -> 01", "01;01 -> 00"]
    cfg = LCSConfig(
        condition_bits=2,
        action_bits=2,
        population_size=5,
        message_list_size=2,
        ga_replace=0,
        cover_threshold=0.0,
        bid_noise=0.1,
    )
    d = {"config": cfg.to_dict(), "classifiers": [{"rule": r, "strength": 1.0} for r in rules]}
    lcs = ClassifierSystem.from_dict(d, rng=np.random.default_rng(1))
    wins = []
    for _ in range(800):
        lcs.step([0b00])
        lcs.reward(0.0)
        wins.append(lcs.step([0b01]) == 0b01)
        lcs.reward(1.0 if wins[-1] else 0.0)
        lcs.reset()
    useful, useless = lcs.strength[0], lcs.strength[1]
    assert useful > 3.0 and useless < 0.5
    assert np.mean(wins[-100:]) > 0.9


def two_step_from_scratch(env_chain: bool, seed: int, episodes: int = 1500) -> float:
    """Random population, GA and covering; 4 first actions, only 01 sets the stage."""
    cfg = LCSConfig(
        condition_bits=4, action_bits=2, population_size=100, ga_replace=5, env_chain=env_chain
    )
    lcs = ClassifierSystem(cfg, rng=np.random.default_rng(seed))
    firsts = []
    for _ in range(episodes):
        a = lcs.step([0b0000])
        lcs.reward(0.0)
        firsts.append(a == 0b01)
        state = 0b0001 if a == 0b01 else 0b0010 | (a & 1)
        b = lcs.step([state])
        lcs.reward(1.0 if state == 0b0001 and b == 0b10 else 0.0)
        lcs.reset()
    return float(np.mean(firsts[-300:]))


def test_stage_setting_is_learned_from_scratch_only_with_the_chain():
    assert two_step_from_scratch(True, seed=0) > 0.95
    assert two_step_from_scratch(False, seed=0) < 0.5


# ----------------------------------------------------------------- light following

DIRS = DIRECTION_VECTORS


def light_world(seed: int, cycles: int, light_speed: float, wrong: float = -1.0) -> np.ndarray:
    """A kinematic stand-in for the robot's light-circle world (the message and motor
    conventions of docs/architecture.md): light on a 1.2 m circle, robot 0.02 m per cycle,
    half-plane message N E S W with a 0.02 m dead band, correct = moving within 45 degrees
    of the bearing (inside the 0.1 m capture radius: ending the cycle inside). +1 for
    correct, ``wrong`` otherwise."""
    light = ModuleSpec("lcs", (("light", 4),))
    ctl = build("monolithic", [light], LCSConfig(), np.random.default_rng(seed))  # the defaults
    rx = ry = ang = 0.0
    radius, step = 1.2, 0.02
    omega = light_speed * step / radius
    ok = np.zeros(cycles, bool)
    for t in range(cycles):
        lx, ly = radius * math.cos(ang), radius * math.sin(ang)
        dx, dy = lx - rx, ly - ry
        band = 0.02
        msg = (dy > band) << 3 | (dx > band) << 2 | (dy < -band) << 1 | (dx < -band)
        a = ctl.act({"light": msg})
        d, move = decode_motor(a)
        inside = math.hypot(dx, dy) <= 0.1
        if move:
            rx += DIRS[d][0] * step
            ry += DIRS[d][1] * step
        if inside:
            correct = math.hypot(lx - rx, ly - ry) <= 0.1
        elif move:
            diff = abs((math.atan2(dx, dy) - d * math.pi / 4 + math.pi) % (2 * math.pi) - math.pi)
            correct = diff <= math.pi / 4 + 1e-9
        else:
            correct = False
        ok[t] = correct
        ctl.reward(1.0 if correct else wrong)
        ang += omega
    return ok


def test_defaults_learn_to_follow_a_slow_light():
    for seed in (0, 1):
        ok = light_world(seed, 5000, light_speed=0.5)
        assert ok[:500].mean() < 0.9
        assert ok[-1000:].mean() >= 0.95


def test_defaults_learn_to_follow_a_fast_light_with_mild_punishment():
    perf = [light_world(seed, 5000, light_speed=1.5, wrong=-0.5)[-1000:].mean() for seed in (0, 1)]
    assert np.mean(perf) >= 0.9
