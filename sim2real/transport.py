"""ISO-TP (ISO 15765-2) links for the rule-set transfer, driven by their owner's loop.

Both ends use ``isotp.TransportLayerLogic`` without its threads: the owner (the node's
thread for its :class:`~sim2real.receiver.DeployReceiver`, or :func:`sim2real.deploy`)
reads the bus itself, hands the segments on the ISO-TP
ids to :meth:`IsoTpLink.feed` and calls :meth:`IsoTpLink.process`. So nothing else competes
for ``bus.recv`` and the node keeps serving its control loop during a transfer. Segments are
padded to 8 bytes (the DBC's length for ids 62/63); the receiver accepts up to
:data:`sim2real.packing.MAX_BINARY_SIZE` bytes, so transfers above 4095 bytes use ISO-TP's
2016 escape length format (the sender switches to it by itself).

Timeouts scale with the size (:func:`transfer_allowance`): both ends allow a transfer
:data:`MIN_TRANSFER_RATE` bytes per second on top of their base timeout, so a 1 MiB rule set
deploys with the defaults (the virtual bus moves it at about 100 kB/s here; a 500 kbit/s
CAN bus carries about 25 kB/s of ISO-TP payload).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import can
import isotp

from sim2real.packing import MAX_BINARY_SIZE
from sim2real.protocol import Protocol

#: The slowest rate (bytes/s) the transfer timeouts allow for, checks on the node included.
MIN_TRANSFER_RATE = 10_000


def transfer_allowance(size: int) -> float:
    """Seconds a transfer of ``size`` bytes is allowed on top of a base timeout."""
    return max(int(size), 0) / MIN_TRANSFER_RATE


class IsoTpLink:
    """One end of the transfer link.

    Args:
        proto: The node's protocol (gives the ids).
        side: ``"host"`` (sends on IsoTpToRobot) or ``"robot"`` (sends on IsoTpToHost).
        send: Puts a ``can.Message`` on the bus.
        blocksize: Consecutive frames per flow control (receiver side).
        stmin_ms: Minimum gap between consecutive frames the receiver asks for.
        cf_timeout_ms: Receiver timeout between consecutive frames.
    """

    def __init__(
        self,
        proto: Protocol,
        side: str,
        send: Callable[[can.Message], object],
        *,
        blocksize: int = 16,
        stmin_ms: int = 0,
        cf_timeout_ms: int = 1000,
    ):
        to_robot = proto.frame_id("IsoTpToRobot")
        to_host = proto.frame_id("IsoTpToHost")
        if side == "host":
            txid, rxid = to_robot, to_host
        elif side == "robot":
            txid, rxid = to_host, to_robot
        else:
            raise ValueError(f"side is 'host' or 'robot', got {side!r}")
        self.rx_id = rxid
        self._queue: deque[isotp.CanMessage] = deque()
        self.errors: list[Exception] = []
        self._send = send
        self._most = 0

        def rxfn() -> isotp.CanMessage | None:
            return self._queue.popleft() if self._queue else None

        def txfn(m: isotp.CanMessage) -> None:
            self._send(
                can.Message(
                    arbitration_id=m.arbitration_id, data=bytes(m.data), is_extended_id=False
                )
            )

        params = {
            "stmin": stmin_ms,
            "blocksize": blocksize,
            "tx_padding": 0,
            "tx_data_length": 8,
            "max_frame_size": MAX_BINARY_SIZE,
            "rx_consecutive_frame_timeout": cf_timeout_ms,
            "rx_flowcontrol_timeout": cf_timeout_ms,
        }
        address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=txid, rxid=rxid)
        self.stack = isotp.TransportLayerLogic(
            rxfn, txfn, address, error_handler=self.errors.append, params=params
        )

    def feed(self, msg: can.Message) -> None:
        """Hand over a received segment (a frame on :attr:`rx_id`)."""
        self._queue.append(
            isotp.CanMessage(
                arbitration_id=msg.arbitration_id, dlc=len(msg.data), data=bytes(msg.data)
            )
        )

    def process(self) -> None:
        """Run the ISO-TP state machines (consume fed segments, send what is due)."""
        self.stack.process()
        self._most = max(self._most, len(getattr(self.stack, "rx_buffer", b"")))

    def send(self, payload: bytes) -> None:
        """Queue a payload for transmission (sent by :meth:`process`)."""
        self.stack.send(bytes(payload))

    def received(self) -> bytes | None:
        """A completely received payload, or None."""
        data = self.stack.recv()
        return bytes(data) if data is not None else None

    @property
    def transmitting(self) -> bool:
        """Whether a payload is still being sent."""
        return self.stack.transmitting()

    @property
    def bytes_received(self) -> int:
        """The most bytes of a payload this link held at once (what arrived before a stall)."""
        return max(self._most, len(getattr(self.stack, "rx_buffer", b"")))
