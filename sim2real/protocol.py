"""The robot's CAN protocol: ``robot.dbc`` is the single source of truth.

Every frame is defined in ``sim2real/robot.dbc`` (written for node id 1) and encoded and
decoded with cantools. Like ODrive's CANSimple, an 11-bit arbitration id is
``node_id << 5 | cmd_id``: the DBC's id for node 1 minus 32 is the command id, and node
``n`` uses ``n << 5 | cmd_id``. Node ids are 0..62 (63 is CANSimple's broadcast id, not used).

:class:`Protocol` binds the DBC to one node id. :meth:`Protocol.decode` is strict: a frame
is valid only when its id is one of this node's, it is a classic data frame with a standard
id, its length is the DBC's and every signal lies within the DBC's range; anything else
raises :class:`InvalidFrame` naming what is wrong (the node counts and ignores those).
:func:`protocol_table` renders the DBC as the README's table
(``python -c "import sim2real; print(sim2real.protocol_table())"``).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools

#: The DBC file (``importlib.resources`` would work too; the package data is installed).
DBC_PATH = Path(__file__).with_name("robot.dbc")
#: The node id the DBC is written for.
DBC_NODE_ID = 1
#: Largest usable node id (63 is CANSimple's broadcast id).
MAX_NODE_ID = 62

#: Node states (the DBC's ``Heartbeat.State`` values).
INIT, READY, RUNNING, FAULT, ESTOP = range(5)
STATE_NAMES = ("init", "ready", "running", "fault", "estop")
#: Fault codes (``Heartbeat.FaultCode``).
FAULT_NONE, FAULT_BUS, FAULT_ROBOT = range(3)
FAULT_NAMES = ("none", "bus_error", "robot_error")

#: Modalities carried by ``SensorMsgs``: (observation name, DBC signal, bits); the order is
#: the bit order of ``SensorMsgs.Present`` and the order of a received observation's
#: messages (the order ``SimRobot`` reports them in).
MODALITIES: tuple[tuple[str, str, int], ...] = (
    ("us", "Us", 4),
    ("ir", "Ir", 4),
    ("touch", "Touch", 4),
    ("light", "Light", 4),
    ("light_dist", "LightDist", 6),
    ("light_b", "LightB", 4),
    ("light_b_dist", "LightBDist", 6),
    ("heat", "Heat", 4),
    ("food", "Food", 4),
    ("predator", "Predator", 4),
)
#: Sides of the raw range frames, in the order of ``Observation.raw`` (N, E, S, W).
SIDES = ("North", "East", "South", "West")

#: ``Reward.Module`` value meaning "the whole controller" (one scalar payoff).
ALL_MODULES = 255

#: Deploy reasons: DBC name -> what it means (``DeployResult.Reason``).
REASON_TEXT: dict[str, str] = {
    "ok": "accepted",
    "truncated": "the binary is shorter than its header says (truncated transfer or file)",
    "bad_magic": "not an animat rule-set binary (bad magic)",
    "unsupported_version": "unsupported binary format version",
    "bad_size": "the header's sizes do not match the bytes received",
    "crc_mismatch": "CRC-32 mismatch: the binary is corrupted",
    "bad_layout": "the module tables do not fit the binary (bad offsets or sizes)",
    "invalid_ruleset": "the rule set does not validate",
    "unsupported_architecture": "the node cannot run this architecture",
    "transfer_timeout": "the transfer did not complete in time",
    "transfer_mismatch": "the bytes received differ from those announced (size or CRC)",
    "too_large": "the announced transfer is larger than the node accepts",
    "transport_error": "ISO-TP transport error",
}


class InvalidFrame(ValueError):
    """A frame that is not a valid frame of this node's protocol (the node ignores it)."""


@functools.cache
def load_dbc() -> cantools.database.can.Database:
    """The protocol database, loaded once (strict: overlapping signals are an error)."""
    return cantools.database.load_file(str(DBC_PATH), strict=True)


def reason_names() -> dict[int, str]:
    """``DeployResult.Reason`` codes -> names, from the DBC's value table."""
    sig = load_dbc().get_message_by_name("DeployResult").get_signal_by_name("Reason")
    return {int(k): str(v) for k, v in sig.choices.items()}


def reason_code(name: str) -> int:
    """The ``DeployResult.Reason`` code of a reason name (``"crc_mismatch"`` -> 5)."""
    for code, n in reason_names().items():
        if n == name:
            return code
    raise KeyError(f"no deploy reason {name!r} in robot.dbc")


