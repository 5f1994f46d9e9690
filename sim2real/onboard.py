"""The onboard runtime: the deployed rule set running on the node, deciding and learning.

:class:`OnboardRuntime` holds what the node runs onboard: the active rule set and the CRC of
its transfer, the controller built from it (``controllers.architectures.from_dict``, which
reads every architecture's envelope and the older single-LCS one with ``inputs``), whether
onboard execution is on, whether it learns, and the seed of its random generator. It
answers ``Decide`` with a motor message and a ``Decision.Status`` code, assembles the
``Reward`` frames of one cycle (``Count`` frames, one per module or one for the whole
controller) into one payoff, and forgets per-episode state on ``Reset``. It owns no bus:
:class:`sim2real.node.RobotNode` decodes the frames, calls it from its one thread and
answers.
"""

from __future__ import annotations

import enum
import logging
from collections import deque
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from controllers import ARCHITECTURES, Controller, from_dict
from sim2real.protocol import (
    ALL_MODULES,
    DECIDE_ERROR,
    DECIDE_NO_RULESET,
    DECIDE_OFF,
    DECIDE_OK,
)

log = logging.getLogger(__name__)

#: How many completed reward cycles are remembered to recognise a retransmitted frame.
REWARDED_MEMORY = 8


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


def build_controller(ruleset: Mapping[str, Any], seed: int = 0) -> Controller:
    """The controller a rule set describes, learning on, its generator seeded with ``seed``.

    Raises:
        UnsupportedRuleset: If the rule set's architecture is not one of
            ``controllers.ARCHITECTURES``.
        ValueError: If the rule set does not describe a controller (naming the field).
    """
    arch = ruleset.get("architecture")
    if arch not in ARCHITECTURES:
        raise UnsupportedRuleset(f"architecture {arch!r}: the node runs {', '.join(ARCHITECTURES)}")
    return from_dict(ruleset, np.random.default_rng(int(seed)))


class OnboardRuntime:
    """The rule set the node runs onboard, and its decisions and rewards.

    Starts with no rule set, execution off, learning frozen, seed 0.
    """

    def __init__(self) -> None:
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
    def module_names(self) -> list[str]:
        """The active rule set's module names in envelope order (``Reward.Module`` indexes it)."""
        return list(self._ruleset["modules"]) if self._ruleset is not None else []

    def build(self, ruleset: Mapping[str, Any]) -> Controller:
        """A controller for ``ruleset`` with the current seed and learning flag (not installed).

        Raises:
            UnsupportedRuleset, ValueError: As :func:`build_controller`.
        """
        controller = build_controller(ruleset, self._seed)
        controller.learning = self._learning
        return controller

    def install(self, ruleset: dict[str, Any], controller: Controller, crc: int) -> None:
        """Make a verified rule set and the controller built from it the active ones."""
        self._controller = controller
        self._ruleset = ruleset
        self._crc = int(crc)
        self._forget()

    def control(self, enable: bool, learning: bool, seed: int) -> None:
        """``OnboardControl``: turn execution on or off, set learning and the seed.

        Turning execution on, or changing the seed while on, rebuilds the controller from the
        deployed rules (a fresh start); otherwise only the learning flag changes.
        """
        restart = enable and (not self._enabled or seed != self._seed)
        self._enabled = bool(enable)
        self._learning = bool(learning)
        self._seed = int(seed)
        if restart and self._ruleset is not None:
            self._controller = self.build(self._ruleset)
            self._forget()
            self._rewarded.clear()
        if self._controller is not None:
            self._controller.learning = self._learning

    def decide(self, seq: int, messages: Mapping[str, int]) -> OnboardDecision:
        """``Decide``: the motor message for ``messages`` with its status.

        A repeated ``seq`` (a retransmission) gets the earlier answer, without deciding again.
        """
        last = self._last_decision
        if last is not None and last[0] == seq:
            return last[1]._replace(repeated=True)
        motor, status = 0, DECIDE_OK
        if self._controller is None:
            status = DECIDE_NO_RULESET
        elif not self._enabled:
            status = DECIDE_OFF
        else:
            try:
                motor = int(self._controller.decide(messages).motor)
            except Exception as exc:
                log.warning("onboard decision failed: %s", exc)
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
            RewardRefused: If onboard execution is off or ``module`` is out of range.
        """
        if seq in self._rewarded:
            return RewardOutcome.REPEATED
        if self._controller is None or not self._enabled:
            raise RewardRefused("Reward: onboard execution is off")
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
            log.warning("onboard reward failed: %s", exc)
            return RewardOutcome.FAILED
        return RewardOutcome.GIVEN

    def reset(self) -> None:
        """``Reset``: the controller forgets its per-episode state; pending answers go."""
        if self._controller is not None:
            self._controller.reset()
        self._forget()

    def _forget(self) -> None:
        self._last_decision = None
        self._parts.clear()
