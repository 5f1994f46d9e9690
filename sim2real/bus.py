"""``ImpairedBus``: a python-can bus wrapper that loses, delays or breaks frames.

For hardware-in-the-loop runs and tests: wrap each end of a virtual bus to drop sent frames
with probability ``drop`` (seeded and deterministic: one generator per arbitration id, so
the frames of one id are dropped by the same pattern whatever other traffic interleaves),
deliver them ``latency_s`` late (in order), or fail like a bus-off controller
(:meth:`ImpairedBus.set_failed`: ``send`` and ``recv`` raise ``can.CanOperationError``).
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
import time
from typing import Any

import can
import numpy as np


class ImpairedBus(can.BusABC):
    """Wraps ``bus``; what this end sends suffers the impairments, what it receives does not.

    Args:
        bus: The bus to wrap (shut down with this one).
        drop: Probability that a sent frame is lost, 0 <= drop < 1.
        latency_s: Delay of every sent frame, seconds (0: sent at once).
        seed: Seeds the drop generators.
        stream: Distinguishes the generators of several wrapped ends with the same seed.

    Raises:
        ValueError: For a drop probability or latency out of range.
    """

    def __init__(
        self,
        bus: can.BusABC,
        *,
        drop: float = 0.0,
        latency_s: float = 0.0,
        seed: int = 0,
        stream: int = 0,
        **kwargs: Any,
    ):
        if not isinstance(bus, can.BusABC):
            raise TypeError(f"bus must be a python-can bus, got {type(bus).__name__}")
        for name, v, hi in (("drop", drop, 1.0), ("latency_s", latency_s, 10.0)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"{name} must be a number, got {v!r}")
            if not 0.0 <= v < hi:
                raise ValueError(f"{name} must lie in [0, {hi:g}), got {v}")
        self.inner = bus
        self.drop = float(drop)
        self.latency_s = float(latency_s)
        self.seed = int(seed)
        self.stream = int(stream)
        self.channel_info = f"impaired({bus.channel_info})"
        self.stats = {"sent": 0, "dropped": 0, "delivered": 0}
        self._rngs: dict[int, np.random.Generator] = {}
        self._lock = threading.Lock()
        self._failed = False
        self._heap: list[tuple[float, int, can.Message]] = []
        self._order = itertools.count()
        self._wake = threading.Condition(self._lock)
        self._closing = False
        self._thread: threading.Thread | None = None
        if self.latency_s > 0:
            self._thread = threading.Thread(target=self._deliver, name="ImpairedBus", daemon=True)
            self._thread.start()
        super().__init__(channel=getattr(bus, "channel_info", None), **kwargs)

    # -- impairments -------------------------------------------------------------------------

    def set_failed(self, failed: bool) -> None:
        """Make ``send``/``recv`` raise ``can.CanOperationError`` (bus off) or work again."""
        self._failed = bool(failed)

    def _dropped(self, arbitration_id: int) -> bool:
        if self.drop <= 0.0:
            return False
        rng = self._rngs.get(arbitration_id)
        if rng is None:
            rng = self._rngs[arbitration_id] = np.random.default_rng(
                [self.seed, self.stream, arbitration_id]
            )
        return bool(rng.random() < self.drop)

    # -- BusABC ------------------------------------------------------------------------------

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._failed:
            raise can.CanOperationError("bus off (simulated by ImpairedBus)")
        with self._lock:
            self.stats["sent"] += 1
            if self._dropped(msg.arbitration_id):
                self.stats["dropped"] += 1
                return
            if self._thread is None:
                self.stats["delivered"] += 1
                self.inner.send(msg, timeout)
                return
            heapq.heappush(self._heap, (time.monotonic() + self.latency_s, next(self._order), msg))
            self._wake.notify()

    def _deliver(self) -> None:
        with self._lock:
            while not self._closing:
                if not self._heap:
                    self._wake.wait(0.1)
                    continue
                due, _, msg = self._heap[0]
                wait = due - time.monotonic()
                if wait > 0:
                    self._wake.wait(wait)
                    continue
                heapq.heappop(self._heap)
                try:
                    self.inner.send(msg)
                    self.stats["delivered"] += 1
                except can.CanError:
                    pass  # the far end is gone; the frame is lost like any other

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._failed:
            if timeout:
                time.sleep(min(timeout, 0.01))
            raise can.CanOperationError("bus off (simulated by ImpairedBus)")
        return self.inner.recv(timeout), True

    def shutdown(self) -> None:
        """Stop delivering, then shut down this end and the wrapped bus (safe twice)."""
        with self._lock:
            if self._closing:
                return
            self._closing = True
            self._wake.notify_all()
        super().shutdown()
        if self._thread is not None:
            self._thread.join(2.0)
        self.inner.shutdown()
