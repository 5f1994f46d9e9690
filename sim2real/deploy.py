"""``deploy``: send a rule set to a robot node over ISO-TP and wait for its verdict."""

from __future__ import annotations

import os
import time
import zlib
from collections.abc import Mapping
from typing import Any

import can

from sim2real.packing import MAGIC, MAX_BINARY_SIZE, load_ruleset, pack_ruleset
from sim2real.protocol import REASON_NAMES, REASON_TEXT, InvalidFrame, Protocol
from sim2real.transport import IsoTpLink


class DeployError(RuntimeError):
    """The node rejected a rule set (or never answered).

    Attributes:
        reason: The DBC's reason name (``crc_mismatch``, ``unsupported_version``, ...), or
            ``no_answer`` when the node did not reply in time.
        detail: The reply's ``Detail`` number (version found, bytes received...).
    """

    def __init__(self, reason: str, message: str, detail: int = 0):
        super().__init__(message)
        self.reason = reason
        self.detail = detail


def to_binary(ruleset: str | os.PathLike | Mapping[str, Any] | bytes) -> bytes:
    """The bytes to transfer: packed bytes as given, else the packed rule set (path or dict).

    A path to a binary is sent as read (so a corrupted file reaches the node unchanged).
    """
    if isinstance(ruleset, bytes | bytearray):
        return bytes(ruleset)
    if isinstance(ruleset, str | os.PathLike):
        with open(ruleset, "rb") as fh:
            data = fh.read()
        if data[:4] == MAGIC:
            return data
        return pack_ruleset(load_ruleset(ruleset))
    if isinstance(ruleset, Mapping):
        return pack_ruleset(ruleset)
    raise TypeError(f"a rule set is a path, a dict or packed bytes, got {type(ruleset).__name__}")


def deploy(
    ruleset: str | os.PathLike | Mapping[str, Any] | bytes,
    bus: can.BusABC,
    node_id: int = 1,
    *,
    timeout_s: float = 10.0,
) -> int:
    """Transfer a rule set to node ``node_id`` and wait until it is verified and active.

    ``DeployBegin`` announces size and CRC-32, the binary follows over ISO-TP; the node checks
    it (version, sizes, CRC, content), swaps it in atomically and answers ``DeployResult``.
    Reads ``bus`` exclusively while it runs (other frames are discarded).

    Args:
        ruleset: A rule-set path (JSON or binary), dict, or already packed bytes.
        bus: The host's end of the bus.
        node_id: The robot's node id.
        timeout_s: How long to wait for the transfer and the node's answer.

    Returns:
        The CRC-32 of the transferred binary (the node's ``active_crc``).

    Raises:
        DeployError: With the node's reason when it rejects the rule set, or ``no_answer``.
        ValueError, TypeError: If ``ruleset`` cannot be packed (from :func:`pack_ruleset`).
    """
    blob = to_binary(ruleset)
    if not 0 < len(blob) <= MAX_BINARY_SIZE:
        raise ValueError(f"a rule-set binary has 1..{MAX_BINARY_SIZE} bytes, got {len(blob)}")
    proto = Protocol(node_id)
    crc = zlib.crc32(blob)
    result_id = proto.frame_id("DeployResult")
    link = IsoTpLink(proto, "host", bus.send)
    bus.send(proto.encode("DeployBegin", Size=len(blob), Crc=crc))
    link.send(blob)
    deadline = time.monotonic() + timeout_s
    while True:
        link.process()
        now = time.monotonic()
        if now > deadline:
            raise DeployError(
                "no_answer",
                f"node {node_id} did not answer the rule-set transfer within {timeout_s:g} s "
                "(is a RobotNode serving this bus?)",
            )
        msg = bus.recv(0.0005 if link.transmitting else 0.02)
        if msg is None:
            continue
        if msg.arbitration_id == link.rx_id and not msg.is_extended_id:
            link.feed(msg)
            continue
        if msg.arbitration_id != result_id or msg.is_extended_id:
            continue
        try:
            _, sig = proto.decode(msg, sender="Robot")
        except InvalidFrame:
            continue
        if int(sig["Crc"]) != crc:
            continue  # the verdict on an older transfer
        reason = REASON_NAMES.get(int(sig["Reason"]), str(sig["Reason"]))
        if sig["Accepted"]:
            return crc
        detail = int(sig["Detail"])
        text = REASON_TEXT.get(reason, reason)
        extra = ""
        if reason == "unsupported_version":
            extra = f" (binary version {detail})"
        elif reason in ("truncated", "transfer_timeout", "transfer_mismatch", "bad_size"):
            extra = f" (node received {detail} bytes of {len(blob)})"
        raise DeployError(
            reason,
            f"node {node_id} rejected the rule set: {reason}: {text}{extra}; "
            "it keeps running its previous rule set",
            detail,
        )
