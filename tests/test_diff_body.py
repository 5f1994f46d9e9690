"""The differential-drive body (``robot.body=diff``), actuator realism (``motors.*``), sensor
delays (``sensors.delay_steps``) and ``SimRobot.reconfigure``."""

from __future__ import annotations

import dataclasses
import math

import pytest

from contract import DIRECTION_VECTORS, motor_message
from robot import ConfigError, SimRobot, override, world_config
from robot.sim import yaw_of


def diff_robot(*sets: str, world: str = "light-circle", seed: int = 1) -> SimRobot:
    return SimRobot(override(world_config(world), ["robot.body=diff", *sets]), seed=seed)


@pytest.fixture(scope="module")
def diff():
    with diff_robot("light.path=static", "light.x=1.5", "light.y=1.5") as r:
        yield r


def test_config_validation():
    with pytest.raises(ConfigError, match="robot.body"):
        override(world_config("light-circle"), ["robot.body=tank"])
    with pytest.raises(ConfigError, match="sensors.frame"):
        override(world_config("light-circle"), ["sensors.frame=polar"])
    with pytest.raises(ConfigError, match="motors.time_constant"):
        override(world_config("light-circle"), ["motors.time_constant=-1"])
    with pytest.raises(ConfigError, match="sensors.delay_steps"):
        override(world_config("light-circle"), ["sensors.delay_steps=1.5"])


@pytest.mark.parametrize("direction", range(8))
def test_turns_then_moves_the_commanded_way(diff, direction):
    diff.reset(1)
    diff.set_heading(math.radians(37.0))  # start off every direction
    move = motor_message(direction)
    for _ in range(8):  # turn (and start driving)
        diff.step(move)
    x0, y0 = diff.robot_position()
    for _ in range(5):
        diff.step(move)
    x1, y1 = diff.robot_position()
    ux, uy = DIRECTION_VECTORS[direction]
    dx, dy = x1 - x0, y1 - y0
    dist = math.hypot(dx, dy)
    assert dist == pytest.approx(5 * 0.02, rel=0.05)  # robot.speed 0.2 m/s, 0.1 s a cycle
    assert (dx * ux + dy * uy) / dist > math.cos(math.radians(5))
    aim = math.atan2(uy, ux)
    assert abs(math.remainder(diff.heading() - aim, 2 * math.pi)) < math.radians(5)


def test_turning_is_the_share_of_the_cycle_spent_braking_or_turning(diff):
    """`SimRobot.turning`: 0 while it drives straight, nearly 1 on the cycle it brakes from
    full speed to turn a quarter, 0 for a stay; the holonomic body never turns."""
    diff.reset(1)
    assert diff.turning == 0.0
    east, north = motor_message(2), motor_message(0)
    for _ in range(10):
        diff.step(east)
    assert diff.turning == 0.0  # driving: the heading error is within the threshold
    p0 = diff.robot_position()
    diff.step(north)  # brakes from 0.2 m/s, then turns in place
    p1 = diff.robot_position()
    assert diff.turning > 0.9
    # it coasts on east while it brakes: the millimetres the task must not judge
    assert p1[0] - p0[0] > 0.002
    shares = []
    for _ in range(8):
        diff.step(north)
        shares.append(diff.turning)
    assert shares[-1] == 0.0 and 0.0 < sum(shares) < 3.0  # the turn ends, it drives north
    diff.step(motor_message(0, move=False))
    assert diff.turning == 0.0
    for sets in ([], ["motors.time_constant=0.03"]):  # the plain and the lagged physics
        with SimRobot(override(world_config("light-circle"), sets), seed=1) as holo:
            holo.step(east)
            holo.step(north)
            assert holo.turning == 0.0


def test_stay_stops(diff):
    diff.reset(1)
    for _ in range(5):
        diff.step(motor_message(2))
    diff.step(motor_message(2, move=False))
    diff.step(motor_message(2, move=False))
    p0 = diff.robot_position()
    h0 = diff.heading()
    for _ in range(3):
        diff.step(motor_message(2, move=False))
    p1 = diff.robot_position()
    assert math.hypot(p1[0] - p0[0], p1[1] - p0[1]) < 1e-4
    assert diff.heading() == pytest.approx(h0, abs=1e-3)


