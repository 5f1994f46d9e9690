"""The Gymnasium environments (``animat.gym``): the API checks, seeding, truncation, the
task's rewards, and an animat controller driving an environment exactly as ``animat run``."""

import os
import pathlib
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip(
    "gymnasium", reason="animat.gym needs the optional gymnasium (pip install -e '.[gym]')"
)

from gymnasium.utils.env_checker import check_env  # noqa: E402

import animat.gym as ag  # noqa: E402
from animat.presets import PRESETS  # noqa: E402
from animat.runner import build_controller, run_episode  # noqa: E402
from animat.tasks import Scene, make_task  # noqa: E402
from controllers import Decision, Proposal  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]

IDS = {
    "animat/LightCircle-v0": ("light-circle", "light-circle"),
    "animat/LightFast-v0": ("light-fast", "light-fast"),
    "animat/LightRandom-v0": ("light-random", "light-random"),
    "animat/LightRectangle-v0": ("light-rectangle", "light-rectangle"),
    "animat/HeatLight-v0": ("heat-light", "heat-light"),
    "animat/TwoLights-v0": ("two-lights", "two-lights-monolithic"),
    "animat/Three-v0": ("three", "three-monolithic"),
    "animat/Four-v0": ("four", "four-tinbergen"),
}

# The README's examples ("Gymnasium environment"), run as written by the tests below.
RANDOM_EXAMPLE = """\
import gymnasium

import animat.gym  # registers animat/LightCircle-v0 ... animat/Three-v0

env = gymnasium.make("animat/LightCircle-v0", cycles=200)
env.action_space.seed(0)
obs, info = env.reset(seed=0)
total, truncated = 0.0, False
while not truncated:
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    total += reward
env.close()
print(f"random policy: return {total:.1f} over {info['cycle']} cycles")
"""

LCS_EXAMPLE = """\
import gymnasium
import numpy as np

import animat.gym
from animat.runner import build_controller

env = gymnasium.make("animat/LightCircle-v0")  # the light-circle preset: 1,000 cycles
ctrl = build_controller(env.unwrapped.config, np.random.default_rng([0, 1]))
obs, info = env.reset(seed=0)
correct, truncated = [], False
while not truncated:
    decision = ctrl.decide(animat.gym.messages(obs))
    obs, reward, terminated, truncated, info = env.step(decision.motor)
    ctrl.reward(animat.gym.payoff(decision, reward, info))
    correct.append(info["correct"])
env.close()
print(f"last 200 cycles: {np.mean(correct[-200:]):.0%} correct")
"""


def run_example(code: str) -> dict:
    namespace: dict = {"__name__": "__example__"}
    exec(compile(code, "README example", "exec"), namespace)
    return namespace


