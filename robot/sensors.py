"""The sensor layer: raw readings -> optional corruption -> 4-bit (and 6-bit) messages.

Stages, like dm_control observables (raw -> corruptor -> delay -> quantise):

1. **Raw readings** (per side N, E, S, W, in that order):

   - *light, heat, food, predator* (computed from geometry; MuJoCo has no such sensor): a
     face-mounted photodiode model. For a source of power ``P`` at offset (dx, dy) and
     distance ``d`` the side facing +y reads ``P * max(0, dy) / d**3`` (inverse square law
     times the cosine of the angle to the face normal), and likewise for E (+dx), S (-dy),
     W (-dx). A source beyond the modality's range reads 0 on every side (heat: its
     ``threshold`` distance; food and predator: their ``sense_range``). With occlusion on, a
     wall or obstacle between robot and source blocks it.
   - *ultrasonic*: per side the nearest echo of a cone of 3 rangefinder rays (-20, 0, +20
     degrees), clipped to ``us_range`` (no echo reads ``us_range``);
   - *infrared*: one short rangefinder ray per side, clipped to ``ir_range``;
   - *touch*: the contact normal force (N) inside each face's touch site.

2. **Corruption** (:class:`Corruptor`): relative Gaussian noise on every raw reading, bit
   flips on every message, and a latency of k cycles; and *sensor realism*, each sensor's
   own noise as a function of its reading, quantisation and dropouts (below). Every stage
   is off by default and an off stage draws no random number.

3. **Messages** (MSB first as N E S W, the ``contract`` package): a light-like bit is on when the
   side's reading exceeds ``light_threshold``, which acts as the half-plane dead band (at
   1 m, 0.01 is a 1 cm band; a light due north at 1 m gives ``1000``, north-east ``1100``).
   Ultrasonic and infrared bits are on when the side's reading is closer than the
   threshold; touch bits when the force exceeds ``touch_threshold``.

Two-lights worlds add a 6-bit *distance code* per light (paper Fig. 17): the distance
estimated from the readings, ``d = sqrt(P / |r|)`` (since ``|r| = P / d**2``), as a
thermometer code, bit k (MSB first) on when ``d > distance_levels[k]``. The 10-bit message
to an LCS-light is then direction (4 bits) followed by distance (6 bits): ``1100 111000``
is a light to the north-east between 0.9 and 1.2 m away. Thermometer codes suit ternary
rules: one ``1`` or ``0`` says "farther / nearer than level k", and ``*`` the rest.

Sensor realism
--------------

Per reading, in this order (each stage only when its keys are on; ``sensors.*`` keys of
:class:`robot.worlds.SensorConfig`), after the relative ``noise_std``:

1. **Reading-dependent noise**, zero-mean Gaussian with a standard deviation that depends
   on the (true) reading:

   - *ultrasonic* (HC-SR04 / MaxBotix class), ``std = us_noise_abs + us_noise_rel * r``:
     a constant timing term plus one proportional to the range. The HC-SR04 datasheet
     (Elecfreaks / Cytron, "Ultrasonic Ranging Module HC-SR04") gives 2 cm to 4 m with
     "ranging accuracy can reach to 3 mm"; MaxBotix's HRUSB-MaxSonar-EZ datasheet
     (PD12141) says affected readings are "typically less than 5 mm" off. The proportional
     part stands for echo-timing jitter and the speed of sound, ``c = 331.3 + 0.606 T``
     m/s: 0.17 % of the range per kelvin of uncompensated air temperature. Suggested
     0.003 m + 0.5 %. A no-echo reading (the range itself) stays as it is.
   - *infrared* (Sharp GP2Y0A41SK0F, 4 to 30 cm, datasheet OP13008EN: 0.4 V at 30 cm, a
     2.25 V swing from 30 to 4 cm), ``std = ir_noise_quad * d**2``: its output voltage is
     about ``k / d`` (Pololu's fit for the 4-30 cm part: ``d[cm] = 2076 / (ADC10 - 11)``, i.e.
     k of about 0.1 V m), so a constant output-voltage noise ``s`` gives a distance noise
     ``s * d**2 / k``; ``s`` = 10 mV gives 0.1 /m: 9 mm at 0.3 m, 1 mm at 0.1 m.
   - *light-like* (light, heat, food, predator: photodiode model),
     ``std = sqrt(light_noise_shot * r + light_noise_floor**2)``: shot noise, whose
     variance is proportional to the photocurrent (Schottky, ``i_n = sqrt(2 q I B)``; see
     Hamamatsu's "Si photodiodes" handbook, noise current), plus a floor (dark current,
     amplifier and ADC noise) added in variance, as independent noises add. A dark side
     (reading 0) then reads ``|N(0, floor)|`` half the time: spurious bits when the floor
     approaches ``light_threshold``. Readings the world sets to 0 before the sensor layer
     (an occluded source, food while not hungry) are not passed through it.

   Noisy ranges are clipped to ``[0, range]`` (a reading past the range is no echo) and
   light-like readings to ``>= 0``.

2. **Quantisation**: ultrasonic and infrared ranges are rounded to ``us_resolution`` /
   ``ir_resolution`` (m; HC-SR04 3 mm, MaxBotix LV-EZ 1 inch, MaxBotix HR 1 mm); light-like
   readings go through an ADC of ``light_bits`` bits over ``[0, light_full_scale]``:
   rounded to ``light_full_scale / (2**bits - 1)``, saturating at ``light_full_scale``.

3. **Dropouts**: with probability ``dropout_prob`` each side's reading is lost (missed
   echoes off soft or slanted surfaces; a dropped sample): a lost rangefinder reads its
   range (no echo), a lost light-like or touch reading reads 0.

Random numbers come from the Corruptor's generator (the ``sens`` child of the robot's
seed), per call in the order: ``noise_std`` normals, the sensor's own noise normals, the
dropout uniforms, one value per side for each stage that is on.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from robot.worlds import SensorConfig


def source_readings(dx: float, dy: float, power: float, rng: float) -> tuple[float, ...]:
    """Raw per-side readings (N, E, S, W) of a point source at offset (dx, dy)."""
    d2 = dx * dx + dy * dy
    if d2 < 1e-12 or d2 > rng * rng:
        return (0.0, 0.0, 0.0, 0.0)
    k = power / (d2 * math.sqrt(d2))
    return (
        k * dy if dy > 0 else 0.0,
        k * dx if dx > 0 else 0.0,
        -k * dy if dy < 0 else 0.0,
        -k * dx if dx < 0 else 0.0,
    )


def bits_above(readings, threshold: float) -> int:
    """4-bit message: the bit of each side whose reading exceeds ``threshold``."""
    n, e, s, w = readings
    return (
        (8 if n > threshold else 0)
        | (4 if e > threshold else 0)
        | (2 if s > threshold else 0)
        | (1 if w > threshold else 0)
    )


def bits_below(readings, threshold: float) -> int:
    """4-bit message: the bit of each side whose reading is below ``threshold``."""
    n, e, s, w = readings
    return (
        (8 if n < threshold else 0)
        | (4 if e < threshold else 0)
        | (2 if s < threshold else 0)
        | (1 if w < threshold else 0)
    )


def distance_estimate(readings, power: float) -> float:
    """Distance to a source estimated from its readings (``inf`` when nothing is seen)."""
    n, e, s, w = readings
    norm = math.sqrt(n * n + e * e + s * s + w * w)
    if norm <= 0.0:
        return math.inf
    return math.sqrt(power / norm)


def distance_code(distance: float, levels) -> int:
    """6-bit thermometer code, MSB first: bit k on when ``distance > levels[k]``."""
    code = 0
    for k, level in enumerate(levels):
        if distance > level:
            code |= 1 << (5 - k)
    return code


class Corruptor:
    """Sim-to-real corruption: relative noise on raw readings, bit flips, latency, and the
    sensor realism of the module docstring (reading-dependent noise, quantisation, dropouts).

    With every probability, noise, resolution and the latency at zero it is the identity
    and draws no random numbers, so a clean run's results do not depend on whether
    corruption exists.
    """

    #: Sensor kinds :meth:`noisy` knows (every light-like modality is ``"light"``).
    KINDS = ("us", "ir", "touch", "light")

    def __init__(self, cfg: SensorConfig, rng: np.random.Generator):
        self.noise_std = float(cfg.noise_std)
        self.flip_prob = float(cfg.flip_prob)
        self.latency = int(cfg.latency)
        self.rng = rng
        self.buffer: deque[dict[str, int]] = deque(maxlen=self.latency + 1)
        self.us_range = float(cfg.us_range)
        self.ir_range = float(cfg.ir_range)
        self.us_noise_abs = float(cfg.us_noise_abs)
        self.us_noise_rel = float(cfg.us_noise_rel)
        self.ir_noise_quad = float(cfg.ir_noise_quad)
        self.light_noise_shot = float(cfg.light_noise_shot)
        self.light_noise_floor = float(cfg.light_noise_floor)
        self.us_resolution = float(cfg.us_resolution)
        self.ir_resolution = float(cfg.ir_resolution)
        self.light_bits = int(cfg.light_bits)
        self.light_full_scale = float(cfg.light_full_scale)
        self.dropout_prob = float(cfg.dropout_prob)
        drop = self.dropout_prob > 0.0
        #: Per kind: whether any realism stage is on (off: :meth:`noisy` skips it).
        self.realistic = {
            "us": drop or self.us_noise_abs > 0 or self.us_noise_rel > 0 or self.us_resolution > 0,
            "ir": drop or self.ir_noise_quad > 0 or self.ir_resolution > 0,
            "touch": drop,
            "light": drop
            or self.light_noise_shot > 0
            or self.light_noise_floor > 0
            or self.light_bits > 0,
        }

    def reset(self) -> None:
        self.buffer.clear()

    def noisy(self, readings: tuple[float, ...], kind: str | None = None) -> tuple[float, ...]:
        """Readings with relative Gaussian noise (``noise_std``), then, given the sensor's
        ``kind`` (``us``, ``ir``, ``touch`` or ``light`` for every light-like modality), the
        sensor realism stages that are on. The identity, drawing nothing, when all are off.
        """
        if self.noise_std > 0.0:
            n = self.rng.normal(0.0, self.noise_std, size=len(readings))
            readings = tuple(float(r * (1.0 + z)) for r, z in zip(readings, n, strict=True))
        if kind is None or not self.realistic[kind]:
            return readings
        if kind == "us":
            return self._range(readings, self.us_range, self.us_resolution, "us")
        if kind == "ir":
            return self._range(readings, self.ir_range, self.ir_resolution, "ir")
        if kind == "light":
            return self._light(readings)
        return self._dropout(np.asarray(readings, dtype=float), 0.0)

    def range_std(self, r: np.ndarray, kind: str) -> np.ndarray | None:
        """The noise standard deviation (m) of true ranges ``r`` (None: no noise)."""
        if kind == "us":
            if self.us_noise_abs <= 0.0 and self.us_noise_rel <= 0.0:
                return None
            return self.us_noise_abs + self.us_noise_rel * r
        if self.ir_noise_quad <= 0.0:
            return None
        return self.ir_noise_quad * r * r

    def light_std(self, r: np.ndarray) -> np.ndarray | None:
        """The noise standard deviation of true light-like readings ``r`` (None: no noise)."""
        if self.light_noise_shot <= 0.0 and self.light_noise_floor <= 0.0:
            return None
        return np.sqrt(self.light_noise_shot * np.maximum(r, 0.0) + self.light_noise_floor**2)

    def _range(self, readings, rmax: float, resolution: float, kind: str) -> tuple[float, ...]:
        r = np.asarray(readings, dtype=float)
        echo = r < rmax  # a no-echo reading (the range) stays as it is
        std = self.range_std(r, kind)
        if std is not None:
            z = self.rng.standard_normal(len(r))
            r = np.where(echo, np.clip(r + std * z, 0.0, rmax), r)
        if resolution > 0.0:
            q = np.minimum(np.round(r / resolution) * resolution, rmax)
            r = np.where(r < rmax, q, r)
        return self._dropout(r, rmax)

    def _light(self, readings) -> tuple[float, ...]:
        r = np.asarray(readings, dtype=float)
        std = self.light_std(r)
        if std is not None:
            z = self.rng.standard_normal(len(r))
            r = np.maximum(r + std * z, 0.0)
        if self.light_bits > 0:
            top = (1 << self.light_bits) - 1
            lsb = self.light_full_scale / top
            r = np.minimum(np.round(r / lsb), top) * lsb
        return self._dropout(r, 0.0)

    def _dropout(self, r: np.ndarray, lost: float) -> tuple[float, ...]:
        if self.dropout_prob > 0.0:
            r = np.where(self.rng.random(len(r)) < self.dropout_prob, lost, r)
        return tuple(float(v) for v in r)

    def messages(self, messages: dict[str, int], widths: dict[str, int]) -> dict[str, int]:
        """Apply bit flips, then latency; returns the messages the controller receives."""
        if self.flip_prob > 0.0:
            out = {}
            for name, value in messages.items():
                bits = widths[name]
                flips = self.rng.random(bits) < self.flip_prob
                mask = 0
                for k in np.flatnonzero(flips):
                    mask |= 1 << (bits - 1 - int(k))
                out[name] = value ^ mask
            messages = out
        if self.latency == 0:
            return messages
        self.buffer.append(messages)
        return self.buffer[0]
