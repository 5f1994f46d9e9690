"""The message contract: motor layout, the 8 directions and the modality widths.

The one home of the conventions every layer shares (see ``docs/architecture.md``,
"Message conventions"). It imports nothing beyond the standard library and sits at the
bottom of the layering: ``robot``, ``controllers``, ``sim2real`` and ``animat`` all import
it, it imports none of them.

- Directions are absolute, in the world frame: N = +y, E = +x, S = -y, W = -x.
- A sensor message of a light-like or obstacle modality has 4 bits, MSB first as N E S W:
  ``0b1100`` (``"1100"``) means N and E are on.
- A motor message has 4 bits ``d d d m``: a direction index 0..7 clockwise from N
  (``DIRECTION_NAMES``), then m = 1 move, 0 stay. ``0b0101`` moves east.
"""

from __future__ import annotations

#: Bits of a motor message (``d d d m``).
MOTOR_BITS = 4
#: Number of motor messages.
N_MOTOR = 1 << MOTOR_BITS
#: Bits of a direction-like sensor message (N E S W).
SENSOR_BITS = 4
#: Bits of a two-lights distance code (a 6-level thermometer code).
DISTANCE_BITS = 6

#: The 8 directions of the motor layer, by index (clockwise from N).
DIRECTION_NAMES = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
_S = 0.7071067811865476
#: Unit vectors (x east, y north) of the 8 directions, indexed like ``DIRECTION_NAMES``.
DIRECTION_VECTORS = (
    (0.0, 1.0),
    (_S, _S),
    (1.0, 0.0),
    (_S, -_S),
    (0.0, -1.0),
    (-_S, -_S),
    (-1.0, 0.0),
    (-_S, _S),
)
#: The motor message "stay" (direction N, m = 0).
STAY = 0

#: Sides of a 4-bit sensor message, MSB first.
SIDES = ("n", "e", "s", "w")
#: Bit of each side in a 4-bit sensor message (MSB first: N E S W).
SIDE_BITS = (8, 4, 2, 1)

#: Every modality a robot may report and its message width in bits.
MODALITY_WIDTHS: dict[str, int] = {
    "us": SENSOR_BITS,
    "ir": SENSOR_BITS,
    "touch": SENSOR_BITS,
    "light": SENSOR_BITS,
    "light_dist": DISTANCE_BITS,
    "light_b": SENSOR_BITS,
    "light_b_dist": DISTANCE_BITS,
    "heat": SENSOR_BITS,
    "food": SENSOR_BITS,
    "predator": SENSOR_BITS,
}


def motor_message(direction: int, move: bool = True) -> int:
    """A 4-bit motor message from a direction index (0 = N, clockwise) and a move flag."""
    if not 0 <= int(direction) <= 7:
        raise ValueError(f"direction index must be 0..7 (0 = N, clockwise), got {direction}")
    return (int(direction) << 1) | int(bool(move))


def motor_direction(message):
    """The direction index (0..7) of a motor message; works on ints and integer arrays."""
    return (message >> 1) & 7


def motor_moves(message):
    """The move flag (1 move, 0 stay) of a motor message; works on ints and integer arrays."""
    return message & 1


def decode_motor(message: int) -> tuple[int, bool]:
    """Split a 4-bit motor message into (direction index, move flag)."""
    message = int(message)
    if not 0 <= message < N_MOTOR:
        raise ValueError(f"a motor message has 4 bits (0..15), got {message}")
    return motor_direction(message), bool(motor_moves(message))


def motor_vector(message: int) -> tuple[float, float]:
    """Unit vector (x east, y north) of a motor message's move; (0, 0) for "stay"."""
    direction, move = decode_motor(message)
    return DIRECTION_VECTORS[direction] if move else (0.0, 0.0)


def motor_text(message: int) -> str:
    """A motor message for people: ``"0101 E move"``."""
    direction, move = decode_motor(message)
    return f"{message:04b} {DIRECTION_NAMES[direction]} {'move' if move else 'stay'}"


def half_plane_vector(message: int) -> tuple[float, float]:
    """The (unnormalised) direction a 4-bit N E S W half-plane message points to."""
    return (
        (1.0 if message & 4 else 0.0) - (1.0 if message & 1 else 0.0),
        (1.0 if message & 8 else 0.0) - (1.0 if message & 2 else 0.0),
    )


def message_text(value: int, bits: int = SENSOR_BITS) -> str:
    """A message as its bit string, MSB first (``12 -> "1100"``)."""
    return format(int(value), f"0{bits}b")
