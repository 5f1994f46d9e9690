"""The onboard runtime: the deployed rule set running on the node, deciding and learning.

:class:`OnboardRuntime` holds what the node runs onboard: the active rule set and the CRC of
its transfer, the controller built from it (``controllers.architectures.from_dict``, which
reads every architecture's envelope and the older single-LCS one with ``inputs``), whether
onboard execution is on, whether it learns, and the seed of its random generator. It
answers ``Decide`` with a motor message and a ``Decision.Status`` code, assembles the
``Reward`` frames of one cycle (``Count`` frames, one per module or one for the whole
controller) into one payoff, and forgets per-episode state on ``Reset``. It owns no bus:
:class:`sim2real.node.RobotNode` decodes the frames, calls it from its loop thread and
answers.

Building a controller takes long for a large rule set (seconds for 65,535 classifiers), so
the runtime hands a rebuild (``OnboardControl`` turning execution on or changing the seed)
to its ``submit`` executor (the node's worker thread) and swaps the new controller in, whole,
when it is done, on the owner's thread; meanwhile ``Decide`` answers ``busy`` (the host asks
again) and never sees a half-built controller. An exception from the controller (deciding,
rewarding, resetting or rebuilding) is the owner's internal error (``on_error``).
"""

from __future__ import annotations

import enum
import itertools
import logging
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np

import controllers
from controllers import ARCHITECTURES, Controller, LCSConfig, ModuleSpec, XCSConfig, from_dict
from controllers.architectures import nearest_direction_exact
from controllers.onboard_random import OnboardRandom
from sim2real.protocol import (
    ALL_MODULES,
    DECIDE_BUSY,
    DECIDE_ERROR,
    DECIDE_NO_RULESET,
    DECIDE_OFF,
    DECIDE_OK,
)

log = logging.getLogger(__name__)

#: How many completed reward cycles are remembered to recognise a retransmitted frame.
REWARDED_MEMORY = 8
#: The largest motor message (4 bits).
MOTOR_MAX = 15

#: ``done(result, exc)``: told a job's result (``exc`` None) or the exception it raised.
Done = Callable[[Any, BaseException | None], object]
#: ``submit(job, done)``: run ``job()`` (maybe on another thread), then call ``done`` on the
#: owner's thread.
Submit = Callable[[Callable[[], Any], Done], object]


def run_now(job: Callable[[], Any], done: Done) -> None:
    """The default executor: run ``job`` here and now, then hand ``done`` its outcome."""
    try:
        result = job()
    except Exception as exc:
        done(None, exc)
    else:
        done(result, None)


class UnsupportedRuleset(ValueError):
    """A valid rule set of an architecture the node cannot run."""


class RewardRefused(ValueError):
    """A ``Reward`` frame that does not fit the onboard state (the node counts it as garbage)."""


class RewardOutcome(enum.Enum):
    """What became of one ``Reward`` frame."""

    #: Frames of the cycle are still missing.
    PENDING = "pending"
    #: The cycle was rewarded already: the frame is a retransmission.
    REPEATED = "repeated"
    #: The cycle's payoff went to the controller.
    GIVEN = "given"
    #: The controller failed to take the payoff (logged).
    FAILED = "failed"


class OnboardDecision(NamedTuple):
    """The answer to one ``Decide``.

    Attributes:
        motor: The motor message (0 unless ``status`` is ok).
        status: The ``Decision.Status`` code.
        repeated: The ``Seq`` was the last one asked: the earlier answer, not a new decision.
    """

    motor: int
    status: int
    repeated: bool


#: What runs a deployed rule set on the node: the Python learners under the onboard
#: semantics, or the C firmware runtime (``firmware/``, through ctypes).
ENGINES = ("python", "firmware")


