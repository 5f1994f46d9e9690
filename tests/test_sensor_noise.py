"""Sensor realism (robot/sensors.py, ``sensors.*`` keys of robot/worlds.py SensorConfig):
reading-dependent noise per sensor, quantisation, dropouts; all off by default, drawing
nothing then, and deterministic for a seed."""

import numpy as np
import pytest

import robot
from robot.config import ConfigError, override
from robot.sensors import Corruptor
from robot.worlds import SensorConfig


def samples(corruptor: Corruptor, value: float, kind: str, calls: int = 4000) -> np.ndarray:
    """``calls`` x 4 corrupted readings of a true ``value`` on every side."""
    return np.array([corruptor.noisy((value,) * 4, kind) for _ in range(calls)]).ravel()


def corruptor(seed: int = 0, **keys) -> Corruptor:
    return Corruptor(SensorConfig(**keys), np.random.default_rng(seed))


def test_ultrasonic_noise_grows_linearly_with_range():
    c = corruptor(us_noise_abs=0.003, us_noise_rel=0.01)
    for r in (0.2, 1.0, 2.5):
        x = samples(c, r, "us")
        expected = 0.003 + 0.01 * r  # 5 mm, 13 mm, 28 mm
        assert abs(x.mean() - r) < 4 * expected / np.sqrt(x.size)
        assert x.std() == pytest.approx(expected, rel=0.03)
    # a no-echo reading (the range) is left as it is
    assert c.noisy((3.0,) * 4, "us") == (3.0,) * 4


def test_infrared_noise_grows_with_the_square_of_the_distance():
    c = corruptor(ir_noise_quad=0.1)
    near, far = samples(c, 0.05, "ir").std(), samples(c, 0.2, "ir").std()
    assert near == pytest.approx(0.1 * 0.05**2, rel=0.03)
    assert far == pytest.approx(0.1 * 0.2**2, rel=0.03)
    assert far / near == pytest.approx(16.0, rel=0.05)  # linear would be 4


def test_light_noise_is_shot_noise_plus_a_floor():
    k, floor = 1e-3, 0.002
    c = corruptor(light_noise_shot=k, light_noise_floor=floor)
    for r in (0.25, 1.0, 4.0):
        assert samples(c, r, "light").std() == pytest.approx(np.sqrt(k * r + floor**2), rel=0.03)
    s1, s4 = samples(c, 1.0, "light").std(), samples(c, 4.0, "light").std()
    assert s4 / s1 == pytest.approx(2.0, rel=0.05)  # sqrt(4): not 4 (relative noise)
    # a dark side reads |N(0, floor)| half of the time, 0 the other half (clipped)
    dark = samples(c, 0.0, "light")
    assert (dark == 0).mean() == pytest.approx(0.5, abs=0.02)
    assert np.sqrt((dark[dark > 0] ** 2).mean()) == pytest.approx(floor, rel=0.03)
    assert dark.min() >= 0.0


def test_noisy_ranges_stay_in_range():
    c = corruptor(us_noise_abs=0.5, ir_noise_quad=50.0)
    us, ir = samples(c, 2.9, "us", 500), samples(c, 0.05, "ir", 500)
    assert us.min() >= 0.0 and us.max() <= 3.0 and (us == 3.0).any()
    assert ir.min() >= 0.0 and ir.max() <= 0.3


def test_quantisation_rounds_to_the_resolution():
    c = corruptor(us_resolution=0.003, ir_resolution=0.005)
    true = np.random.default_rng(1).uniform(0.0, 2.99, 400)
    for res, top, kind, vals in ((0.003, 3.0, "us", true), (0.005, 0.3, "ir", true / 10)):
        out = np.array([c.noisy((v,) * 4, kind)[0] for v in vals])
        steps = out / res
        assert np.allclose(steps, np.round(steps), atol=1e-6)
        assert np.all(np.abs(out - vals) <= res / 2 + 1e-12)
        assert c.noisy((top,) * 4, kind) == (top,) * 4  # no echo stays no echo
    assert c.noisy((1.2344, 0.0014, 0.0016, 2.9999), "us") == pytest.approx(
        (1.233, 0.0, 0.003, 3.0)
    )


def test_light_adc_quantises_and_saturates():
    c = corruptor(light_bits=10, light_full_scale=4.0)
    lsb = 4.0 / 1023
    out = c.noisy((5.0, 0.01, 0.0, 1.0), "light")
    assert out[0] == pytest.approx(4.0)  # saturated
    assert out[1] == pytest.approx(3 * lsb)  # 0.01 / lsb = 2.56 -> 3
    assert out[2] == 0.0
    assert out[3] == pytest.approx(round(1.0 / lsb) * lsb)
    # 2 LSB (7.8e-3) is below the default light_threshold 0.01: quantisation moves bits
    low = c.noisy((0.008,) * 4, "light")[0]
    assert low == pytest.approx(2 * lsb) and low < 0.01


