"""A hardware-in-the-loop rig in one process: controller -> CanRobot -> bus -> RobotNode.

:func:`virtual_rig` puts a ``RobotNode`` serving a robot (a ``SimRobot``) on a fresh
python-can ``virtual`` channel, wraps both ends in :class:`~sim2real.bus.ImpairedBus` for
latency and drops, listens on a third end with a ``can.Notifier`` that counts every frame
and logs it with python-can's ``can.Logger`` (``.blf`` or ``.asc``), optionally deploys a
rule set, and hands back the :class:`~sim2real.can_robot.CanRobot`. Closing the robot tears
the rig down (node, notifier, logger, buses). Only the ``virtual`` interface is used: its
frames never leave the process (never ``udp_multicast``, whose traffic leaves loopback).
"""

from __future__ import annotations

import os
import threading
import time
import uuid
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can

from robot.interface import RobotInterface
from sim2real.bus import ImpairedBus
from sim2real.can_robot import CanRobot
from sim2real.node import RobotNode

#: Log file suffixes python-can's Logger writes here.
LOG_SUFFIXES = (".blf", ".asc")


class _Counter(can.Listener):
    """Counts the frames seen on the bus, with the time of the first and the last."""

    def __init__(self) -> None:
        self.frames = 0
        self.first: float | None = None
        self.last: float | None = None
        self._lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        with self._lock:
            self.frames += 1
            if self.first is None:
                self.first = msg.timestamp
            self.last = msg.timestamp


class _AsChannel1(can.Listener):
    """Hands frames to a log writer as CAN channel 1 (BLF/ASC channels are numbers; a
    virtual channel's name would be read as one when it ends in digits)."""

    def __init__(self, writer: Any) -> None:
        self.writer = writer

    def on_message_received(self, msg: can.Message) -> None:
        msg.channel = 1  # the notifier's copy, owned by this listener chain
        self.writer.on_message_received(msg)

    def stop(self) -> None:
        self.writer.stop()


@dataclass
class Rig:
    """What :func:`virtual_rig` built. Close it with ``rig.robot.close()`` or ``rig.close()``."""

    robot: CanRobot
    node: RobotNode
    channel: str
    host_bus: ImpairedBus
    node_bus: ImpairedBus
    monitor: can.BusABC | None
    notifier: can.Notifier | None
    logger: Any
    counter: _Counter
    log_path: str | None
    deployed_crc: int | None = None
    started: float = field(default_factory=time.perf_counter)
    closed: bool = False

    def close(self) -> None:
        """Close the robot (which tears down the rest)."""
        self.robot.close()

    def _teardown(self) -> None:
        """Stop the node and listeners, then shut the buses (once; closing the robot)."""
        if self.closed:
            return
        self.closed = True
        try:
            self.node.stop()
            if self.notifier is not None:
                self.notifier.stop()  # stops its listeners too: the log file is complete
        finally:
            for b in (self.host_bus, self.node_bus, self.monitor):
                if b is not None:
                    b.shutdown()

    def bus_stats(self) -> dict[str, Any]:
        """Frames on the bus, drops, retransmissions and node counters."""
        c = self.counter
        span = (c.last - c.first) if c.first is not None and c.last is not None else 0.0
        return {
            "frames": c.frames,
            "frames_per_s": round(c.frames / span, 1) if span > 0 else None,
            "host_sent": self.host_bus.stats["sent"],
            "host_dropped": self.host_bus.stats["dropped"],
            "node_sent": self.node_bus.stats["sent"],
            "node_dropped": self.node_bus.stats["dropped"],
            "retries": self.robot.stats["retries"],
            "node": dict(self.node.stats),
        }


def virtual_rig(
    robot: RobotInterface,
    *,
    mode: str = "lockstep",
    node_id: int = 1,
    watchdog_s: float = 0.25,
    latency_s: float = 0.0,
    drop: float = 0.0,
    seed: int = 0,
    log: str | os.PathLike | None = None,
    ruleset: str | os.PathLike | Mapping[str, Any] | bytes | None = None,
    channel: str | None = None,
    timeout_s: float = 5.0,
    retry_s: float | None = None,
    engine: str = "python",
) -> Rig:
    """Serve ``robot`` over a virtual CAN bus and return the rig (its ``robot`` is a CanRobot).

    Args:
        robot: The body the node serves (closed by its owner, not by the rig).
        mode: The node's timing mode, ``"lockstep"`` or ``"realtime"``.
        node_id: The node id.
        watchdog_s: The node's motor watchdog.
        latency_s: Delay of every frame, each way.
        drop: Probability that a frame is lost, each way (seeded by ``seed``).
        seed: Seeds the drops.
        log: Log every frame on the bus to this ``.blf`` or ``.asc`` file.
        ruleset: Deploy this rule set (path, dict or bytes) before returning.
        channel: The virtual channel name (default: a fresh unique one).
        timeout_s: The CanRobot's answer timeout.
        retry_s: The CanRobot's retransmission delay (default: 0.02 s + 3 x latency in
            lockstep).
        engine: What runs a deployed rule set on the node (``python`` or ``firmware``).

    Raises:
        ValueError: For a bad log suffix, mode or impairment.
        sim2real.DeployError: If the node rejects ``ruleset``.
    """
    log_path = os.fspath(log) if log is not None else None
    if log_path is not None and not log_path.lower().endswith(LOG_SUFFIXES):
        raise ValueError(f"the bus log must be a .blf or .asc file, got {log_path!r}")
    channel = channel or f"animat-hil-{uuid.uuid4().hex[:12]}"
    made: list[can.BusABC] = []
    try:
        host_raw = can.Bus(interface="virtual", channel=channel)
        made.append(host_raw)
        node_raw = can.Bus(interface="virtual", channel=channel)
        made.append(node_raw)
        host_bus = ImpairedBus(host_raw, drop=drop, latency_s=latency_s, seed=seed, stream=1)
        made[0] = host_bus
        node_bus = ImpairedBus(node_raw, drop=drop, latency_s=latency_s, seed=seed, stream=2)
        made[1] = node_bus
        counter = _Counter()
        monitor = can.Bus(interface="virtual", channel=channel)
        made.append(monitor)
        logger = can.Logger(log_path) if log_path is not None else None
        listeners: list[Any] = [counter] + ([_AsChannel1(logger)] if logger is not None else [])
        notifier = can.Notifier(monitor, listeners, timeout=0.05)
    except BaseException:
        for b in made:
            b.shutdown()
        raise
    try:
        node = RobotNode(
            node_bus, robot, node_id=node_id, watchdog_s=watchdog_s, mode=mode, engine=engine
        )
    except BaseException:
        notifier.stop()
        for b in made:
            b.shutdown()
        raise
    rig = Rig(
        robot=None,  # type: ignore[arg-type] - set below
        node=node,
        channel=channel,
        host_bus=host_bus,
        node_bus=node_bus,
        monitor=monitor,
        notifier=notifier,
        logger=logger,
        counter=counter,
        log_path=log_path,
    )
    try:
        node.start()
        if retry_s is None and mode == "lockstep":
            retry_s = 0.02 + 3 * latency_s
        rig.robot = CanRobot(
            host_bus,
            node_id,
            timeout_s=timeout_s,
            retry_s=retry_s,
            control_period=robot.control_period,
            on_close=rig._teardown,
        )
        if ruleset is not None:
            rig.deployed_crc = rig.robot.deploy(ruleset)  # the timeout scales with the size
    except BaseException:
        if rig.robot is not None:
            rig.robot.close()
        else:
            rig._teardown()
        raise
    return rig
