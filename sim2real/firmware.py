"""The onboard semantics in Python: a deployed rule set deciding as the firmware does.

The C99 runtime in ``firmware/`` and this module are one definition (``docs/architecture.md``,
"Onboard semantics"): the learners' own arithmetic (IEEE double, in the order of the
Python code), one :class:`controllers.onboard_random.OnboardRandom` stream for the whole
controller, and :func:`controllers.architectures.nearest_direction_exact` for summed moves.
Given the same rule-set binary, seed and message stream, :func:`onboard_controller`'s
decisions and the firmware's are the same, bit for bit.

Both run rule sets frozen (learning off) or learning onboard, a strength module's message
list included (internal messages on: ``message_list_size`` > 1 with ``internal_messages``
and equal condition and action widths; the firmware's ``AFW_MAX_MESSAGES``, 8 by default,
bounds ``message_list_size`` at load). Learning
(:func:`check_onboard_learning`) is built for both learner kinds, the strength LCS and the
accuracy kind (XCS), in any mix, their GAs included (the host build's ``-DAFW_GA``; a
firmware built without it refuses a strength learner with ``ga_replace`` > 0 and an XCS
whose ``theta_ga`` is below 2**52).

The line format of ``animat decide`` and of ``firmware/build/animat_fw_host``: one line per
decision, ``MODALITY=BITS`` tokens in any order (``light=1100 light_dist=111000``; and
``hunger=BITS``, 1 to 8 digits, the robot's hunger level that a tinbergen rule set's
motivation reads: :data:`INTERNAL_CODES`), then
optionally ``r=PAYOFF`` or ``r=MODULE:PAYOFF,MODULE:PAYOFF`` (the payoff of the decision
just made; read and checked, and ignored while frozen); the answer is one line, the
4-bit motor message (``0101``). Learning, the payoff goes to the controller after the
line's decision (``Architecture.reward``: a float to every learner that acted, a mapping
to each named learner that acted).
"""

from __future__ import annotations

import ctypes
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from contract import MODALITY_WIDTHS
from controllers import Controller, Decision
from controllers.architectures import from_dict
from controllers.base import check_payoff_names
from controllers.learner import DEFAULT_KIND


class UnsupportedOnboard(ValueError):
    """A valid rule set that the onboard runtime cannot run (the DBC's
    ``unsupported_architecture``)."""


class LineError(ValueError):
    """A malformed input line (``line N: ...``)."""


#: An accuracy learner's ``theta_ga`` from which its GA never runs onboard: the GA is due
#: when the clock minus the action set's mean time stamp exceeds ``theta_ga``, and no clock
#: reaches 2**52 steps (142,000 years at 1 kHz).
XCS_GA_OFF = 2**52


def check_onboard_learning(ruleset: Mapping[str, Any], ga: bool = True) -> None:
    """Raise :class:`UnsupportedOnboard` for a rule set the firmware cannot learn with (the
    firmware's ``afw_learning_refusal``, in its order): for a firmware built without the GA
    (``ga`` False: ``-DAFW_GA`` off), a strength learner whose config has ``ga_replace`` > 0,
    then an accuracy learner (XCS) whose GA can run (``theta_ga`` below
    :data:`XCS_GA_OFF`). Both kinds learn onboard otherwise (every valid rule set runs
    onboard; what a build's compile-time sizes cannot hold is its loader's refusal)."""
    if ga:
        return
    mods = ruleset["modules"]
    strength = {n: m for n, m in mods.items() if m.get("kind", DEFAULT_KIND) == "strength"}
    with_ga = [n for n, m in strength.items() if m["config"].get("ga_replace", 10) > 0]
    if with_ga:
        raise UnsupportedOnboard(
            f"module(s) {', '.join(map(repr, with_ga))} have ga_replace > 0 and this firmware "
            "has no GA: deploy with --set lcs.ga_replace=0 (and coordinator.ga_replace=0 for "
            "a coordinator or switch), which disables the GA, or build it with -DAFW_GA=1"
        )
    xcs_ga = [n for n, m in mods.items() if n not in strength
              and m["config"].get("theta_ga", 25) < XCS_GA_OFF]  # fmt: skip
    if xcs_ga:
        raise UnsupportedOnboard(
            f"accuracy module(s) {', '.join(map(repr, xcs_ga))} can run their GA (theta_ga "
            f"below 2**52) and this firmware has no GA: deploy with --set "
            f"lcs.theta_ga={XCS_GA_OFF} (and coordinator.theta_ga), which keeps the GA off, "
            "or build it with -DAFW_GA=1"
        )


