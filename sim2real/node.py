"""``RobotNode``: the robot's firmware twin, serving a ``RobotInterface`` over CAN.

The node runs in one background thread (:meth:`RobotNode.start`, :meth:`RobotNode.stop`)
that owns the bus: it reads every frame, applies motor commands to the robot, publishes the
robot's observation (``RawUs``, ``RawIr``, ``SensorMsgs``, then ``CycleStatus`` closing the
publication) and sends a ``Heartbeat`` every 100 ms, like an ODrive axis. The rule-set
transfer is its :class:`~sim2real.receiver.DeployReceiver`'s, the rule set running onboard
its :class:`~sim2real.onboard.OnboardRuntime`'s; the node decodes their frames and calls them
from its thread.

**Timing modes** (``mode=``):

- ``"realtime"``: firmware on the wall clock. Every control period the node applies the
  latest motor command (or "stay"), steps the robot once and publishes; a command's ``Seq``
  is echoed in the first publication after it was applied.
- ``"lockstep"``: the simulation advances exactly one control period per *new* motor command
  (a new ``Seq``), then publishes; a repeated ``Seq`` (a retransmission after a lost frame)
  only republishes the last observation, so lost frames never change the trajectory.

**Safety**, as motor controllers do it:

- watchdog: without a valid motor command for ``watchdog_s`` the motors stop (realtime: the
  next period applies "stay", so the robot stops within ``watchdog_s`` plus one control
  period); the node goes back to ``ready`` and a new command resumes;
- e-stop (``Estop``) stops the motors at once and latches (state ``estop``) until
  ``ClearFaults``; motor commands meanwhile are refused (counted; in lockstep the world still
  advances one period per command, with the motors stopped);
- frames that are not valid for this node -- unknown ids, wrong lengths, out-of-range
  values, frames the robot itself sends, remote/extended/FD/error frames -- are counted in
  ``stats["garbage"]`` and ignored; standard frames for other node ids in
  ``stats["other_node"]``;
- a bus error (``can.CanError`` from send or receive) puts the node into ``fault``
  (``bus_error``) with the motors stopped; it recovers by itself when the bus works again
  (back to ``ready``, motors stopped until the next command). An exception from the robot
  is a latched ``robot_error`` fault (cleared by ``ClearFaults``).

**Speed**: ``MotorCmd.Speed`` (mm/s, 0 = the robot's own speed) goes to the robot's
``set_speed(m_per_s | None)``; a robot without ``set_speed`` has no speed control, and a
command with a speed is garbage to it.

**Rule sets**: ``DeployBegin`` then the binary over ISO-TP; the receiver checks version,
sizes and CRC, has the runtime rebuild the controller and only then swaps it in (the old
one stays active until the new one is verified), and answers ``DeployResult``.
``OnboardControl`` starts onboard execution (learning frozen or on); ``Decide`` asks the
onboard rule set for a motor message, ``Reward`` gives it the trainer's payoff.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from typing import Any

import can

from contract import MODALITY_WIDTHS
from robot.interface import Observation, RobotInterface
from sim2real.onboard import OnboardRuntime, RewardOutcome, RewardRefused
from sim2real.packing import MAX_BINARY_SIZE
from sim2real.protocol import (
    DECIDE_OK,
    ESTOP,
    FAULT,
    FAULT_BUS,
    FAULT_NAMES,
    FAULT_NONE,
    FAULT_ROBOT,
    INIT,
    MODALITIES,
    RAW_FRAMES,
    RAW_MAX,
    READY,
    RUNNING,
    SIDES,
    STATE_NAMES,
    InvalidFrame,
    Protocol,
)
from sim2real.receiver import DeployReceiver, Verdict

log = logging.getLogger(__name__)

#: Timing modes of the node.
MODES = ("realtime", "lockstep")
#: The host counts as alive while its heartbeat came within this many seconds (LeKiwi: 0.5 s).
HOST_ALIVE_S = 0.5
#: Counters of :attr:`RobotNode.stats`.
STATS = (
    "rx",
    "tx",
    "garbage",
    "other_node",
    "refused",
    "duplicates",
    "steps",
    "watchdog_trips",
    "bus_errors",
    "heartbeats",
    "deploys_ok",
    "deploys_rejected",
    "decisions",
    "rewards",
)


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TypeError(f"{name} must be a finite number of seconds, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0 seconds, got {value}")
    return float(value)


class _Speed:
    """Applies ``MotorCmd.Speed`` (mm/s, 0 = the robot's own) through ``robot.set_speed``."""

    def __init__(self, robot: RobotInterface):
        set_speed = getattr(robot, "set_speed", None)
        self._set_speed = set_speed if callable(set_speed) else None
        self._current = 0

    @property
    def supported(self) -> bool:
        """Whether the robot has speed control (a ``set_speed`` method)."""
        return self._set_speed is not None

    def apply(self, mm_s: int) -> None:
        """Move at ``mm_s`` from the next step on (0: the robot's own speed)."""
        if mm_s == self._current or self._set_speed is None:
            return
        self._set_speed(mm_s / 1000 if mm_s else None)
        self._current = mm_s


class RobotNode:
    """The robot's firmware twin: serves ``robot`` on ``bus`` as CAN node ``node_id``.

    Args:
        bus: The node's end of the bus (python-can); the node reads it exclusively while
            running. Not closed by the node.
        robot: The body it serves (a ``SimRobot`` here). Not closed by the node.
        node_id: CAN node id (0..62).
        watchdog_s: Motors stop when no valid motor command arrives within this time.
        mode: ``"realtime"`` or ``"lockstep"`` (see the module docstring).
        heartbeat_s: Heartbeat period (CANSimple: 0.1 s).
        period_s: Realtime control period (default: the robot's ``control_period``).
        deploy_timeout_s: A rule-set transfer must complete within this time.
        max_ruleset_bytes: The largest rule-set binary the node accepts (its memory).
        trace_len: How many control periods :meth:`trace` keeps.

    Raises:
        TypeError, ValueError: For a bad argument (the message says which).
    """

    def __init__(
        self,
        bus: can.BusABC,
        robot: RobotInterface,
        node_id: int = 1,
        watchdog_s: float = 0.25,
        mode: str = "realtime",
        *,
        heartbeat_s: float = 0.1,
        period_s: float | None = None,
        deploy_timeout_s: float = 5.0,
        max_ruleset_bytes: int = MAX_BINARY_SIZE,
        trace_len: int = 4096,
    ):
        if not isinstance(bus, can.BusABC):
            raise TypeError(f"bus must be a python-can bus (can.BusABC), got {type(bus).__name__}")
        if not isinstance(robot, RobotInterface):
            raise TypeError(f"robot must be a robot.RobotInterface, got {type(robot).__name__}")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.bus = bus
        self.robot = robot
        self.proto = Protocol(node_id)
        self.node_id = node_id
        self.mode = mode
        self.watchdog_s = _positive("watchdog_s", watchdog_s)
        self.heartbeat_s = _positive("heartbeat_s", heartbeat_s)
        self.period_s = _positive(
            "period_s", robot.control_period if period_s is None else period_s
        )
        self._runtime = OnboardRuntime()
        self._receiver = DeployReceiver(
            self.proto,
            self._send,
            self._runtime,
            self._deployed,
            timeout_s=_positive("deploy_timeout_s", deploy_timeout_s),
            max_bytes=max_ruleset_bytes,
        )
        self._speed = _Speed(robot)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._started = False
        self.stats: dict[str, int] = dict.fromkeys(STATS, 0)
        self._trace: deque[tuple[float, int, int, int]] = deque(maxlen=trace_len)
        self.last_garbage: str = ""
        self.last_deploy_error: str = ""
        self.error: BaseException | None = None
        # safety state (owned by the node thread)
        self._estop = False
        self._robot_fault = False
        self._bus_fault = False
        self._rx_ok = True
        self._cmd: tuple[int, int, int] | None = None  # motor, speed, seq
        self._cmd_time = -math.inf
        self._host_seen = -math.inf
        self._hb_counter = 0
        # the served robot and the publications
        self._obs: Observation | None = None
        self._applied = 0
        self._echo = 0
        self._last_step_seq: int | None = None
        self._last_reset_seq: int | None = None

    # -- public ------------------------------------------------------------------------------

    def start(self) -> RobotNode:
        """Start serving from a background thread; returns the node.

        Raises:
            RuntimeError: If already started.
            ValueError: If the robot reports a modality the protocol cannot carry.
        """
        if self._started:
            raise RuntimeError("this RobotNode was already started; make a new one")
        obs = self.robot.observe()
        for name, width in obs.widths.items():
            if name not in MODALITY_WIDTHS:
                raise ValueError(
                    f"the robot reports modality {name!r}, which robot.dbc's SensorMsgs does not "
                    f"carry (it has {', '.join(MODALITY_WIDTHS)})"
                )
            if width != MODALITY_WIDTHS[name]:
                raise ValueError(
                    f"modality {name!r} has {width} bits; SensorMsgs carries "
                    f"{MODALITY_WIDTHS[name]}"
                )
        self._obs = obs
        self._started = True
        self._thread = threading.Thread(
            target=self._main, name=f"RobotNode-{self.node_id}", daemon=True
        )
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving (the robot's motors are left stopped). Safe to call twice."""
        self._stop.set()
        t = self._thread
        if t is not None and t.is_alive() and t is not threading.current_thread():
            t.join(timeout)
        if t is not None and not t.is_alive():
            self._speed.apply(0)  # give the robot back at its own speed

    def __enter__(self) -> RobotNode:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        """Whether the node's thread is serving."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def state(self) -> str:
        """``init``, ``ready``, ``running``, ``fault`` or ``estop``."""
        return STATE_NAMES[self._state_code(time.monotonic())]

    @property
    def fault(self) -> str:
        """``none``, ``bus_error`` or ``robot_error``."""
        return FAULT_NAMES[self._fault_code()]

    @property
    def active_ruleset(self) -> dict[str, Any] | None:
        """The rule set the node runs onboard (as unpacked from its binary), or None."""
        return self._runtime.ruleset

    @property
    def active_crc(self) -> int:
        """CRC-32 of the active rule set's binary transfer (0 when none)."""
        return self._runtime.crc

    @property
    def onboard(self) -> bool:
        """Whether onboard execution is enabled."""
        return self._runtime.enabled

    @property
    def controller(self) -> Any:
        """The onboard controller built from the active rule set (None when none)."""
        return self._runtime.controller

    def trace(self) -> list[tuple[float, int, int, int]]:
        """The last control periods: ``(time.monotonic(), cycle, motor applied, state)``."""
        return list(self._trace)

    # -- state -------------------------------------------------------------------------------

    def _fault_code(self) -> int:
        if self._robot_fault:
            return FAULT_ROBOT
        if self._bus_fault:
            return FAULT_BUS
        return FAULT_NONE

    def _state_code(self, now: float) -> int:
        if not self._started:
            return INIT
        if self._estop:
            return ESTOP
        if self._robot_fault or self._bus_fault:
            return FAULT
        if self._cmd is not None and now - self._cmd_time <= self.watchdog_s:
            return RUNNING
        return READY

    def _blocked(self) -> bool:
        return self._estop or self._robot_fault or self._bus_fault

    # -- bus I/O -----------------------------------------------------------------------------

    def _send(self, msg: can.Message) -> bool:
        try:
            self.bus.send(msg)
        except can.CanError as exc:
            self._on_bus_error(exc)
            return False
        self.stats["tx"] += 1
        if self._bus_fault and self._rx_ok:
            self._bus_fault = False
            self._cmd = None
            log.info("node %d: bus recovered", self.node_id)
        return True

    def _recv(self, timeout: float) -> can.Message | None:
        try:
            msg = self.bus.recv(timeout)
        except can.CanError as exc:
            self._rx_ok = False
            self._on_bus_error(exc)
            self._stop.wait(min(max(timeout, 0.0), 0.01))
            return None
        self._rx_ok = True
        return msg

    def _on_bus_error(self, exc: Exception) -> None:
        self.stats["bus_errors"] += 1
        if not self._bus_fault:
            log.warning("node %d: bus error, motors stopped: %s", self.node_id, exc)
        self._bus_fault = True
        self._cmd = None

    # -- main loop ---------------------------------------------------------------------------

    def _main(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # pragma: no cover - a bug; keep it visible
            self.error = exc
            log.exception("node %d: stopped by an error", self.node_id)
            raise

    def _loop(self) -> None:
        mono = time.monotonic
        realtime = self.mode == "realtime"
        now = mono()
        next_tick = now + self.period_s
        next_hb = now
        self._publish(0)
        while not self._stop.is_set():
            now = mono()
            deadline = min(next_hb, next_tick) if realtime else next_hb
            if self._receiver.busy:
                deadline = min(deadline, now + 0.005)
            msg = self._recv(min(max(deadline - now, 0.0), 0.05))
            n = 0
            while msg is not None:
                self._handle(msg, mono())
                n += 1
                if n >= 256:
                    break
                msg = self._recv(0.0)
            now = mono()
            if self._cmd is not None and now - self._cmd_time > self.watchdog_s:
                self._cmd = None
                self.stats["watchdog_trips"] += 1
            self._receiver.poll(now)
            if realtime and now >= next_tick:
                if self._blocked() or self._cmd is None:
                    motor, speed = 0, 0
                else:
                    motor, speed = self._cmd[0], self._cmd[1]
                self._step(motor, speed, self._cmd[2] if self._cmd else self._echo)
                next_tick += self.period_s
                if next_tick < now:
                    next_tick = now + self.period_s
            if now >= next_hb:
                self._heartbeat(now)
                next_hb += self.heartbeat_s
                if next_hb < now:
                    next_hb = now + self.heartbeat_s

    def _heartbeat(self, now: float) -> None:
        self._hb_counter = (self._hb_counter + 1) & 0xFF
        obs = self._obs
        rt = self._runtime
        msg = self.proto.encode(
            "Heartbeat",
            State=self._state_code(now),
            FaultCode=self._fault_code(),
            Counter=self._hb_counter,
            Lockstep=int(self.mode == "lockstep"),
            RulesetLoaded=int(rt.ruleset is not None),
            Onboard=int(rt.enabled),
            Learning=int(rt.learning),
            HostAlive=int(now - self._host_seen <= HOST_ALIVE_S),
            GarbageCount=self.stats["garbage"] & 0xFFFF,
            Cycle=(obs.cycle if obs is not None else 0) & 0xFFFF,
        )
        if self._send(msg):
            self.stats["heartbeats"] += 1

    # -- frames ------------------------------------------------------------------------------

    def _garbage(self, why: str) -> None:
        self.stats["garbage"] += 1
        self.last_garbage = why

    def _handle(self, msg: can.Message, now: float) -> None:
        self.stats["rx"] += 1
        if not (msg.is_extended_id or msg.is_error_frame or self.proto.is_mine(msg)):
            self.stats["other_node"] += 1  # a standard frame in another node's id block
            return
        try:
            name, sig = self.proto.decode(msg, sender="Host")
        except InvalidFrame as exc:
            self._garbage(str(exc))
            return
        handler = getattr(self, "_on_" + name)
        handler(sig, msg, now)

    def _on_HostHeartbeat(self, sig, msg, now) -> None:  # noqa: N802 - DBC names
        self._host_seen = now

    def _on_Estop(self, sig, msg, now) -> None:  # noqa: N802
        was = self._estop
        self._estop = True
        self._cmd = None
        if not was:
            log.warning("node %d: e-stop", self.node_id)
            self._heartbeat(now)

    def _on_ClearFaults(self, sig, msg, now) -> None:  # noqa: N802
        if self._estop or self._robot_fault:
            self._estop = False
            self._robot_fault = False
            self._cmd = None
            self._heartbeat(now)

    def _on_MotorCmd(self, sig, msg, now) -> None:  # noqa: N802
        motor, seq, speed = int(sig["Motor"]), int(sig["Seq"]), int(sig["Speed"])
        if speed and not self._speed.supported:
            self._garbage("MotorCmd.Speed: this robot has no speed control")
            return
        if self.mode == "realtime":
            if self._blocked():
                self.stats["refused"] += 1
                return
            self._cmd = (motor, speed, seq)
            self._cmd_time = now
            return
        # lockstep: one new Seq = one control period
        if seq == self._last_step_seq:
            self.stats["duplicates"] += 1
            if not self._blocked():
                self._cmd_time = now
            self._publish(self._echo)
            return
        self._last_step_seq = seq
        if self._blocked():
            self.stats["refused"] += 1
            motor, speed = 0, 0
        else:
            self._cmd = (motor, speed, seq)
            self._cmd_time = now
        self._step(motor, speed, seq)

    def _on_Reset(self, sig, msg, now) -> None:  # noqa: N802
        seq = int(sig["Seq"])
        if seq == self._last_reset_seq:
            self.stats["duplicates"] += 1
            self._publish(self._echo)
            return
        self._last_reset_seq = seq
        try:
            self._obs = self.robot.reset(int(sig["Seed"]) if sig["HasSeed"] else None)
        except Exception as exc:
            self._robot_error(exc)
            return
        self._cmd = None
        self._applied = 0
        self._last_step_seq = None
        self._runtime.reset()
        self._publish(seq)

    def _on_Sync(self, sig, msg, now) -> None:  # noqa: N802
        self._publish(int(sig["Seq"]))

    def _on_Reward(self, sig, msg, now) -> None:  # noqa: N802
        try:
            outcome = self._runtime.reward(
                int(sig["Seq"]), int(sig["Module"]), int(sig["Count"]), float(sig["Payoff"])
            )
        except RewardRefused as exc:
            self._garbage(str(exc))
            return
        if outcome is RewardOutcome.REPEATED:
            self.stats["duplicates"] += 1
        elif outcome is RewardOutcome.GIVEN:
            self.stats["rewards"] += 1

    def _on_OnboardControl(self, sig, msg, now) -> None:  # noqa: N802
        self._runtime.control(bool(sig["Enable"]), bool(sig["Learning"]), int(sig["Seed"]))

    def _on_Decide(self, sig, msg, now) -> None:  # noqa: N802
        seq = int(sig["Seq"])
        d = self._runtime.decide(seq, self._obs.messages)
        if d.repeated:
            self.stats["duplicates"] += 1
        elif d.status == DECIDE_OK:
            self.stats["decisions"] += 1
        self._send(self.proto.encode("Decision", Seq=seq, Motor=d.motor, Status=d.status))

    def _on_DeployBegin(self, sig, msg, now) -> None:  # noqa: N802
        self._receiver.begin(int(sig["Size"]), int(sig["Crc"]), now)

    def _on_IsoTpToRobot(self, sig, msg, now) -> None:  # noqa: N802
        if not self._receiver.feed(msg):
            self._garbage("IsoTpToRobot without a DeployBegin")

    def _deployed(self, verdict: Verdict) -> None:
        """Count the receiver's verdict on a transfer (just before it replies)."""
        if verdict.accepted:
            self.stats["deploys_ok"] += 1
            return
        self.stats["deploys_rejected"] += 1
        self.last_deploy_error = f"{verdict.reason}: {verdict.text}"
        log.warning(
            "node %d: rule set rejected: %s: %s", self.node_id, verdict.reason, verdict.text
        )

    # -- stepping and publishing -------------------------------------------------------------

    def _robot_error(self, exc: Exception) -> None:
        log.error("node %d: robot error, motors stopped: %s", self.node_id, exc)
        self._robot_fault = True
        self._cmd = None

    def _step(self, motor: int, speed: int, seq: int) -> None:
        t = time.monotonic()
        try:
            self._speed.apply(speed)
            obs = self.robot.step(motor)
        except Exception as exc:
            self._robot_error(exc)
            motor = 0
        else:
            self._obs = obs
            self.stats["steps"] += 1
        self._applied = motor
        self._trace.append((t, self._obs.cycle, motor, self._state_code(t)))
        self._publish(seq)

    def _publish(self, seq: int) -> None:
        obs = self._obs
        if obs is None:
            return
        self._echo = seq
        p = self.proto
        for name, frame in RAW_FRAMES.items():
            if name in obs.raw:
                d = [min(max(float(v), 0.0), RAW_MAX[name]) for v in obs.raw[name]]
                self._send(p.encode(frame, **dict(zip(SIDES, d, strict=False))))
        msgs = obs.messages
        sig: dict[str, int] = {}
        present = 0
        for i, (name, signal, _bits) in enumerate(MODALITIES):
            if name in msgs:
                sig[signal] = int(msgs[name])
                present |= 1 << i
            else:
                sig[signal] = 0
        sig["Present"] = present
        sig["Cycle8"] = obs.cycle & 0xFF
        self._send(p.encode("SensorMsgs", **sig))
        internal = obs.internal
        self._send(
            p.encode(
                "CycleStatus",
                Cycle=obs.cycle & 0xFFFFFFFF,
                Seq=seq,
                Motor=self._applied,
                State=self._state_code(time.monotonic()),
                Onboard=int(self._runtime.enabled),
                HasInternal=int("hunger" in internal),
                Hungry=int(bool(internal.get("hungry", 0))),
                Hunger=min(max(float(internal.get("hunger", 0.0)), 0.0), 1.0),
            )
        )
