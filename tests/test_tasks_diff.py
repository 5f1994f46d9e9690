"""Judging moves on the differential-drive body (animat/tasks.py, ``robot.body=diff``): the
performed move's direction is its actual displacement's, a turning cycle (the motor layer
braking or turning in place for TURNING_SHARE of it, or a displacement under
TURNING_FRACTION of a full move) and a stay are judged by the command, the
counterfactual ceiling and module proposals stay on commanded moves, and the holonomic
body judges exactly as before."""

import itertools
import math
from dataclasses import replace

import pytest

from animat.runner import resolve_config
from animat.tasks import (
    PUT_FRACTION,
    TURNING_FRACTION,
    TURNING_SHARE,
    Danger,
    Scene,
    Task,
    TaskConfig,
    TwoLights,
    make_task,
)
from contract import N_MOTOR, motor_vector
from controllers import Decision, Proposal

N, NE, E, SE, S, SW, W, NW, STAY = 1, 3, 5, 7, 9, 11, 13, 15, 0
STEP = 0.02  # robot.speed 0.2 m/s * control_period 0.1 s


def task(preset: str, body: str = "diff", more=(), per_module: bool = False) -> Task:
    return make_task(resolve_config(preset, [f"robot.body={body}", *more]), per_module=per_module)


def moved(robot, by, sources, hungry=False):
    """A scene in which the robot moved by ``by`` (the world standing still)."""
    after = (robot[0] + by[0], robot[1] + by[1])
    return Scene(robot, after, sources, sources, hungry)


def test_the_body_reaches_the_task():
    assert task("light-circle").body == "diff"
    assert task("light-circle", "holonomic").body == "holonomic"
    assert make_task(resolve_config("light-circle")).body == "holonomic"
    with pytest.raises(ValueError, match="body"):
        Task(task("light-circle").behaviours, TaskConfig(), body="legs")


def h_ne_ok(motor, light):
    """The holonomic body's verdict on the move ``motor`` toward ``light``, moved one step."""
    from contract import motor_vector

    ux, uy = motor_vector(motor)
    return task("light-circle", "holonomic").judge_move(
        motor, moved((0.0, 0.0), (STEP * ux, STEP * uy), light)
    )[1]


def test_the_displacement_not_the_command_counts():
    t = task("light-circle")
    light = {"light": (1.0, 0.0)}  # due east
    slipped = moved((0.0, 0.0), (0.018, 0.003), light)  # commanded N, went east
    assert t.judge_move(N, slipped)[:2] == ("light", True)
    assert t.judge_move(N, slipped)[2] == 1.0
    backwards = moved((0.0, 0.0), (-0.015, 0.0), light)  # commanded E, went west
    assert t.judge_move(E, backwards)[:2] == ("light", False)
    assert t.judge_move(E, backwards)[2] == -t.cfg.punishment
    # a curve: commanded E, went 70 degrees north of east: the move made is N, wrong
    a = math.radians(70)
    curved = moved((0.0, 0.0), (0.015 * math.cos(a), 0.015 * math.sin(a)), light)
    assert not t.judge_move(E, curved)[1]
    # the move made is read at the motor layer's 8 directions: commanded NE with the light
    # due east (45 degrees: correct on the holonomic body), driven 3 degrees off (48 degrees
    # from the light) it is still the NE move, and correct; 30 degrees off it is the N move
    ne = 3  # the NE move's motor message (direction 1, move bit)
    assert h_ne_ok(ne, light)
    for deg, ok in ((48, True), (75, False)):
        r = math.radians(deg)
        drift = moved((0.0, 0.0), (0.015 * math.cos(r), 0.015 * math.sin(r)), light)
        assert t.judge_move(ne, drift)[1] is ok, deg
    # the holonomic body judges the same scenes by the command
    h = task("light-circle", "holonomic")
    assert not h.judge_move(N, slipped)[1] and h.judge_move(E, backwards)[1]
    assert h.judge_move(E, curved)[1]


