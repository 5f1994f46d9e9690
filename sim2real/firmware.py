"""The onboard semantics in Python: a deployed rule set deciding as the firmware does.

The C99 runtime in ``firmware/`` and this module are one definition (``docs/architecture.md``,
"Onboard semantics"): the learners' own arithmetic (IEEE double, in the order of the
Python code), one :class:`controllers.onboard_random.OnboardRandom` stream for the whole
controller, and :func:`controllers.architectures.nearest_direction_exact` for summed moves.
Given the same rule-set binary, seed and message stream, :func:`onboard_controller`'s
decisions and the firmware's are the same, bit for bit.

This slice runs rule sets frozen (learning off); onboard learning is not in the firmware
yet. A strength module whose internal messages are on (``message_list_size`` > 1 with
``internal_messages`` and equal condition and action widths) is refused: the firmware has
no message list.

The line format of ``animat decide`` and of ``firmware/build/animat_fw_host``: one line per
decision, ``MODALITY=BITS`` tokens in any order (``light=1100 light_dist=111000``), then
optionally ``r=PAYOFF`` or ``r=MODULE:PAYOFF,MODULE:PAYOFF`` (the payoff of the decision
just made; read and checked, and ignored while frozen); the answer is one line, the
4-bit motor message (``0101``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import IO, Any

from contract import MODALITY_WIDTHS
from controllers import Controller
from controllers.architectures import from_dict, nearest_direction_exact
from controllers.learner import DEFAULT_KIND
from controllers.onboard_random import OnboardRandom


class UnsupportedOnboard(ValueError):
    """A valid rule set that the onboard runtime cannot run (the DBC's
    ``unsupported_architecture``)."""


class LineError(ValueError):
    """A malformed input line (``line N: ...``)."""


def check_onboard(ruleset: Mapping[str, Any]) -> None:
    """Raise :class:`UnsupportedOnboard` for what the firmware cannot run."""
    for name, mod in ruleset["modules"].items():
        if mod.get("kind", DEFAULT_KIND) != "strength":
            continue
        cfg = mod["config"]
        if (
            cfg.get("internal_messages", True)
            and cfg.get("message_list_size", 1) > 1
            and cfg.get("condition_bits") == cfg.get("action_bits")
        ):
            raise UnsupportedOnboard(
                f"module {name!r} uses internal messages (message_list_size "
                f"{cfg['message_list_size']}); the onboard runtime has no message list yet "
                "(train with --set lcs.message_list_size=1)"
            )


def onboard_controller(ruleset: Mapping[str, Any], seed: int = 0) -> Controller:
    """The controller of a (deployed, unpacked) rule set under the onboard semantics:
    frozen, drawing from ``OnboardRandom(seed)``, summing moves with the exact rule.

    Raises:
        UnsupportedOnboard: for a rule set the firmware cannot run.
        ValueError: for an invalid rule set (naming the field).
    """
    check_onboard(ruleset)
    ctrl = from_dict(ruleset, OnboardRandom(seed))
    ctrl.direction = nearest_direction_exact
    ctrl.learning = False
    return ctrl


def parse_line(line: str, lineno: int, learners: Iterable[str] = ()) -> tuple[dict, Any]:
    """One input line: its messages by modality, and its payoff (None, a float, or
    payoffs by learner name).

    Raises:
        LineError: naming the line and the problem.
    """
    names = set(learners)
    messages: dict[str, int] = {}
    payoff: Any = None
    tokens = line.split()
    if not tokens:
        raise LineError(f"line {lineno}: empty (give MODALITY=BITS tokens)")
    for tok in tokens:
        key, eq, value = tok.partition("=")
        if not eq or not value:
            raise LineError(f"line {lineno}: {tok!r} is not KEY=VALUE")
        if payoff is not None:
            raise LineError(f"line {lineno}: r=PAYOFF must come last")
        if key == "r":
            payoff = _payoff(value, lineno, names)
            continue
        if key not in MODALITY_WIDTHS:
            raise LineError(
                f"line {lineno}: unknown modality {key!r} (use {', '.join(MODALITY_WIDTHS)})"
            )
        if key in messages:
            raise LineError(f"line {lineno}: {key} given twice")
        width = MODALITY_WIDTHS[key]
        if len(value) != width or set(value) - {"0", "1"}:
            raise LineError(f"line {lineno}: {key} takes {width} binary digits, got {value!r}")
        messages[key] = int(value, 2)
    if not messages:
        raise LineError(f"line {lineno}: no MODALITY=BITS token")
    return messages, payoff


def _number(text: str, lineno: int) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise LineError(f"line {lineno}: payoff {text!r} is not a finite number")
    return v


def _payoff(value: str, lineno: int, names: set[str]) -> float | dict[str, float]:
    if ":" not in value:
        return _number(value, lineno)
    out = {}
    for part in value.split(","):
        name, colon, num = part.partition(":")
        if not colon or name not in names:
            raise LineError(
                f"line {lineno}: {part!r} is not MODULE:PAYOFF with a module of the rule set "
                f"({', '.join(sorted(names))})"
            )
        out[name] = _number(num, lineno)
    return out


def decide_lines(ctrl: Controller, lines: Iterable[str], out: IO[str]) -> int:
    """Answer every input line with its 4-bit motor message on ``out`` (flushed per line);
    returns the number of decisions.

    Raises:
        LineError: for a malformed line or one that lacks a modality the rule set reads.
    """
    reads = {m for spec in ctrl.modules for m, _ in spec.inputs}
    learners = list(getattr(ctrl, "learners", {}))
    n = 0
    for n, line in enumerate(lines, 1):
        messages, _payoff_ignored = parse_line(line, n, learners)
        missing = sorted(reads - set(messages))
        if missing:
            raise LineError(f"line {n}: the rule set reads {', '.join(missing)}, not given")
        out.write(f"{ctrl.decide(messages).motor:04b}\n")
        out.flush()
    return n