def build_controller(
    ruleset: Mapping[str, Any], seed: int = 0, engine: str = "python"
) -> Controller:
    """The controller a deployed rule set describes under the onboard semantics
    (``docs/architecture.md``, "Onboard semantics and the firmware"): its draws from
    ``OnboardRandom(seed)``, summed moves by the exact direction rule; learning on.

    ``engine`` ``firmware`` runs it in the compiled C runtime instead (the same decisions,
    bit for bit, and for the strength kind the same onboard learning:
    :class:`sim2real.firmware.FirmwareController`).

    Raises:
        UnsupportedRuleset: If the rule set's architecture is not one of
            ``controllers.ARCHITECTURES`` (or one the firmware refuses).
        ValueError: If the rule set does not describe a controller (naming the field).
    """
    arch = ruleset.get("architecture")
    if arch not in ARCHITECTURES:
        raise UnsupportedRuleset(f"architecture {arch!r}: the node runs {', '.join(ARCHITECTURES)}")
    if engine == "firmware":
        from sim2real.firmware import FirmwareController, UnsupportedOnboard

        try:
            return FirmwareController(ruleset, int(seed))
        except UnsupportedOnboard as exc:
            raise UnsupportedRuleset(str(exc)) from None
    if engine != "python":
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    ctrl = from_dict(ruleset, OnboardRandom(int(seed)))
    ctrl.direction = nearest_direction_exact
    return ctrl


def warm_up() -> float:
    """Have a small controller of every learner kind decide and learn a few cycles, so that
    the compiled kernels (numba's, when it is in use) are loaded before the first ``Decide``
    of a deployed rule set (about 0.3 s, paid once per process). Returns the seconds it took.
    """
    t0 = time.perf_counter()
    spec = [ModuleSpec("warm", (("light", 4),), "")]
    rng = np.random.default_rng(0)
    for cfg in (LCSConfig(population_size=16), XCSConfig(population_size=16)):
        ctrl = controllers.build("monolithic", spec, cfg, rng)
        ctrl.learning = True
        for light in (1, 2, 4, 8):
            ctrl.decide({"light": light})
            ctrl.reward(1.0)
    return time.perf_counter() - t0


