"""The sensor layer's messages for placed scenes (issue 2's acceptance)."""

import math

import pytest

import robot
from robot.config import override
from robot.sensors import Corruptor, distance_code, distance_estimate, source_readings
from robot.worlds import SensorConfig

BEARINGS = {
    "N": (0, "1000"),
    "NE": (45, "1100"),
    "E": (90, "0100"),
    "SE": (135, "0110"),
    "S": (180, "0010"),
    "SW": (225, "0011"),
    "W": (270, "0001"),
    "NW": (315, "1001"),
}


@pytest.fixture(scope="module")
def light_robot():
    with robot.make("light-circle", seed=0) as r:
        yield r


@pytest.mark.parametrize("compass", list(BEARINGS))
def test_light_message_at_each_bearing(light_robot, compass):
    angle, expected = BEARINGS[compass]
    rx, ry = 0.3, -0.2
    light_robot.set_position("robot", rx, ry)
    x = rx + math.sin(math.radians(angle))
    y = ry + math.cos(math.radians(angle))
    obs = light_robot.set_position("light", x, y)
    assert obs.message_text("light") == expected


def test_light_reading_falls_with_distance(light_robot):
    light_robot.set_position("robot", 0, 0)
    near = light_robot.set_position("light", 0.5, 0).raw["light"][1]
    far = light_robot.set_position("light", 1.5, 0).raw["light"][1]
    assert near == pytest.approx(4.0, rel=1e-6)  # power / d^2
    assert far == pytest.approx(1 / 2.25, rel=1e-6)


def test_heat_only_within_threshold():
    with robot.make("heat-light", seed=0) as r:
        thr = r.config.heat.threshold
        r.set_position("robot", 0, 0)
        assert r.set_position("heat", thr + 0.1, 0).message_text("heat") == "0000"
        assert r.set_position("heat", 0, -(thr - 0.1)).message_text("heat") == "0010"
        assert r.set_position("heat", -0.3, 0.3).message_text("heat") == "1001"


def test_rangefinders_and_touch_face_the_near_wall():
    with robot.make("light-circle", seed=0) as r:
        obs = r.set_position("robot", 1.8, 0.0)  # east face 0.1 m from the wall
        assert obs.message_text("us") == "0100"
        assert obs.message_text("ir") == "0100"
        assert obs.raw["us"][1] == pytest.approx(0.1, abs=0.01)
        assert obs.raw["ir"][0] == pytest.approx(r.config.sensors.ir_range)  # north: nothing
        obs = r.set_position("robot", -1.3, -1.8)  # south face near, west at 0.6 m
        assert obs.message_text("us") == "0010"
        assert obs.message_text("ir") == "0010"
        assert obs.message_text("touch") == "0000"
        for _ in range(8):  # drive south-west into the corner
            obs = r.step(0b1011)
        assert obs.message_text("touch") == "0010"
        r.set_position("robot", -1.75, -1.8)
        for _ in range(15):
            obs = r.step(0b1011)
        assert obs.message_text("touch") == "0011"
        assert obs.message_text("ir") == "0011"


def test_obstacle_echoes():
    cfg = override(robot.world_config("light-circle"), ["arena.obstacles=0.5,0,0.1,0.3"])
    with robot.SimRobot(cfg) as r:
        obs = r.set_position("robot", 0.15, 0)
        assert obs.message_text("us") == "0100"
        assert obs.raw["us"][1] == pytest.approx(0.15, abs=0.01)


def test_occlusion_blocks_light():
    sets = ["arena.obstacles=0.5,0,0.1,0.3", "light.path=static"]
    cfg = override(robot.world_config("light-circle"), sets)
    with robot.SimRobot(cfg) as r:
        r.set_position("robot", 0, 0)
        assert r.set_position("light", 1.0, 0).message_text("light") == "0100"
    cfg = override(cfg, ["sensors.occlusion=true"])
    with robot.SimRobot(cfg) as r:
        r.set_position("robot", 0, 0)
        assert r.set_position("light", 1.0, 0).message_text("light") == "0000"
        assert r.set_position("light", 0, 1.0).message_text("light") == "1000"


def test_two_lights_ten_bit_messages():
    with robot.make("two-lights", seed=0) as r:
        r.set_position("robot", 0, 0)
        r.set_position("light", 1.0, 1.0)  # NE, 1.41 m
        obs = r.set_position("light_b", -0.4, 0.0)  # W, 0.4 m
        assert obs.widths["light_dist"] == 6
        assert obs.message_text("light") + obs.message_text("light_dist") == "1100111100"
        assert obs.message_text("light_b") + obs.message_text("light_b_dist") == "0001100000"


def test_distance_code_is_a_thermometer():
    levels = SensorConfig().distance_levels
    assert distance_code(0.1, levels) == 0
    assert distance_code(1.0, levels) == 0b111000
    assert distance_code(10.0, levels) == 0b111111
    r = source_readings(0.6, -0.8, 2.0, math.inf)
    assert distance_estimate(r, 2.0) == pytest.approx(1.0)


def test_food_seen_only_when_hungry():
    with robot.make("three", seed=0) as r:
        r.set_position("robot", 0, 0)
        obs = r.set_position("food", 1.0, 0)
        assert not r.hungry and obs.message_text("food") == "0000"
        r.hunger = 0.9
        assert r.set_position("food", 1.0, 0).message_text("food") == "0100"
        assert r.set_position("predator", 0, 0.5).message_text("predator") == "1000"
        assert r.set_position("predator", 0, 1.5).message_text("predator") == "0000"


def test_corruption_stages():
    import numpy as np

    rng = np.random.default_rng(0)
    flip_all = Corruptor(SensorConfig(flip_prob=1.0), rng)
    assert flip_all.messages({"light": 0b1100}, {"light": 4}) == {"light": 0b0011}
    late = Corruptor(SensorConfig(latency=2), rng)
    seen = [late.messages({"light": v}, {"light": 4})["light"] for v in (1, 2, 3, 4)]
    assert seen == [1, 1, 1, 2]
    noisy = Corruptor(SensorConfig(noise_std=0.1), rng)
    out = noisy.noisy((1.0, 1.0, 0.0, 2.0))
    assert out != (1.0, 1.0, 0.0, 2.0) and out[2] == 0.0
    clean = Corruptor(SensorConfig(), rng)
    state = rng.bit_generator.state
    assert clean.noisy((1.0, 2.0)) == (1.0, 2.0)
    assert rng.bit_generator.state == state  # a clean corruptor draws nothing


def test_noise_reaches_messages_deterministically():
    cfg = override(robot.world_config("light-circle"), ["sensors.noise_std=0.5"])
    runs = []
    for _ in range(2):
        with robot.SimRobot(cfg, seed=3) as r:
            runs.append([r.step(5).raw["light"] for _ in range(20)])
    assert runs[0] == runs[1]
    with robot.make("light-circle", seed=3) as r:
        clean = [r.step(5).raw["light"] for _ in range(20)]
    assert clean != runs[0]
