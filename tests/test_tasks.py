"""Tasks: correct-move rules, payoffs and the oracle (animat/tasks.py)."""

import pytest

from animat.tasks import (
    Approach,
    Danger,
    Escape,
    OracleController,
    Scene,
    TaskConfig,
    TwoLights,
    make_task,
)
from robot.worlds import world_config

N, NE, E, SE, S, W, NW, STAY = 0b0001, 0b0011, 0b0101, 0b0111, 0b1001, 0b1101, 0b1111, 0
CFG = TaskConfig()


def scene(robot, sources, robot_after=None, after=None, hungry=False):
    return Scene(robot, robot_after or robot, sources, after or sources, hungry)


def test_approach_rule():
    b = Approach("light", "light")
    sc = scene((0, 0), {"light": (1.0, 0.5)})  # bearing 63 deg
    assert b.correct(E, sc, CFG) and b.correct(NE, sc, CFG)
    assert not b.correct(N, sc, CFG) and not b.correct(STAY, sc, CFG)
    caught = scene((0, 0), {"light": (0.05, 0)}, (0, 0), {"light": (0.08, 0)})
    assert b.correct(STAY, caught, CFG)  # inside the capture radius: staying counts
    lost = scene((0, 0), {"light": (0.05, 0)}, (-0.02, 0), {"light": (0.09, 0)})
    assert not b.correct(W, lost, CFG)
    # inside the capture radius only heading for the target pays
    assert b.payoff(True, STAY, caught, CFG) == 0.0
    assert b.payoff(True, E, caught, CFG) == 1.0
    assert b.payoff(True, N, caught, TaskConfig(capture_reward=0.2)) == 0.2
    assert b.payoff(False, W, lost, CFG) == -0.5
    assert b.payoff(True, NE, sc, CFG) == 1.0


def test_escape_rule():
    b = Escape(sense_range=1.0)
    sc = scene((0, 0), {"predator": (0, 0.5)})
    assert b.active(sc, CFG) and b.correct(S, sc, CFG) and b.correct(SE, sc, CFG)
    assert not b.correct(E, sc, CFG) and not b.correct(STAY, sc, CFG)  # 90 deg is not away
    assert not b.active(scene((0, 0), {"predator": (0, 1.5)}), CFG)


def test_danger_rule_and_payoff():
    b = Danger(radius=0.35)
    sc = scene((0, 0), {"heat": (0.2, 0)})
    assert b.active(sc, CFG)
    assert b.correct(W, sc, CFG) and b.correct(N, sc, CFG) and b.correct(STAY, sc, CFG)
    assert not b.correct(E, sc, CFG) and not b.correct(NE, sc, CFG)
    assert b.payoff(True, STAY, sc, CFG) == 0.0  # staying in the heat is not paid
    assert b.payoff(True, W, sc, CFG) == 1.0 and b.payoff(False, E, sc, CFG) == -0.5
    assert Danger().payoff(True, STAY, sc, TaskConfig(heat_stay_reward=0.3)) == 0.3


def test_two_lights_rule():
    b = TwoLights()
    sc = scene((0, 0), {"light": (1, 0), "light_b": (1, 1)})  # descent 67.5 deg from N
    assert b.correct(NE, sc, CFG) and b.correct(E, sc, CFG)
    assert not b.correct(N, sc, CFG) and not b.correct(STAY, sc, CFG)
    between = scene((0, 0), {"light": (1, 0), "light_b": (-1, 0.1)})
    assert b.correct(STAY, between, CFG)


def test_priorities_and_food_hunger():
    task = make_task(world_config("three"), CFG)
    assert task.names == ("predator", "food", "light")
    src = {"predator": (0, 0.5), "food": (1, 0), "light": (-1, 0)}
    assert task.judge(S, scene((0, 0), src))[:2] == ("predator", True)
    far = {**src, "predator": (0, 1.8)}
    assert task.judge(W, scene((0, 0), far))[:2] == ("light", True)
    assert task.judge(E, scene((0, 0), far, hungry=True))[:2] == ("food", True)
    name, ok, reward = task.judge(W, scene((0, 0), far, hungry=True))
    assert (name, ok, reward) == ("food", False, -0.5)


def test_oracle_policies():
    o = OracleController()
    assert o.act({"light": 0b1100}) == NE
    assert o.act({"light": 0b1000, "predator": 0b0100}) == W  # away from an eastern predator
    assert o.act({"light": 0b1000, "food": 0b0010}) == S
    assert o.act({"light": 0b1000, "heat": 0b1000}) in (E, W)  # not towards the heat
    assert o.act({"light": 0b0100, "light_b": 0b0001}) == STAY  # the two lights cancel


def test_task_config_validation():
    with pytest.raises(ValueError, match="task.capture_radius must be > 0"):
        TaskConfig(capture_radius=0)


def test_heat_pain_changes_payoff_not_judgement():
    task = make_task(world_config("heat-light"), CFG)
    src = {"light": (0.0, 1.0), "heat": (0.0, 0.5)}  # heat perceived (0.5 < 0.7), not in danger
    name, ok, pay = task.judge(N, scene((0, 0), src))
    pain = CFG.heat_pain
    assert (name, ok) == ("light", True) and pay == pytest.approx(1.0 - pain)  # straight at it
    name, ok, pay = task.judge(NE, scene((0, 0), src))
    assert ok and pay == pytest.approx(1.0 - pain * 0.70710678)
    far = {"light": (0.0, 2.0), "heat": (0.0, 1.5)}  # beyond the heat sensors' range
    assert task.judge(N, scene((0, 0), far))[2] == 1.0
    calm = make_task(world_config("heat-light"), TaskConfig(heat_pain=0))
    assert calm.judge(N, scene((0, 0), src))[2] == 1.0