def test_a_turning_cycle_is_judged_by_its_command():
    t = task("light-circle")
    light = {"light": (1.0, 0.0)}
    short = TURNING_FRACTION * STEP * 0.9
    # turning toward the light (commanded E), drifting a little west while it turns
    turning = moved((0.0, 0.0), (-short, 0.0), light)
    assert t.judge_move(E, turning)[1]
    # commanded away from the light, drifting a little toward it: still wrong
    assert not t.judge_move(W, moved((0.0, 0.0), (short, 0.0), light))[1]
    # blocked (no displacement at all): the command, as on the holonomic body
    assert t.judge_move(E, moved((0.0, 0.0), (0.0, 0.0), light))[1]
    # just over the fraction the displacement counts again
    just = TURNING_FRACTION * STEP * 1.1
    assert not t.judge_move(E, moved((0.0, 0.0), (-just, 0.0), light))[1]


def test_a_cycle_spent_braking_to_turn_is_judged_by_its_command():
    """After a change of direction at full speed the robot coasts some millimetres the old
    way while it brakes to turn: with the motor layer braking or turning for at least
    TURNING_SHARE of the cycle the command is judged, below it the displacement."""
    t = task("light-circle")
    light = {"light": (0.0, 1.0)}  # north; the robot was driving east, now commanded N
    coast = moved((0.0, 0.0), (0.3 * STEP, -0.05 * STEP), light)  # longer than a turn's
    assert TURNING_FRACTION * STEP < math.hypot(0.3 * STEP, 0.05 * STEP)
    assert not t.judge_move(N, coast)[1]  # judged by its ESE displacement
    assert t.judge_move(N, replace(coast, turning=TURNING_SHARE))[1]
    assert not t.judge_move(N, replace(coast, turning=TURNING_SHARE - 0.01))[1]
    # a wrong command stays wrong while it turns, whatever the coasting does
    toward = moved((0.0, 0.0), (0.0, 0.4 * STEP), light)
    assert t.judge_move(S, toward)[1] and not t.judge_move(S, replace(toward, turning=1.0))[1]
    # the holonomic body judges the command anyway
    h = task("light-circle", "holonomic")
    assert h.judge_move(N, coast)[1] == h.judge_move(N, replace(coast, turning=1.0))[1]


def test_a_placement_is_judged_by_its_command():
    t = task("light-circle")
    light = {"light": (1.5, 0.0)}
    far = PUT_FRACTION * STEP * 1.5  # a respawn put the robot 9 cm west
    assert t.judge_move(E, moved((0.0, 0.0), (-far, 0.0), light))[1]


def test_stay_is_judged_as_today():
    light = {"light": (1.0, 0.0)}
    coasting = moved((0.0, 0.0), (0.02, 0.0), light)  # still rolling toward the light
    for body in ("diff", "holonomic"):
        t = task("light-circle", body)
        assert t.judge_move(STAY, coasting) == ("light", False, -t.cfg.punishment)
    # inside the capture radius: ending inside is correct, and staying pays capture_reward
    caught = moved((0.0, 0.0), (0.01, 0.0), {"light": (0.05, 0.0)})
    assert task("light-circle").judge_move(STAY, caught) == ("light", True, 0.0)
    # a stay inside the danger radius is not wrong (and pays heat_stay_reward) on both bodies
    heat = {"heat": (0.0, 0.2), "light": (1.2, 0.0)}
    drifting_in = moved((0.0, 0.0), (0.0, 0.02), heat)
    for body in ("diff", "holonomic"):
        assert task("heat-light", body).judge_move(STAY, drifting_in) == ("heat", True, 0.0)


def test_capture_payoff_follows_the_displacement():
    t = task("light-circle")
    near = {"light": (0.05, 0.0)}
    # inside the capture radius, commanded N but moved toward the target: pays +reward
    toward = moved((0.0, 0.0), (0.012, 0.0), near)
    assert t.judge_move(N, toward) == ("light", True, 1.0)
    assert task("light-circle", "holonomic").judge_move(N, toward) == ("light", True, 0.0)


