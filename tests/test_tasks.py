"""Tasks: correct-move rules, payoffs, per-module judgements, counterfactual moves, the
ceiling (animat/tasks.py, animat/metrics.py) and the oracle (animat/oracle.py)."""

import pytest

from animat.metrics import ceiling
from animat.oracle import OracleController
from animat.tasks import (
    Approach,
    Danger,
    Escape,
    NearestLight,
    Scene,
    TaskConfig,
    TwoLights,
    make_task,
)
from controllers import Decision, Proposal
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
    assert task.judge_move(S, scene((0, 0), src))[:2] == ("predator", True)
    far = {**src, "predator": (0, 1.8)}
    assert task.judge_move(W, scene((0, 0), far))[:2] == ("light", True)
    assert task.judge_move(E, scene((0, 0), far, hungry=True))[:2] == ("food", True)
    name, ok, reward = task.judge_move(W, scene((0, 0), far, hungry=True))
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
    name, ok, pay = task.judge_move(N, scene((0, 0), src))
    pain = CFG.heat_pain
    assert (name, ok) == ("light", True) and pay == pytest.approx(1.0 - pain)  # straight at it
    name, ok, pay = task.judge_move(NE, scene((0, 0), src))
    assert ok and pay == pytest.approx(1.0 - pain * 0.70710678)
    far = {"light": (0.0, 2.0), "heat": (0.0, 1.5)}  # beyond the heat sensors' range
    assert task.judge_move(N, scene((0, 0), far))[2] == 1.0
    calm = make_task(world_config("heat-light"), TaskConfig(heat_pain=0))
    assert calm.judge_move(N, scene((0, 0), src))[2] == 1.0


def test_center_pain_pays_a_center_over_the_danger_leaf_its_proposals_pain():
    """task.center_pain: a complete-model center whose subtree holds the danger behaviour
    (``light|heat``) is paid its proposal's heat pain as well; off (the default), only the
    subtree's behaviour judges it. A center without danger below it, and the leaves, never
    feel it."""
    src = {"light": (0.0, 1.0), "heat": (0.0, 0.5)}  # heat perceived, not in danger
    d = Decision(N, {"light": Proposal(N, "light"), "drive": Proposal(N, "light|heat"),
                     "other": Proposal(N, "light|food")},
                 ("light", "drive", "other"))  # fmt: skip
    world = world_config("heat-light")
    plain = make_task(world, CFG, per_module=True).judge(d, scene((0, 0), src))
    assert plain.payoffs == {"light": 1.0, "drive": 1.0, "other": 1.0}
    cfg = TaskConfig(center_pain=True)
    felt = make_task(world, cfg, per_module=True).judge(d, scene((0, 0), src))
    # straight at the heat source: the whole pain (its cosine is 1)
    assert felt.payoffs == {"light": 1.0, "drive": 1.0 - cfg.heat_pain, "other": 1.0}
    assert felt.reward == plain.reward == 1.0 - cfg.heat_pain  # the performed move's, as ever
    with pytest.raises(ValueError, match="task.center_pain takes true or false"):
        TaskConfig(center_pain="yes")


def test_nearest_light_rule():
    b = NearestLight()
    sc = scene((0, 0), {"light": (1.0, 0.0), "light_b": (0.0, -0.5)})  # b is nearer
    assert b.target(sc) == "light_b"
    assert b.correct(S, sc, CFG) and not b.correct(E, sc, CFG)
    assert b.payoff(False, E, sc, CFG) == -0.5 and b.payoff(True, S, sc, CFG) == 1.0
    tie = scene((0, 0), {"light": (1.0, 0.0), "light_b": (-1.0, 0.0)})
    assert b.target(tie) == "light" and b.correct(E, tie, CFG)
    world = world_config("two-lights")
    assert type(make_task(world, TaskConfig(two_lights="nearest")).behaviours[0]) is NearestLight
    assert type(make_task(world, TaskConfig(two_lights="sum")).behaviours[0]) is TwoLights
    with pytest.raises(ValueError, match="task.two_lights must be one of"):
        TaskConfig(two_lights="closest")


def test_per_module_judgement_judges_each_proposal_by_its_own_behaviour():
    task = make_task(world_config("heat-light"), CFG, per_module=True)
    src = {"light": (0.0, 1.5), "heat": (1.0, 0.0)}  # heat beyond the sensors: no pain
    d = Decision(N, {"light": Proposal(N, "light"), "danger": Proposal(E, "heat")},
                 ("light", "danger", "coordinator"))  # fmt: skip
    j = task.judge(d, scene((0, 0), src))
    assert (j.behaviour, j.correct, j.reward) == ("light", True, 1.0)
    assert j.modules == {"light": True, "danger": False}  # E heads for the heat source
    assert j.payoffs == {"light": 1.0, "danger": -0.5, "coordinator": 1.0}
    plain = make_task(world_config("heat-light"), CFG).judge(d, scene((0, 0), src))
    assert plain.payoffs == {} and plain.modules == {} and plain.reward == 1.0


def test_correct_moves_judges_all_16_counterfactually():
    task = make_task(world_config("light-circle"), CFG)
    mask = task.correct_moves(scene((0, 0), {"light": (1.0, 1.0)}))  # north-east
    right = {m for m in range(16) if mask >> m & 1}
    assert right == {N, NE, E}  # within 45 degrees of the bearing; staying is wrong
    caught = task.correct_moves(scene((0, 0), {"light": (0.05, 0.0)}, after={"light": (0.09, 0)}))
    assert caught >> STAY & 1 and caught >> E & 1 and not caught >> W & 1  # W leaves the radius


def test_ceiling_is_the_best_single_action_per_message_tuple():
    e, n = 1 << E, 1 << N
    # message (1,): E right twice, N right once -> best 2 of 3; message (2,): N right -> 1 of 1
    assert ceiling([(1,), (1,), (1,), (2,)], [e, e | n, n, n]) == pytest.approx(3 / 4)
    assert ceiling([(1,), (1,)], [e, n]) == pytest.approx(1 / 2)  # one policy cannot do both
    assert ceiling([], []) is None


def test_oracle_nearest_reading_heads_for_the_nearer_light():
    o = OracleController("nearest")
    far, near = 0b111100, 0b100000
    assert o.act({"light": 0b0100, "light_dist": far, "light_b": 0b0001, "light_b_dist": near}) == W
    assert o.act({"light": 0b0100, "light_dist": near, "light_b": 0b0001, "light_b_dist": far}) == E
    assert o.act({"light": 0b0100, "light_dist": far, "light_b": 0b0001, "light_b_dist": far}) == (
        STAY
    )  # a tie: the sum rule, and the lights cancel
    with pytest.raises(ValueError, match="two_lights"):
        OracleController("closest")