class OnboardRuntime:
    """The rule set the node runs onboard, and its decisions and rewards.

    Starts with no rule set, execution off, learning frozen, seed 0.

    Args:
        submit: Runs controller rebuilds (default :func:`run_now`, synchronous); its ``done``
            callbacks must come back on the thread that calls this runtime.
        on_error: Told ``(what, exception)`` when the controller raises (``"decide"``,
            ``"reward"``, ``"reset"`` or ``"rebuild"``); the default logs it.
        engine: ``python`` (the learners under the onboard semantics) or ``firmware`` (the
            compiled C runtime, frozen): :data:`ENGINES`.
    """

    def __init__(
        self,
        submit: Submit = run_now,
        on_error: Callable[[str, BaseException], object] | None = None,
        engine: str = "python",
    ) -> None:
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        self.engine = engine
        self._submit = submit
        self._on_error = on_error
        self._tokens = itertools.count(1)
        self._building: int | None = None  # the token of the rebuild under way
        self._failed = ""  # why the controller for the current settings is missing
        self._ruleset: dict[str, Any] | None = None
        self._crc = 0
        self._controller: Controller | None = None
        self._enabled = False
        self._learning = False
        self._seed = 0
        self._last_decision: tuple[int, OnboardDecision] | None = None
        self._parts: dict[int, dict[int, float]] = {}
        self._rewarded: deque[int] = deque(maxlen=REWARDED_MEMORY)

    @property
    def ruleset(self) -> dict[str, Any] | None:
        """The active rule set (as unpacked from its binary), or None."""
        return self._ruleset

    @property
    def crc(self) -> int:
        """CRC-32 of the active rule set's binary transfer (0 when none)."""
        return self._crc

    @property
    def controller(self) -> Controller | None:
        """The controller built from the active rule set (None when none)."""
        return self._controller

    @property
    def enabled(self) -> bool:
        """Whether onboard execution is on."""
        return self._enabled

    @property
    def learning(self) -> bool:
        """Whether the onboard controller learns from the rewards."""
        return self._learning

    @property
    def seed(self) -> int:
        """The seed of the onboard controller's random generator."""
        return self._seed

    @property
    def building(self) -> bool:
        """Whether a rebuilt controller is under way (``Decide`` answers ``busy`` meanwhile)."""
        return self._building is not None

    @property
    def module_names(self) -> list[str]:
        """The active rule set's module names in envelope order (``Reward.Module`` indexes it)."""
        return list(self._ruleset["modules"]) if self._ruleset is not None else []

    def build(self, ruleset: Mapping[str, Any]) -> Controller:
        """A controller for ``ruleset`` with the current seed and learning flag (not installed).

        Raises:
            UnsupportedRuleset, ValueError: As :func:`build_controller`.
        """
        controller = build_controller(ruleset, self._seed, self.engine)
        controller.learning = self._learning
        return controller

    def install(
        self, ruleset: dict[str, Any], controller: Controller, crc: int, seed: int | None = None
    ) -> None:
        """Make a verified rule set and the controller built from it the active ones.

        ``seed`` is the one the controller was built with (None: the current one); when the
        seed changed meanwhile and execution is on, the controller is rebuilt with the new one.
        A rebuild of the previous rule set still under way is dropped.
        """
        controller.learning = self._learning
        self._controller = controller
        self._ruleset = ruleset
        self._crc = int(crc)
        self._building = None
        self._failed = ""
        self._forget()
        if seed is not None and int(seed) != self._seed and self._enabled:
            self._rebuild()

    def control(self, enable: bool, learning: bool, seed: int) -> None:
        """``OnboardControl``: turn execution on or off, set learning and the seed.

        Turning execution on, or changing the seed while on, rebuilds the controller from the
        deployed rules (a fresh start, through ``submit``: ``Decide`` answers ``busy`` until
        it is swapped in); otherwise only the learning flag changes.
        """
        restart = enable and (not self._enabled or seed != self._seed)
        self._enabled = bool(enable)
        self._learning = bool(learning)
        self._seed = int(seed)
        if restart and self._ruleset is not None:
            self._rebuild()
        if self._controller is not None:
            self._controller.learning = self._learning

    def _rebuild(self) -> None:
        token = next(self._tokens)
        self._building = token
        self._forget()
        self._rewarded.clear()
        ruleset, seed = self._ruleset, self._seed

        def job() -> Controller:
            return build_controller(ruleset, seed, self.engine)

        def done(controller: Any, exc: BaseException | None) -> None:
            self._built(token, controller, exc)

        self._submit(job, done)

    def _built(self, token: int, controller: Any, exc: BaseException | None) -> None:
        if token != self._building:
            return  # a newer rule set or seed came meanwhile
        self._building = None
        self._forget()
        if exc is not None:
            self._failed = f"rebuilding the controller failed: {exc!r}"
            self._error("rebuild", exc)
            return
        controller.learning = self._learning
        self._controller = controller
        self._failed = ""

    def _error(self, what: str, exc: BaseException) -> None:
        if self._on_error is not None:
            self._on_error(what, exc)
        else:
            log.warning("onboard %s failed: %r", what, exc)

    def decide(self, seq: int, messages: Mapping[str, int]) -> OnboardDecision:
        """``Decide``: the motor message for ``messages`` with its status.

        A repeated ``seq`` (a retransmission) gets the earlier answer, without deciding again.
        While a rebuilt controller is under way the answer is ``busy`` (not remembered: the
        same ``seq`` asked again is decided once the controller is in); after a failed rebuild
        or when the controller raises (told to ``on_error``) it is ``error``.
        """
        last = self._last_decision
        if last is not None and last[0] == seq:
            return last[1]._replace(repeated=True)
        motor, status = 0, DECIDE_OK
        if self._controller is None:
            status = DECIDE_NO_RULESET
        elif not self._enabled:
            status = DECIDE_OFF
        elif self._building is not None:
            return OnboardDecision(0, DECIDE_BUSY, False)
        elif self._failed:
            status = DECIDE_ERROR
        else:
            try:
                motor = self._controller.decide(messages).motor
                if isinstance(motor, bool) or not 0 <= int(motor) <= MOTOR_MAX:
                    raise ValueError(f"the controller chose motor message {motor!r} (0..15)")
                motor = int(motor)
            except Exception as exc:
                self._error("decide", exc)
                motor, status = 0, DECIDE_ERROR
        answer = OnboardDecision(motor, status, False)
        self._last_decision = (seq, answer)
        return answer

    def reward(self, seq: int, module: int, count: int, payoff: float) -> RewardOutcome:
        """``Reward``: one frame of the payoff of cycle ``seq``.

        Args:
            seq: The cycle the payoff is for.
            module: The module's index in :attr:`module_names`, or ``ALL_MODULES``.
            count: How many frames make this cycle's reward.
            payoff: This frame's payoff.

        Raises:
            RewardRefused: If onboard execution is off, the controller is being rebuilt, or
                ``module`` is out of range.
        """
        if seq in self._rewarded:
            return RewardOutcome.REPEATED
        if self._controller is None or not self._enabled:
            raise RewardRefused("Reward: onboard execution is off")
        if self._building is not None:
            raise RewardRefused("Reward: the onboard controller is being rebuilt")
        if self._failed:
            raise RewardRefused(f"Reward: {self._failed}")
        names = self.module_names
        if module != ALL_MODULES and module >= len(names):
            raise RewardRefused(f"Reward.Module={module}: the rule set has {len(names)} modules")
        parts = self._parts.setdefault(seq, {})
        parts[module] = float(payoff)
        if len(parts) < count:
            return RewardOutcome.PENDING
        self._parts.clear()  # this cycle's, and those of older cycles that never completed
        self._rewarded.append(seq)
        if ALL_MODULES in parts:
            total: float | dict[str, float] = parts[ALL_MODULES]
        else:
            total = {names[i]: p for i, p in parts.items()}
        try:
            self._controller.reward(total)
        except Exception as exc:
            self._error("reward", exc)
            return RewardOutcome.FAILED
        return RewardOutcome.GIVEN

    def reset(self) -> None:
        """``Reset``: the controller forgets its per-episode state; pending answers go."""
        self._forget()
        if self._controller is not None:
            try:
                self._controller.reset()
            except Exception as exc:
                self._error("reset", exc)

    def restart_numbering(self) -> None:
        """A new numbering of the cycles begins (the node's own, when it starts deciding by
        itself): the last decision, the pending ``Reward`` frames and the memory of the
        rewarded ``Seq`` values are forgotten, so that no ``Seq`` of the old numbering is
        taken for a retransmission of the new one. What the controller learned stays."""
        self._forget()
        self._rewarded.clear()

    def current_binary(self) -> bytes | None:
        """The rule set as the node holds it now, packed (:func:`sim2real.packing.pack_ruleset`,
        the binary a deploy sends, CRC included): what a pull (``PullBegin``) reads back.

        With learning, the learned strengths and rules: the Python engine's controller
        written back into a rule set (``to_dict``, the deployed rule set's extra fields such
        as ``made_for`` kept), the C engine's strength tables as its runtime holds them
        (``afw_rules``/``afw_strengths``) written into the deployed binary. Both give the same
        bytes for the same run: strengths are Q16.16 in the binary either way. None when no
        rule set is deployed.

        Raises:
            ValueError: If the rule set does not pack (e.g. a strength beyond Q16.16).
        """
        if self._ruleset is None:
            return None
        from sim2real.packing import pack_ruleset

        ctrl = self._controller
        if ctrl is None:
            return pack_ruleset(self._ruleset)
        if self.engine == "firmware":
            return _firmware_binary(ctrl, self._ruleset)
        rs = dict(ctrl.to_dict())
        for key, value in self._ruleset.items():
            rs.setdefault(key, value)
        for mod in rs["modules"].values():  # the binary carries no resumable state
            if isinstance(mod, dict):
                mod.pop("state", None)
        return pack_ruleset(rs)

    def _forget(self) -> None:
        self._last_decision = None
        self._parts.clear()


def _firmware_binary(ctrl: Any, ruleset: Mapping[str, Any]) -> bytes:
    """The deployed rule set with each accuracy table's classifiers as the C runtime holds
    them now (packed anew: an XCS's table grows and shrinks), then each strength table
    replaced by the runtime's (its rules, then its strengths as unsigned Q16.16), CRC
    recomputed."""
    from sim2real.packing import pack_ruleset, with_accuracy_classifiers, with_strength_tables

    rs = with_accuracy_classifiers(ruleset, ctrl.accuracy_table)
    return with_strength_tables(
        pack_ruleset(rs), lambda name: (ctrl.rules(name), ctrl.strengths(name))
    )
