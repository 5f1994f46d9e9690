"""The onboard random generator: one small generator defined the same way in Python and C.

A deployed rule set runs on the robot's microcontroller (``firmware/``, C99) and, in the
Python node, as the learners of this package. Both draw their random numbers (bid noise,
roulette choices, an XCS module's uniforms) from :class:`OnboardRandom`, one stream for
the whole controller consumed in call order, so that given the same seed they draw the
same numbers and make the same decisions, bit for bit. ``docs/architecture.md``
("Onboard semantics") has the whole definition:

- **splitmix64** (Steele, Lea & Flood 2014): ``state += 0x9E3779B97F4A7C15``; ``z =
  state``; ``z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9``; ``z = (z ^ (z >> 27)) *
  0x94D049BB133111EB``; the output is ``z ^ (z >> 31)`` (all modulo 2**64). The state
  starts at the seed.
- a **uniform** in [0, 1): ``(next() >> 11) * 2**-53``, exact in IEEE double;
- a **normal**: twelve uniforms summed left to right from 0.0, minus 6.0 (Irwin-Hall: mean
  0, variance 1, within +-6; it needs no logarithm or square root, which the firmware's
  libc-free build does not have, and every step is an exactly rounded addition);
- an **integer** below ``n``: ``min(int(uniform * n), n - 1)``; ``integers(low, high)``
  adds ``low``.

It offers the part of ``numpy.random.Generator``'s interface that the learners call, with
arrays filled in C order, one draw after another.
"""

from __future__ import annotations

import numbers

import numpy as np

_MASK = (1 << 64) - 1
_GAMMA = 0x9E3779B97F4A7C15
_M1 = 0xBF58476D1CE4E5B9
_M2 = 0x94D049BB133111EB
_STEP = 2.0**-53


def mix(z: int) -> int:
    """splitmix64's output function of a state."""
    z = ((z ^ (z >> 30)) * _M1) & _MASK
    z = ((z ^ (z >> 27)) * _M2) & _MASK
    return z ^ (z >> 31)


class OnboardRandom:
    """A seeded splitmix64 stream with the ``Generator`` methods the learners use.

    Args:
        seed: a whole number in 0 .. 2**64 - 1.
    """

    def __init__(self, seed: int = 0):
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
            raise TypeError(f"seed must be a whole number, got {type(seed).__name__}")
        if not 0 <= int(seed) <= _MASK:
            raise ValueError(f"seed must lie in 0 .. 2**64 - 1, got {seed}")
        self.state = int(seed)

    def next_u64(self) -> int:
        """The next 64-bit output."""
        self.state = (self.state + _GAMMA) & _MASK
        return mix(self.state)

    def uniform(self) -> float:
        """The next uniform in [0, 1)."""
        return (self.next_u64() >> 11) * _STEP

    def normal(self) -> float:
        """The next normal: twelve uniforms summed, minus 6."""
        s = 0.0
        for _ in range(12):
            s += self.uniform()
        return s - 6.0

    def below(self, n: int) -> int:
        """The next integer in 0 .. n - 1."""
        return min(int(self.uniform() * n), n - 1)

    # -- the Generator interface the learners call -----------------------------------------

    def random(self, size=None, out: np.ndarray | None = None):
        """Uniforms: one float (no ``size``), or an array of ``size``, or into ``out``."""
        if out is None and size is None:
            return self.uniform()
        return _fill(np.empty(size) if out is None else out, self.uniform)

    def standard_normal(self, size=None):
        """Normals (see the module docstring): one float, or an array of ``size``."""
        return self.normal() if size is None else _fill(np.empty(size), self.normal)

    def integers(self, low, high=None, size=None):
        """Integers in ``low .. high - 1`` (``0 .. low - 1`` without ``high``)."""
        lo, hi = (0, int(low)) if high is None else (int(low), int(high))
        if hi <= lo:
            raise ValueError(f"integers: high ({hi}) must exceed low ({lo})")
        if size is None:
            return lo + self.below(hi - lo)
        return _fill(np.empty(size, np.int64), lambda: lo + self.below(hi - lo))


def _fill(a: np.ndarray, draw) -> np.ndarray:
    """``a`` filled in C order, one ``draw()`` after another (any layout: ``a.flat``)."""
    for k in range(a.size):
        a.flat[k] = draw()
    return a