def test_compass_matches_the_model_orientation(diff):
    diff.reset(1)
    for m in (motor_message(1), motor_message(5), motor_message(6)):
        for _ in range(2):
            obs = diff.step(m)
        w, x, y, z = diff.data.xquat[diff._chassis]
        yaw = yaw_of(w, x, y, z)
        assert diff.heading() == pytest.approx(yaw, abs=1e-9)
        assert obs.raw["compass"][0] == pytest.approx(yaw, abs=1e-9)
        assert "compass" not in obs.messages  # raw only: the rule sets are unchanged


def _place(robot, x, y, heading=None, lx=1.0, ly=0.6):
    robot.set_position("robot", x, y)
    if heading is not None:
        robot.set_heading(heading)
    return robot.set_position("light", lx, ly)


@pytest.mark.parametrize("deg", [0, 30, 90, 135, 180, -100, -90])
def test_absolute_messages_match_the_holonomic_body(deg):
    # Near the east wall (obstacles) with a light to the north-west. The rangefinders turn
    # with the body, so their readings match the holonomic body's only at whole quarter
    # turns; the light-like readings are computed in the world frame at every heading.
    holo = SimRobot(world_config("light-circle"), seed=1)
    ref = _place(holo, 1.75, 0.3, lx=1.0, ly=1.3)
    with diff_robot() as r:
        obs = _place(r, 1.75, 0.3, math.radians(deg), lx=1.0, ly=1.3)
        names = ("light", "ir", "us", "touch") if deg % 90 == 0 else ("light",)
        for name in names:
            assert obs.messages[name] == ref.messages[name], (deg, name)
        assert obs.raw["light"] == pytest.approx(ref.raw["light"])
        if deg % 90 == 0:
            assert obs.raw["ir"] == pytest.approx(ref.raw["ir"], abs=1e-6)
    holo.close()


def test_body_frame_messages_rotate():
    with diff_robot("sensors.frame=body") as r:
        # Light due north. Heading east: the body's n face (its left) looks north.
        assert _place(r, 0, 0, 0.0, lx=0.0, ly=1.0).message_text("light") == "1000"
        # Heading north: the light is ahead, on the body's e face.
        assert _place(r, 0, 0, math.pi / 2, lx=0.0, ly=1.0).message_text("light") == "0100"
        # Heading west: on the body's s face.
        assert _place(r, 0, 0, math.pi, lx=0.0, ly=1.0).message_text("light") == "0010"
        # Wall due east at 0.15 m: heading north puts it on the body's s face.
        obs = _place(r, 1.75, 0.0, math.pi / 2)
        assert obs.message_text("ir") == "0010"
    with diff_robot() as r:
        assert _place(r, 1.75, 0.0, math.pi / 2).message_text("ir") == "0100"


def _travel(robot, motor, cycles):
    """Distance east of the start after each cycle."""
    x0 = robot.robot_position()[0]
    out = []
    for _ in range(cycles):
        robot.step(motor)
        out.append(robot.robot_position()[0] - x0)
    return out


def test_actuator_lag_follows_the_exponential():
    tau, v = 0.15, 0.2
    with diff_robot(f"motors.time_constant={tau}") as r:
        trace = _travel(r, motor_message(2), 8)  # already facing east
    for k, x in enumerate(trace, start=1):
        t = 0.1 * k
        want = v * (t - tau * (1 - math.exp(-t / tau)))  # the integral of the exponential
        assert x == pytest.approx(want, abs=0.003), (k, x, want)
    assert trace[0] < 0.5 * v * 0.1  # far behind the ideal drive
    with diff_robot() as r:  # no lag: full speed within a cycle (traction-limited start)
        trace = _travel(r, motor_message(2), 3)
        assert trace[0] > 0.7 * v * 0.1
        assert trace[2] - trace[1] == pytest.approx(v * 0.1, abs=0.001)


def test_accel_limit_bounds_the_velocity_change():
    a = 0.5
    with diff_robot(f"motors.accel_limit={a}") as r:
        trace = _travel(r, motor_message(2), 8)
    for k, x in enumerate(trace, start=1):
        t = 0.1 * k
        want = 0.5 * a * t * t if t <= 0.4 else 0.04 + 0.2 * (t - 0.4)  # 0.2 m/s at 0.4 s
        assert x == pytest.approx(want, abs=0.003), (k, x, want)


