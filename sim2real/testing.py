"""Helpers for testing CAN code without hardware (python-can's ``virtual`` interface).

Import :func:`no_open_buses` into a test module to get an autouse fixture that fails a test
which leaves a virtual bus open (as python-can's own test suite does); use
:func:`unique_channel` so that tests never share a channel. Never ``udp_multicast``.
"""

from __future__ import annotations

import itertools
import os
import threading
import time
from collections.abc import Callable
from typing import Any

import can
from can.interfaces import virtual

from robot.interface import Observation, RobotInterface

_counter = itertools.count()


def unique_channel(prefix: str = "test") -> str:
    """A virtual channel name no other test uses."""
    return f"{prefix}-{os.getpid()}-{next(_counter)}"


def open_channels() -> list[Any]:
    """The virtual channels that still have a bus attached."""
    with virtual.channels_lock:
        return list(virtual.channels)


def wait_until(cond: Callable[[], bool], timeout: float = 5.0, step: float = 0.005) -> bool:
    """Poll ``cond`` until it holds or ``timeout`` passes; returns its last value."""
    deadline = time.monotonic() + timeout
    while True:
        if cond():
            return True
        if time.monotonic() > deadline:
            return bool(cond())
        time.sleep(step)


class RecordingRobot(RobotInterface):
    """Wraps a robot and records every step: ``(time.monotonic() at start, motor, x, y)``.

    It has no ``set_speed``: to a node it is a robot without speed control.

    Args:
        inner: The robot to wrap (a ``SimRobot``: its ``robot_position`` is recorded).

    Attributes:
        fail: While set, ``step`` raises ``RuntimeError`` (a robot fault).
    """

    def __init__(self, inner: RobotInterface):
        self.inner = inner
        self.control_period = inner.control_period
        self.steps: list[tuple[float, int, float, float]] = []
        self.fail = threading.Event()
        self._lock = threading.Lock()

    def reset(self, seed: int | None = None) -> Observation:
        return self.inner.reset(seed)

    def observe(self) -> Observation:
        return self.inner.observe()

    def step(self, motor: int) -> Observation:
        t = time.monotonic()
        if self.fail.is_set():
            raise RuntimeError("simulated motor driver failure")
        obs = self.inner.step(motor)
        x, y = self.inner.robot_position()  # type: ignore[attr-defined]
        with self._lock:
            self.steps.append((t, int(motor), x, y))
        return obs

    def snapshot(self) -> list[tuple[float, int, float, float]]:
        """The steps so far (a copy)."""
        with self._lock:
            return list(self.steps)

    def _close(self) -> None:
        self.inner.close()


class FrameLog(can.Listener):
    """Keeps every received frame with its arrival time (``time.monotonic()``)."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, can.Message]] = []
        self._lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        with self._lock:
            self.frames.append((time.monotonic(), msg))

    def of(self, arbitration_id: int) -> list[tuple[float, can.Message]]:
        """The frames received on one id, with their arrival times."""
        with self._lock:
            return [(t, m) for t, m in self.frames if m.arbitration_id == arbitration_id]


def no_open_buses_check() -> None:
    """Raise AssertionError if a virtual bus is still open (the fixture's check)."""
    left = open_channels()
    if left:
        with virtual.channels_lock:
            virtual.channels.clear()  # do not let one leak fail every later test
        raise AssertionError(f"virtual CAN bus(es) left open on channel(s) {left}")


try:  # the fixture exists only where pytest does
    import pytest

    @pytest.fixture(autouse=True)
    def no_open_buses():
        """Autouse: fail the test if it leaves a virtual bus open."""
        yield
        no_open_buses_check()

except ImportError:  # pragma: no cover - pytest is a test extra
    pass
