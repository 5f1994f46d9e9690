"""The robot's CAN protocol: ``robot.dbc`` is the single source of truth.

Every frame is defined in ``sim2real/robot.dbc`` (written for node id 1) and encoded and
decoded with cantools. Like ODrive's CANSimple, an 11-bit arbitration id is
``node_id << 5 | cmd_id``: the DBC's id for node 1 minus 32 is the command id, and node
``n`` uses ``n << 5 | cmd_id``. Node ids are 0..62 (63 is CANSimple's broadcast id, not used).

The codes both ends share come from the DBC's value tables, read once at import: node
states (:data:`STATES`), fault codes (:data:`FAULTS`), decision statuses
(:data:`DECISIONS`), deploy and pull reasons (:data:`REASONS`, :data:`PULL_REASONS`) and the
answers to ``AutonomousControl`` (:data:`AUTONOMOUS_REASONS`). The modalities of ``SensorMsgs``
(:data:`MODALITIES`) are ``contract.MODALITY_WIDTHS``, checked against the DBC's signals.
Importing this module fails (``LookupError``, naming the value or signal) when the DBC
lacks something the code needs.

:class:`Protocol` binds the DBC to one node id. :meth:`Protocol.decode` is strict: a frame
is valid only when its id is one of this node's, it is a classic data frame with a standard
id, its length is the DBC's and every signal lies within the DBC's range; anything else
raises :class:`InvalidFrame` naming what is wrong (the node counts and ignores those).
:func:`protocol_table` renders the DBC as the README's table
(``python -c "import sim2real; print(sim2real.protocol_table())"``).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools

from contract import MODALITY_WIDTHS

#: The DBC file (``importlib.resources`` would work too; the package data is installed).
DBC_PATH = Path(__file__).with_name("robot.dbc")
#: The node id the DBC is written for.
DBC_NODE_ID = 1
#: Largest usable node id (63 is CANSimple's broadcast id).
MAX_NODE_ID = 62


class InvalidFrame(ValueError):
    """A frame that is not a valid frame of this node's protocol (the node ignores it)."""


@functools.cache
def load_dbc() -> cantools.database.can.Database:
    """The protocol database, loaded once (strict: overlapping signals are an error)."""
    return cantools.database.load_file(str(DBC_PATH), strict=True)


def value_codes(message: str, signal: str, needed: Iterable[str] = ()) -> dict[str, int]:
    """A signal's value table in the DBC, as ``{name: code}``.

    Args:
        message: The DBC message, e.g. ``"Heartbeat"``.
        signal: One of its signals with a value table, e.g. ``"State"``.
        needed: Names the caller relies on.

    Raises:
        LookupError: If the DBC has no such message or signal, or its value table lacks one
            of ``needed``.
    """
    try:
        sig = load_dbc().get_message_by_name(message).get_signal_by_name(signal)
    except KeyError:
        raise LookupError(f"robot.dbc has no signal {message}.{signal}") from None
    table = {str(name): int(code) for code, name in (sig.choices or {}).items()}
    missing = [n for n in needed if n not in table]
    if missing:
        raise LookupError(
            f"robot.dbc's {message}.{signal} lacks the value(s) {', '.join(missing)} "
            f"(it has {', '.join(table) or 'no value table'})"
        )
    return table


def _names(codes: dict[str, int]) -> dict[int, str]:
    return {code: name for name, code in codes.items()}


#: Node states (``Heartbeat.State``; ``CycleStatus.State`` has the same table): name -> code.
STATES = value_codes("Heartbeat", "State", ("init", "ready", "running", "fault", "estop"))
if value_codes("CycleStatus", "State") != STATES:
    raise LookupError("robot.dbc: CycleStatus.State and Heartbeat.State differ in their values")
INIT, READY, RUNNING, FAULT, ESTOP = (
    STATES[n] for n in ("init", "ready", "running", "fault", "estop")
)
#: State code -> name.
STATE_NAMES = _names(STATES)

#: Fault codes (``Heartbeat.FaultCode``): name -> code.
FAULTS = value_codes(
    "Heartbeat", "FaultCode", ("none", "bus_error", "robot_error", "internal_error")
)
FAULT_NONE, FAULT_BUS, FAULT_ROBOT, FAULT_INTERNAL = (
    FAULTS[n] for n in ("none", "bus_error", "robot_error", "internal_error")
)
#: Fault code -> name.
FAULT_NAMES = _names(FAULTS)

#: What each decision status means (``Decision.Status``), for the host's errors.
DECISION_TEXT: dict[str, str] = {
    "ok": "decided",
    "no_ruleset": "no rule set deployed",
    "onboard_off": "onboard execution is off",
    "error": "the onboard decision failed",
    "busy": "the node is building its controller; ask again",
    "autonomous": "the node decides by itself (autonomous); Decide is refused meanwhile",
}
#: Decision statuses (``Decision.Status``): name -> code.
DECISIONS = value_codes("Decision", "Status", DECISION_TEXT)
DECIDE_OK, DECIDE_NO_RULESET, DECIDE_OFF, DECIDE_ERROR, DECIDE_BUSY, DECIDE_AUTONOMOUS = (
    DECISIONS[n] for n in ("ok", "no_ruleset", "onboard_off", "error", "busy", "autonomous")
)

