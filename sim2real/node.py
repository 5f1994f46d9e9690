"""``RobotNode``: the robot's firmware twin, serving a ``RobotInterface`` over CAN.

The node runs a loop thread (:meth:`RobotNode.start`, :meth:`RobotNode.stop`) that owns
the bus: it reads every frame, applies motor commands to the robot, publishes the robot's
observation (``RawUs``, ``RawIr``, ``SensorMsgs``, then ``CycleStatus`` closing the
publication) and sends a ``Heartbeat`` every 100 ms, like an ODrive axis. The rule-set
transfer is its :class:`~sim2real.receiver.DeployReceiver`'s, the rule set running onboard
its :class:`~sim2real.onboard.OnboardRuntime`'s; the node decodes their frames and calls them
from its loop thread. Whatever may take long runs on the node's **worker thread**, off the
loop: checking a received rule set (unpacking, CRC, building its controller), rebuilding the
controller for ``OnboardControl``, and at start a warm-up (:func:`~sim2real.onboard.warm_up`:
numba's kernels are compiled or loaded then, not on the first ``Decide``). The outcome comes
back to the loop thread, which swaps it in whole; so ``Estop`` is acted on and heartbeats go
out on time whatever the worker does, and ``Decide`` answers ``busy`` until a rebuilt
controller is in.

**Timing modes** (``mode=``):

- ``"realtime"``: firmware on the wall clock. Every control period the node applies the
  latest motor command (or "stay"), steps the robot once and publishes; a command's ``Seq``
  is echoed in the first publication after it was applied.
- ``"lockstep"``: the simulation advances exactly one control period per *new* motor command
  (a new ``Seq``), then publishes; a repeated ``Seq`` (a retransmission after a lost frame)
  only republishes the last observation, so lost frames never change the trajectory.

**Autonomous onboard execution** (``AutonomousControl`` ``Enable=1``, realtime mode only):
every control period, on the node's own clock, the onboard rule set decides from the node's
latest publication (the observation it last sent), the node announces the decision (a
``Decision`` frame whose ``Seq`` the node counts itself, 1, 2, ... from the switch on), applies
its motor message for that period (the robot's own speed), steps the robot and publishes,
with that ``Seq`` echoed in ``CycleStatus``. A decision whose status is not ``ok`` (no rule
set, onboard off, ``busy`` while the controller is rebuilt, ``error``) is announced too, and
the motors stay stopped that period. Each ``AutonomousControl`` is answered by
``AutonomousResult``; in lockstep, where the host's commands are the node's clock, and in
e-stop or a fault it is refused (``Reason`` ``lockstep``, ``stopped``; counted in
``stats["refused"]``). Meanwhile the host only observes: ``MotorCmd`` is refused (counted in
``stats["refused"]``, never applied) and ``Decide`` is answered with status ``autonomous``
(counted there too); a ``Reward`` is taken only for the node's latest decision (its ``Seq``,
status ``ok``), since the controller's payoff goes to the decision just made: one for an
older ``Seq`` came too late and is counted in ``stats["late_rewards"]``. The node's own
decisions feed the motor watchdog. ``Estop`` and every fault (robot, internal, bus) end
autonomous execution at once: after ``ClearFaults`` the host switches it on again, as a stop
never resumes by itself. The host's heartbeat is not needed
(a robot that decides by itself goes on without a host; ``Estop`` stops it).
``Heartbeat.Autonomous`` tells the host whether the node decides by itself. A control period
that starts a whole period or more late (the loop was held up) counts the periods it missed
in ``stats["overruns"]``, in either mode.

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
  is a latched ``robot_error`` fault (cleared by ``ClearFaults``);
- an internal error -- any exception from the node's own code or the onboard controller
  (deciding, rewarding, building) other than a documented refusal of a rule set -- is a
  latched ``internal_error`` fault: the motors stop, an immediate heartbeat reports it, the
  loop goes on (heartbeats, ``Estop``, publications) until ``ClearFaults`` clears it. A
  rule set whose checks raise such an exception is refused (``DeployResult`` reason
  ``internal_error``); the last error is :attr:`RobotNode.error`.

**Speed**: ``MotorCmd.Speed`` (mm/s, 0 = the robot's own speed) goes to the robot's
``set_speed(m_per_s | None)``; a robot without ``set_speed`` has no speed control, and a
command with a speed is garbage to it.

**Rule sets**: ``DeployBegin`` (answered ``DeployReady``, or refused at once with a
``DeployResult``: too large, zero bytes, or ``busy`` while another transfer is in progress)
then the binary over ISO-TP; the worker checks version, sizes and CRC and builds the
controller, and only then is it swapped in (the old one stays active until the new one is
verified), answered by ``DeployResult``.
``OnboardControl`` starts onboard execution (learning frozen or on); ``Decide`` asks the
onboard rule set for a motor message, ``Reward`` gives it the trainer's payoff.
"""

