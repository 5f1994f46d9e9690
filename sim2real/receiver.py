"""The deploy receiver: the node's end of a rule-set transfer, from ``DeployBegin`` to verdict.

A transfer is ``DeployBegin`` (size and CRC-32 of the binary), then the binary over ISO-TP
(``IsoTpToRobot``, flow control back on ``IsoTpToHost``). Every announcement is answered:
``DeployReady`` when the node takes it (the host sends the bytes only then), else a
``DeployResult`` refusal at once: ``too_large`` above the node's memory (or the DBC's range),
``bad_size`` for zero bytes, ``busy`` while another transfer is received or judged (one at
a time: the transfer in progress goes on undisturbed, and ISO-TP first frames of another
sender are not fed to it). :class:`DeployReceiver` holds the one transfer in progress and
its deadline (the base timeout plus :func:`sim2real.transport.transfer_allowance` of its
size), and judges what arrives: the bytes must be those announced (size and CRC), the binary
must unpack (:func:`sim2real.packing.unpack_ruleset`: magic, version, sizes, CRC, layout,
content) and the controller must build. Judging runs through ``submit`` (the node's worker
thread), off the node's loop; only then, back on the loop, is the rule set installed in the
:class:`~sim2real.onboard.OnboardRuntime` (the old one stays active until the new one is
verified). A documented refusal (``PackError``, ``UnsupportedRuleset``, ``ValueError``,
``TypeError``) names its reason from the DBC's value table; any other exception while
judging is refused as ``internal_error`` and told to ``on_error`` (the node faults). Every
transfer ends in one :class:`Verdict`, told to the owner and answered with ``DeployResult``.
It owns no bus: :class:`sim2real.node.RobotNode` hands it the frames and calls
:meth:`DeployReceiver.poll` from its loop.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can

from sim2real.onboard import OnboardRuntime, Submit, UnsupportedRuleset, build_controller, run_now
from sim2real.packing import MAX_BINARY_SIZE, PackError, unpack_ruleset
from sim2real.protocol import REASONS, Protocol
from sim2real.transport import IsoTpLink, transfer_allowance

#: ISO-TP frame types that open a message (single frame, first frame): PCI high nibble.
_OPENING_FRAMES = (0x0, 0x1)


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
    opened: bool = False  # its first ISO-TP frame came


class DeployReceiver:
    """Receives, checks and installs rule-set binaries for one node.

    Args:
        proto: The node's protocol (ids and ``DeployResult`` encoding).
        send: Puts a frame on the bus (the node's sender: it counts and handles bus errors).
        runtime: Where an accepted rule set goes.
        on_verdict: Told every verdict before the reply goes out (so a host holding the
            reply sees the node's counts already updated).
        timeout_s: A transfer must complete within this time of its ``DeployBegin``, plus
            :func:`~sim2real.transport.transfer_allowance` of its size.
        max_bytes: The largest binary accepted (the node's memory).
        submit: Runs the checks of a received binary (default: at once, on the caller's
            thread); ``done`` must come back on the thread that calls this receiver.
        on_error: Told ``("deploy", exception)`` when judging raised something other than a
            documented refusal.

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
        submit: Submit = run_now,
        on_error: Callable[[str, BaseException], object] | None = None,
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
        self._submit = submit
        self._on_error = on_error
        #: The messages the robot sends (modality -> bits; the node sets it at start); a
        #: rule set reading any other is refused ``wrong_inputs``. None: not checked.
        self.sends: dict[str, int] | None = None
        self._xfer: _Transfer | None = None  # being received
        self._judging: _Transfer | None = None  # received, being checked

    @property
    def busy(self) -> bool:
        """Whether a transfer is in progress (being received or judged)."""
        return self._xfer is not None or self._judging is not None

    @property
    def phase(self) -> str:
        """``idle``, ``receiving`` (a transfer's bytes are coming) or ``checking`` (they are
        being judged)."""
        if self._xfer is not None:
            return "receiving"
        return "checking" if self._judging is not None else "idle"

    def deadline(self, size: int) -> float:
        """Seconds a transfer of ``size`` bytes may take from its ``DeployBegin``."""
        return self.timeout_s + transfer_allowance(size)

    def begin(self, size: int, crc: int, now: float) -> None:
        """``DeployBegin``: answer the announcement of ``size`` bytes with CRC-32 ``crc``.

        Taken (``DeployReady``) when no transfer is in progress and ``size`` is 1 ..
        ``max_bytes``; else refused at once with ``DeployResult`` (``too_large``,
        ``bad_size``, ``busy``), the transfer in progress going on.
        """
        if size > self.max_bytes:
            text = f"{size} bytes announced, the node takes at most {self.max_bytes}"
            self._reply(Verdict(False, "too_large", min(size, 0xFFFF), crc, text))
            return
        if size < 1:
            self._reply(Verdict(False, "bad_size", 0, crc, "0 bytes announced"))
            return
        current = self._xfer or self._judging
        if current is not None:
            what = "received" if current is self._xfer else "checked"
            text = f"a transfer of {current.size} bytes (CRC 0x{current.crc:08x}) is being {what}"
            self._reply(Verdict(False, "busy", min(current.size, 0xFFFF), crc, text))
            return
        link = IsoTpLink(self.proto, "robot", self._send)
        self._xfer = _Transfer(size, crc, now + self.deadline(size), link)
        self._send(self.proto.encode("DeployReady", Size=size, Crc=crc))

    def feed(self, msg: can.Message) -> bool:
        """Hand over an ``IsoTpToRobot`` segment; False when it is not the transfer's (none
        announced, or a second opening frame: another sender's)."""
        x = self._xfer
        if x is None:
            return False
        data = bytes(msg.data)
        if data and data[0] >> 4 in _OPENING_FRAMES:
            if x.opened:
                return False
            x.opened = True
        x.link.feed(msg)
        return True

    def poll(self, now: float) -> None:
        """Advance the transfer; have it judged once complete, or refuse it when it failed or
        is past its deadline.

        One verdict per transfer: a complete payload is judged even when polled past the
        deadline, and a transport error takes precedence over the deadline.
        """
        x = self._xfer
        if x is None:
            return
        link = x.link
        try:
            link.process()
            payload = link.received()
        except Exception as exc:  # a bug of the ISO-TP stack: end the transfer, answer it
            self._xfer = None
            self._failed(x, "transfer", exc)
            return
        if payload is not None:
            self._xfer = None
            self._judging = x
            seed, sends, engine = self.runtime.seed, self.sends, self.runtime.engine

            def job() -> tuple[Verdict, Any, Any]:
                return self._judge(payload, x.size, x.crc, seed, sends, engine)

            def done(result: Any, exc: BaseException | None) -> None:
                self._judged(x, seed, result, exc)

            self._submit(job, done)
        elif link.errors and not link.stack.is_rx_active():
            self._xfer = None
            err = link.errors[-1]
            reason = "transfer_timeout" if "timed out" in str(err).lower() else "transport_error"
            self._reply(Verdict(False, reason, link.bytes_received, x.crc, str(err)))
        elif now > x.deadline:
            self._xfer = None
            got = link.bytes_received
            text = f"received {got} of {x.size} bytes in {self.deadline(x.size):g} s"
            self._reply(Verdict(False, "transfer_timeout", got, x.crc, text))

    @staticmethod
    def _judge(
        payload: bytes,
        size: int,
        crc: int,
        seed: int,
        sends: dict[str, int] | None = None,
        engine: str = "python",
    ) -> tuple[Verdict, Any, Any]:
        """Check a received binary and build its controller with the node's ``engine`` (any
        thread; touches nothing); with ``sends`` (modality -> bits), refuse one that reads
        any other message.

        Returns:
            ``(verdict, rule set, controller)``; the last two None when refused.
        """
        got_crc = zlib.crc32(payload)
        if len(payload) != size or got_crc != crc:
            text = (
                f"announced {size} bytes CRC 0x{crc:08x}, received {len(payload)} bytes "
                f"CRC 0x{got_crc:08x}"
            )
            return Verdict(False, "transfer_mismatch", len(payload), crc, text), None, None
        try:
            ruleset = unpack_ruleset(payload)
        except PackError as exc:
            return Verdict(False, exc.reason, exc.detail, crc, str(exc)), None, None
        except (ValueError, TypeError) as exc:
            return Verdict(False, "invalid_ruleset", 0, crc, str(exc)), None, None
        try:
            controller = build_controller(ruleset, seed, engine)
        except UnsupportedRuleset as exc:
            return Verdict(False, "unsupported_architecture", 0, crc, str(exc)), None, None
        except (ValueError, TypeError) as exc:
            return Verdict(False, "invalid_ruleset", 0, crc, str(exc)), None, None
        if sends is not None:
            wrong = [
                f"{spec.name} reads {m}:{b}"
                for spec in controller.modules
                for m, b in spec.inputs
                if sends.get(m) != b
            ]
            if wrong:
                robot = ", ".join(f"{m}:{b}" for m, b in sends.items())
                text = f"{'; '.join(wrong)}, but the robot sends {robot}"
                return Verdict(False, "wrong_inputs", 0, crc, text), None, None
        return Verdict(True, "ok", len(payload), crc), ruleset, controller

    def _judged(self, x: _Transfer, seed: int, result: Any, exc: BaseException | None) -> None:
        """Back on the owner's thread: install an accepted rule set, answer the verdict."""
        self._judging = None
        if exc is not None:
            self._failed(x, "deploy", exc)
            return
        verdict, ruleset, controller = result
        if verdict.accepted:
            try:
                self.runtime.install(ruleset, controller, verdict.crc, seed=seed)
            except Exception as error:
                self._failed(x, "deploy", error)
                return
        self._reply(verdict)

    def _failed(self, x: _Transfer, what: str, exc: BaseException) -> None:
        """An unexpected exception ended transfer ``x``: refused as ``internal_error``."""
        if self._on_error is not None:
            self._on_error(what, exc)
        self._reply(Verdict(False, "internal_error", 0, x.crc, f"{type(exc).__name__}: {exc}"))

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
