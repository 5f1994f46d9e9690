"""The deploy receiver: the node's end of a rule-set transfer, from ``DeployBegin`` to verdict.

A transfer is ``DeployBegin`` (size and CRC-32 of the binary), then the binary over ISO-TP
(``IsoTpToRobot``, flow control back on ``IsoTpToHost``). :class:`DeployReceiver` holds
the one transfer in progress and its deadline, and judges what arrives: the bytes must be
those announced (size and CRC), the binary must unpack
(:func:`sim2real.packing.unpack_ruleset`: magic, version, sizes, CRC, layout, content) and
the onboard runtime must be able to build its controller. Only then does it install the
rule set in the :class:`~sim2real.onboard.OnboardRuntime` (the old one stays active until
the new one is verified). Every transfer ends in a :class:`Verdict`, told to the owner and
answered with ``DeployResult`` (a rejection names its reason from the DBC's value table).
It owns no bus: :class:`sim2real.node.RobotNode` hands it the frames and calls
:meth:`DeployReceiver.poll` from its loop.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass

import can

from sim2real.onboard import OnboardRuntime, UnsupportedRuleset
from sim2real.packing import MAX_BINARY_SIZE, PackError, unpack_ruleset
from sim2real.protocol import REASONS, Protocol
from sim2real.transport import IsoTpLink


@dataclass(frozen=True)
class Verdict:
    """The answer to one transfer, as sent in ``DeployResult``.

    Attributes:
        accepted: Whether the rule set is now the active one.
        reason: The DBC's reason name (``ok``, ``crc_mismatch``...).
        detail: The reply's ``Detail`` number (version found, bytes received...).
        crc: The CRC-32 announced for the transfer judged.
        text: What was wrong, for people (empty when accepted).
    """

    accepted: bool
    reason: str
    detail: int
    crc: int
    text: str = ""


@dataclass
class _Transfer:
    size: int
    crc: int
    deadline: float
    link: IsoTpLink


class DeployReceiver:
    """Receives, checks and installs rule-set binaries for one node.

    Args:
        proto: The node's protocol (ids and ``DeployResult`` encoding).
        send: Puts a frame on the bus (the node's sender: it counts and handles bus errors).
        runtime: Where an accepted rule set goes.
        on_verdict: Told every verdict before the reply goes out (so a host holding the
            reply sees the node's counts already updated).
        timeout_s: A transfer must complete within this time of its ``DeployBegin``.
        max_bytes: The largest binary accepted (the node's memory).

    Raises:
        ValueError: If ``max_bytes`` is not 1 .. ``MAX_BINARY_SIZE``.
    """

    def __init__(
        self,
        proto: Protocol,
        send: Callable[[can.Message], object],
        runtime: OnboardRuntime,
        on_verdict: Callable[[Verdict], object],
        *,
        timeout_s: float,
        max_bytes: int = MAX_BINARY_SIZE,
    ):
        whole = isinstance(max_bytes, int) and not isinstance(max_bytes, bool)
        if not whole or not 1 <= max_bytes <= MAX_BINARY_SIZE:
            raise ValueError(f"max_ruleset_bytes must be 1..{MAX_BINARY_SIZE}, got {max_bytes!r}")
        self.proto = proto
        self.runtime = runtime
        self.timeout_s = float(timeout_s)
        self.max_bytes = max_bytes
        self._send = send
        self._on_verdict = on_verdict
        self._xfer: _Transfer | None = None

    @property
    def busy(self) -> bool:
        """Whether a transfer is in progress."""
        return self._xfer is not None

    def begin(self, size: int, crc: int, now: float) -> None:
        """``DeployBegin``: start receiving ``size`` bytes (a new one replaces any in progress).

        A transfer larger than ``max_bytes`` is rejected at once (``too_large``).
        """
        if size > self.max_bytes:
            self._reply(
                Verdict(
                    False,
                    "too_large",
                    min(size, 0xFFFF),
                    crc,
                    f"{size} bytes announced, the node takes at most {self.max_bytes}",
                )
            )
            return
        link = IsoTpLink(self.proto, "robot", self._send)
        self._xfer = _Transfer(size, crc, now + self.timeout_s, link)

    def feed(self, msg: can.Message) -> bool:
        """Hand over an ``IsoTpToRobot`` segment; False when no transfer was announced."""
        if self._xfer is None:
            return False
        self._xfer.link.feed(msg)
        return True

    def poll(self, now: float) -> None:
        """Advance the transfer; judge it once complete, failed or past its deadline.

        One verdict per transfer: a complete payload is judged even when polled past the
        deadline, and a transport error takes precedence over the deadline.
        """
        x = self._xfer
        if x is None:
            return
        link = x.link
        link.process()
        payload = link.received()
        if payload is not None:
            self._xfer = None
            self._reply(self._judge(payload, x.size, x.crc))
        elif link.errors and not link.stack.is_rx_active():
            self._xfer = None
            err = link.errors[-1]
            reason = "transfer_timeout" if "timed out" in str(err).lower() else "transport_error"
            self._reply(Verdict(False, reason, link.bytes_received, x.crc, str(err)))
        elif now > x.deadline:
            self._xfer = None
            got = link.bytes_received
            text = f"received {got} of {x.size} bytes in {self.timeout_s:g} s"
            self._reply(Verdict(False, "transfer_timeout", got, x.crc, text))

    def _judge(self, payload: bytes, size: int, crc: int) -> Verdict:
        """Check a received binary; install it in the runtime when it passes."""
        got_crc = zlib.crc32(payload)
        if len(payload) != size or got_crc != crc:
            return Verdict(
                False,
                "transfer_mismatch",
                len(payload),
                crc,
                f"announced {size} bytes CRC 0x{crc:08x}, received {len(payload)} bytes "
                f"CRC 0x{got_crc:08x}",
            )
        try:
            ruleset = unpack_ruleset(payload)
        except PackError as exc:
            return Verdict(False, exc.reason, exc.detail, crc, str(exc))
        try:
            controller = self.runtime.build(ruleset)
        except UnsupportedRuleset as exc:
            return Verdict(False, "unsupported_architecture", 0, crc, str(exc))
        except ValueError as exc:
            return Verdict(False, "invalid_ruleset", 0, crc, str(exc))
        self.runtime.install(ruleset, controller, crc)
        return Verdict(True, "ok", len(payload), crc)

    def _reply(self, v: Verdict) -> None:
        self._on_verdict(v)
        self._send(
            self.proto.encode(
                "DeployResult",
                Accepted=int(v.accepted),
                Reason=REASONS[v.reason],
                Detail=min(max(int(v.detail), 0), 0xFFFF),
                Crc=v.crc,
            )
        )