def onboard_controller(
    ruleset: Mapping[str, Any], seed: int = 0, learning: bool = False
) -> Controller:
    """The controller of a (deployed, unpacked) rule set under the onboard semantics:
    drawing from ``OnboardRandom(seed)``, summing moves with the exact rule; frozen, or
    learning when ``learning`` (only what the firmware can learn: see
    :func:`check_onboard_learning`).

    Raises:
        UnsupportedOnboard: for a rule set the firmware cannot run (or learn with).
        ValueError: for an invalid rule set (naming the field).
    """
    from sim2real.onboard import build_controller  # the node's own (which imports this)

    if learning:
        check_onboard_learning(ruleset)
    ctrl = build_controller(ruleset, seed)
    ctrl.learning = bool(learning)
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
        if key not in MODALITY_WIDTHS and key not in INTERNAL_CODES:
            raise LineError(
                f"line {lineno}: unknown modality {key!r} (use "
                f"{', '.join([*MODALITY_WIDTHS, *INTERNAL_CODES])})"
            )
        if key in messages:
            raise LineError(f"line {lineno}: {key} given twice")
        if key in INTERNAL_CODES:  # a motivation message: 1 to 8 bits, the rule set's width
            if not 1 <= len(value) <= INTERNAL_MAX_BITS or set(value) - {"0", "1"}:
                raise LineError(
                    f"line {lineno}: {key} takes 1 to {INTERNAL_MAX_BITS} binary digits, "
                    f"got {value!r}"
                )
            messages[key] = int(value, 2)
            continue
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
    """Answer every input line with its 4-bit motor message on ``out`` (flushed per line),
    then give the line's payoff, if any, to ``ctrl`` (while it learns); returns the number
    of decisions.

    Raises:
        LineError: for a malformed line or one that lacks a modality the rule set reads.
    """
    reads = {m for spec in ctrl.modules for m, _ in spec.inputs}
    reads |= {m for m, _ in getattr(ctrl, "motivations", {}).values()}  # tinbergen's hunger
    learners = list(getattr(ctrl, "learners", {}))
    n = 0
    for n, line in enumerate(lines, 1):
        messages, payoff = parse_line(line, n, learners)
        missing = sorted(reads - set(messages))
        if missing:
            raise LineError(f"line {n}: the rule set reads {', '.join(missing)}, not given")
        motor = ctrl.decide(messages).motor
        if payoff is not None and ctrl.learning:
            ctrl.reward(payoff)
        out.write(f"{motor:04b}\n")
        out.flush()
    return n


# ---- the compiled runtime, through ctypes --------------------------------------------------

#: Environment variable naming the firmware's host library (default: the repository's
#: ``firmware/build/libanimat_fw.so``, built by ``make -C firmware host``).
LIBRARY_ENV = "ANIMAT_FIRMWARE_LIB"
_MODALITY_CODES = {name: code for code, name in enumerate(MODALITY_WIDTHS)}
#: The internal-state messages ``afw_decide_ext`` takes (``sim2real.packing.INTERNAL_CODES``).
INTERNAL_CODES = {"hunger": 0}
#: The widest internal-state message (a tinbergen motivation's bits).
INTERNAL_MAX_BITS = 8
_LIBRARIES: dict[str, Any] = {}


def library_path() -> str:
    """Where the firmware's host library is (``ANIMAT_FIRMWARE_LIB`` or the repository's)."""
    env = os.environ.get(LIBRARY_ENV)
    if env:
        return env
    return str(Path(__file__).resolve().parents[1] / "firmware" / "build" / "libanimat_fw.so")


