"""The host's end of the CAN bus: the robot node as a ``RobotInterface``, and its onboard brain.

:class:`CanRobot` is a ``RobotInterface`` whose body is a robot node behind the bus. Every
controller runs unchanged against ``SimRobot`` or ``CanRobot``. ``step(motor)`` sends
``MotorCmd`` with a fresh sequence number and waits for the publication that echoes it
(``CycleStatus`` plus the ``SensorMsgs`` of the same cycle); when no answer comes within
``retry_s`` it sends the same command again (the node treats a repeated ``Seq`` as a
retransmission: in lockstep it republishes without stepping), up to ``timeout_s`` in all.
The host sends its own heartbeat every 100 ms (python-can's periodic send).

:class:`OnboardController` is the host-side face of a rule set running *on the node*: its
``decide`` asks the node to decide (``Decide``/``Decision``; while the node is still
building its controller it answers ``busy`` and the host asks again, up to
:data:`BUILD_WAIT_S`) and its ``reward`` forwards the trainer's payoff (``Reward``), so
``animat.runner.run_episode`` drives an onboard rule set like any other controller.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import can

from controllers import Controller, Decision
from robot.interface import Observation, RobotInterface
from sim2real.protocol import (
    ALL_MODULES,
    DECIDE_BUSY,
    DECIDE_OK,
    DECISION_TEXT,
    DECISIONS,
    FAULT_NAMES,
    FAULT_NONE,
    INIT,
    MODALITIES,
    RAW_FRAMES,
    SIDES,
    STATE_NAMES,
    InvalidFrame,
    Protocol,
)

#: How long :meth:`CanRobot.decide` asks again while the node answers ``busy`` (building the
#: controller of a large rule set takes seconds).
BUILD_WAIT_S = 60.0


class CanTimeoutError(TimeoutError):
    """The node did not answer in time."""


class NodeError(RuntimeError):
    """The node answered, but could not do what was asked (e.g. no rule set to decide)."""


#: ``Decision.Status`` code -> what it means.
_STATUS_TEXT = {code: DECISION_TEXT[name] for name, code in DECISIONS.items()}
#: Raw range frame (DBC message) -> its ``Observation.raw`` modality.
_RAW_MODALITY = {frame: name for name, frame in RAW_FRAMES.items()}


class CanRobot(RobotInterface):
    """A robot served by a ``RobotNode`` (or real firmware) on ``bus``.

    Args:
        bus: The host's end of the bus; this object reads it while it waits for answers.
        node_id: The robot's node id.
        timeout_s: Longest wait for one answer (retransmissions included).
        retry_s: Resend a request after this long without an answer (default: 0.02 s in
            lockstep, 1.5 control periods in realtime).
        connect_timeout_s: Longest wait for the node's first heartbeat.
        control_period: Seconds per control cycle of the robot (its ``control_period``).
        host_heartbeat_s: Period of the host's heartbeat (0 disables it).
        on_close: Called once by :meth:`close` (a rig tearing down its bus and node).

    Raises:
        CanTimeoutError: If no heartbeat of the node arrives within ``connect_timeout_s``.
    """

    def __init__(
        self,
        bus: can.BusABC,
        node_id: int = 1,
        *,
        timeout_s: float = 2.0,
        retry_s: float | None = None,
        connect_timeout_s: float = 2.0,
        control_period: float = 0.1,
        host_heartbeat_s: float = 0.1,
        on_close: Callable[[], None] | None = None,
    ):
        if not isinstance(bus, can.BusABC):
            raise TypeError(f"bus must be a python-can bus (can.BusABC), got {type(bus).__name__}")
        self.bus = bus
        self.proto = Protocol(node_id)
        self.node_id = node_id
        self.timeout_s = float(timeout_s)
        self.control_period = float(control_period)
        self._on_close = on_close
        self._closed = False
        self._seq = 0
        self._hb_task: Any = None
        self.node_status: dict[str, Any] = {}
        self.stats = {"tx": 0, "rx": 0, "retries": 0, "invalid": 0, "other": 0}
        self.last_motor_applied = 0
        self._sensor: dict[str, Any] | None = None
        self._raw: dict[str, tuple[float, ...]] = {}
        self._obs: Observation | None = None
        self._ids = {self.proto.frame_id(n): n for n in self.proto.names("Robot")}
        try:
            self._connect(float(connect_timeout_s))
            self.lockstep = bool(self.node_status.get("Lockstep", 0))
            if retry_s is None:
                retry_s = 0.02 if self.lockstep else 1.5 * self.control_period
            if not (isinstance(retry_s, int | float) and math.isfinite(retry_s) and retry_s > 0):
                raise ValueError(f"retry_s must be > 0 seconds, got {retry_s!r}")
            self.retry_s = float(retry_s)
            if host_heartbeat_s:
                self._start_host_heartbeat(float(host_heartbeat_s))
            self._obs = self._exchange("Sync")
        except BaseException:
            self.close()
            raise

    # -- RobotInterface ----------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> Observation:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if seed is not None and seed > 0xFFFFFFFF:
            raise ValueError(f"the CAN reset carries a 32-bit seed, got {seed}")
        self._obs = self._exchange("Reset", HasSeed=int(seed is not None), Seed=seed or 0)
        return self._obs

    def observe(self) -> Observation:
        return self._obs

    def step(self, motor: int, speed_mm_s: int = 0) -> Observation:
        """Apply a 4-bit motor message for one control period (``speed_mm_s`` 0 = default)."""
        if isinstance(motor, bool) or not isinstance(motor, int) or not 0 <= motor <= 15:
            raise ValueError(f"a motor message has 4 bits (0..15), got {motor!r}")
        if self._closed:
            raise RuntimeError("this CanRobot is closed")
        self._obs = self._exchange("MotorCmd", Motor=motor, Speed=int(speed_mm_s))
        return self._obs

    def _close(self) -> None:
        if self._hb_task is not None:
            try:
                self._hb_task.stop()
            except Exception:  # pragma: no cover - bus already gone
                pass
        if self._on_close is not None:
            cb, self._on_close = self._on_close, None
            cb()

    # -- node commands -----------------------------------------------------------------------

    @property
    def state(self) -> str:
        """The node's state from its last heartbeat (``ready``, ``running``, ``estop``...)."""
        return STATE_NAMES[self.node_status.get("State", INIT)]

    @property
    def fault(self) -> str:
        """The node's fault code from its last heartbeat."""
        return FAULT_NAMES[self.node_status.get("FaultCode", FAULT_NONE)]

    def estop(self) -> None:
        """Emergency stop (latched on the node until :meth:`clear_fault`)."""
        self._send(self.proto.encode("Estop"))

    def clear_fault(self) -> None:
        """Clear a latched e-stop or robot fault."""
        self._send(self.proto.encode("ClearFaults"))

    def set_onboard(self, enable: bool = True, learning: bool = False, seed: int = 0) -> None:
        """Run the deployed rule set onboard (learning on or frozen), seeded with ``seed``."""
        self._send(
            self.proto.encode(
                "OnboardControl", Enable=int(enable), Learning=int(learning), Seed=int(seed)
            )
        )

    def decide(self) -> int:
        """The onboard rule set's motor message for the current observation.

        While the node answers ``busy`` (its controller is being built, after
        :meth:`set_onboard`) it is asked again, for up to :data:`BUILD_WAIT_S` seconds.

        Raises:
            NodeError: If the node has no rule set, onboard execution is off, the decision
                failed or the node stayed busy (the message says which).
        """
        give_up = time.monotonic() + BUILD_WAIT_S
        while True:
            self._seq = (self._seq + 1) & 0xFF
            seq = self._seq
            msg = self.proto.encode("Decide", Seq=seq)
            sig = self._wait(msg, lambda name, s, seq=seq: name == "Decision" and s["Seq"] == seq)
            status = int(sig["Status"])
            if status != DECIDE_BUSY or time.monotonic() > give_up:
                break
            self._pause(min(self.retry_s, 0.02))
        if status != DECIDE_OK:
            why = _STATUS_TEXT.get(status, f"status {status}")
            raise NodeError(f"node {self.node_id} cannot decide: {why}")
        return int(sig["Motor"])

    def send_reward(self, payoff: float | Mapping[int, float], seq: int | None = None) -> None:
        """The trainer's payoff for the cycle just stepped (or for the node's cycle ``seq``):
        one float, or {module index: p}."""
        seq = self._seq if seq is None else seq
        parts = {ALL_MODULES: payoff} if not isinstance(payoff, Mapping) else dict(payoff)
        for module, p in parts.items():
            self._send(
                self.proto.encode(
                    "Reward", Seq=seq, Module=int(module), Count=len(parts), Payoff=float(p)
                )
            )

    def deploy(self, ruleset: Any, timeout_s: float | None = None) -> int:
        """:func:`sim2real.deploy` on this robot's bus and node; returns the CRC-32 (the
        default timeout scales with the size: :func:`sim2real.deploy.deploy_timeout`)."""
        from sim2real.deploy import deploy

        return deploy(ruleset, self.bus, self.node_id, timeout_s=timeout_s)

    def pull(self, timeout_s: float | None = None) -> Any:
        """:func:`sim2real.deploy.pull` on this robot's bus and node: the node's current rule
        set read back (a :class:`~sim2real.deploy.Pulled`)."""
        from sim2real.deploy import pull

        return pull(self.bus, self.node_id, timeout_s=timeout_s)

    # -- internals ---------------------------------------------------------------------------

    def _send(self, msg: can.Message) -> None:
        self.bus.send(msg)
        self.stats["tx"] += 1

    def _pause(self, seconds: float) -> None:
        """Wait, taking in the node's frames meanwhile (heartbeats keep the status fresh)."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            msg = self.bus.recv(left)
            if msg is not None:
                self._absorb(msg)

    def _start_host_heartbeat(self, period: float) -> None:
        counter = [0]

        def bump(msg: can.Message) -> None:
            counter[0] = (counter[0] + 1) & 0xFF
            msg.data[0] = counter[0]

        msg = self.proto.encode("HostHeartbeat", Counter=0)
        self._hb_task = self.bus.send_periodic(msg, period, modifier_callback=bump)

    def _connect(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not self.node_status:
            left = deadline - time.monotonic()
            if left <= 0:
                raise CanTimeoutError(
                    f"no heartbeat from node {self.node_id} within {timeout:g} s; is a "
                    "RobotNode (or the robot) running on this bus?"
                )
            msg = self.bus.recv(min(left, 0.05))
            if msg is not None:
                self._absorb(msg)

    def _absorb(self, msg: can.Message) -> tuple[str, dict[str, Any]] | None:
        """Take in one received frame; returns (name, signals) of a valid frame of the node."""
        name = self._ids.get(msg.arbitration_id)
        if name is None or msg.is_extended_id:
            self.stats["other"] += 1
            return None
        try:
            name, sig = self.proto.decode(msg, sender="Robot")
        except InvalidFrame:
            self.stats["invalid"] += 1
            return None
        self.stats["rx"] += 1
        if name == "Heartbeat":
            self.node_status = sig
        elif name == "SensorMsgs":
            self._sensor = sig
        elif name in _RAW_MODALITY:
            self._raw[_RAW_MODALITY[name]] = tuple(sig[s] for s in SIDES)
        return name, sig

    def _wait(
        self, request: can.Message, match: Callable[[str, dict[str, Any]], bool]
    ) -> dict[str, Any]:
        self._send(request)
        now = time.monotonic()
        deadline = now + self.timeout_s
        retry_at = now + self.retry_s
        while True:
            msg = self.bus.recv(max(0.0, min(retry_at, deadline) - now))
            if msg is not None:
                got = self._absorb(msg)
                if got is not None and match(*got):
                    return got[1]
            now = time.monotonic()
            if now >= deadline:
                what = self.proto.spec_name(request.arbitration_id)
                raise CanTimeoutError(
                    f"node {self.node_id} did not answer {what}"
                    f" within {self.timeout_s:g} s (state {self.state}, {self.stats['retries']} "
                    "retransmissions so far)"
                )
            if now >= retry_at:
                self._send(request)
                self.stats["retries"] += 1
                retry_at = now + self.retry_s

    def _exchange(self, name: str, **signals: Any) -> Observation:
        """Send a request answered by a publication; return the observation it carries."""
        self._seq = (self._seq + 1) & 0xFF
        seq = self._seq
        msg = self.proto.encode(name, Seq=seq, **signals)

        def closes(n: str, s: dict[str, Any]) -> bool:
            return (
                n == "CycleStatus"
                and s["Seq"] == seq
                and self._sensor is not None
                and self._sensor["Cycle8"] == (int(s["Cycle"]) & 0xFF)
            )

        status = self._wait(msg, closes)
        return self._observation(status)

    def _observation(self, status: dict[str, Any]) -> Observation:
        sensor = self._sensor
        present = int(sensor["Present"])
        messages: dict[str, int] = {}
        widths: dict[str, int] = {}
        for i, (name, signal, bits) in enumerate(MODALITIES):
            if present >> i & 1:
                messages[name] = int(sensor[signal])
                widths[name] = bits
        if status["HungerBits"]:  # the robot's motivation message (sensors.hunger_bits)
            messages["hunger"] = int(status["HungerLevel"])
            widths["hunger"] = int(status["HungerBits"])
        internal: dict[str, float] = {}
        if status["HasInternal"]:
            internal = {"hunger": float(status["Hunger"]), "hungry": float(status["Hungry"])}
        self.last_motor_applied = int(status["Motor"])
        return Observation(int(status["Cycle"]), messages, widths, dict(self._raw), internal)


class OnboardController(Controller):
    """The host's handle on a rule set running on the node (learning frozen or on).

    ``decide`` returns the node's own decision (``Decide``), so the node's rule set picks
    every move; ``reward`` sends the trainer's payoff (``Reward``). Bind it to the robot with
    :meth:`attach` (``run_episode`` builds the controller before the body exists).

    Args:
        robot: The CAN robot (or None, then :meth:`attach` it later).
        learning: Whether the onboard rule set learns from the rewards.
        seed: Seeds the onboard rule set's random generator.
        modules: Module names in the rule set's order, to send per-module payoffs.
    """

    name = "onboard"

    def __init__(
        self,
        robot: CanRobot | None = None,
        *,
        learning: bool = False,
        seed: int = 0,
        modules: Sequence[str] = (),
    ):
        self.robot: CanRobot | None = None
        self._learning = bool(learning)
        self.seed = int(seed)
        #: The rule set's module names (``Controller.modules`` stays empty: the host holds no
        #: module specs of the onboard rule set).
        self.module_names = list(modules)
        if robot is not None:
            self.attach(robot)

    @property
    def learning(self) -> bool:  # type: ignore[override]
        """Whether the onboard rule set learns; setting it tells the node at once."""
        return self._learning

    @learning.setter
    def learning(self, value: bool) -> None:
        self._learning = bool(value)
        if self.robot is not None:
            self.robot.set_onboard(True, self._learning, self.seed)

    def attach(self, robot: CanRobot) -> None:
        """Bind to ``robot`` and start onboard execution there."""
        self.robot = robot
        robot.set_onboard(True, self._learning, self.seed)

    def _robot(self) -> CanRobot:
        if self.robot is None:
            raise RuntimeError("OnboardController is not attached to a CanRobot; call attach()")
        return self.robot

    def decide(self, messages: Mapping[str, int]) -> Decision:
        """The node's decision for its own current observation (``messages`` are the host's
        copy of it, not sent)."""
        return Decision(self._robot().decide())

    def reward(self, payoff: float | Mapping[str, float]) -> None:
        if self._learning:
            self._robot().send_reward(self._by_index(payoff))

    def _by_index(self, payoff: float | Mapping[str, float]) -> float | dict[int, float]:
        """A payoff as ``Reward`` frames carry it: one float, or {module index: payoff}
        (``ValueError`` naming a module the rule set does not have)."""
        if not isinstance(payoff, Mapping):
            return float(payoff)
        names = self.module_names
        unknown = [m for m in payoff if m not in names]
        if unknown:
            raise ValueError(f"payoff for unknown module(s) {unknown}; has {names}")
        return {names.index(m): float(p) for m, p in payoff.items()}