@dataclass(frozen=True)
class _Spec:
    name: str
    cmd: int
    length: int
    sender: str
    message: Any
    ranges: tuple[tuple[str, float, float], ...]


def _check_node_id(node_id: int) -> int:
    if isinstance(node_id, bool) or not isinstance(node_id, int):
        raise TypeError(f"node_id must be an int 0..{MAX_NODE_ID}, got {type(node_id).__name__}")
    if not 0 <= node_id <= MAX_NODE_ID:
        raise ValueError(
            f"node_id must be 0..{MAX_NODE_ID} (6 bits of the 11-bit id; 63 is the CANSimple "
            f"broadcast id), got {node_id}"
        )
    return node_id


class Protocol:
    """The DBC bound to one node id: encode frames by name, decode and validate frames.

    Args:
        node_id: The robot's node id (0..62); the DBC is written for 1.

    Example:
        >>> p = Protocol(1)
        >>> msg = p.encode("MotorCmd", Motor=0b0101, Seq=0, Speed=0)
        >>> hex(msg.arbitration_id)
        '0x25'
        >>> p.decode(msg)
        ('MotorCmd', {'Motor': 5, 'Seq': 0, 'Speed': 0})
    """

    def __init__(self, node_id: int = DBC_NODE_ID):
        self.node_id = _check_node_id(node_id)
        db = load_dbc()
        self._by_name: dict[str, _Spec] = {}
        self._by_id: dict[int, _Spec] = {}
        for m in db.messages:
            cmd = m.frame_id & 0x1F
            ranges = tuple(
                (s.name, float(s.minimum), float(s.maximum))
                for s in m.signals
                if s.minimum is not None and s.maximum is not None
            )
            sender = m.senders[0] if m.senders else ""
            spec = _Spec(m.name, cmd, m.length, sender, m, ranges)
            self._by_name[m.name] = spec
            self._by_id[(self.node_id << 5) | cmd] = spec

    def frame_id(self, name: str) -> int:
        """The arbitration id of a message for this node (``"Heartbeat"`` -> ``0x21`` on node 1)."""
        try:
            return (self.node_id << 5) | self._by_name[name].cmd
        except KeyError:
            raise ValueError(
                f"no message {name!r} in robot.dbc; known: {', '.join(self._by_name)}"
            ) from None

    def names(self, sender: str | None = None) -> list[str]:
        """Message names, optionally only those sent by ``"Host"`` or ``"Robot"``."""
        return [n for n, s in self._by_name.items() if sender is None or s.sender == sender]

    def length(self, name: str) -> int:
        """The DBC's data length of a message."""
        return self._by_name[name].length

    def encode(self, name: str, **signals: float) -> can.Message:
        """A frame of this node: ``encode("MotorCmd", Motor=5, Seq=1, Speed=0)``.

        Raises:
            ValueError: For an unknown message, a missing or unknown signal, or a value out of
                the DBC's range (cantools' strict encoding).
        """
        spec = self._by_name.get(name)
        if spec is None:
            raise ValueError(f"no message {name!r} in robot.dbc; known: {', '.join(self._by_name)}")
        try:
            data = spec.message.encode(signals, strict=True)
        except Exception as exc:  # cantools raises EncodeError / KeyError
            raise ValueError(f"{name}: {exc}") from None
        return can.Message(
            arbitration_id=(self.node_id << 5) | spec.cmd,
            data=data,
            is_extended_id=False,
        )

    def encode_raw(self, name: str, data: bytes) -> can.Message:
        """A frame of this node with raw data (ISO-TP segments); the length must be the DBC's."""
        spec = self._by_name[name]
        if len(data) != spec.length:
            raise ValueError(f"{name} carries {spec.length} bytes, got {len(data)}")
        return can.Message(
            arbitration_id=(self.node_id << 5) | spec.cmd, data=data, is_extended_id=False
        )

    def is_mine(self, msg: can.Message) -> bool:
        """Whether a frame's id lies in this node's id block (``node_id << 5`` .. ``+ 31``)."""
        return (
            not msg.is_extended_id
            and not msg.is_error_frame
            and (msg.arbitration_id >> 5) == self.node_id
            and msg.arbitration_id <= 0x7FF
        )

    def spec_name(self, arbitration_id: int) -> str | None:
        """The message name of one of this node's ids, or None."""
        spec = self._by_id.get(arbitration_id)
        return spec.name if spec is not None else None

    def decode(self, msg: can.Message, sender: str | None = None) -> tuple[str, dict[str, Any]]:
        """Validate and decode a frame of this node.

        Args:
            msg: The frame.
            sender: Accept only messages the DBC has this node (``"Host"`` or ``"Robot"``)
                send; None accepts both.

        Returns:
            ``(message name, {signal: value})``; enumerated signals decode to their integers.

        Raises:
            InvalidFrame: Naming what is wrong: not a classic data frame with a standard id,
                not this node's id, unknown command, wrong sender, wrong length, or a value out
                of range.
        """
        if msg.is_error_frame:
            raise InvalidFrame("error frame")
        if msg.is_remote_frame:
            raise InvalidFrame("remote frame (the protocol has none)")
        if msg.is_extended_id:
            raise InvalidFrame(
                f"extended id 0x{msg.arbitration_id:08x} (the protocol uses 11 bits)"
            )
        if msg.is_fd:
            raise InvalidFrame("CAN FD frame (the protocol is classic CAN)")
        if (msg.arbitration_id >> 5) != self.node_id:
            raise InvalidFrame(
                f"id 0x{msg.arbitration_id:03x} is node {msg.arbitration_id >> 5}'s, "
                f"not node {self.node_id}'s"
            )
        spec = self._by_id.get(msg.arbitration_id)
        if spec is None:
            raise InvalidFrame(f"unknown command id {msg.arbitration_id & 0x1F}")
        if sender is not None and spec.sender != sender:
            raise InvalidFrame(f"{spec.name} is sent by the {spec.sender.lower()}, not to it")
        data = bytes(msg.data)
        if len(data) != spec.length:
            raise InvalidFrame(f"{spec.name} has {spec.length} bytes, got {len(data)}")
        if not spec.message.signals:
            return spec.name, {}
        try:
            values = spec.message.decode(data, decode_choices=False, allow_excess=False)
        except Exception as exc:  # pragma: no cover - lengths are checked above
            raise InvalidFrame(f"{spec.name}: {exc}") from None
        for name, lo, hi in spec.ranges:
            v = values[name]
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise InvalidFrame(f"{spec.name}.{name}={v} outside [{lo:g}, {hi:g}]")
        return spec.name, values