def load_library(path: str | None = None):
    """The firmware's host library, loaded once (ctypes).

    Raises:
        ValueError: when it is not built, saying how to build it.
    """
    path = path or library_path()
    if path in _LIBRARIES:
        return _LIBRARIES[path]
    if not os.path.isfile(path):
        raise ValueError(
            f"the firmware's host library {path} is not built: run make -C firmware host "
            f"(or set {LIBRARY_ENV} to a built libanimat_fw.so)"
        )
    lib = ctypes.CDLL(path)
    lib.afw_runtime_size.restype = ctypes.c_size_t
    lib.afw_load.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint32,
                             ctypes.POINTER(ctypes.c_uint32)]  # fmt: skip
    lib.afw_seed.argtypes = [ctypes.c_void_p, ctypes.c_uint64]
    lib.afw_decide.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32),
                               ctypes.c_uint32, ctypes.POINTER(ctypes.c_uint8)]  # fmt: skip
    lib.afw_reason_name.restype = ctypes.c_char_p
    if hasattr(lib, "afw_decide_ext"):  # the internal-state messages (tinbergen's hunger)
        lib.afw_decide_ext.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32),
                                       ctypes.c_uint32, ctypes.POINTER(ctypes.c_uint32),
                                       ctypes.c_uint32, ctypes.POINTER(ctypes.c_uint8)]  # fmt: skip
        lib.afw_last_table_proposals.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        lib.afw_last_acted.argtypes = [ctypes.c_void_p]
        lib.afw_last_acted.restype = ctypes.c_uint32
        lib.afw_in_control.argtypes = [ctypes.c_void_p]
        lib.afw_rng_state.argtypes = [ctypes.c_void_p]
        lib.afw_rng_state.restype = ctypes.c_uint64
    if hasattr(lib, "afw_set_learning"):  # the learning API (a node library has it too)
        vp = ctypes.c_void_p
        lib.afw_set_learning.argtypes = [vp, ctypes.c_int]
        lib.afw_learning.argtypes = [vp]
        lib.afw_learning_refusal.argtypes = [vp]
        lib.afw_learning_refusal.restype = ctypes.c_char_p
        lib.afw_reward.argtypes = [vp, ctypes.c_double]
        lib.afw_reward_module.argtypes = [vp, ctypes.c_uint, ctypes.c_double]
        lib.afw_reset.argtypes = [vp]
        lib.afw_reset.restype = None
        lib.afw_strengths.argtypes = [vp, ctypes.c_uint, ctypes.POINTER(ctypes.c_double),
                                      ctypes.c_uint32]  # fmt: skip
        lib.afw_strengths.restype = ctypes.c_long
        lib.afw_covered.argtypes = [vp, ctypes.c_uint]
        lib.afw_covered.restype = ctypes.c_long
        lib.afw_rules.argtypes = [vp, ctypes.c_uint, ctypes.c_char_p, ctypes.c_uint32]
        lib.afw_rules.restype = ctypes.c_long
        lib.afw_ga_runs.argtypes = [vp, ctypes.c_uint]
        lib.afw_ga_runs.restype = ctypes.c_long
        if hasattr(lib, "afw_load_error"):  # the loader's failed check, in words
            lib.afw_load_error.argtypes = [vp]
            lib.afw_load_error.restype = ctypes.c_char_p
        if hasattr(lib, "afw_messages"):  # the strength kind's message list
            lib.afw_messages.argtypes = [vp, ctypes.c_uint, ctypes.POINTER(ctypes.c_uint64),
                                         ctypes.POINTER(ctypes.c_int32),
                                         ctypes.c_uint32]  # fmt: skip
            lib.afw_messages.restype = ctypes.c_long
        if hasattr(lib, "afw_accuracy_table"):  # the accuracy kind's learned tables
            u64p = ctypes.POINTER(ctypes.c_uint64)
            lib.afw_accuracy_table.argtypes = [vp, ctypes.c_uint, ctypes.POINTER(ctypes.c_double),
                                               u64p, ctypes.c_uint32]  # fmt: skip
            lib.afw_accuracy_table.restype = ctypes.c_long
            lib.afw_accuracy_stats.argtypes = [vp, ctypes.c_uint, u64p]
            lib.afw_accuracy_stats.restype = ctypes.c_long
        lib.afw_n_tables.argtypes = [vp]
        lib.afw_table_name.argtypes = [vp, ctypes.c_uint, ctypes.c_char_p]
        lib.afw_table_name.restype = ctypes.c_char_p
    _LIBRARIES[path] = lib
    return lib


