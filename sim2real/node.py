"""``RobotNode``: the robot's firmware twin, serving a ``RobotInterface`` over CAN.

The node runs in one background thread (:meth:`RobotNode.start`, :meth:`RobotNode.stop`)
that owns the bus: it reads every frame, applies motor commands to the robot, publishes the
robot's observation (``RawUs``, ``RawIr``, ``SensorMsgs``, then ``CycleStatus`` closing the
publication) and sends a ``Heartbeat`` every 100 ms, like an ODrive axis.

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
  ``stats["garbage"]`` and ignored; frames for other node ids in ``stats["other_node"]``;
- a bus error (``can.CanError`` from send or receive) puts the node into ``fault``
  (``bus_error``) with the motors stopped; it recovers by itself when the bus works again
  (back to ``ready``, motors stopped until the next command). An exception from the robot
  is a latched ``robot_error`` fault (cleared by ``ClearFaults``).

**Rule sets**: ``DeployBegin`` then the binary over ISO-TP; the node checks version, sizes
and CRC, rebuilds the controller (:mod:`sim2real.onboard`) and only then swaps it in (the
old one stays active until the new one is verified), and answers ``DeployResult``.
``OnboardControl`` starts onboard execution (learning frozen or on); ``Decide`` asks the
onboard rule set for a motor message, ``Reward`` gives it the trainer's payoff.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
import zlib
from collections import deque
from typing import Any

import can

from robot.interface import Observation, RobotInterface
from sim2real.onboard import UnsupportedRuleset, build_controller, module_names
from sim2real.packing import MAX_BINARY_SIZE, PackError, unpack_ruleset
from sim2real.protocol import (
    ALL_MODULES,
    ESTOP,
    FAULT,
    FAULT_BUS,
    FAULT_NAMES,
    FAULT_NONE,
    FAULT_ROBOT,
    INIT,
    MODALITIES,
    READY,
    RUNNING,
    STATE_NAMES,
    InvalidFrame,
    Protocol,
    reason_code,
)
from sim2real.transport import IsoTpLink

log = logging.getLogger(__name__)

#: Timing modes of the node.
MODES = ("realtime", "lockstep")
#: Decision status codes (``Decision.Status``).
DECIDE_OK, DECIDE_NO_RULESET, DECIDE_OFF, DECIDE_ERROR = range(4)
#: The host counts as alive while its heartbeat came within this many seconds (LeKiwi: 0.5 s).
HOST_ALIVE_S = 0.5
_US_MAX, _IR_MAX = 65.535, 6.5535


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TypeError(f"{name} must be a finite number of seconds, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0 seconds, got {value}")
    return float(value)


class _Speed:
    """Applies ``MotorCmd.Speed`` (mm/s, 0 = the robot's own speed) to the served robot.

    A ``SimRobot`` reads its speed from ``config.robot.speed`` at every step, so the node
    swaps in a config with that speed; any other robot needs a ``set_speed(m_per_s)`` method.
    """

    def __init__(self, robot: RobotInterface):
        self.robot = robot
        cfg = getattr(robot, "config", None)
        self._sim = dataclasses.is_dataclass(cfg) and hasattr(getattr(cfg, "robot", None), "speed")
        self._base_cfg = cfg
        self._current = 0

    @property
    def supported(self) -> bool:
        return self._sim or callable(getattr(self.robot, "set_speed", None))

    def apply(self, mm_s: int) -> None:
        if mm_s == self._current:
            return
        if self._sim:
            cfg = self._base_cfg
            if mm_s:
                cfg = dataclasses.replace(
                    cfg, robot=dataclasses.replace(cfg.robot, speed=mm_s / 1000)
                )
            self.robot.config = cfg  # type: ignore[attr-defined]
        else:
            base = getattr(self.robot, "default_speed", None)
            self.robot.set_speed(mm_s / 1000 if mm_s else base)  # type: ignore[attr-defined]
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
        self.deploy_timeout_s = _positive("deploy_timeout_s", deploy_timeout_s)
        if not isinstance(max_ruleset_bytes, int) or not 1 <= max_ruleset_bytes <= MAX_BINARY_SIZE:
            raise ValueError(
                f"max_ruleset_bytes must be 1..{MAX_BINARY_SIZE}, got {max_ruleset_bytes!r}"
            )
        self.max_ruleset_bytes = max_ruleset_bytes
        self._speed = _Speed(robot)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._started = False
        self.stats: dict[str, int] = {
            k: 0
            for k in (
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
        }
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
        self._obs: Observation | None = None
        self._applied = 0
        self._echo = 0
        self._last_step_seq: int | None = None
        self._last_reset_seq: int | None = None
        self._last_decide: tuple[int, int, int] | None = None
        self._rewards: dict[int, dict[int, float]] = {}
        self._rewarded: deque[int] = deque(maxlen=8)
        # rule sets
        self._ruleset: dict[str, Any] | None = None
        self._ruleset_crc = 0
        self._ctrl: Any = None
        self._onboard = False
        self._learning = False
        self._seed = 0
        self._xfer: dict[str, Any] | None = None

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
        known = {name: bits for name, _sig, bits in MODALITIES}
        for name, width in obs.widths.items():
            if name not in known:
                raise ValueError(
                    f"the robot reports modality {name!r}, which robot.dbc's SensorMsgs does not "
                    f"carry (it has {', '.join(known)})"
                )
            if width != known[name]:
                raise ValueError(
                    f"modality {name!r} has {width} bits; SensorMsgs carries {known[name]}"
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
        return self._ruleset

    @property
    def active_crc(self) -> int:
        """CRC-32 of the active rule set's binary transfer (0 when none)."""
        return self._ruleset_crc

    @property
    def onboard(self) -> bool:
        """Whether onboard execution is enabled."""
        return self._onboard

    @property
    def controller(self) -> Any:
        """The onboard controller built from the active rule set (None when none)."""
        return self._ctrl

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
            if self._xfer is not None:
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
            if self._xfer is not None:
                self._deploy_process(now)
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
        msg = self.proto.encode(
            "Heartbeat",
            State=self._state_code(now),
            FaultCode=self._fault_code(),
            Counter=self._hb_counter,
            Lockstep=int(self.mode == "lockstep"),
            RulesetLoaded=int(self._ruleset is not None),
            Onboard=int(self._onboard),
            Learning=int(self._learning),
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
        if (
            not msg.is_extended_id
            and not msg.is_error_frame
            and msg.arbitration_id <= 0x7FF
            and (msg.arbitration_id >> 5) != self.node_id
        ):
            self.stats["other_node"] += 1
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
        self._last_decide = None
        self._rewards.clear()
        if self._ctrl is not None:
            self._ctrl.reset()
        self._publish(seq)

    def _on_Sync(self, sig, msg, now) -> None:  # noqa: N802
        self._publish(int(sig["Seq"]))

    def _on_Reward(self, sig, msg, now) -> None:  # noqa: N802
        seq, module, count = int(sig["Seq"]), int(sig["Module"]), int(sig["Count"])
        if seq in self._rewarded:
            self.stats["duplicates"] += 1
            return
        if self._ctrl is None or not self._onboard:
            self._garbage("Reward: onboard execution is off")
            return
        names = module_names(self._ruleset or {"modules": {}})
        if module != ALL_MODULES and module >= len(names):
            self._garbage(f"Reward.Module={module}: the rule set has {len(names)} modules")
            return
        parts = self._rewards.setdefault(seq, {})
        parts[module] = float(sig["Payoff"])
        if len(parts) < count:
            return
        del self._rewards[seq]
        self._rewarded.append(seq)
        for old in [s for s in self._rewards if s != seq]:
            del self._rewards[old]  # parts of older cycles that never completed
        if ALL_MODULES in parts:
            payoff: Any = parts[ALL_MODULES]
        else:
            payoff = {names[i]: p for i, p in parts.items()}
        try:
            self._ctrl.reward(payoff)
        except Exception as exc:
            log.warning("node %d: onboard reward failed: %s", self.node_id, exc)
            return
        self.stats["rewards"] += 1

    def _on_OnboardControl(self, sig, msg, now) -> None:  # noqa: N802
        enable, seed = bool(sig["Enable"]), int(sig["Seed"])
        restart = enable and (not self._onboard or seed != self._seed)
        self._onboard = enable
        self._learning = bool(sig["Learning"])
        self._seed = seed
        if restart and self._ruleset is not None:
            # (re)start from the deployed rules; only the learning flag changes otherwise
            self._ctrl = build_controller(self._ruleset, seed)
            self._last_decide = None
            self._rewards.clear()
            self._rewarded.clear()
        if self._ctrl is not None:
            self._ctrl.learning = self._learning

    def _on_Decide(self, sig, msg, now) -> None:  # noqa: N802
        seq = int(sig["Seq"])
        last = self._last_decide
        if last is not None and last[0] == seq:
            self.stats["duplicates"] += 1
            motor, status = last[1], last[2]
        else:
            motor, status = 0, DECIDE_OK
            if self._ctrl is None:
                status = DECIDE_NO_RULESET
            elif not self._onboard:
                status = DECIDE_OFF
            else:
                try:
                    motor = int(self._ctrl.act(self._obs.messages))
                    self.stats["decisions"] += 1
                except Exception as exc:
                    log.warning("node %d: onboard decision failed: %s", self.node_id, exc)
                    status = DECIDE_ERROR
            self._last_decide = (seq, motor, status)
        self._send(self.proto.encode("Decision", Seq=seq, Motor=motor, Status=status))

    def _on_DeployBegin(self, sig, msg, now) -> None:  # noqa: N802
        size, crc = int(sig["Size"]), int(sig["Crc"])
        if size > self.max_ruleset_bytes:
            self._deploy_reply(
                False,
                "too_large",
                min(size, 0xFFFF),
                crc,
                f"{size} bytes announced, the node takes at most {self.max_ruleset_bytes}",
            )
            return
        self._xfer = {
            "size": size,
            "crc": crc,
            "deadline": now + self.deploy_timeout_s,
            "link": IsoTpLink(self.proto, "robot", self._send),
        }

    def _on_IsoTpToRobot(self, sig, msg, now) -> None:  # noqa: N802
        if self._xfer is None:
            self._garbage("IsoTpToRobot without a DeployBegin")
            return
        self._xfer["link"].feed(msg)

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
        raw = obs.raw
        if "us" in raw:
            us = [min(max(float(v), 0.0), _US_MAX) for v in raw["us"]]
            self._send(p.encode("RawUs", North=us[0], East=us[1], South=us[2], West=us[3]))
        if "ir" in raw:
            ir = [min(max(float(v), 0.0), _IR_MAX) for v in raw["ir"]]
            self._send(p.encode("RawIr", North=ir[0], East=ir[1], South=ir[2], West=ir[3]))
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
                Onboard=int(self._onboard),
                HasInternal=int("hunger" in internal),
                Hungry=int(bool(internal.get("hungry", 0))),
                Hunger=min(max(float(internal.get("hunger", 0.0)), 0.0), 1.0),
            )
        )

    # -- rule-set transfer -------------------------------------------------------------------

    def _deploy_reply(self, ok: bool, reason: str, detail: int, crc: int, text: str) -> None:
        if ok:
            self.stats["deploys_ok"] += 1
        else:
            self.stats["deploys_rejected"] += 1
            self.last_deploy_error = f"{reason}: {text}"
            log.warning("node %d: rule set rejected: %s: %s", self.node_id, reason, text)
        self._send(
            self.proto.encode(
                "DeployResult",
                Accepted=int(ok),
                Reason=reason_code(reason),
                Detail=min(max(int(detail), 0), 0xFFFF),
                Crc=crc,
            )
        )

    def _deploy_process(self, now: float) -> None:
        x = self._xfer
        link: IsoTpLink = x["link"]
        link.process()
        payload = link.received()
        if payload is not None:
            self._xfer = None
            self._deploy_check(payload, x["size"], x["crc"])
            return
        if link.errors and not link.stack.is_rx_active():
            self._xfer = None
            err = link.errors[-1]
            reason = "transfer_timeout" if "timed out" in str(err).lower() else "transport_error"
            self._deploy_reply(False, reason, link.bytes_received, x["crc"], str(err))
            return
        if now > x["deadline"]:
            self._xfer = None
            got = link.bytes_received
            self._deploy_reply(
                False,
                "transfer_timeout",
                got,
                x["crc"],
                f"received {got} of {x['size']} bytes in {self.deploy_timeout_s:g} s",
            )

    def _deploy_check(self, payload: bytes, size: int, crc: int) -> None:
        got_crc = zlib.crc32(payload)
        if len(payload) != size or got_crc != crc:
            self._deploy_reply(
                False,
                "transfer_mismatch",
                len(payload),
                crc,
                f"announced {size} bytes CRC 0x{crc:08x}, received {len(payload)} bytes "
                f"CRC 0x{got_crc:08x}",
            )
            return
        try:
            rs = unpack_ruleset(payload)
        except PackError as exc:
            self._deploy_reply(False, exc.reason, exc.detail, crc, str(exc))
            return
        try:
            ctrl = build_controller(rs, self._seed)
        except UnsupportedRuleset as exc:
            self._deploy_reply(False, "unsupported_architecture", 0, crc, str(exc))
            return
        except ValueError as exc:
            self._deploy_reply(False, "invalid_ruleset", 0, crc, str(exc))
            return
        ctrl.learning = self._learning
        # verified: swap in atomically (one reference assignment each, in the node's thread)
        self._ctrl = ctrl
        self._ruleset = rs
        self._ruleset_crc = crc
        self._last_decide = None
        self._rewards.clear()
        self._deploy_reply(True, "ok", len(payload) & 0xFFFF, crc, "")
