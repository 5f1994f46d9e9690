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
   flips on every message, and a latency of k cycles.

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
    """Sim-to-real corruption: relative noise on raw readings, bit flips, latency.

    With every probability and the latency at zero it is the identity and draws no random
    numbers, so a clean run's results do not depend on whether corruption exists.
    """

    def __init__(self, cfg: SensorConfig, rng: np.random.Generator):
        self.noise_std = float(cfg.noise_std)
        self.flip_prob = float(cfg.flip_prob)
        self.latency = int(cfg.latency)
        self.rng = rng
        self.buffer: deque[dict[str, int]] = deque(maxlen=self.latency + 1)

    def reset(self) -> None:
        self.buffer.clear()

    def noisy(self, readings: tuple[float, ...]) -> tuple[float, ...]:
        """Readings with relative Gaussian noise (identity when ``noise_std`` is 0)."""
        if self.noise_std <= 0.0:
            return readings
        n = self.rng.normal(0.0, self.noise_std, size=len(readings))
        return tuple(float(r * (1.0 + z)) for r, z in zip(readings, n, strict=True))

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