from __future__ import annotations

import logging
import math
import queue
import struct
import threading
import time
import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can

from contract import MODALITY_WIDTHS
from robot.interface import Observation, RobotInterface
from sim2real.onboard import Done, OnboardRuntime, RewardOutcome, RewardRefused, warm_up
from sim2real.packing import MAX_BINARY_SIZE, BinaryTooLarge
from sim2real.protocol import (
    AUTONOMOUS_REASONS,
    DECIDE_AUTONOMOUS,
    DECIDE_OK,
    ESTOP,
    FAULT,
    FAULT_BUS,
    FAULT_INTERNAL,
    FAULT_NAMES,
    FAULT_NONE,
    FAULT_ROBOT,
    INIT,
    MODALITIES,
    PULL_REASONS,
    RAW_FRAMES,
    RAW_MAX,
    READY,
    REASONS,
    RUNNING,
    SIDES,
    STATE_NAMES,
    InvalidFrame,
    Protocol,
)
from sim2real.receiver import DeployReceiver, Verdict
from sim2real.transport import IsoTpLink, transfer_allowance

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
    "pulls_ok",
    "pulls_refused",
    "decisions",
    "rewards",
    "internal_errors",
    "autonomous_periods",
    "late_rewards",
    "overruns",
)
#: How long the loop waits for frames at most while the worker or a transfer is busy.
BUSY_POLL_S = 0.005
#: ISO-TP flow-control frames (PCI high nibble 3): what the host sends back during a pull.
_FLOW_CONTROL = 0x3


@dataclass
class _Pull:
    """A pull in progress: the node's current rule set going to the host over ISO-TP."""

    link: IsoTpLink
    size: int
    crc: int
    deadline: float


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TypeError(f"{name} must be a finite number of seconds, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0 seconds, got {value}")
    return float(value)


#: The widest hunger message (``sensors.hunger_bits``) CycleStatus carries.
HUNGER_BITS_MAX = 3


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