#: What each answer to ``AutonomousControl`` means (``AutonomousResult.Reason``).
AUTONOMOUS_REASON_TEXT: dict[str, str] = {
    "ok": "done",
    "lockstep": "the node is in lockstep mode, where the host's commands are its clock: "
    "autonomous decisions need the realtime mode",
    "stopped": "the node is in e-stop or a fault (ClearFaults first, then ask again)",
}
#: ``AutonomousResult.Reason``: name -> code.
AUTONOMOUS_REASONS = value_codes("AutonomousResult", "Reason", AUTONOMOUS_REASON_TEXT)
#: ``AutonomousResult.Reason`` code -> name.
AUTONOMOUS_REASON_NAMES = _names(AUTONOMOUS_REASONS)

#: What each deploy reason means (``DeployResult.Reason``).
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
    "busy": "another transfer is in progress on the node (one at a time); try again when it ends",
    "internal_error": "the node failed while checking the rule set (it reports fault "
    "internal_error until ClearFaults)",
    "wrong_inputs": "the rule set reads messages this robot does not send, or with other "
    "widths (made for another world)",
}
#: Deploy reasons (``DeployResult.Reason``): name -> code.
REASONS = value_codes("DeployResult", "Reason", REASON_TEXT)
#: Deploy reason code -> name.
REASON_NAMES = _names(REASONS)

#: What each pull reason means (``PullResult.Reason``): reading the rule set back.
PULL_REASON_TEXT: dict[str, str] = {
    "ok": "sent",
    "no_ruleset": "the node has no rule set to send (none deployed)",
    "busy": "a deploy or another pull is in progress on the node; try again when it ends",
    "transfer_timeout": "the transfer did not complete in time",
    "transport_error": "ISO-TP transport error",
    "internal_error": "the node failed while packing its rule set",
    "too_large": "the node's rule set does not fit the binary (too large)",
}
#: Pull reasons (``PullResult.Reason``): name -> code.
PULL_REASONS = value_codes("PullResult", "Reason", PULL_REASON_TEXT)
#: Pull reason code -> name.
PULL_REASON_NAMES = _names(PULL_REASONS)


def _signal_name(modality: str) -> str:
    """The ``SensorMsgs`` signal of a modality: ``"light_b_dist"`` -> ``"LightBDist"``."""
    return "".join(part.capitalize() for part in modality.split("_"))


def _modalities() -> tuple[tuple[str, str, int], ...]:
    sensor = {s.name: s for s in load_dbc().get_message_by_name("SensorMsgs").signals}
    out = []
    for name, bits in MODALITY_WIDTHS.items():
        signal = _signal_name(name)
        if signal not in sensor or sensor[signal].length != bits:
            got = f"{sensor[signal].length} bits" if signal in sensor else "no such signal"
            raise LookupError(
                f"robot.dbc: SensorMsgs.{signal} must carry modality {name!r} in {bits} bits "
                f"(contract.MODALITY_WIDTHS), found {got}"
            )
        out.append((name, signal, bits))
    others = set(sensor) - {s for _, s, _ in out} - {"Present", "Cycle8"}
    if others or sensor["Present"].length != len(out):
        raise LookupError(
            f"robot.dbc: SensorMsgs must carry exactly the {len(out)} modalities of "
            f"contract.MODALITY_WIDTHS and a {len(out)}-bit Present (extra: {sorted(others)})"
        )
    return tuple(out)


#: Modalities carried by ``SensorMsgs``: (observation name, DBC signal, bits), in the order of
#: ``contract.MODALITY_WIDTHS``, which is the bit order of ``SensorMsgs.Present`` and the
#: order of a received observation's messages (the order ``SimRobot`` reports them in).
MODALITIES: tuple[tuple[str, str, int], ...] = _modalities()
#: Sides of the raw range frames, in the order of ``Observation.raw`` (N, E, S, W).
SIDES = ("North", "East", "South", "West")
#: The raw range frames: ``Observation.raw`` modality -> DBC message (in publication order).
RAW_FRAMES = {"us": "RawUs", "ir": "RawIr"}
#: The largest distance (m) each raw range frame carries, by modality: the DBC's range.
RAW_MAX = {
    name: float(load_dbc().get_message_by_name(message).get_signal_by_name(SIDES[0]).maximum)
    for name, message in RAW_FRAMES.items()
}

#: ``Reward.Module`` value meaning "the whole controller" (one scalar payoff).
ALL_MODULES = 255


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
