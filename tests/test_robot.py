"""SimRobot, the motor layer, scenarios and the world configs."""

import math

import numpy as np
import pytest

import robot
from robot.config import ConfigError, override
from robot.interface import RobotInterface
from robot.scenarios import CirclePath, LightMover, RandomWalkPath, RectanglePath
from robot.worlds import LightConfig


def test_interface_and_close_twice():
    r = robot.make("light-circle", seed=0)
    assert isinstance(r, RobotInterface)
    obs = r.observe()
    assert obs.cycle == 0 and set(obs.messages) >= {"us", "ir", "touch", "light"}
    r.close()
    r.close()
    assert r.closed
    with robot.make("light-circle") as r2:
        r2.step(0)
    assert r2.closed


@pytest.mark.parametrize(
    "motor,angle", [(0b0001, 0), (0b0011, 45), (0b0101, 90), (0b1001, 180), (0b1111, 315)]
)
def test_motor_layer_moves_in_the_commanded_direction(motor, angle):
    with robot.make("light-circle", seed=0) as r:
        x0, y0 = r.get_position("robot")
        for _ in range(10):
            r.step(motor)
        x1, y1 = r.get_position("robot")
    dx, dy = x1 - x0, y1 - y0
    assert math.hypot(dx, dy) == pytest.approx(0.2, abs=0.01)  # 0.02 m a cycle
    got = math.degrees(math.atan2(dx, dy)) % 360
    assert min(abs(got - angle), 360 - abs(got - angle)) < 1.0


def test_stay_does_not_move():
    with robot.make("light-circle", seed=0) as r:
        for _ in range(10):
            r.step(0b0100)
        assert r.get_position("robot") == pytest.approx((0.0, 0.0), abs=1e-9)


def test_one_step_is_one_control_period():
    with robot.make("light-circle", seed=0) as r:
        r.step(5)
        assert r.data.time == pytest.approx(r.control_period)
        assert r.observe().cycle == 1


def test_bad_motor_message():
    with robot.make("light-circle") as r, pytest.raises(ValueError, match="4 bits"):
        r.step(16)


def test_positions_by_name():
    with robot.make("heat-light", seed=0) as r:
        assert r.names() == ("robot", "light", "heat")
        r.set_position("robot", 0.5, -0.5)
        assert r.get_position("robot") == pytest.approx((0.5, -0.5))
        r.set_position("light", -1, 1)
        r.step(0)
        assert r.get_position("light") == pytest.approx((-1, 1))  # pinned until reset
        with pytest.raises(ValueError, match="no entity 'food'"):
            r.get_position("food")
        with pytest.raises(ValueError, match="inside the arena"):
            r.set_position("robot", 5, 0)
        r.reset()
        assert r.get_position("light") == pytest.approx((1.2, 0.0))


def test_circle_path_speed_and_radius():
    p = CirclePath(0, 0, 1.2, 0.1, 0, False)
    p.reset(np.random.default_rng(0))
    pts = [p.step(0.1) for _ in range(100)]
    assert all(math.hypot(*q) == pytest.approx(1.2) for q in pts)
    step = math.hypot(pts[1][0] - pts[0][0], pts[1][1] - pts[0][1])
    assert step == pytest.approx(0.01, rel=1e-3)
    assert pts[0][1] > 0  # counter-clockwise from east


def test_rectangle_path_is_continuous_and_closed():
    p = RectanglePath(0, 0, 1.0, 0.5, 0.5, 0, False)
    start = p.reset(np.random.default_rng(0))
    assert start == pytest.approx((1.0, 0.0))
    prev = start
    n = int(round(p.perimeter / 0.05))
    for _ in range(n):
        cur = p.step(0.1)
        assert math.hypot(cur[0] - prev[0], cur[1] - prev[1]) <= 0.05 + 1e-9
        assert abs(cur[0]) <= 1.0 + 1e-9 and abs(cur[1]) <= 0.5 + 1e-9
        prev = cur
    assert prev == pytest.approx(start, abs=1e-9)