class FirmwareController(Controller):
    """A deployed rule set decided by the compiled C runtime: the same decisions as
    :func:`onboard_controller`'s, bit for bit, frozen or (``learning = True``, for what
    :func:`check_onboard_learning` accepts) learning from :meth:`reward`.

    Args:
        ruleset: the (unpacked) rule set; it is packed here into the binary the runtime reads.
        seed: the onboard generator's seed.
        library: the host library's path (default :func:`library_path`).

    Raises:
        UnsupportedOnboard: for a rule set the firmware cannot run.
        ValueError: when the library is not built, or the runtime rejects the binary.
    """

    name = "firmware"

    def __init__(self, ruleset: Mapping[str, Any], seed: int = 0, library: str | None = None):
        from sim2real.packing import pack_ruleset

        self._lib = lib = load_library(library)
        self._specs = from_dict(ruleset, np.random.default_rng(0)).modules
        blob = pack_ruleset(ruleset)
        self._rt = ctypes.create_string_buffer(lib.afw_runtime_size())
        self._image = ctypes.create_string_buffer(blob, len(blob))  # read in place: kept
        detail = ctypes.c_uint32(0)
        code = lib.afw_load(self._rt, self._image, len(blob), ctypes.byref(detail))
        if code != 0:
            reason = lib.afw_reason_name(code).decode()
            err = UnsupportedOnboard if reason == "unsupported_architecture" else ValueError
            why = ""
            if hasattr(lib, "afw_load_error"):  # the check that failed
                why = ": " + (lib.afw_load_error(self._rt) or b"").decode()
            raise err(f"the firmware refuses the rule set: {reason} (detail {detail.value}){why}")
        lib.afw_seed(self._rt, int(seed))
        self._ruleset = ruleset
        buf = ctypes.create_string_buffer(17)
        self._names = [lib.afw_table_name(self._rt, k, buf).decode()
                       for k in range(lib.afw_n_tables(self._rt))]  # fmt: skip
        self._values = (ctypes.c_uint32 * len(MODALITY_WIDTHS))()
        self._internal = (ctypes.c_uint32 * len(INTERNAL_CODES))()
        self._motor = ctypes.c_uint8(0)
        self._props = ctypes.create_string_buffer(16)

    @property
    def modules(self):
        return self._specs

    @property
    def learners(self) -> dict[str, int]:
        """The learners' names (as an architecture's ``learners``), each its table index."""
        return {name: k for k, name in enumerate(self._names)}

    @property
    def learning(self) -> bool:
        return bool(self._lib.afw_learning(self._rt))

    @learning.setter
    def learning(self, value: bool) -> None:
        if value:
            check_onboard_learning(self._ruleset)  # the reasons, naming the modules
        if self._lib.afw_set_learning(self._rt, int(bool(value))) != 0:  # e.g. no GA built
            why = self._lib.afw_learning_refusal(self._rt) or b"?"
            raise UnsupportedOnboard(f"the firmware cannot learn with this rule set: "
                                     f"{why.decode()}")  # fmt: skip

    def reward(self, payoff: float | Mapping[str, float]) -> None:
        """The payoff of the decision just made (``Architecture.reward``): a float for every
        learner that acted, or payoffs by learner name; ignored while frozen."""
        if isinstance(payoff, Mapping):
            check_payoff_names(payoff, self._names)
            for name, p in payoff.items():
                self._lib.afw_reward_module(self._rt, self._names.index(name), _finite(p))
            return
        self._lib.afw_reward(self._rt, _finite(payoff))

    def reset(self) -> None:
        self._lib.afw_reset(self._rt)

    def strengths(self, name: str) -> np.ndarray:
        """A strength learner's strengths in population order (float64, as the runtime
        holds them)."""
        k = self._names.index(name)
        n = len(self._ruleset["modules"][name]["classifiers"])
        out = np.zeros(n)
        got = self._lib.afw_strengths(
            self._rt, k, out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), n
        )
        if got != n:
            raise ValueError(f"module {name!r} is not of the strength kind")
        return out

    def rules(self, name: str) -> bytes:
        """A strength learner's rules as they are now, in population order: each record of
        the image (``sim2real.packing``) without its strength bytes."""
        k = self._names.index(name)
        n = len(self._ruleset["modules"][name]["classifiers"])
        buf = ctypes.create_string_buffer(n * 256)
        got = self._lib.afw_rules(self._rt, k, buf, len(buf))
        if got < 0:
            raise ValueError(f"module {name!r} is not of the strength kind")
        return buf.raw[:got]

    def messages(self, name: str) -> list[tuple[int, int]]:
        """A strength learner's pending internal messages, ``[(message, poster), ...]`` by
        rank (``ClassifierSystem.to_dict()["state"]["pending"]``: poster -2 = replaced
        since): what its next step's list holds after the detector message."""
        k = self._names.index(name)
        n = 64
        msgs, posters = (ctypes.c_uint64 * n)(), (ctypes.c_int32 * n)()
        got = self._lib.afw_messages(self._rt, k, msgs, posters, n)
        if got < 0:
            raise ValueError(f"module {name!r} is not of the strength kind")
        return [(int(msgs[i]), int(posters[i])) for i in range(min(got, n))]

    def accuracy_table(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """An accuracy learner's classifiers as the runtime holds them now, in population
        order: ``(numbers, integers)``, numbers float64 rows (prediction, error, fitness,
        action-set size), integers uint64 rows (care, value, action, numerosity, experience,
        time stamp)."""
        k = self._names.index(name)
        lib, n = self._lib, 0
        while True:
            nums, ints = np.zeros((max(n, 1), 4)), np.zeros((max(n, 1), 6), np.uint64)
            got = lib.afw_accuracy_table(
                self._rt, k, nums.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                ints.ctypes.data_as(ctypes.POINTER(ctypes.c_uint64)), n,
            )  # fmt: skip
            if got < 0:
                raise ValueError(f"module {name!r} is not of the accuracy kind")
            if got <= n:
                return nums[:got], ints[:got]
            n = got

    def accuracy_stats(self, name: str) -> dict[str, int]:
        """An accuracy learner's clock and counters (``afw_accuracy_stats``; all 0 while
        its state is not in RAM)."""
        out = (ctypes.c_uint64 * 10)()
        if self._lib.afw_accuracy_stats(self._rt, self._names.index(name), out) < 0:
            raise ValueError(f"module {name!r} is not of the accuracy kind")
        keys = ("time", "micro", "covered", "ga_events", "subsumed", "deleted", "explored",
                "matched", "action_set", "pending")  # fmt: skip
        return dict(zip(keys, (int(v) for v in out), strict=True))

    def covered(self, name: str) -> int:
        """Covering events of a learner since the start."""
        return int(self._lib.afw_covered(self._rt, self._names.index(name)))

    def ga_runs(self, name: str) -> int:
        """GA invocations of a learner since the start."""
        return int(self._lib.afw_ga_runs(self._rt, self._names.index(name)))

    def decide(self, messages: Mapping[str, int]) -> Decision:
        present = internal = 0
        for name, v in messages.items():
            code = _MODALITY_CODES.get(name)
            if code is None:
                code = INTERNAL_CODES.get(name)
                if code is None:
                    continue  # a message no rule set reads
                if not 0 <= int(v) < 1 << INTERNAL_MAX_BITS:
                    raise ValueError(f"the {name} message does not fit 8 bits: {v!r}")
                self._internal[code] = int(v)
                internal |= 1 << code
                continue
            self._values[code] = int(v)
            present |= 1 << code
        rc = self._lib.afw_decide_ext(
            self._rt, self._values, present, self._internal, internal, ctypes.byref(self._motor)
        )
        if rc == 1:
            raise ValueError(f"the rule set reads a modality not among {sorted(messages)}")
        if rc != 0:
            raise ValueError(f"a message does not fit its modality's width: {dict(messages)}")
        return Decision(int(self._motor.value))

    def last(self) -> tuple[dict[str, int], set[str], str | None]:
        """The last decision's proposals (motor messages by learner name: the layout modules
        that proposed and, tinbergen, the centers that acted), the learners that acted
        (``Decision.acted``) and the one in control (tinbergen's ``Decision.in_control``;
        None for the other architectures)."""
        lib, rt = self._lib, self._rt
        lib.afw_last_table_proposals(rt, self._props)
        props = {n: self._props.raw[k] for k, n in enumerate(self._names)
                 if self._props.raw[k] != 0xFF}  # fmt: skip
        acted = lib.afw_last_acted(rt)
        ctl = lib.afw_in_control(rt)
        return (props, {n for k, n in enumerate(self._names) if acted >> k & 1},
                self._names[ctl] if ctl >= 0 else None)  # fmt: skip

    def rng_state(self) -> int:
        """The shared generator's state (how far the decisions drew)."""
        return int(self._lib.afw_rng_state(self._rt))


def _finite(payoff: Any) -> float:
    p = float(payoff)
    if not math.isfinite(p):
        raise ValueError(f"payoff must be a finite number, got {payoff!r}")
    return p