def test_holonomic_lag_and_accel_limit():
    cfg = override(world_config("light-circle"), ["motors.accel_limit=1.0"])
    with SimRobot(cfg, seed=1) as r:
        r.step(motor_message(2))
        assert float(r.data.qvel[r._vx]) == pytest.approx(0.1, abs=0.01)  # 1 m/s^2 for 0.1 s
    cfg = override(world_config("light-circle"), ["motors.time_constant=0.1"])
    with SimRobot(cfg, seed=1) as r:
        r.step(motor_message(2))
        want = 0.2 * (1 - math.exp(-1))
        assert float(r.data.qvel[r._vx]) == pytest.approx(want, abs=0.015)


def test_gain_error_makes_it_curve():
    sets = ("motors.gain_left=0.1", "motors.heading_gain=0.001", "motors.turn_rate=0.001")
    with diff_robot(*sets) as r:
        for _ in range(10):
            r.step(motor_message(2))
        # The left wheel runs 10 % fast: the robot turns right (clockwise) at
        # (v_r - v_l) / track = -0.02 / 0.16 rad/s.
        assert r.heading() == pytest.approx(-0.125, rel=0.15)
        assert r.robot_position()[1] < -0.005


def test_low_friction_slips():
    with diff_robot("motors.friction=0.05") as r:
        r.step(motor_message(2))
        slow = r.robot_position()[0]
    with diff_robot() as r:
        r.step(motor_message(2))
        assert r.robot_position()[0] > slow + 0.005


@pytest.mark.parametrize("body", ["holonomic", "diff"])
def test_delay_steps_reads_the_past(body):
    sets = [f"robot.body={body}", "light.path=static", "light.x=0.0", "light.y=1.5"]
    base = override(world_config("light-circle"), sets)
    late = dataclasses.replace(base, sensors=dataclasses.replace(base.sensors, delay_steps=50))
    with SimRobot(base, seed=1) as now, SimRobot(late, seed=1) as past:
        for r in (now, past):
            r.set_position("robot", 1.75 - 0.18, 0.0)  # 0.07 m from the east wall
        now.step(motor_message(2))
        seen = [now.step(motor_message(2)).raw["ir"][1] for _ in range(3)]
        past.step(motor_message(2))
        late_seen = [past.step(motor_message(2)).raw["ir"][1] for _ in range(3)]
        # One cycle (50 steps) late: the delayed robot reads what the other read a cycle ago.
        assert late_seen[1:] == pytest.approx(seen[:-1], abs=2e-3)
        assert past.robot_position() == pytest.approx(now.robot_position(), abs=1e-9)


def test_reconfigure_live_and_rebuild_keys():
    with diff_robot() as r:
        r.step(motor_message(2))
        x0 = r.robot_position()[0]
        r.step(motor_message(2))
        assert r.robot_position()[0] - x0 == pytest.approx(0.02, abs=0.002)
        r.reconfigure(override(r.config, ["robot.speed=0.1", "motors.friction=0.8"]))
        r.step(motor_message(2))
        x1 = r.robot_position()[0]
        r.step(motor_message(2))
        assert r.robot_position()[0] - x1 == pytest.approx(0.01, abs=0.002)
        assert r.speed == pytest.approx(0.1)
        with pytest.raises(ValueError, match="arena.half_size"):
            r.reconfigure(override(r.config, ["arena.half_size=3"]))
        with pytest.raises(ValueError, match="robot.body"):
            r.reconfigure(override(r.config, ["robot.body=holonomic"]))


def test_rob2_has_a_diff_body():
    with diff_robot(world="three") as r:
        obs = r.step(motor_message(3))
        assert {"food", "predator", "compass"} <= set(obs.raw)


@pytest.mark.parametrize(
    "preset",
    [
        "light-circle",
        "light-fast",
        "light-random",
        "light-rectangle",
        "heat-light",
        "two-lights-monolithic",
        "two-lights-hierarchical",
        "three-monolithic",
        "three-switch",
    ],
)
def test_every_preset_runs_on_the_diff_body(preset, tmp_path):
    from animat.runner import run_episode

    run_episode(preset, cycles=30, seed=3, overrides=["robot.body=diff"], controller="lcs",
                out_dir=str(tmp_path), progress=False)  # fmt: skip
    assert (tmp_path / "episode.csv").stat().st_size > 0