def test_random_walk_stays_inside_and_is_seeded():
    def walk(seed):
        p = RandomWalkPath(0, 0, 0.5, 40, 1.0)
        p.reset(np.random.default_rng(seed))
        return [p.step(0.1) for _ in range(2000)]

    a = walk(1)
    assert a == walk(1) and a != walk(2)
    assert max(max(abs(x), abs(y)) for x, y in a) <= 1.0 + 1e-9


def test_switch_to_rectangle_at_cycle():
    cfg = LightConfig(switch_to="rectangle", switch_cycle=50)
    m = LightMover(cfg, 1.85)
    m.reset(np.random.default_rng(0))
    pts = [m.step(0.1) for _ in range(200)]
    assert all(math.hypot(*q) == pytest.approx(1.2) for q in pts[:49])
    after = pts[60:]
    assert all(max(abs(x), abs(y)) == pytest.approx(1.2) for x, y in after)
    assert any(math.hypot(*q) > 1.25 for q in after)  # reaches a corner region


def test_light_fast_outruns_the_robot():
    cfg = robot.world_config("light-fast")
    assert cfg.light.speed == pytest.approx(1.5 * cfg.robot.speed)


def test_predator_chases_when_near():
    with robot.make("three", seed=0) as r:
        r.set_position("robot", 0, 0)
        r._predator.x, r._predator.y = 0.8, 0.0
        r._put("predator", 0.8, 0.0)
        r.step(0)
        x, _ = r.get_position("predator")
        assert x == pytest.approx(0.8 - 0.012, abs=1e-9)


def test_hungry_robot_eats_food():
    cfg = override(robot.world_config("three"), ["food.hunger_start=0.9", "predator.x=-1.8"])
    with robot.SimRobot(cfg, seed=0) as r:
        r.set_position("robot", 0, 0)
        r.food_before = r.get_position("food")
        r._put("food", 0.05, 0.0)
        r.step(0)
        assert r.meals == 1 and r.hunger == 0.0
        assert math.hypot(*r.get_position("food")) >= 1.0  # respawned away


def test_config_validation_messages():
    cfg = robot.world_config("light-circle")
    with pytest.raises(ConfigError, match="light.radius must be > 0"):
        override(cfg, ["light.radius=-1"])
    with pytest.raises(ConfigError, match="did you mean light.radius"):
        override(cfg, ["light.radiu=1"])
    with pytest.raises(ConfigError, match="takes a number"):
        override(cfg, ["light.speed=fast"])
    with pytest.raises(ConfigError, match="robot.speed must be > 0"):
        override(cfg, ["robot.speed=-0.1"])
    with pytest.raises(ConfigError, match="whole number of sim.timestep"):
        override(cfg, ["sim.control_period=0.003"])
    new = override(cfg, ["light.radius=0.8", "light.speed=0.1", "sensors.occlusion=yes"])
    assert (new.light.radius, new.sensors.occlusion) == (0.8, True)
    assert cfg.light.radius == 1.2  # the original is untouched


def test_config_round_trip():
    from robot.config import from_dict, to_dict
    from robot.worlds import WorldConfig

    cfg = override(robot.world_config("two-lights"), ["sensors.latency=2"])
    assert from_dict(WorldConfig, to_dict(cfg)) == cfg


def test_motor_layer_moves_along_the_contract_directions():
    import math

    from contract import DIRECTION_VECTORS

    for m in range(16):
        vx, vy = robot.motor_velocity(m, 0.2)
        if m & 1:
            ux, uy = DIRECTION_VECTORS[m >> 1]
            assert (vx, vy) == (0.2 * ux, 0.2 * uy)
            assert math.hypot(vx, vy) == pytest.approx(0.2)
        else:
            assert (vx, vy) == (0.0, 0.0)
    with robot.make("light-circle") as r:  # east, one cycle: 0.02 m along +x
        x0, y0 = r.get_position("robot")
        r.step(0b0101)
        x1, y1 = r.get_position("robot")
        assert 0.015 < x1 - x0 <= 0.0201 and abs(y1 - y0) < 1e-3  # velocity servo: ~0.018