def is_valid_for(proto: Protocol, msg: can.Message, sender: str | None = None) -> bool:
    """Whether :meth:`Protocol.decode` accepts the frame."""
    try:
        proto.decode(msg, sender)
    except InvalidFrame:
        return False
    return True


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:.10g}"


def _signal_text(sig: Any) -> str:
    bits = f"{sig.length} bit" + ("s" if sig.length != 1 else "")
    extra = []
    if sig.scale != 1:
        extra.append(f"x{sig.scale:g}")
    if sig.unit:
        extra.append(sig.unit)
    if sig.choices:
        extra.append("/".join(str(v) for v in sig.choices.values()))
    elif (
        sig.minimum is not None
        and sig.maximum is not None
        and (sig.minimum, sig.maximum) != (0, 2**sig.length - 1)
        and sig.length > 1
        and sig.length < 64
    ):
        extra.append(f"{_num(sig.minimum)}..{_num(sig.maximum)}")
    inner = f"{bits}" + (", " + ", ".join(extra) if extra else "")
    return f"`{sig.name}` ({inner})"


def protocol_table() -> str:
    """The README's protocol table, generated from the DBC (one row per message).

    Returns:
        A Markdown table: id for node 1, command id, message, direction, data length,
        signals (little-endian, in bit order) and the DBC's comment.
    """
    db = load_dbc()
    rows = [
        "| id (node 1) | cmd | message | direction | bytes | signals | meaning |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        sender = m.senders[0] if m.senders else ""
        direction = "robot -> host" if sender == "Robot" else "host -> robot"
        sigs = ", ".join(_signal_text(s) for s in sorted(m.signals, key=lambda s: s.start))
        comment = (m.comment or "").replace("|", "/")
        rows.append(
            f"| 0x{m.frame_id:03x} | {m.frame_id & 0x1F} | {m.name} | {direction} | {m.length} "
            f"| {sigs or '-'} | {comment} |"
        )
    return "\n".join(rows)


def signals_of(name: str) -> Mapping[str, Any]:
    """The DBC's signals of a message by name (for peers and tests)."""
    return {s.name: s for s in load_dbc().get_message_by_name(name).signals}