def test_danger_and_pain_follow_the_displacement():
    t = task("heat-light")
    h = task("heat-light", "holonomic")
    heat = {"heat": (0.0, 0.2), "light": (1.2, 0.0)}  # the heat due north, in danger
    # commanded E (sideways: correct), but the robot curved north-east, toward the heat
    curved = moved((0.0, 0.0), (0.012, 0.012), heat)
    beh, ok, pay = t.judge_move(E, curved)
    assert beh == "heat" and not ok
    cfg = t.cfg  # punishment 0.5, heat_pain 2.0
    assert pay == pytest.approx(-cfg.punishment - cfg.heat_pain * math.cos(math.radians(45)))
    assert h.judge_move(E, curved) == ("heat", True, 1.0)  # the holonomic body: no pain
    # commanded N (toward the heat: wrong) but slipped south, away from it: correct
    assert t.judge_move(N, moved((0.0, 0.0), (0.0, -0.015), heat)) == ("heat", True, 1.0)
    # turning (short displacement): the command and its pain
    turning = moved((0.0, 0.0), (0.0, -0.002), heat)
    assert t.judge_move(N, turning) == h.judge_move(N, turning)
    assert t.judge_move(N, turning)[2] == pytest.approx(-cfg.punishment - cfg.heat_pain)


def test_escape_follows_the_displacement():
    t = task("three-monolithic")
    src = {"predator": (0.0, 0.5), "food": (1.0, 1.0), "light": (1.2, 0.0)}
    # commanded S (away: correct) but went north toward the predator: wrong
    assert t.judge_move(S, moved((0.0, 0.0), (0.0, 0.015), src))[:2] == ("predator", False)
    # commanded N (toward: wrong) but went south-west: correct
    assert t.judge_move(N, moved((0.0, 0.0), (-0.01, -0.01), src))[:2] == ("predator", True)


def test_food_follows_the_displacement():
    t = task("three-monolithic")
    src = {"predator": (1.8, 1.8), "food": (-1.0, 0.0), "light": (1.2, 0.0)}
    sc = replace(moved((0.0, 0.0), (-0.015, 0.002), src), hungry=True)
    assert t.judge_move(E, sc)[:2] == ("food", True)
    assert t.judge_move(W, replace(sc, robot_after=(0.015, 0.0)))[:2] == ("food", False)


def test_two_lights_follow_the_displacement():
    lights = {"light": (1.0, 0.0), "light_b": (0.0, 1.0)}  # steepest descent: north-east
    t = task("two-lights-vectorial")
    assert isinstance(t.behaviours[0], TwoLights)
    assert t.judge_move(S, moved((0.0, 0.0), (0.01, 0.012), lights))[:2] == ("lights", True)
    assert not t.judge_move(NE, moved((0.0, 0.0), (-0.01, -0.012), lights))[1]
    # between the lights staying is correct, on either body
    between = {"light": (1.0, 0.0), "light_b": (-1.0, 0.0)}
    assert t.judge_move(STAY, moved((0.0, 0.0), (0.0, 0.0), between))[1]
    # nearest: approach the nearer light (light, east) by the displacement
    near = task("two-lights-vectorial", more=["task.two_lights=nearest"])
    lights = {"light": (0.6, 0.0), "light_b": (0.0, 1.0)}
    assert near.judge_move(N, moved((0.0, 0.0), (0.015, 0.0), lights))[1]
    assert not near.judge_move(E, moved((0.0, 0.0), (0.0, 0.015), lights))[1]