@pytest.mark.parametrize("kind,lost", [("us", 3.0), ("ir", 0.3), ("light", 0.0), ("touch", 0.0)])
def test_dropout_rate_matches_the_probability(kind, lost):
    c = corruptor(dropout_prob=0.2)
    value = {"us": 1.0, "ir": 0.1, "light": 0.5, "touch": 0.3}[kind]
    x = samples(c, value, kind, 5000)
    dropped = x == lost
    assert dropped.mean() == pytest.approx(0.2, abs=0.012)  # 20000 draws: 4 sigma
    assert np.all(x[~dropped] == value)


def test_defaults_draw_nothing():
    rng = np.random.default_rng(7)
    fresh = np.random.default_rng(7).bit_generator.state
    c = Corruptor(SensorConfig(), rng)
    for kind in (*Corruptor.KINDS, None):
        assert c.noisy((0.4, 1.0, 0.0, 3.0), kind) == (0.4, 1.0, 0.0, 3.0)
    assert rng.bit_generator.state == fresh
    # one sensor's realism on: the others still draw nothing
    c = Corruptor(SensorConfig(us_noise_abs=0.01), rng)
    for kind in ("ir", "touch", "light"):
        c.noisy((0.1, 0.2, 0.0, 0.3), kind)
    assert rng.bit_generator.state == fresh
    c.noisy((0.1, 0.2, 0.0, 0.3), "us")
    assert rng.bit_generator.state != fresh


def test_a_default_robot_leaves_the_sensor_generator_untouched():
    """The SimRobot's ``sens`` generator (the 4th child of its SeedSequence) after sensing
    with every default equals a fresh one's."""
    with robot.make("three", seed=11) as r:
        for m in (5, 5, 1, 9, 0, 13):
            r.step(m)
        fresh = np.random.default_rng(np.random.SeedSequence(11).spawn(5)[3])
        assert r._corrupt.rng.bit_generator.state == fresh.bit_generator.state


def test_noise_std_alone_draws_as_before():
    """``noise_std`` draws exactly its 4 normals per call, whatever the kind."""
    out = corruptor(3, noise_std=0.1).noisy((1.0, 2.0, 0.5, 0.0), "us")
    z = np.random.default_rng(3).normal(0.0, 0.1, size=4)
    true = (1.0, 2.0, 0.5, 0.0)
    assert out == tuple(float(r * (1.0 + n)) for r, n in zip(true, z, strict=True))


REALISTIC = [
    "sensors.us_noise_abs=0.003",
    "sensors.us_noise_rel=0.005",
    "sensors.ir_noise_quad=0.1",
    "sensors.light_noise_shot=1e-4",
    "sensors.light_noise_floor=0.002",
    "sensors.us_resolution=0.003",
    "sensors.ir_resolution=0.005",
    "sensors.light_bits=10",
    "sensors.dropout_prob=0.05",
]


def test_realism_is_deterministic_for_a_seed():
    cfg = override(robot.world_config("three"), REALISTIC)
    runs = []
    for _ in range(2):
        with robot.SimRobot(cfg, seed=4) as r:
            runs.append([(o.raw, o.messages) for o in (r.step(m) for m in [5, 3, 1, 15] * 10)])
    assert runs[0] == runs[1]
    with robot.make("three", seed=4) as r:
        clean = [(o.raw, o.messages) for o in (r.step(m) for m in [5, 3, 1, 15] * 10)]
    assert clean != runs[0]
    with robot.SimRobot(cfg, seed=5) as r:
        other = [(o.raw, o.messages) for o in (r.step(m) for m in [5, 3, 1, 15] * 10)]
    assert other != runs[0]


def test_every_reading_lost_reaches_the_messages():
    cfg = override(robot.world_config("light-circle"), ["sensors.dropout_prob=1"])
    with robot.SimRobot(cfg, seed=0) as r:
        r.set_position("robot", 1.75, 0.0)  # next to the east wall, the light due west
        obs = r.step(0)
    assert obs.raw["us"] == (3.0,) * 4 and obs.raw["ir"] == (0.3,) * 4
    assert obs.raw["light"] == (0.0,) * 4 and obs.raw["touch"] == (0.0,) * 4
    assert obs.messages["us"] == obs.messages["light"] == 0


@pytest.mark.parametrize(
    "key,value",
    [
        ("dropout_prob", "1.5"),
        ("us_noise_abs", "-0.1"),
        ("us_noise_rel", "2"),
        ("ir_noise_quad", "-1"),
        ("light_noise_shot", "-1"),
        ("light_noise_floor", "nan"),
        ("us_resolution", "5"),
        ("ir_resolution", "1"),
        ("light_bits", "2.5"),
        ("light_bits", "30"),
        ("light_full_scale", "0"),
    ],
)
def test_bad_values_name_the_key(key, value):
    with pytest.raises(ConfigError, match=rf"^sensors\.{key} ") as err:
        override(robot.world_config("light-circle"), [f"sensors.{key}={value}"])
    assert "\n" not in str(err.value)