def drive(env, seed, actions):
    """Observations, rewards and infos of ``actions`` from ``reset(seed=seed)``."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        assert terminated is False
        out.append((obs, reward, info))
    return out


def same(a, b) -> bool:
    return gymnasium.utils.env_checker.data_equivalence(a, b, exact=True)


# -- registration and the API ----------------------------------------------------------------


def test_one_environment_per_preset_world_with_its_first_preset():
    assert ag.ENV_IDS == {i: w for i, (w, _) in IDS.items()}
    assert set(ag.ENV_IDS.values()) == {p.world for p in PRESETS.values()}
    for eid, (world, preset) in IDS.items():
        assert eid in gymnasium.registry
        env = gymnasium.make(eid)
        assert (env.unwrapped.world, env.unwrapped.preset) == (world, preset)
        assert env.unwrapped.cycles == PRESETS[preset].cycles
        env.close()
    # module-prefixed ids import the module first
    gymnasium.make("animat.gym:animat/TwoLights-v0", preset="two-lights-vectorial").close()


@pytest.mark.parametrize("eid", list(IDS))
def test_check_env_passes_without_warnings(eid):
    env = gymnasium.make(eid)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_spaces_are_the_messages_the_controllers_read():
    env = ag.AnimatEnv("two-lights")
    space = env.observation_space
    assert {k: s.n for k, s in space.spaces.items()} == {
        "light": 4, "light_dist": 6, "light_b": 4, "light_b_dist": 6}  # fmt: skip
    assert env.action_space == gymnasium.spaces.Discrete(16)
    obs, _ = env.reset(seed=0)
    # at the start the red light lies east at 1.2 m, the blue one west at 0.8 m
    assert obs["light"].tolist() == [0, 1, 0, 0] and obs["light_b"].tolist() == [0, 0, 0, 1]
    assert obs["light_dist"].tolist() == [1, 1, 1, 0, 0, 0]  # between 0.9 and 1.2 m
    assert ag.messages(obs) == {"light": 4, "light_dist": 56, "light_b": 1, "light_b_dist": 48}
    heat = ag.AnimatEnv("heat-light")
    assert set(heat.observation_space.spaces) == {"light", "heat"}
    env.close()
    heat.close()


def test_messages_reads_bits_most_significant_first_and_rejects_batches():
    assert ag.messages({"light": np.array([1, 1, 0, 0], dtype=np.int8)}) == {"light": 12}
    assert ag.messages({"light_dist": [1, 1, 1, 0, 0, 0], "heat": [0, 0, 0, 1]}) == {
        "light_dist": 56, "heat": 1}  # fmt: skip
    with pytest.raises(ValueError, match="one environment's"):
        ag.messages({"light": np.zeros((2, 4), dtype=np.int8)})
    with pytest.raises(ValueError, match="0s and 1s"):
        ag.messages({"light": [0, 2, 0, 0]})


def test_make_vec_sync_steps_and_autoresets():
    envs = gymnasium.make_vec(
        "animat/HeatLight-v0", num_envs=2, vectorization_mode="sync", cycles=3
    )
    obs, info = envs.reset(seed=5)
    assert obs["light"].shape == (2, 4) and obs["heat"].shape == (2, 4)
    assert info["seed"].tolist() == [5, 6]
    envs.action_space.seed(0)
    for t in range(4):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert reward.shape == (2,) and not terminated.any()
        assert truncated.tolist() == [t == 2, t == 2]
        if t < 3:
            assert info["payoffs"]["light"].shape == (2, 16)  # per-module rewards on heat-light
    envs.close()


# -- episodes and seeding ---------------------------------------------------------------------


def test_truncated_exactly_after_cycles_never_terminated():
    env = gymnasium.make("animat/LightCircle-v0", cycles=5)
    env.reset(seed=0)
    flags = [env.step(5)[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]
    with pytest.raises(RuntimeError, match="call reset"):
        env.unwrapped.step(5)
    obs, info = env.reset()
    assert env.step(5)[3] is False  # a new episode
    env.close()


@pytest.mark.parametrize("eid", ["animat/LightRandom-v0", "animat/Three-v0"])
def test_same_seed_same_actions_same_trajectory(eid):
    actions = np.random.default_rng(1).integers(16, size=150).tolist()
    a = gymnasium.make(eid)
    b = gymnasium.make(eid)
    first = drive(a, 3, actions)
    drive(a, 99, actions[:40])  # another episode in between: reset restores everything
    assert same(drive(a, 3, actions), first)
    assert same(drive(b, 3, actions), first)  # a fresh environment alike
    other = drive(b, 4, actions)
    assert not same(other, first)
    assert other[-1][2]["positions"] != first[-1][2]["positions"]  # the world differs
    a.close()
    b.close()


def test_reset_without_a_seed_draws_the_worlds_seed_from_np_random():
    a, b = ag.AnimatEnv("light-random"), ag.AnimatEnv("light-random")
    a.reset(seed=11)
    b.reset(seed=11)
    seeds = [a.reset()[1]["seed"] for _ in range(3)]
    assert seeds == [b.reset()[1]["seed"] for _ in range(3)]
    assert len(set(seeds)) == 3 and all(0 <= s < ag.SEED_BOUND for s in seeds)
    # the drawn seed is the world's: resetting with it gives the same world
    actions = [1, 3, 5, 7] * 10
    a.reset(seed=11)
    unseeded = drive(a, None, actions)
    assert same(drive(b, unseeded[0][2]["seed"], actions)[1:], unseeded[1:])
    a.close()
    b.close()


# -- rewards ----------------------------------------------------------------------------------


def test_reward_is_the_tasks_payoff_for_the_move():
    env = gymnasium.make("animat/LightCircle-v0")
    env.reset(seed=0)  # the light starts 1.2 m due east
    _, reward, _, _, info = env.step(0b0101)  # east
    assert (reward, info["correct"], info["behaviour"]) == (1.0, True, "light")
    _, reward, _, _, info = env.step(0b1101)  # west
    assert (reward, info["correct"]) == (-2.0, False)  # light-circle punishes with 2
    env.close()
    env = gymnasium.make("animat/LightCircle-v0", overrides=["task.punishment=0.25"])
    env.reset(seed=0)
    assert env.step(0b1101)[1] == -0.25
    env.close()


@pytest.mark.parametrize("body", ["holonomic", "diff"])
def test_rewards_and_infos_agree_with_the_task_judging_the_positions(body):
    """The info is enough to judge the move again: positions, and on the diff body the share
    of the cycle spent braking or turning in place."""
    env = ag.AnimatEnv("heat-light", overrides=[f"robot.body={body}"])
    task = make_task(env.config)
    actions = np.random.default_rng(2).integers(16, size=300).tolist()
    steps = drive(env, 0, actions)
    turned = 0
    for (_, _, before), (_, reward, info), a in zip(steps[:-1], steps[1:], actions, strict=True):
        pb, pa = before["positions"], info["positions"]
        scene = Scene(pb["robot"], pa["robot"], {s: pb[s] for s in ("light", "heat")},
                      {s: pa[s] for s in ("light", "heat")}, turning=info["turning"])  # fmt: skip
        turned += info["turning"] >= 0.5
        assert task.judge_move(a, scene) == (info["behaviour"], info["correct"], reward)
        for name, behaviour in (("light", "light"), ("danger", "heat")):
            table = [task.judge_proposal(behaviour, m, scene)[1] for m in range(16)]
            assert info["payoffs"][name].tolist() == table
    assert {i["behaviour"] for _, _, i in steps[1:]} == {"light"}
    assert (turned > 0) == (body == "diff")  # random moves keep the diff body turning
    env.close()


def test_payoff_gives_what_the_episode_loop_gives():
    info = {"payoffs": {"light": np.arange(16.0), "danger": -np.arange(16.0)}}
    d = Decision(5, {"light": Proposal(3, "light"), "danger": Proposal(7, "heat")},
                 ("light", "danger", "coordinator"))  # fmt: skip
    assert ag.payoff(d, 0.5, info) == {"light": 3.0, "danger": -7.0, "coordinator": 0.5}
    assert ag.payoff(Decision(5), 0.5, info) == 0.5  # nobody acted
    assert ag.payoff(d, 0.5, {"payoffs": {}}) == 0.5  # black-box rewards
    with pytest.raises(ValueError, match="another preset"):
        ag.payoff(Decision(5, {"food": Proposal(3, "food")}, ("food",)), 0.5, info)


def test_the_oracle_follows_the_light_a_fixed_direction_does_not():
    from animat.oracle import OracleController

    env = gymnasium.make("animat/LightCircle-v0", cycles=400)
    oracle = OracleController()
    obs, _ = env.reset(seed=0)
    good = []
    for _ in range(400):
        obs, _, _, _, info = env.step(oracle.decide(ag.messages(obs)).motor)
        good.append(info["correct"])
    east = [i["correct"] for _, _, i in drive(env, 0, [0b0101] * 400)[1:]]
    assert np.mean(good) > 0.95 and np.mean(east) < 0.5
    env.close()


# -- an animat controller drives the environment ------------------------------------------------


def test_the_readme_examples_run_and_the_lcs_learns(capsys):
    ns = run_example(RANDOM_EXAMPLE)
    assert ns["info"]["cycle"] == 200
    ns = run_example(LCS_EXAMPLE)
    lcs = np.mean(ns["correct"][-200:])
    rng = np.random.default_rng(0)
    steps = drive(gymnasium.make("animat/LightCircle-v0"), 0, rng.integers(16, size=1000).tolist())
    rand = np.mean([i["correct"] for _, _, i in steps[-200:]])
    assert len(ns["correct"]) == 1000
    assert lcs >= 0.9 and lcs > rand + 0.5, (lcs, rand)
    # and it is `animat run light-circle --seed 0`, cycle for cycle
    res = run_episode("light-circle", seed=0, controller="lcs", progress=False)
    assert res.correct.tolist() == ns["correct"]
    assert "correct" in capsys.readouterr().out


@pytest.mark.parametrize(
    "preset, cycles, sets",
    [("heat-light", 600, []), ("three-switch", 400, []), ("two-lights-hierarchical", 300, []),
     ("light-random", 300, []), ("light-circle", 600, ["robot.body=diff"])],
)  # fmt: skip
def test_an_lcs_in_the_env_is_animat_run_cycle_for_cycle(preset, cycles, sets):
    """Same preset, seed and controller: the environment's verdicts are the runner's, so the
    world's seeding, the messages, the rewards and per-module payoffs are the same (on the
    diff body too, where a cycle spent braking to turn is judged by its command)."""
    seed = 3
    env = gymnasium.make(ag.env_id(PRESETS[preset].world), preset=preset, cycles=cycles,
                         overrides=sets)  # fmt: skip
    cfg = env.unwrapped.config
    twin = build_controller(cfg, np.random.default_rng([seed, 1]))
    res = run_episode(preset, cycles=cycles, seed=seed, controller=twin, progress=False,
                      overrides=sets)  # fmt: skip
    ctrl = build_controller(cfg, np.random.default_rng([seed, 1]))
    obs, info = env.reset(seed=seed)
    correct, behaviour, truncated = [], [], False
    while not truncated:
        decision = ctrl.decide(ag.messages(obs))
        obs, reward, _, truncated, info = env.step(decision.motor)
        ctrl.reward(ag.payoff(decision, reward, info))
        correct.append(info["correct"])
        behaviour.append(info["behaviour"])
    assert correct == res.correct.tolist()
    assert behaviour == res.behaviour
    env.close()


# -- errors -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (
            dict(preset="two-lights-vectorial"),
            ValueError,
            "runs in world .two-lights.*one of: light-circle$",
        ),
        (dict(preset="nope"), ValueError, "choose one of: light-circle$"),
        (dict(overrides="task.reward=2"), TypeError, "sequence of 'key=value'"),
        (dict(overrides=[3]), TypeError, "'key=value' string"),
        (dict(overrides=["task.rewrad=2"]), ValueError, "did you mean task.reward"),
        (dict(overrides=["task.reward"]), ValueError, "key=value"),
        (dict(cycles=0), ValueError, "cycles takes a whole number >= 1"),
        (dict(cycles="10"), TypeError, "cycles takes a whole number >= 1"),
        (dict(cycles=True), TypeError, "cycles"),
        (dict(render_mode="human"), ValueError, "does not render"),
        (dict(world="moon"), ValueError, "no animat environment runs world 'moon'"),
        (dict(speed=2), TypeError, "speed"),
    ],
)
def test_bad_arguments_say_what_is_allowed(kwargs, error, match):
    kwargs.setdefault("world", "light-circle")
    with pytest.raises(error, match=match):
        ag.AnimatEnv(**kwargs)


def test_the_error_for_another_worlds_preset_names_the_allowed_ones():
    with pytest.raises(ValueError) as e:
        gymnasium.make("animat/Three-v0", preset="heat-light")
    assert "three-monolithic, three-switch, three-switch-two-phase" in str(e.value)
    with pytest.raises(TypeError, match="world or a preset"):
        ag.AnimatEnv()
    assert ag.AnimatEnv(preset="three-switch").world == "three"


def test_bad_actions_options_and_a_closed_environment():
    env = ag.AnimatEnv("light-circle")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(5)
    env.reset(seed=0)
    for bad, error in ((16, ValueError), (-1, ValueError), (True, TypeError), (1.5, TypeError)):
        with pytest.raises(error, match="int in 0..15"):
            env.step(bad)
    env.step(np.int64(5))
    env.step(np.array(5))
    with pytest.raises(ValueError, match="no options"):
        env.reset(options={"x": 1})
    env.close()
    env.close()
    with pytest.raises(RuntimeError, match="closed"):
        env.reset()


# -- gymnasium stays optional ------------------------------------------------------------------


def test_animat_and_its_cli_do_not_need_gymnasium():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"  # an import of it now fails
        "import animat, animat.cli, animat.runner, animat.presets\n"
        "try:\n    import animat.gym\nexcept ImportError as e:\n    print(e)\n"
    )
    env = {**os.environ, "MUJOCO_GL": "disable"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=60)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "pip install -e '.[gym]'" in out.stdout


def test_the_readme_section_holds_these_examples():
    """Once the README has its "Gymnasium environment" section, its examples are these."""
    text = (ROOT / "README.md").read_text()
    if "## Gymnasium environment" not in text:
        pytest.skip("README.md has no Gymnasium section yet")
    section = text[text.index("## Gymnasium environment") :]
    section = section[: section.find("\n## ", 5)] if "\n## " in section[5:] else section
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks == [RANDOM_EXAMPLE, LCS_EXAMPLE]
