"""``deploy``: send a rule set to a robot node over ISO-TP and wait for its verdict.

The host announces the transfer (``DeployBegin``) and sends the bytes only once the node
answered ``DeployReady``; a refusal of the announcement (``busy``, ``too_large``...) comes
back as a ``DeployResult`` at once. The wait scales with the size
(:func:`deploy_timeout`), so the largest binary the node takes deploys with the defaults.
"""

from __future__ import annotations

import os
import time
import zlib
from collections.abc import Mapping
from typing import Any

import can

from sim2real.packing import MAGIC, MAX_BINARY_SIZE, load_ruleset, pack_ruleset
from sim2real.protocol import REASON_NAMES, REASON_TEXT, InvalidFrame, Protocol
from sim2real.transport import IsoTpLink, transfer_allowance

#: The base of the default deploy timeout (seconds), before the allowance for the size.
DEPLOY_TIMEOUT_S = 10.0


def deploy_timeout(size: int) -> float:
    """The default wait for a deploy of ``size`` bytes: :data:`DEPLOY_TIMEOUT_S` plus
    :func:`~sim2real.transport.transfer_allowance` (about 115 s for 1 MiB, 10.3 s for 3 kB)."""
    return DEPLOY_TIMEOUT_S + transfer_allowance(size)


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
    timeout_s: float | None = None,
) -> int:
    """Transfer a rule set to node ``node_id`` and wait until it is verified and active.

    ``DeployBegin`` announces size and CRC-32; once the node answers ``DeployReady`` the binary
    follows over ISO-TP; the node checks it (version, sizes, CRC, content), swaps it in
    atomically and answers ``DeployResult``. Reads ``bus`` exclusively while it runs (other
    frames are discarded).

    Args:
        ruleset: A rule-set path (JSON or binary), dict, or already packed bytes.
        bus: The host's end of the bus.
        node_id: The robot's node id.
        timeout_s: How long to wait for the transfer and the node's answer (default:
            :func:`deploy_timeout` of the binary's size).

    Returns:
        The CRC-32 of the transferred binary (the node's ``active_crc``).

    Raises:
        DeployError: With the node's reason when it rejects the rule set (``busy`` when
            another transfer is in progress on the node), or ``no_answer``.
        ValueError, TypeError: If ``ruleset`` cannot be packed (from :func:`pack_ruleset`).
    """
    blob = to_binary(ruleset)
    if not 0 < len(blob) <= MAX_BINARY_SIZE:
        raise ValueError(f"a rule-set binary has 1..{MAX_BINARY_SIZE} bytes, got {len(blob)}")
    if timeout_s is None:
        timeout_s = deploy_timeout(len(blob))
    proto = Protocol(node_id)
    crc = zlib.crc32(blob)
    result_id = proto.frame_id("DeployResult")
    ready_id = proto.frame_id("DeployReady")
    link = IsoTpLink(proto, "host", bus.send)
    bus.send(proto.encode("DeployBegin", Size=len(blob), Crc=crc))
    ready = False
    deadline = time.monotonic() + timeout_s
    while True:
        link.process()
        now = time.monotonic()
        if now > deadline:
            what = "rule-set transfer" if ready else "rule-set announcement (DeployBegin)"
            raise DeployError(
                "no_answer",
                f"node {node_id} did not answer the {what} within {timeout_s:g} s "
                "(is a RobotNode serving this bus?)",
            )
        msg = bus.recv(0.0005 if link.transmitting else 0.02)
        if msg is None or msg.is_extended_id:
            continue
        if msg.arbitration_id == link.rx_id:
            if ready:
                link.feed(msg)
            continue
        if msg.arbitration_id not in (result_id, ready_id):
            continue
        try:
            name, sig = proto.decode(msg, sender="Robot")
        except InvalidFrame:
            continue
        if int(sig["Crc"]) != crc:
            continue  # about another transfer
        if name == "DeployReady":
            if not ready and int(sig["Size"]) == len(blob):
                ready = True
                link.send(blob)
            continue
        reason = REASON_NAMES.get(int(sig["Reason"]), str(sig["Reason"]))
        if ready and reason == "busy":
            continue  # another host's announcement of the same binary, refused
        if sig["Accepted"]:
            return crc
        detail = int(sig["Detail"])
        text = REASON_TEXT.get(reason, reason)
        extra = ""
        if reason == "unsupported_version":
            extra = f" (binary version {detail})"
        elif reason in ("truncated", "transfer_timeout", "transfer_mismatch", "bad_size"):
            extra = f" (node received {detail} bytes of {len(blob)})"
        elif reason == "busy":
            more = "+" if detail == 0xFFFF else ""
            extra = f" (the transfer in progress has {detail}{more} bytes)"
        elif reason == "internal_error":
            extra = f" (node {node_id} is in fault internal_error until ClearFaults)"
        raise DeployError(
            reason,
            f"node {node_id} rejected the rule set: {reason}: {text}{extra}; "
            "it keeps running its previous rule set",
            detail,
        )
