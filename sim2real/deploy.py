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
from typing import Any, NamedTuple

import can

from sim2real.packing import (
    MAGIC,
    MAX_BINARY_SIZE,
    PackError,
    load_ruleset,
    pack_ruleset,
    unpack_ruleset,
)
from sim2real.protocol import (
    PULL_REASON_NAMES,
    PULL_REASON_TEXT,
    REASON_NAMES,
    REASON_TEXT,
    InvalidFrame,
    Protocol,
)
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


# -- read-back ---------------------------------------------------------------------------------


class PullError(RuntimeError):
    """Reading the node's rule set back failed; nothing was received.

    Attributes:
        reason: The ``PullResult`` reason name (``no_ruleset``, ``busy``...), ``no_answer``
            when the node did not reply in time, or, for a transfer the host refuses,
            ``transfer_mismatch`` (size or CRC-32 not those of ``PullReady``) or a
            :class:`~sim2real.packing.PackError` reason (``crc_mismatch``, ``truncated``...).
    """

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


class Pulled(NamedTuple):
    """A rule set read back from a node.

    Attributes:
        binary: The bytes received (the packed rule set, its header CRC checked).
        ruleset: The rule set unpacked from them (:func:`~sim2real.packing.unpack_ruleset`).
        crc: CRC-32 of ``binary`` (as the node announced it in ``PullReady``).
    """

    binary: bytes
    ruleset: dict[str, Any]
    crc: int


def check_pulled(payload: bytes, size: int, crc: int, node_id: int = 1) -> Pulled:
    """Check a pulled binary against its announcement and unpack it.

    Raises:
        PullError: ``transfer_mismatch`` when its size or CRC-32 differ from ``PullReady``'s,
            else the reason of :func:`~sim2real.packing.unpack_ruleset`'s failed check.
    """
    got = zlib.crc32(payload)
    if len(payload) != size or got != crc:
        raise PullError(
            "transfer_mismatch",
            f"the rule set read back from node {node_id} is corrupted: announced {size} bytes "
            f"CRC 0x{crc:08x}, received {len(payload)} bytes CRC 0x{got:08x}",
        )
    try:
        ruleset = unpack_ruleset(payload)
    except PackError as exc:
        raise PullError(
            exc.reason, f"the rule set read back from node {node_id} is refused: {exc}"
        ) from None
    except (ValueError, TypeError) as exc:
        raise PullError(
            "invalid_ruleset", f"the rule set read back from node {node_id} is refused: {exc}"
        ) from None
    return Pulled(bytes(payload), ruleset, crc)


def pull(bus: can.BusABC, node_id: int = 1, *, timeout_s: float | None = None) -> Pulled:
    """Read node ``node_id``'s current rule set back (learned strengths included).

    ``PullBegin`` asks; the node answers ``PullReady`` (size and CRC-32 of its packed rule
    set, the binary a deploy sends) and sends the bytes over ISO-TP (``IsoTpToHost``, flow
    control back on ``IsoTpToRobot``), or refuses with ``PullResult``. The host checks the
    size and CRC-32 announced and every check of
    :func:`~sim2real.packing.unpack_ruleset` (header CRC, magic, version, sizes, layout,
    content). Reads ``bus`` exclusively while it runs (other frames are discarded).

    Args:
        bus: The host's end of the bus.
        node_id: The robot's node id.
        timeout_s: How long to wait for the answer and the transfer (default: the deploy's,
            :func:`deploy_timeout` of the announced size, counted from ``PullReady``).

    Raises:
        PullError: With the node's reason (``no_ruleset`` when none is deployed, ``busy``
            while a transfer is in progress), ``no_answer``, or the check that failed.
    """
    proto = Protocol(node_id)
    ready_id = proto.frame_id("PullReady")
    result_id = proto.frame_id("PullResult")
    link = IsoTpLink(proto, "host", bus.send)
    bus.send(proto.encode("PullBegin"))
    announced: tuple[int, int] | None = None
    deadline = time.monotonic() + (DEPLOY_TIMEOUT_S if timeout_s is None else timeout_s)
    while True:
        link.process()
        if announced is not None:
            payload = link.received()
            if payload is not None:
                return check_pulled(payload, *announced, node_id=node_id)
            if link.errors and not link.stack.is_rx_active():
                raise PullError(
                    "transport_error",
                    f"reading the rule set back from node {node_id} failed: {link.errors[-1]}",
                )
        if time.monotonic() > deadline:
            what = "rule-set transfer" if announced else "pull request (PullBegin)"
            raise PullError(
                "no_answer",
                f"node {node_id} did not answer the {what} in time (is a RobotNode serving "
                "this bus?)",
            )
        msg = bus.recv(0.0005 if announced else 0.02)
        if msg is None or msg.is_extended_id:
            continue
        if msg.arbitration_id == link.rx_id:
            if announced is not None:
                link.feed(msg)
            continue
        if msg.arbitration_id not in (ready_id, result_id):
            continue
        try:
            name, sig = proto.decode(msg, sender="Robot")
        except InvalidFrame:
            continue
        if name == "PullReady":
            if announced is None:
                announced = (int(sig["Size"]), int(sig["Crc"]))
                if timeout_s is None:
                    deadline = time.monotonic() + deploy_timeout(announced[0])
            continue
        if sig["Accepted"]:
            continue  # the node sent everything; the payload completes above
        reason = PULL_REASON_NAMES.get(int(sig["Reason"]), str(sig["Reason"]))
        if announced is not None and int(sig["Crc"]) != announced[1]:
            continue  # about another pull
        text = PULL_REASON_TEXT.get(reason, reason)
        raise PullError(reason, f"node {node_id} refused the pull: {reason}: {text}")