def test_counterfactual_and_proposals_stay_on_commanded_moves():
    """The ceiling asks which commanded moves would have been correct: the same on both
    bodies, whatever the performed move's displacement."""
    for preset in ("light-circle", "heat-light", "two-lights-vectorial", "three-monolithic"):
        d, h = task(preset), task(preset, "holonomic")
        for sc in _grid(preset):
            assert d.correct_moves(sc) == h.correct_moves(sc)
            for m in range(N_MOTOR):
                assert d.predicted(m, sc) == h.predicted(m, sc)
                assert d.predicted(m, sc).heading is None
    d = task("heat-light", per_module=True)
    h = task("heat-light", "holonomic", per_module=True)
    heat = {"heat": (0.0, 0.2), "light": (1.2, 0.0)}
    sc = moved((0.0, 0.0), (0.012, 0.012), heat)  # performed E, curved toward the heat
    decision = Decision(E, {"heat": Proposal(E, "heat"), "light": Proposal(N, "light")},
                        ("heat", "light"))  # fmt: skip
    jd, jh = d.judge(decision, sc), h.judge(decision, sc)
    assert jd.modules == jh.modules and jd.payoffs == jh.payoffs  # proposals: commanded
    assert not jd.correct and jh.correct  # the performed move: its displacement


def _grid(preset: str):
    """Scenes over a grid of robot positions, displacements and source positions."""
    names = {
        "light-circle": ("light",),
        "heat-light": ("heat", "light"),
        "two-lights-vectorial": ("light", "light_b"),
        "three-monolithic": ("predator", "food", "light"),
    }[preset]
    spots = [(0.3, 0.0), (-0.2, 0.25), (0.05, -0.04), (0.6, 0.6), (-0.9, 0.1)]
    out = []
    for robot, by in itertools.product(
        [(0.0, 0.0), (0.1, -0.1)], [(0.0, 0.0), (0.02, 0.0), (-0.003, 0.004), (0.01, -0.015)]
    ):
        for k, combo in enumerate(itertools.permutations(spots, len(names))):
            if k % 3:
                continue
            sources = dict(zip(names, combo, strict=True))
            out.append(replace(moved(robot, by, sources), hungry=bool(k % 2)))
    return out


@pytest.mark.parametrize(
    "preset", ["light-circle", "heat-light", "two-lights-vectorial", "three-monolithic"]
)
def test_holonomic_judges_as_before(preset):
    """Holonomic: the verdict of every move on a grid of scenes is the rule applied to the
    scene as given (the commanded direction; animat/tasks.py as it was), and the diff body
    agrees wherever the robot made exactly the commanded move."""
    h, d = task(preset, "holonomic"), task(preset)
    for sc in _grid(preset):
        b = h.governing(sc)
        for m in range(N_MOTOR):
            got = h.judge_move(m, sc)
            if b is None:
                assert got == ("", True, 0.0)
                continue
            ok = b.correct(m, sc, h.cfg)
            pay = b.payoff(ok, m, sc, h.cfg) - sum(p.pain(m, sc, h.cfg) for p in h.painful)
            assert got == (b.name, ok, pay)
            assert h.actual(m, sc) is sc
            ux, uy = motor_vector(m)
            ideal = replace(sc, robot_after=(sc.robot[0] + STEP * ux, sc.robot[1] + STEP * uy))
            hb, hok, hpay = h.judge_move(m, ideal)
            db, dok, dpay = d.judge_move(m, ideal)
            assert (db, dok) == (hb, hok) and dpay == pytest.approx(hpay)


def test_danger_pain_is_payoff_only_on_diff():
    """Pain never changes the verdict on the diff body either."""
    b = Danger("heat", "heat", 0.35, 0.7)
    heat = {"heat": (0.0, 0.5)}  # perceived, not in danger
    sc = replace(moved((0.0, 0.0), (0.0, 0.02), heat), heading=(0.0, 1.0))
    assert b.pain(E, sc, TaskConfig()) == pytest.approx(2.0)  # moved north, toward it
    assert b.pain(E, replace(sc, heading=None), TaskConfig()) == 0.0  # commanded sideways


def test_the_oracle_follows_the_light_on_the_diff_body(tmp_path):
    """End to end: with a cycle spent braking to turn judged by its command, the hand-written
    oracle's light-circle is right nearly every cycle on the diff body (0.995; judged by the
    coasting displacement, 0.89)."""
    from animat.runner import run_episode

    m = run_episode("light-circle", cycles=1000, seed=1, overrides=["robot.body=diff"],
                    controller="oracle", out_dir=str(tmp_path), progress=False).metrics  # fmt: skip
    assert m["performance"] >= 0.97, m["performance"]
