"""The host's side of a node that decides by itself (autonomous onboard execution).

In autonomous execution (``AutonomousControl``, the node's realtime mode) the node decides
every control period on its own clock: it announces each decision (``Decision``, with a
``Seq`` it counts itself), applies it for the period and publishes (``CycleStatus`` echoing
that ``Seq``). The host sends no command; it observes. :class:`NodeDecides` is the host's
controller for that: ``decide`` waits for the node's next own decision and the publication
that closes its period and returns the motor message the node applied; ``reward`` sends the
trainer's payoff for that ``Seq`` (learning on). :meth:`NodeDecides.body` is the body the
episode loop steps: its ``step`` hands back the observation of the period ``decide`` read,
and nothing is sent. So ``animat.runner.run_episode`` judges and records the node's own
periods like any other episode (``animat hil --autonomous``).

:class:`StepCounter` wraps the robot the node serves and counts the steps begun and ended,
so that the host can tell whether the node had begun its next period before the host had
judged one (the task reads the simulator's ground truth, which the node's next step moves).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

from controllers import Decision
from robot.interface import Observation, RobotInterface
from sim2real.can_robot import BUILD_WAIT_S, CanRobot, CanTimeoutError, NodeError, OnboardController
from sim2real.protocol import (
    AUTONOMOUS_REASON_NAMES,
    AUTONOMOUS_REASON_TEXT,
    DECIDE_BUSY,
    DECIDE_OK,
    DECISION_TEXT,
    DECISIONS,
)

_STATUS_TEXT = {code: DECISION_TEXT[name] for name, code in DECISIONS.items()}


class StepCounter(RobotInterface):
    """A robot whose steps are counted: :attr:`begun` before each step, :attr:`ended` after
    it (read from any thread). It forwards everything to ``inner`` and does not close it
    (its owner does).

    Args:
        inner: The robot (a ``SimRobot``); its ``set_speed``, if any, is forwarded.
    """

    def __init__(self, inner: RobotInterface):
        self.inner = inner
        self.control_period = inner.control_period
        self.begun = 0
        self.ended = 0
        self._lock = threading.Lock()
        if callable(getattr(inner, "set_speed", None)):
            self.set_speed = inner.set_speed  # type: ignore[attr-defined]

    def reset(self, seed: int | None = None) -> Observation:
        return self.inner.reset(seed)

    def observe(self) -> Observation:
        return self.inner.observe()

    def step(self, motor: int) -> Observation:
        with self._lock:
            self.begun += 1
        try:
            return self.inner.step(motor)
        finally:
            with self._lock:
                self.ended += 1

    def counts(self) -> tuple[int, int]:
        """``(begun, ended)`` now."""
        with self._lock:
            return self.begun, self.ended

    def _close(self) -> None:
        pass  # the inner robot is its owner's


class NodeDecides(OnboardController):
    """The host's controller of a node that decides by itself: it observes, never commands.

    :meth:`attach` starts onboard execution (``OnboardControl``, as
    :class:`~sim2real.can_robot.OnboardController` does); autonomous execution
    (``AutonomousControl``) starts with the body's first :meth:`~RobotInterface.observe`,
    timed just after a publication so that the node's first own step is about a period
    away. Periods whose decision is ``busy`` (the node still builds its controller) before
    the first decision are skipped (up to :data:`~sim2real.can_robot.BUILD_WAIT_S`); any
    other status but ``ok`` is a :class:`~sim2real.can_robot.NodeError`, and so is the node
    leaving autonomous execution (e-stop, a fault: its heartbeat says so).

    Args:
        learning, seed, modules: As for :class:`~sim2real.can_robot.OnboardController`.
        counter: The :class:`StepCounter` the node steps, if any: periods the node began
            before the host had judged the previous one are counted (``late_judgements``).
        timeout_s: Longest wait for a frame of the next period.

    Attributes:
        counts: ``observed`` periods, ``unobserved`` ones (a gap in the node's ``Seq``),
            ``busy`` periods skipped at the start, ``late_judgements``, ``rewards_sent``.
        seq: The ``Seq`` of the last period observed (None before the first).
    """

    name = "onboard"

    def __init__(
        self,
        *,
        learning: bool = False,
        seed: int = 0,
        modules: Sequence[str] = (),
        counter: StepCounter | None = None,
        timeout_s: float = 2.0,
    ):
        super().__init__(learning=learning, seed=seed, modules=modules)
        self.counter = counter
        self.timeout_s = float(timeout_s)
        self.on = False
        self.seq: int | None = None
        self.counts = {
            "observed": 0,
            "unobserved": 0,
            "busy": 0,
            "late_judgements": 0,
            "rewards_sent": 0,
        }
        self._last_pub: Observation | None = None  # the latest publication received
        self._pending: Observation | None = None  # the period decide read, for step
        self._applied = 0
        self._steps_seen: tuple[int, int] | None = None

    # -- the episode's side ------------------------------------------------------------------

    def body(self) -> RobotInterface:
        """The body the episode loop steps (closing it ends autonomous execution and closes
        the CAN robot)."""
        return _ObservedBody(self)

    def decide(self, messages: Mapping[str, int]) -> Decision:
        """The node's next own decision: waits for its ``Decision`` and the publication that
        closes its period; returns the motor message the node applied (``messages``, the
        host's copy of the observation decided from, are not sent)."""
        robot = self._robot()
        if not self.on:
            self.start()
        give_up = time.monotonic() + BUILD_WAIT_S
        while True:
            sig = self._receive(lambda n, s: n == "Decision", "Decision")
            seq, status = int(sig["Seq"]), int(sig["Status"])
            if self.seq is not None and seq != (self.seq + 1) & 0xFF:
                self.counts["unobserved"] += (seq - self.seq - 1) & 0xFF
            self.seq = seq
            if status == DECIDE_BUSY and not self.counts["observed"]:
                if time.monotonic() < give_up:
                    self.counts["busy"] += 1
                    continue  # the node still builds its controller: its next period
            if status != DECIDE_OK:
                why = _STATUS_TEXT.get(status, f"status {status}")
                raise NodeError(f"node {robot.node_id} could not decide by itself: {why}")
            break

        def closes(n: str, s: dict[str, Any]) -> bool:
            pub = self._last_pub  # taken from this very frame when its SensorMsgs came
            return (
                n == "CycleStatus"
                and int(s["Seq"]) == seq
                and pub is not None
                and pub.cycle == int(s["Cycle"])
            )

        self._receive(closes, f"publication of its period {seq}")
        self._pending = self._last_pub
        self._applied = robot.last_motor_applied
        self.counts["observed"] += 1
        if self.counter is not None:
            self._steps_seen = self.counter.counts()
        return Decision(self._applied)

    def judged(self) -> None:
        """Called once the host has judged the period :meth:`decide` read: counts it in
        ``late_judgements`` when the node has begun a step since (the judgement may have
        read the world after it)."""
        if self.counter is not None and self._steps_seen is not None:
            if self.counter.counts() != self._steps_seen:
                self.counts["late_judgements"] += 1
            self._steps_seen = None

    def reward(self, payoff: float | Mapping[str, float]) -> None:
        """The trainer's payoff for the period just observed, sent with its ``Seq`` (the
        node takes it only while that is its latest decision)."""
        if not self._learning or self.seq is None:
            return
        self._robot().send_reward(self._by_index(payoff), seq=self.seq)
        self.counts["rewards_sent"] += 1

    # -- switching ---------------------------------------------------------------------------

    def start(self) -> None:
        """Switch autonomous execution on, just after a publication of the node.

        Raises:
            NodeError: If the node refuses (lockstep mode, e-stop or a fault).
        """
        if not self._robot().lockstep:  # (in lockstep nothing is published unasked)
            self._receive(lambda n, s: n == "CycleStatus", "publication")
        self._switch(True)

    def stop(self) -> None:
        """Switch autonomous execution off (the node's motors stop until a command)."""
        if self.on:
            self.on = False  # (its heartbeats may say so before the answer comes)
            self._switch(False)

    def _switch(self, enable: bool) -> None:
        robot = self._robot()
        msg = robot.proto.encode("AutonomousControl", Enable=int(enable))
        sig = robot._wait(msg, self._tracking(lambda n, s: n == "AutonomousResult"))
        reason = AUTONOMOUS_REASON_NAMES.get(int(sig["Reason"]), str(sig["Reason"]))
        if enable and not sig["Autonomous"]:
            why = AUTONOMOUS_REASON_TEXT.get(reason, reason)
            raise NodeError(f"node {robot.node_id} refused autonomous execution: {why}")
        self.on = bool(sig["Autonomous"])
        if self.on:
            self.seq = int(sig["Seq"])

    # -- frames ------------------------------------------------------------------------------

    def _tracking(self, match):
        """``match``, also keeping the latest publication and watching the heartbeat."""
        robot = self._robot()

        def check(name: str, sig: dict[str, Any]) -> bool:
            if name == "CycleStatus" and robot._sensor is not None:
                if robot._sensor["Cycle8"] == (int(sig["Cycle"]) & 0xFF):
                    self._last_pub = robot._observation(sig)
            elif name == "Heartbeat" and self.on and not sig.get("Autonomous", 0):
                raise NodeError(
                    f"node {robot.node_id} stopped deciding by itself (state {robot.state}, "
                    f"fault {robot.fault})"
                )
            return match(name, sig)

        return check

    def _receive(self, match, what: str) -> dict[str, Any]:
        robot = self._robot()
        check = self._tracking(match)
        deadline = time.monotonic() + self.timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise CanTimeoutError(
                    f"node {robot.node_id} sent no {what} within {self.timeout_s:g} s "
                    f"(state {robot.state})"
                )
            msg = robot.bus.recv(min(left, 0.05))
            if msg is None:
                continue
            got = robot._absorb(msg)
            if got is not None and check(*got):
                return got[1]


class _ObservedBody(RobotInterface):
    """The body of an autonomous episode: what the node did, as the host observed it."""

    def __init__(self, ctrl: NodeDecides):
        self.ctrl = ctrl
        self.robot: CanRobot = ctrl._robot()
        self.control_period = self.robot.control_period

    def reset(self, seed: int | None = None) -> Observation:
        raise RuntimeError("a node that decides by itself is not reset by the host")

    def observe(self) -> Observation:
        """The latest publication; the first call switches autonomous execution on."""
        ctrl = self.ctrl
        if not ctrl.on:
            ctrl.start()
        return ctrl._last_pub if ctrl._last_pub is not None else self.robot.observe()

    def step(self, motor: int) -> Observation:
        """The observation of the period the controller read (nothing is sent)."""
        ctrl = self.ctrl
        obs, ctrl._pending = ctrl._pending, None
        if obs is None or motor != ctrl._applied:
            raise RuntimeError(
                "an autonomous node is not commanded: step only the motor message of the "
                "period NodeDecides.decide read"
            )
        return obs

    def _close(self) -> None:
        try:
            self.ctrl.stop()
        except Exception:  # noqa: BLE001 - the node may be gone; closing goes on
            pass
        finally:
            self.robot.close()