class _Worker:
    """The node's worker thread: runs jobs off the loop; their outcomes go back to the loop
    thread (:meth:`collect`), one job at a time in the order submitted."""

    def __init__(self, name: str):
        self._jobs: queue.SimpleQueue[tuple[Callable[[], Any], Done] | None] = queue.SimpleQueue()
        self._done: deque[tuple[Done, Any, BaseException | None]] = deque()
        self._pending = 0  # submitted and not yet collected (the loop thread's count)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    @property
    def pending(self) -> int:
        """Jobs submitted whose outcome the loop has not collected yet."""
        return self._pending

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def start(self) -> None:
        self._thread.start()

    def submit(self, job: Callable[[], Any], done: Done) -> None:
        """Run ``job()`` on the worker; ``done(result, exc)`` is called by :meth:`collect`."""
        self._pending += 1
        self._jobs.put((job, done))

    def _run(self) -> None:
        while True:
            item = self._jobs.get()
            if item is None:
                return
            job, done = item
            try:
                result, exc = job(), None
            except BaseException as e:  # noqa: BLE001 - every outcome goes back to the loop
                result, exc = None, e
            self._done.append((done, result, exc))
            del item, job, done, result, exc

    def collect(self) -> None:
        """On the loop thread: hand every finished job's outcome to its ``done``."""
        while self._done:
            done, result, exc = self._done.popleft()
            self._pending -= 1
            done(result, exc)

    def stop(self, timeout: float) -> None:
        """Let the job under way finish (up to ``timeout``), run no more, end the thread."""
        self._jobs.put(None)
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(max(timeout, 0.0))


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
        deploy_timeout_s: A rule-set transfer must complete within this time, plus
            :func:`~sim2real.transport.transfer_allowance` of its size (0.1 s per kB).
        max_ruleset_bytes: The largest rule-set binary the node accepts (its memory).
        trace_len: How many control periods :meth:`trace` keeps.
        engine: What runs a deployed rule set: ``python`` (the learners under the onboard
            semantics) or ``firmware`` (the C runtime of ``firmware/``, frozen).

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
        engine: str = "python",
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
        self._worker = _Worker(f"RobotNode-{node_id}-worker")
        self._runtime = OnboardRuntime(self._worker.submit, self._onboard_error, engine)
        self._receiver = DeployReceiver(
            self.proto,
            self._send,
            self._runtime,
            self._deployed,
            timeout_s=_positive("deploy_timeout_s", deploy_timeout_s),
            max_bytes=max_ruleset_bytes,
            submit=self._worker.submit,
            on_error=self._internal_error,
        )
        self._pull: _Pull | None = None
        self._pull_timeout_s = _positive("deploy_timeout_s", deploy_timeout_s)
        self._begin_id = self.proto.frame_id("DeployBegin")
        self._isotp_id = self.proto.frame_id("IsoTpToRobot")
        self._speed = _Speed(robot)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._started = False
        self.stats: dict[str, int] = dict.fromkeys(STATS, 0)
        self._trace: deque[tuple[float, int, int, int]] = deque(maxlen=trace_len)
        self.last_garbage: str = ""
        self.last_deploy_error: str = ""
        #: The last internal error (None while there was none); its text in ``last_error``.
        self.error: BaseException | None = None
        self.last_error: str = ""
        #: Seconds the start-up warm-up took (None until it is done).
        self.warm_up_s: float | None = None
        # safety state (owned by the node thread)
        self._estop = False
        self._robot_fault = False
        self._internal_fault = False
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
        # autonomous onboard execution (the node's own decisions, numbered by _auto_seq)
        self._autonomous = False
        self._auto_seq = 0
        self._auto_decided: int | None = None  # the Seq of the latest ok decision, if any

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
            if name == "hunger":  # a motivation message: CycleStatus carries it
                if not 1 <= width <= HUNGER_BITS_MAX:
                    raise ValueError(
                        f"the hunger message has {width} bits; CycleStatus carries 1 to "
                        f"{HUNGER_BITS_MAX} (use --set sensors.hunger_bits=2)"
                    )
                continue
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
        self._receiver.sends = dict(obs.widths)  # a rule set must read what the robot sends
        self._started = True
        self._worker.start()
        self._worker.submit(warm_up, self._warmed)
        self._thread = threading.Thread(
            target=self._main, name=f"RobotNode-{self.node_id}", daemon=True
        )
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving (the robot's motors are left stopped), then the worker (a job under way
        finishes first, within ``timeout``). Safe to call twice."""
        end = time.monotonic() + timeout
        self._stop.set()
        t = self._thread
        if t is not None and t.is_alive() and t is not threading.current_thread():
            t.join(timeout)
        if self._started:
            self._worker.stop(end - time.monotonic())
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
    def busy(self) -> bool:
        """Whether the worker has work under way (a rule set being checked, a controller
        being built, the warm-up) or a transfer is being received."""
        return self._worker.pending > 0 or self._receiver.busy

    @property
    def deploy_phase(self) -> str:
        """Where the rule-set transfer stands: ``idle``, ``receiving`` (the bytes are coming)
        or ``checking`` (the worker unpacks and builds it)."""
        return self._receiver.phase

    @property
    def state(self) -> str:
        """``init``, ``ready``, ``running``, ``fault`` or ``estop`` (``fault`` too when the
        loop thread died, which only a bug would do)."""
        if self._died():
            return STATE_NAMES[FAULT]
        return STATE_NAMES[self._state_code(time.monotonic())]

    @property
    def fault(self) -> str:
        """``none``, ``bus_error``, ``robot_error`` or ``internal_error``."""
        if self._died():
            return FAULT_NAMES[FAULT_INTERNAL]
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
    def autonomous(self) -> bool:
        """Whether the node decides by itself every control period (``AutonomousControl``)."""
        return self._autonomous

    @property
    def controller(self) -> Any:
        """The onboard controller built from the active rule set (None when none)."""
        return self._runtime.controller

    def trace(self) -> list[tuple[float, int, int, int]]:
        """The last control periods: ``(time.monotonic(), cycle, motor applied, state)``."""
        return list(self._trace)

    # -- state -------------------------------------------------------------------------------

    def _died(self) -> bool:
        t = self._thread
        return t is not None and not t.is_alive() and not self._stop.is_set()

    def _fault_code(self) -> int:
        if self._internal_fault:
            return FAULT_INTERNAL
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
        if self._robot_fault or self._internal_fault or self._bus_fault:
            return FAULT
        if self._cmd is not None and now - self._cmd_time <= self.watchdog_s:
            return RUNNING
        return READY

    def _blocked(self) -> bool:
        return self._estop or self._robot_fault or self._internal_fault or self._bus_fault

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
        except Exception as exc:
            self._internal_error("receive", exc)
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
        self._end_autonomous("bus error")

    # -- main loop ---------------------------------------------------------------------------

    def _main(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # pragma: no cover - the guards below catch everything
            self.error = exc
            self._internal_fault = True
            self._cmd = None
            log.exception("node %d: loop stopped by an error", self.node_id)

    def _guarded(self, what: str, fn: Callable[..., object], *args: Any) -> None:
        """``fn(*args)``; an exception is an internal error (the loop goes on)."""
        try:
            fn(*args)
        except Exception as exc:
            self._internal_error(what, exc)

    def _loop(self) -> None:
        mono = time.monotonic
        realtime = self.mode == "realtime"
        now = mono()
        next_tick = now + self.period_s
        next_hb = now
        self._guarded("publish", self._publish, 0)
        while not self._stop.is_set():
            now = mono()
            deadline = min(next_hb, next_tick) if realtime else next_hb
            if self._receiver.busy or self._worker.pending or self._pull is not None:
                deadline = min(deadline, now + BUSY_POLL_S)
            msg = self._recv(min(max(deadline - now, 0.0), 0.05))
            due = min(next_hb, next_tick) if realtime else next_hb
            n = 0
            while msg is not None:
                t = mono()
                self._guarded("frame", self._handle, msg, t)
                n += 1
                if n >= 256 or t >= due:  # a burst of frames waits for the period's duties
                    break
                msg = self._recv(0.0)
            now = mono()
            self._guarded("loop", self._housekeeping, now)
            if now >= next_hb:  # before the step: the robot's work never delays it
                self._guarded("heartbeat", self._heartbeat, now)
                next_hb += self.heartbeat_s
                if next_hb < now:
                    next_hb = now + self.heartbeat_s
            if realtime and now >= next_tick:
                late = now - next_tick
                if late >= self.period_s:  # the loop was held up: whole periods were missed
                    self.stats["overruns"] += int(late // self.period_s)
                self._guarded("step", self._tick)
                next_tick += self.period_s
                if next_tick < now:
                    next_tick = now + self.period_s

    def _housekeeping(self, now: float) -> None:
        """The watchdog, the worker's finished jobs, the transfer in progress."""
        if self._cmd is not None and now - self._cmd_time > self.watchdog_s:
            self._cmd = None
            self.stats["watchdog_trips"] += 1
        self._worker.collect()
        self._receiver.poll(now)
        if self._pull is not None:
            self._poll_pull(now)

    def _tick(self) -> None:
        """A realtime control period: the latest command (or "stay") for one step."""
        if self._autonomous:
            self._autonomous_tick()
            return
        if self._blocked() or self._cmd is None:
            motor, speed = 0, 0
        else:
            motor, speed = self._cmd[0], self._cmd[1]
        self._step(motor, speed, self._cmd[2] if self._cmd else self._echo)

    def _autonomous_tick(self) -> None:
        """An autonomous control period: the onboard rule set decides from the latest
        publication, the decision is announced, applied for one step and published."""
        seq = (self._auto_seq + 1) & 0xFF
        self._auto_seq = seq
        self.stats["autonomous_periods"] += 1
        d = self._runtime.decide(seq, self._obs.messages)
        ok = d.status == DECIDE_OK
        if ok:
            self.stats["decisions"] += 1
        if ok and not self._blocked():
            motor = d.motor
            self._cmd = (motor, 0, seq)  # the node's own command feeds the watchdog
            self._cmd_time = time.monotonic()
            self._auto_decided = seq
        else:  # no decision (or the decision faulted the node): the motors stay stopped
            motor = 0
            self._cmd = None
            self._auto_decided = None
        self._send(self.proto.encode("Decision", Seq=seq, Motor=motor, Status=d.status))
        self._step(motor, 0, seq)

    def _end_autonomous(self, why: str) -> None:
        """Autonomous execution ends (e-stop, a fault): the host must switch it on again."""
        if self._autonomous:
            self._autonomous = False
            log.warning("node %d: autonomous execution ended: %s", self.node_id, why)

    def _internal_error(self, what: str, exc: BaseException) -> None:
        """Latch the ``internal_error`` fault: motors stopped, told at once by a heartbeat."""
        self.stats["internal_errors"] += 1
        self.error = exc
        self.last_error = f"{what}: {type(exc).__name__}: {exc}"[:1000]
        first = not self._internal_fault
        self._internal_fault = True
        self._cmd = None
        self._end_autonomous("internal error")
        if first:
            log.error(
                "node %d: internal error in %s, motors stopped: %s", self.node_id, what, exc,
                exc_info=(type(exc), exc, exc.__traceback__),
            )  # fmt: skip
        else:
            log.debug("node %d: internal error in %s: %s", self.node_id, what, exc)
        if first:
            try:
                self._heartbeat(time.monotonic())
            except Exception:  # noqa: BLE001 - already faulted; the loop's next one may go out
                pass

    def _onboard_error(self, what: str, exc: BaseException) -> None:
        self._internal_error(f"onboard {what}", exc)

    def _warmed(self, seconds: Any, exc: BaseException | None) -> None:
        if exc is not None:  # the kernels then load on the first Decide; nothing is unsafe
            log.warning("node %d: warm-up failed: %r", self.node_id, exc)
            return
        self.warm_up_s = float(seconds)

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
            Autonomous=int(self._autonomous),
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
        if (
            msg.arbitration_id == self._isotp_id
            and len(msg.data) == 8
            and not (msg.is_extended_id or msg.is_remote_frame or msg.is_fd or msg.is_error_frame)
        ):  # the bulk of a transfer: every 8 bytes are a valid segment (the DBC's 64 bits)
            self._on_IsoTpToRobot(None, msg, now)
            return
        try:
            name, sig = self.proto.decode(msg, sender="Host")
        except InvalidFrame as exc:
            if not self._announcement(msg, now):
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
        self._end_autonomous("e-stop")
        if not was:
            log.warning("node %d: e-stop", self.node_id)
            self._heartbeat(now)

    def _on_ClearFaults(self, sig, msg, now) -> None:  # noqa: N802
        if self._estop or self._robot_fault or self._internal_fault:
            self._estop = False
            self._robot_fault = False
            self._internal_fault = False
            self._cmd = None
            self._heartbeat(now)

    def _on_MotorCmd(self, sig, msg, now) -> None:  # noqa: N802
        motor, seq, speed = int(sig["Motor"]), int(sig["Seq"]), int(sig["Speed"])
        if speed and not self._speed.supported:
            self._garbage("MotorCmd.Speed: this robot has no speed control")
            return
        if self.mode == "realtime":
            if self._blocked() or self._autonomous:  # autonomous: the node commands itself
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
        if self._autonomous and int(sig["Seq"]) != self._auto_decided:
            self.stats["late_rewards"] += 1  # not the latest decision: it has decided since
            return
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

    def _on_AutonomousControl(self, sig, msg, now) -> None:  # noqa: N802
        enable = bool(sig["Enable"])
        reason = "ok"
        if enable and self.mode != "realtime":
            reason = "lockstep"
        elif enable and self._blocked():
            reason = "stopped"
        if reason != "ok":
            self.stats["refused"] += 1
            log.warning("node %d: autonomous execution refused: %s", self.node_id, reason)
        elif enable and not self._autonomous:
            self._autonomous = True
            self._auto_seq = 0
            self._auto_decided = None
            self._cmd = None  # the host's last command is not applied again
            self._runtime.restart_numbering()
            log.info("node %d: autonomous execution on", self.node_id)
        elif not enable and self._autonomous:
            self._autonomous = False
            self._cmd = None  # motors stopped until the host's next command
            log.info("node %d: autonomous execution off", self.node_id)
        self._send(
            self.proto.encode(
                "AutonomousResult",
                Autonomous=int(self._autonomous),
                Reason=AUTONOMOUS_REASONS[reason],
                Seq=self._auto_seq,
            )
        )

    def _on_Decide(self, sig, msg, now) -> None:  # noqa: N802
        seq = int(sig["Seq"])
        if self._autonomous:  # deciding here would put a decision between the node's own
            self.stats["refused"] += 1
            self._send(self.proto.encode("Decision", Seq=seq, Motor=0, Status=DECIDE_AUTONOMOUS))
            return
        d = self._runtime.decide(seq, self._obs.messages)
        if d.repeated:
            self.stats["duplicates"] += 1
        elif d.status == DECIDE_OK:
            self.stats["decisions"] += 1
        self._send(self.proto.encode("Decision", Seq=seq, Motor=d.motor, Status=d.status))

    def _on_DeployBegin(self, sig, msg, now) -> None:  # noqa: N802
        if self._pull is not None:  # one transfer at a time: the ISO-TP ids are shared
            self.stats["deploys_rejected"] += 1
            self._send(
                self.proto.encode(
                    "DeployResult",
                    Accepted=0,
                    Reason=REASONS["busy"],
                    Detail=min(self._pull.size, 0xFFFF),
                    Crc=int(sig["Crc"]),
                )
            )
            return
        self._receiver.begin(int(sig["Size"]), int(sig["Crc"]), now)

    # -- read-back (pull) --------------------------------------------------------------------

    def _on_PullBegin(self, sig, msg, now) -> None:  # noqa: N802
        """``PullBegin``: send the current rule set (``PullReady``, then the binary over
        ISO-TP on ``IsoTpToHost``), or refuse at once with ``PullResult``."""
        if self._pull is not None or self._receiver.busy:
            size = self._pull.size if self._pull is not None else 0
            self._pull_result("busy", size, 0)
            return
        try:
            blob = self._runtime.current_binary()
        except ValueError as exc:
            log.warning("node %d: pull: the rule set does not pack: %s", self.node_id, exc)
            self._pull_result("too_large" if isinstance(exc, BinaryTooLarge) else "internal_error")
            return
        except Exception as exc:
            self._internal_error("pull", exc)
            self._pull_result("internal_error")
            return
        if blob is None:
            self._pull_result("no_ruleset")
            return
        crc = zlib.crc32(blob)
        link = IsoTpLink(self.proto, "robot", self._send)
        deadline = now + self._pull_timeout_s + transfer_allowance(len(blob))
        self._pull = _Pull(link, len(blob), crc, deadline)
        self._send(self.proto.encode("PullReady", Size=len(blob), Crc=crc))
        link.send(blob)
        self._poll_pull(now)

    def _poll_pull(self, now: float) -> None:
        """Advance the pull in progress; answer ``PullResult`` once it is sent or failed."""
        x = self._pull
        assert x is not None
        try:
            x.link.process()
        except Exception as exc:  # a bug of the ISO-TP stack: end the pull, answer it
            self._pull = None
            self._internal_error("pull", exc)
            self._pull_result("internal_error", x.size, x.crc)
            return
        if x.link.errors:
            self._pull = None
            err = x.link.errors[-1]
            reason = "transfer_timeout" if "timed out" in str(err).lower() else "transport_error"
            self._pull_result(reason, x.size, x.crc)
        elif not x.link.transmitting:
            self._pull = None
            self._pull_result("ok", x.size, x.crc)
        elif now > x.deadline:
            self._pull = None
            self._pull_result("transfer_timeout", x.size, x.crc)

    def _pull_result(self, reason: str, size: int = 0, crc: int = 0) -> None:
        ok = reason == "ok"
        self.stats["pulls_ok" if ok else "pulls_refused"] += 1
        if not ok:
            log.warning("node %d: pull refused: %s", self.node_id, reason)
        self._send(
            self.proto.encode(
                "PullResult",
                Accepted=int(ok),
                Reason=PULL_REASONS[reason],
                Detail=min(size, 0xFFFF),
                Crc=crc,
            )
        )

    def _announcement(self, msg: can.Message, now: float) -> bool:
        """A ``DeployBegin`` whose ``Size`` is outside the DBC's range is still answered (a
        refusal); True when ``msg`` was one."""
        if (
            msg.arbitration_id != self._begin_id
            or len(msg.data) != self.proto.length("DeployBegin")
            or msg.is_remote_frame
            or msg.is_fd
        ):
            return False
        size, crc = struct.unpack_from("<II", bytes(msg.data))
        self._receiver.begin(size, crc, now)
        return True

    def _on_IsoTpToRobot(self, sig, msg, now) -> None:  # noqa: N802
        data = bytes(msg.data)
        if self._pull is not None and data and data[0] >> 4 == _FLOW_CONTROL:
            self._pull.link.feed(msg)  # the host's flow control for the pull
            return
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
        self._end_autonomous("robot error")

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
                HungerBits=obs.widths.get("hunger", 0),
                HungerLevel=obs.messages.get("hunger", 0),
                Hunger=min(max(float(internal.get("hunger", 0.0)), 0.0), 1.0),
            )
        )
