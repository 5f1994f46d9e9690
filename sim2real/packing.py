"""The rule-set binary: a rule set packed compactly and checkably for the robot.

A rule set is the versioned JSON envelope of :mod:`controllers.ruleset` (see
``docs/architecture.md``, "Rule sets")::

    {"format": "animat-ruleset", "version": 1, "architecture": ...,
     "modules": {name: {"kind": "strength" | "accuracy", "config": ...,
                        "classifiers": [...]}}, ...}

:func:`pack_ruleset` turns it into the binary that :func:`sim2real.deploy` sends over ISO-TP,
:func:`unpack_ruleset` checks and reads it back (the node's checks), and
:func:`sim2real.cheader.ruleset_to_c` writes a C header holding the same tables. Modules of
both learner kinds (``strength``: :class:`controllers.lcs.ClassifierSystem`; ``accuracy``:
:class:`controllers.xcs.XCSClassifierSystem`) go in one binary, in any mix.

Binary format, version 3 (all integers little-endian): version 2's header, descriptors and
tables, then a *runtime block* (below), then the metadata. The header is the same in
versions 1, 2 and 3:

========  =====  ==============================================================
offset    bytes  field
========  =====  ==============================================================
0         4      magic ``b"ANRS"``
4         2      format version (2; version 1 is still read)
6         2      header size (40)
8         4      total size in bytes
12        4      CRC-32 (zlib/IEEE) of the whole binary with these 4 bytes as zero
16        16     architecture name, ASCII, NUL-padded
32        2      number of modules
34        1      strength fraction bits (16)
35        1      flags (0)
36        4      metadata size (bytes of JSON at the end)
40        40 n   module descriptors (below)
...              one table per module: ``population`` records of its kind's layout
...              metadata: compact JSON ``{"configs": [module config, ...], "extra": {...}}``
========  =====  ==============================================================

A version-2 module descriptor (40 bytes) has a common part and a part that its learner
kind defines:

========  =====  ==============================================================
offset    bytes  field
========  =====  ==============================================================
0         16     module name, ASCII, NUL-padded
16        1      learner kind: 0 = ``strength``, 1 = ``accuracy`` (XCS)
17        1      reserved (0)
18        2      record size in bytes
20        4      population (records in the table)
24        8      the kind's shape (below)
32        4      table offset
36        4      table size (population x record size)
========  =====  ==============================================================

Each kind has its own code, shape and record layout; a reader dispatches on the kind byte
and rejects a kind it does not know (``bad_layout``, naming it), and the common part still
locates every table. Both kinds pack a condition of ``b`` bits as one integer
``care << b | value`` of ``ceil(2 b / 8)`` bytes (``care`` has a bit set where the condition
has 0 or 1, ``value`` the bits that must be 1; a message ``m`` matches when
``m & care == value``): a 4-bit condition is one byte.

**Kind 0, strength** (the paper's LCS; ``population`` = the config's ``population_size``,
at least 1):

- shape: conditions per rule ``n`` (1), condition bits ``b`` (1), action bits (1), bytes
  per condition (1), bytes per action (1), flag bytes (1), 2 zero bytes;
- record: ``n`` packed conditions, the packed action, the flags, the strength (4 bytes).

The action packs like a condition (a clear care bit is a pass-through ``*``). Flags
(:func:`rule_flags`): bit ``j`` = condition ``j`` negated (``~``), bit ``n + j`` =
condition ``j`` reads internal messages (``@``), bit ``2 n`` = internal classifier
(``=>``), in ``ceil((2 n + 1) / 8)`` bytes (one byte for up to 3 conditions).

**Kind 1, accuracy** (XCS: one condition per rule, a plain action, no message list;
``population`` = the macro-classifiers, 0 up to the config's ``population_size``: a fresh
XCS has none and covers when it learns):

- shape: condition bits ``b`` (1), action bits ``k`` (1), bytes per condition ``c`` (1),
  bytes per action ``a`` (1), prediction and error fraction bits (16), fitness fraction
  bits (31), action-set size fraction bits (12), 1 zero byte;
- record (``c + a + 28`` bytes: 30 for the robot's 4-bit conditions and actions):

========  =====  ===============  ==========================================================
offset    bytes  field            encoding
========  =====  ===============  ==========================================================
0         c      condition        ``care << b | value`` (``c = ceil(2 b / 8)``)
c         a      action           unsigned integer below ``n_actions`` (``a = ceil(k / 8)``)
c+a       4      prediction       int32, signed Q16.16: ``round(p * 2**16)``
c+a+4     4      error            uint32, unsigned Q16.16: ``round(e * 2**16)``
c+a+8     4      fitness          uint32, Q1.31: ``round(F * 2**31)``, at most ``2**31``
c+a+12    4      action-set size  uint32, Q20.12: ``round(as * 2**12)``, at least ``2**12``
c+a+16    4      numerosity       uint32, 1 .. ``population_size``
c+a+20    4      experience       uint32
c+a+24    4      time stamp       uint32 (the GA's clock)
========  =====  ===============  ==========================================================

The scales fit what the numbers hold. A prediction is a payoff estimate in the
environment's units, signed (the robot pays +1 and -2, the multiplexer 1000 or 0): signed
Q16.16 holds -32768 .. 32767.99998, exact to within half a step, ``2**-17`` (7.6e-6). The
error estimates ``|P - p|``, at least 0 and at most about the payoff range: unsigned
Q16.16, 0 .. 65535.99998, exact to within ``2**-17``. Fitness lies in [0, 1] (XCS moves it
towards a relative accuracy; covering starts it at ``fitness_init``): Q1.31 holds 0 .. 1
exactly to within ``2**-32`` (2.3e-10), except that a positive fitness never packs as 0: one
below ``2**-32`` comes back as one step, ``2**-31``, so that a classifier whose fitness has
decayed keeps a weight in the prediction array (a niche whose fitnesses were all 0 would
predict 0 there). The action-set size estimate lies in [1, ``population_size``] and
``population_size`` is at most 10**6 < 2**20: Q20.12 holds 1 .. 1048575.99976, exact to
within ``2**-13`` (1.2e-4; it only weighs the deletion vote). Numerosity, experience and time
stamp are exact integers. Packing refuses a number that does not fit, naming the module,
the classifier, the field and what to change; unpacking refuses bad masks, an action not in
use, a fitness above 1, an action-set size below 1, a numerosity of 0 or above the
population size, numerosities that sum to more than the population size, more records than
the population size and repeated rules (``invalid_ruleset``).

**The runtime block** (version 3) lies between the last table and the metadata; it carries,
as fixed-size numbers, everything the firmware (``firmware/``, C99 without a JSON or float
parser) needs to run the rule set: tables end + block size + metadata size = total size.

========  =====  ==============================================================
offset    bytes  field
========  =====  ==============================================================
0         4      block size B (these 4 bytes included; a multiple of 8)
4         1      architecture: 0 monolithic, 1 vectorial, 2 hierarchical, 3 switch,
                 4 tinbergen, 0xFF none that runs onboard (:data:`NO_ARCH`: learners
                 of no architecture, inputs no robot sends, a table the layout leaves
                 out, a tinbergen motivation other than ``hunger``)
5         1      the coordinator's table index (descriptor order), 0xFF for none
6         1      L, the layout's modules (0 with 0xFF)
7         1      0
8         8      ``stay_below`` (f64; 0.0 where the architecture has none)
16        32     the excitation levels, 4 x f64 (0.0 x 4 for tinbergen)
48        16 L   per layout module: table index (1), inputs n (1, at most 7), n pairs
                 (modality code, bits) (codes: ``contract.MODALITY_WIDTHS``'s order),
                 zero padding to 16 bytes
...              per table, in descriptor order: kind (1), F (1), 6 zero bytes, then
                 F x f64: every field of the module's config in dataclass order
                 (``LCSConfig``: 30, ``XCSConfig``: 27; ints and bools exactly, strings
                 as the index of the value in its tuple of choices)
...              tinbergen only: its section (below)
...              zero padding to B
========  =====  ==============================================================

The **tinbergen section** (architecture 4; :func:`tinbergen_section`) follows the parameter
records; the L layout records are the leaves. Nodes are numbered leaves first (layout
order, 0 .. L-1), then the centers above them in layout order (L ..); every table is a
leaf or a center, once. With C centers, M motivations and D domains its size is ``96 + 16 C
+ 8 M + 8 D`` (D follows from the size: no count byte, so a reader that knows no domains
refuses a section with them as one whose size does not fit its counts):

========  =====  ==============================================================
offset    bytes  field
========  =====  ==============================================================
0         4      section size S (these 4 bytes included; a multiple of 8)
4         1      C, the centers above the leaves
5         1      M, the motivations
6         1      the top level (1 without centers)
7         1      settle: rounds of competition within a cycle (0 .. 20; 0: the
                 previous cycle's inhibition)
8         88     11 x f64: release_threshold, release_hysteresis, inhibition,
                 stimulus_gain, motivation_gain, parent_gain, parent_levels (4, codes
                 00 01 10 11), stay_below (as in the head)
96        16 C   per center, children before parents: table index (1), level (1),
                 children k (1, 2 .. 8), 0 (1), its receptive field (4: bit j = leaf
                 j lies below it), k child node numbers (1 each), zero padding to 16
...       8 M    per motivation, in leaf order: the leaf (1), the internal message
                 (1: :data:`INTERNAL_CODES`, 0 = ``hunger``), its bits (1, 1 .. 8),
                 5 zero bytes
...       8 D    per leaf with a domain (``layout.params.domains``), in leaf order: the
                 leaf (1), its stimulus field's bits (1, the first input's, 1 .. 4), the
                 leaf it was split off (1: ``layout.params.split_from``, an earlier leaf
                 with a domain disjoint from it and the same inputs; 0xFF none), 0 (1),
                 the mask of its stimulus values (u32: bit v = stimulated by value v; bit
                 0 clear, no bit at or above 2**bits)
========  =====  ==============================================================

A loaded tinbergen rule set does not grow (``from_dict`` builds it without ``Growth``):
the section is the whole hierarchy the firmware runs; ``candidates`` and the growth
parameters (``associate``...) are not in it.

:func:`runtime_block` builds it from the rule set; reading a version-3 binary, the block
must be exactly the one its rule set gives (``bad_layout`` otherwise), so the block and the
JSON configs never disagree.

Version 2 (no runtime block) is still read. Version 1 (written before modules had kinds;
still read, every module as ``strength``) has 32-byte descriptors: name (16), population
(2), conditions per rule (1), condition bits (1), action bits (1), bytes per condition (1),
bytes per action (1), record size (1), table offset (4), table size (4). Version 2 exists
because those descriptors have no room for a kind: firmware must know a table's record
layout from the descriptor alone (not from the JSON metadata), and a version-1 reader must
refuse (``unsupported_version``) a binary whose tables it could misread.

**Fixed-point strengths**: unsigned Q16.16 (``round(strength * 65536)`` in 32 bits), so
strengths up to 65535.99998 are exact to within half a step, ``2**-17`` (7.6e-6) absolute;
an unpacked strength is clamped into the module's ``[min_strength, max_strength]`` (it can
only get closer to the original).

``json -> bin -> json`` is lossless otherwise: kinds, rules, configs, the integers and the
envelope's extra fields (``layout``, ``inputs``...) come back exactly, as
:func:`controllers.ruleset_to_dict` wrote them, and the numbers to the precisions above
(``bin -> json -> bin`` gives the same bytes). A module's resumable ``state`` (message
list, last action set, the XCS's clock and uniforms) is not carried: a deployed rule set
starts a fresh episode (an accuracy module's clock resumes at its newest time stamp).
"""

from __future__ import annotations

import dataclasses
import json
import os
import stat
import struct
import zlib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from contract import MODALITY_WIDTHS
from controllers import LCSConfig, Rule, ruleset_from_dict
from controllers.lcs_config import EFFECTOR_CHOICES, PAYMENTS
from controllers.learner import DEFAULT_KIND
from controllers.rules import MAX_BITS, unmask
from controllers.ruleset import ENVELOPE_KEYS, MAX_DEPTH, RULESET_FORMAT, RULESET_VERSION
from controllers.xcs_config import CROSSOVERS, MAX_ACTION_BITS, SELECTIONS, XCSConfig

#: First bytes of every rule-set binary.
MAGIC = b"ANRS"
#: The binary format version this code writes.
FORMAT_VERSION = 3
#: The binary format versions this code reads.
READ_VERSIONS = (1, 2, 3)
#: Architecture codes of the runtime block (version 3).
ARCH_CODES = {"monolithic": 0, "vectorial": 1, "hierarchical": 2, "switch": 3, "tinbergen": 4}
#: Modality codes of the runtime block: ``contract.MODALITY_WIDTHS``'s order.
MODALITY_CODES = {name: code for code, name in enumerate(MODALITY_WIDTHS)}
#: The runtime block's architecture code of a rule set the C runtime does not run:
#: learners that form no architecture, inputs no robot sends, a table the layout leaves out
#: (it packs and unpacks, but runs nowhere).
NO_ARCH = 0xFF
#: Codes of the internal-state (motivation) messages a tinbergen section names: the robot's
#: ``hunger`` (``sensors.hunger_bits`` wide, 1 to 8 bits; CycleStatus's HungerLevel).
INTERNAL_CODES = {"hunger": 0}
#: The tinbergen section: its head (size, counts, 11 parameters as f64), a center's record
#: and a motivation's record (module docstring).
TINBERGEN_HEAD = 8 + 8 * 11
TINBERGEN_CENTER = 16
TINBERGEN_MOTIVATION = 8
TINBERGEN_DOMAIN = 8
#: The most children of a center (``controllers.tinbergen.MAX_CHILDREN``).
TINBERGEN_MAX_CHILDREN = 8
#: Bytes of the runtime block before its layout records.
BLOCK_HEAD = 48
#: Bytes of one layout record of the runtime block.
BLOCK_LAYOUT_RECORD = 16
#: Most inputs one layout record holds.
BLOCK_MAX_INPUTS = 7
#: Learner kind -> its code in a module descriptor.
KIND_CODES = {"strength": 0, "accuracy": 1}
_KIND_NAMES = {code: kind for kind, code in KIND_CODES.items()}
#: Fraction bits of the fixed-point strengths (Q16.16).
STRENGTH_FRAC_BITS = 16
#: One step of the fixed-point strengths; packing rounds to the nearest step.
STRENGTH_STEP = 2.0**-STRENGTH_FRAC_BITS
#: Largest strength the binary can hold.
STRENGTH_MAX = (2**32 - 1) * STRENGTH_STEP
#: Fraction bits of the accuracy kind's predictions (signed Q16.16) and errors (Q16.16).
PREDICTION_FRAC_BITS = 16
#: Fraction bits of the accuracy kind's fitnesses (Q1.31, 0 .. 1).
FITNESS_FRAC_BITS = 31
#: Fraction bits of the accuracy kind's action-set size estimates (Q20.12, 1 .. 2**20).
AS_SIZE_FRAC_BITS = 12
#: Largest binary the node accepts (ISO-TP's 2016 length format carries it).
MAX_BINARY_SIZE = 1 << 20
#: Most conditions per rule the strength records hold (``LCSConfig``'s limit).
MAX_CONDITIONS = 8

_HEADER = struct.Struct("<4sHHII16sHBBI")
_DESC = struct.Struct("<16sBBHI8sII")
_DESC_V1 = struct.Struct("<16sHBBBBBBII")
HEADER_SIZE = _HEADER.size  # 40
DESCRIPTOR_SIZE = _DESC.size  # 40
_CRC_OFFSET = 12
_STRENGTH = struct.Struct("<I")
#: An accuracy record's numbers: prediction, error, fitness, action-set size, numerosity,
#: experience, time stamp.
_ACCURACY = struct.Struct("<iIIIIII")
_U32 = 2**32 - 1


class PackError(ValueError):
    """A rule-set binary that fails a check; ``reason`` is the DBC's deploy reason name.

    Attributes:
        reason: ``truncated``, ``bad_magic``, ``unsupported_version``, ``bad_size``,
            ``crc_mismatch``, ``bad_layout`` or ``invalid_ruleset``.
        detail: A number for the node's reply (the version found, the bytes present...).
    """

    def __init__(self, reason: str, message: str, detail: int = 0):
        super().__init__(message)
        self.reason = reason
        self.detail = int(detail)


# ----------------------------------------------------------------------------------------
# validation of the JSON form
# ----------------------------------------------------------------------------------------


def validate_ruleset(ruleset: Mapping[str, Any]) -> dict[str, Any]:
    """Check a rule-set envelope with the controllers' own loader; returns it as a dict.

    Raises:
        ValueError: Naming the bad field (from ``controllers.ruleset_from_dict``).
    """
    if not isinstance(ruleset, Mapping):
        raise ValueError(f"a rule set is a JSON object, got {type(ruleset).__name__}")
    ruleset_from_dict(ruleset, np.random.default_rng(0))
    return dict(ruleset)


def load_ruleset(source: str | os.PathLike | Mapping[str, Any] | bytes) -> dict[str, Any]:
    """A validated rule-set dict from a path (JSON or binary), a dict or packed bytes.

    A path must name a regular file (a folder, a FIFO or a device is refused before it is
    read, so nothing blocks).

    Raises:
        ValueError: The file is not JSON nor a rule-set binary, not a regular file, or the
            rule set is invalid (a binary's checks raise :class:`PackError`).
        FileNotFoundError: The path does not exist (the message names it).
        PermissionError: The file cannot be read (the message names it).
        TypeError: ``source`` is none of these.
    """
    if isinstance(source, bytes | bytearray):
        return unpack_ruleset(bytes(source))
    if isinstance(source, Mapping):
        return validate_ruleset(source)
    if not isinstance(source, str | os.PathLike):
        raise TypeError(
            "a rule set is a path, a dict or packed bytes, got " + type(source).__name__
        )
    path = Path(source)
    return ruleset_from_bytes(read_regular_file(path, "rule set"), path)


def ruleset_from_bytes(data: bytes, name: str | os.PathLike = "the rule set") -> dict[str, Any]:
    """A validated rule-set dict from a file's bytes (JSON or binary), ``name`` naming it in
    errors: :func:`load_ruleset` of a file whose bytes are already read.

    Raises:
        ValueError: Neither JSON nor a rule-set binary, or an invalid rule set.
    """
    path = name
    if data[:4] == MAGIC:
        return unpack_ruleset(data)
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: neither a JSON rule set nor a rule-set binary ({exc})") from None
    except RecursionError:
        raise ValueError(
            f"{path}: its JSON nests too deep to be a rule set (at most {MAX_DEPTH} levels)"
        ) from None
    try:
        return validate_ruleset(obj)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def read_regular_file(path: str | os.PathLike, what: str) -> bytes:
    """The bytes of a regular file, refusing anything else before reading it.

    The file is opened without blocking and checked with ``fstat``: a folder, a FIFO, a
    socket or a device is refused (reading a FIFO would wait for a writer forever).

    Raises:
        FileNotFoundError: No such file (the message names it and ``what``).
        PermissionError: It cannot be read.
        ValueError: It is not a regular file, or reading it fails.
    """
    name = os.fspath(path)
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise FileNotFoundError(f"no {what} file {name} (no such file)") from None
    except PermissionError:
        raise PermissionError(f"cannot read the {what} file {name}: permission denied") from None
    except OSError as exc:
        raise ValueError(f"cannot open the {what} file {name}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            raise ValueError(f"{name} is {kind}; the {what} must be a file")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    except OSError as exc:
        raise ValueError(f"cannot read the {what} file {name}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------------------
# fixed point
# ----------------------------------------------------------------------------------------


class FixedPoint(NamedTuple):
    """A fixed-point field of the records: ``round(value * 2**frac_bits)`` within bounds.

    Attributes:
        name: The field's name in the JSON classifiers (``strength``, ``prediction``...).
        frac_bits: Fraction bits.
        lo: Smallest raw value the field holds.
        hi: Largest raw value the field holds.
        fmt: The format and its range, for messages.
        fix: What to change when a value does not fit, for messages.
    """

    name: str
    frac_bits: int
    lo: int
    hi: int
    fmt: str
    fix: str

    @property
    def step(self) -> float:
        """One step (packing rounds to the nearest; the precision is half of it)."""
        return 2.0**-self.frac_bits

    def raw(self, value: Any) -> int:
        """The raw field of a number (round to nearest).

        Raises:
            ValueError: If the value is not a finite number or rounds outside the bounds.
        """
        try:
            raw = round(float(value) * 2.0**self.frac_bits)
        except (TypeError, ValueError, OverflowError):
            raw = None
        if raw is None or not self.lo <= raw <= self.hi:
            raise ValueError(
                f"{self.name} {value!r} does not fit the binary's {self.fmt}; {self.fix}"
            )
        return int(raw)

    def value(self, raw: int) -> float:
        """The number a raw field holds."""
        return raw * self.step


#: Strengths: unsigned Q16.16.
STRENGTH_Q = FixedPoint(
    "strength", STRENGTH_FRAC_BITS, 0, _U32,
    "unsigned Q16.16 strengths (0 .. 65535.99998)", "lower LCSConfig.max_strength",
)  # fmt: skip
#: Accuracy predictions: signed Q16.16.
PREDICTION_Q = FixedPoint(
    "prediction", PREDICTION_FRAC_BITS, -(2**31), 2**31 - 1,
    "signed Q16.16 predictions (-32768 .. 32767.99998)",
    "scale the payoffs down (a prediction stays within the range of the payoffs)",
)  # fmt: skip
#: Accuracy prediction errors: unsigned Q16.16.
ERROR_Q = FixedPoint(
    "error", PREDICTION_FRAC_BITS, 0, _U32, "unsigned Q16.16 errors (0 .. 65535.99998)",
    "scale the payoffs down (an error stays within the payoff range)",
)  # fmt: skip
#: Accuracy fitnesses: Q1.31, at most 1.
FITNESS_Q = FixedPoint(
    "fitness", FITNESS_FRAC_BITS, 0, 1 << FITNESS_FRAC_BITS, "Q1.31 fitnesses (0 .. 1)",
    "XCS keeps fitness in [0, 1] when XCSConfig.fitness_init <= 1: lower fitness_init",
)  # fmt: skip
#: Accuracy action-set size estimates: Q20.12, at least 1.
AS_SIZE_Q = FixedPoint(
    "as_size", AS_SIZE_FRAC_BITS, 1 << AS_SIZE_FRAC_BITS, _U32,
    "Q20.12 action-set sizes (1 .. 1048575.99976)",
    "an action-set size estimate is at least 1 (XCS starts it at 1) and at most "
    "XCSConfig.population_size",
)  # fmt: skip


def strength_to_fixed(strength: float) -> int:
    """Q16.16 of a strength (round to nearest).

    Raises:
        ValueError: If the strength is not finite or rounds outside 0 .. 2**32 - 1 steps.
    """
    return STRENGTH_Q.raw(strength)


def fitness_to_fixed(fitness: float) -> int:
    """Q1.31 of an accuracy classifier's fitness: round to nearest, except that a positive
    fitness is at least one step (``2**-31``), never 0.

    Raises:
        ValueError: If it is not finite or rounds outside 0 .. 1.
    """
    raw = FITNESS_Q.raw(fitness)
    return 1 if raw == 0 and float(fitness) > 0.0 else raw


def _to_count(value: Any, lo: int, what: str, fix: str) -> int:
    """An integer field of ``[lo, 2**32 - 1]``; ValueError naming ``what`` and ``fix``."""
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= _U32:
        raise ValueError(
            f"{what} {value!r} does not fit the binary's 32-bit counts ({lo} .. {_U32}); {fix}"
        )
    return value


# ----------------------------------------------------------------------------------------
# the records of each kind
# ----------------------------------------------------------------------------------------


def _nbytes(bits: int) -> int:
    return (bits + 7) // 8


class StrengthRecord(NamedTuple):
    """The fields of one strength record, as the binary holds them.

    Attributes:
        care: Per condition, the bits it cares for (set where the condition has 0 or 1).
        value: Per condition, the bits that must be 1.
        action_care: The action's care bits (clear for a pass-through ``*``).
        action_value: The action's value bits.
        flags: :func:`rule_flags`.
        strength: The strength, unsigned Q16.16.
    """

    care: tuple[int, ...]
    value: tuple[int, ...]
    action_care: int
    action_value: int
    flags: int
    strength: int


class AccuracyRecord(NamedTuple):
    """The fields of one accuracy (XCS) record, as the binary holds them (record order).

    Attributes:
        care: The bits the condition cares for.
        value: The bits that must be 1.
        action: The action.
        prediction: Signed Q16.16.
        error: Unsigned Q16.16.
        fitness: Q1.31.
        as_size: The action-set size estimate, Q20.12.
        numerosity: The numerosity.
        experience: The experience.
        time_stamp: The time stamp.
    """

    care: int
    value: int
    action: int
    prediction: int
    error: int
    fitness: int
    as_size: int
    numerosity: int
    experience: int
    time_stamp: int


class StrengthLayout(NamedTuple):
    """The record layout of a strength module: its sizes and the bytes they take."""

    n_conditions: int
    condition_bits: int
    action_bits: int

    @classmethod
    def of(cls, config: Mapping[str, Any]) -> StrengthLayout:
        """The layout of a module config (``n_conditions``, ``condition_bits``...)."""
        return cls(
            int(config["n_conditions"]), int(config["condition_bits"]), int(config["action_bits"])
        )

    @classmethod
    def from_shape(cls, shape: bytes) -> StrengthLayout:
        """The layout a descriptor's shape bytes name (checked by :meth:`check`)."""
        return cls(*shape[:3])

    @property
    def cond_bytes(self) -> int:
        """Bytes of one packed condition (``care << b | value``)."""
        return _nbytes(2 * self.condition_bits)

    @property
    def act_bytes(self) -> int:
        """Bytes of the packed action."""
        return _nbytes(2 * self.action_bits)

    @property
    def flag_bytes(self) -> int:
        """Bytes of the flags (:func:`rule_flags`)."""
        return _nbytes(2 * self.n_conditions + 1)

    @property
    def record(self) -> int:
        """Bytes of one record: conditions, action, flags, strength."""
        return self.n_conditions * self.cond_bytes + self.act_bytes + self.flag_bytes + 4

    @property
    def shape(self) -> bytes:
        """The descriptor's 8 shape bytes."""
        n, cb, ab = self
        return bytes((n, cb, ab, self.cond_bytes, self.act_bytes, self.flag_bytes, 0, 0))

    def check(self, what: str) -> None:
        """Raise ``PackError("bad_layout")`` unless the sizes are ones a record can hold."""
        n, cb, ab = self
        if not (1 <= n <= MAX_CONDITIONS and 1 <= cb <= MAX_BITS and 1 <= ab <= MAX_BITS):
            raise PackError(
                "bad_layout",
                f"{what}: bad sizes ({n} conditions of {cb} bits, {ab}-bit actions)",
            )

    def fields(self, entry: Mapping[str, Any], where: str) -> StrengthRecord:
        """The fields of a classifier's record (``where`` names it in errors).

        Raises:
            ValueError: If its strength does not fit the record (naming ``where``).
        """
        n, cb, ab = self
        rule = Rule.parse(entry["rule"], condition_bits=cb, action_bits=ab, n_conditions=n)
        care, value, a_care, a_value = rule.masks()
        try:
            strength = strength_to_fixed(entry["strength"])
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        return StrengthRecord(
            tuple(care), tuple(value), a_care, a_value, rule_flags(rule), strength
        )

    def pack(self, rec: StrengthRecord) -> bytes:
        """A record's bytes."""
        _n, cb, ab = self
        out = bytearray()
        for c, v in zip(rec.care, rec.value, strict=True):
            out += ((c << cb) | v).to_bytes(self.cond_bytes, "little")
        out += ((rec.action_care << ab) | rec.action_value).to_bytes(self.act_bytes, "little")
        out += rec.flags.to_bytes(self.flag_bytes, "little")
        return bytes(out + _STRENGTH.pack(rec.strength))


class AccuracyLayout(NamedTuple):
    """The record layout of an accuracy (XCS) module: its sizes and the bytes they take."""

    condition_bits: int
    action_bits: int

    @classmethod
    def of(cls, config: Mapping[str, Any]) -> AccuracyLayout:
        """The layout of a module config (``condition_bits``, ``action_bits``)."""
        return cls(int(config["condition_bits"]), int(config["action_bits"]))

    @classmethod
    def from_shape(cls, shape: bytes) -> AccuracyLayout:
        """The layout a descriptor's shape bytes name (checked by :meth:`check`)."""
        return cls(*shape[:2])

    @property
    def cond_bytes(self) -> int:
        """Bytes of the packed condition (``care << b | value``)."""
        return _nbytes(2 * self.condition_bits)

    @property
    def act_bytes(self) -> int:
        """Bytes of the action (a plain unsigned integer)."""
        return _nbytes(self.action_bits)

    @property
    def record(self) -> int:
        """Bytes of one record: condition, action and the seven numbers (28 bytes)."""
        return self.cond_bytes + self.act_bytes + _ACCURACY.size

    @property
    def shape(self) -> bytes:
        """The descriptor's 8 shape bytes."""
        cb, ab = self
        fracs = (PREDICTION_FRAC_BITS, FITNESS_FRAC_BITS, AS_SIZE_FRAC_BITS)
        return bytes((cb, ab, self.cond_bytes, self.act_bytes, *fracs, 0))

    def check(self, what: str) -> None:
        """Raise ``PackError("bad_layout")`` unless the sizes are ones a record can hold."""
        cb, ab = self
        if not (1 <= cb <= MAX_BITS and 1 <= ab <= MAX_ACTION_BITS):
            raise PackError(
                "bad_layout", f"{what}: bad sizes (conditions of {cb} bits, {ab}-bit actions)"
            )

    def fields(self, entry: Mapping[str, Any], where: str) -> AccuracyRecord:
        """The fields of a classifier's record (``where`` names it in errors).

        Raises:
            ValueError: If one of its numbers does not fit the record (naming ``where``,
                the field and what to change).
        """
        cb, ab = self
        rule = Rule.parse(entry["rule"], condition_bits=cb, action_bits=ab, n_conditions=1)
        (care,), (value,), _, action = rule.masks()
        try:
            numbers = accuracy_numbers(entry)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        return AccuracyRecord(care, value, action, *numbers)

    def pack(self, rec: AccuracyRecord) -> bytes:
        """A record's bytes."""
        cb, _ab = self
        return (
            ((rec.care << cb) | rec.value).to_bytes(self.cond_bytes, "little")
            + rec.action.to_bytes(self.act_bytes, "little")
            + _ACCURACY.pack(*rec[3:])
        )


def rule_flags(rule: Rule) -> int:
    """A rule's flag bits: negated conditions, internal-source conditions, internal rule."""
    n = len(rule.conditions)
    flags = sum(int(neg) << j for j, neg in enumerate(rule.negated))
    flags |= sum(int(src) << (n + j) for j, src in enumerate(rule.sources))
    return flags | int(rule.internal) << (2 * n)


def accuracy_numbers(entry: Mapping[str, Any]) -> tuple[int, ...]:
    """The raw fixed-point numbers of an accuracy classifier, in record order.

    Returns:
        ``(prediction, error, fitness, as_size, numerosity, experience, time_stamp)`` as the
        record holds them (Q16.16, Q16.16, Q1.31, Q20.12, then the integers).

    Raises:
        ValueError: Naming the field that does not fit and what to change.
    """
    return (
        PREDICTION_Q.raw(entry["prediction"]),
        ERROR_Q.raw(entry["error"]),
        fitness_to_fixed(entry["fitness"]),
        AS_SIZE_Q.raw(entry["as_size"]),
        _to_count(entry["numerosity"], 1, "numerosity", "use 1 .. XCSConfig.population_size"),
        _to_count(
            entry["experience"],
            0,
            "experience",
            "cap it (XCS only compares experience with thresholds below 2**32)",
        ),
        _to_count(
            entry["time_stamp"],
            0,
            "time_stamp",
            "subtract one offset from every time_stamp (only their differences count)",
        ),
    )


def module_records(
    name: str, module: Mapping[str, Any]
) -> tuple[StrengthLayout | AccuracyLayout, list[StrengthRecord] | list[AccuracyRecord]]:
    """A module's record layout and the fields of its records, as the binary holds them.

    Raises:
        ValueError: If a number does not fit its record (naming the module, the classifier
            and the field).
    """
    lay = _CODECS[module.get("kind", DEFAULT_KIND)].layout.of(module["config"])
    where = f"modules.{name}.classifiers"
    return lay, [lay.fields(e, f"{where}[{i}]") for i, e in enumerate(module["classifiers"])]


def _table(name: str, module: Mapping[str, Any]) -> tuple[StrengthLayout | AccuracyLayout, bytes]:
    """A module's record layout and its table (the records' bytes)."""
    lay, records = module_records(name, module)
    return lay, b"".join(lay.pack(r) for r in records)  # type: ignore[arg-type]


def _masks(blob: bytes, pos: int, nbytes: int, bits: int, bad: str) -> tuple[int, int]:
    """The ``(care, value)`` masks packed as ``care << bits | value`` in ``nbytes`` at
    ``pos``; ``PackError(bad)`` when a care bit lies beyond ``bits`` or a value bit is not
    cared for."""
    word = int.from_bytes(blob[pos : pos + nbytes], "little")
    full = (1 << bits) - 1
    care, value = word >> bits, word & full
    if care > full or value & ~care:
        raise PackError("invalid_ruleset", bad)
    return care, value


def _strength_classifiers(t: _Table, cfg: dict[str, Any], blob: bytes) -> list[dict[str, Any]]:
    """Read a strength module's records back (checked against its config)."""
    lay = t.layout
    n, cb, ab = lay
    sizes = (cfg.get("population_size"), cfg.get("n_conditions"),
             cfg.get("condition_bits"), cfg.get("action_bits"))  # fmt: skip
    if sizes != (t.population, n, cb, ab):
        raise PackError(
            "invalid_ruleset",
            f"module {t.name!r}: config sizes {sizes} differ from the table's "
            f"{(t.population, n, cb, ab)} (population, conditions, condition bits, action bits)",
        )
    try:
        lo, hi = float(cfg["min_strength"]), float(cfg["max_strength"])
    except (KeyError, TypeError, ValueError):
        raise PackError(
            "invalid_ruleset", f"module {t.name!r}: config lacks min/max_strength"
        ) from None
    classifiers = []
    p = t.offset
    for i in range(t.population):
        where = f"module {t.name!r} rule {i}"
        conds = []
        for _j in range(n):
            care, value = _masks(blob, p, lay.cond_bytes, cb, f"{where}: bad condition masks")
            conds.append(unmask(care, value, cb))
            p += lay.cond_bytes
        care, value = _masks(blob, p, lay.act_bytes, ab, f"{where}: bad action masks")
        action = unmask(care, value, ab)
        p += lay.act_bytes
        flags = int.from_bytes(blob[p : p + lay.flag_bytes], "little")
        p += lay.flag_bytes
        if flags >> (2 * n + 1):
            raise PackError("invalid_ruleset", f"{where}: bad flag bits")
        (raw,) = _STRENGTH.unpack_from(blob, p)
        p += 4
        try:
            rule = Rule(
                tuple(conds),
                action,
                negated=tuple(bool(flags >> j & 1) for j in range(n)),
                internal=bool(flags >> (2 * n) & 1),
                sources=tuple(bool(flags >> (n + j) & 1) for j in range(n)),
            )
        except ValueError as exc:
            raise PackError("invalid_ruleset", f"{where}: {exc}") from None
        classifiers.append({"rule": str(rule), "strength": min(max(STRENGTH_Q.value(raw), lo), hi)})
    return classifiers


def _accuracy_classifiers(t: _Table, cfg: dict[str, Any], blob: bytes) -> list[dict[str, Any]]:
    """Read an accuracy module's records back (checked against its config)."""
    cb, ab = t.layout
    try:
        xcfg = XCSConfig.from_dict(cfg)
    except ValueError as exc:
        raise PackError("invalid_ruleset", f"module {t.name!r}: {exc}") from None
    if (xcfg.condition_bits, xcfg.action_bits) != (cb, ab):
        raise PackError(
            "invalid_ruleset",
            f"module {t.name!r}: config sizes {(xcfg.condition_bits, xcfg.action_bits)} "
            f"differ from the table's {(cb, ab)} (condition bits, action bits)",
        )
    size, used = xcfg.population_size, xcfg.actions_used
    if t.population > size:
        raise PackError(
            "invalid_ruleset",
            f"module {t.name!r}: {t.population} classifiers exceed population_size={size}",
        )
    classifiers = []
    seen: dict[tuple[int, int, int], int] = {}
    total = 0
    p = t.offset
    for i in range(t.population):
        where = f"module {t.name!r} rule {i}"
        care, value = _masks(blob, p, t.layout.cond_bytes, cb, f"{where}: bad condition masks")
        p += t.layout.cond_bytes
        action = int.from_bytes(blob[p : p + t.layout.act_bytes], "little")
        p += t.layout.act_bytes
        pred, err, fit, asz, num, exp, ts = _ACCURACY.unpack_from(blob, p)
        p += _ACCURACY.size
        bad = None
        if action >= used:
            bad = f"action {action} is not in use (n_actions: actions 0..{used - 1})"
        elif (care, value, action) in seen:
            bad = f"repeats rule {seen[care, value, action]} (macro-classifiers are unique)"
        elif fit > FITNESS_Q.hi:
            bad = f"fitness {FITNESS_Q.value(fit)!r} is above 1"
        elif asz < AS_SIZE_Q.lo:
            bad = f"action-set size {AS_SIZE_Q.value(asz)!r} is below 1"
        elif not 1 <= num <= size:
            bad = f"numerosity {num} is outside 1..{size} (population_size)"
        if bad is not None:
            raise PackError("invalid_ruleset", f"{where}: {bad}")
        seen[care, value, action] = i
        total += num
        classifiers.append(
            {
                "rule": f"{unmask(care, value, cb)} -> {action:0{ab}b}",
                "prediction": PREDICTION_Q.value(pred),
                "error": ERROR_Q.value(err),
                "fitness": FITNESS_Q.value(fit),
                "numerosity": num,
                "experience": exp,
                "as_size": AS_SIZE_Q.value(asz),
                "time_stamp": ts,
            }
        )
    if total > size:
        raise PackError(
            "invalid_ruleset",
            f"module {t.name!r}: the numerosities sum to {total}, above population_size={size}",
        )
    return classifiers


class _Codec(NamedTuple):
    """How the records of one learner kind pack and unpack.

    Attributes:
        layout: The kind's layout class (``of(config)``, ``from_shape(shape)``; its
            ``fields(entry, where)`` encodes a record, ``pack(fields)`` writes its bytes).
        classifiers: ``(table, config, binary) -> classifiers``, checked.
        min_population: The fewest records a table of the kind has.
    """

    layout: type[StrengthLayout] | type[AccuracyLayout]
    classifiers: Callable[[_Table, dict[str, Any], bytes], list[dict[str, Any]]]
    min_population: int


_CODECS = {
    "strength": _Codec(StrengthLayout, _strength_classifiers, 1),
    "accuracy": _Codec(AccuracyLayout, _accuracy_classifiers, 0),
}
assert set(_CODECS) == set(KIND_CODES)


# ----------------------------------------------------------------------------------------
# packing
# ----------------------------------------------------------------------------------------


def _ascii_field(text: str, what: str) -> bytes:
    if not isinstance(text, str) or not text:
        raise ValueError(f"{what} must be a non-empty string")
    try:
        raw = text.encode("ascii")
    except UnicodeEncodeError:
        raise ValueError(f"{what} {text!r} must be ASCII to fit the binary header") from None
    if len(raw) > 16 or b"\0" in raw:
        raise ValueError(f"{what} {text!r} must be at most 16 ASCII characters (no NUL)")
    return raw.ljust(16, b"\0")


#: The codes of a config's string fields in the runtime block: the value's index here.
_CHOICES = {
    "payment": PAYMENTS,
    "effector_choice": EFFECTOR_CHOICES,
    "crossover": CROSSOVERS,
    "selection": SELECTIONS,
}
_CONFIG_CLASSES = {"strength": LCSConfig, "accuracy": XCSConfig}


#: Integers a runtime block's doubles hold exactly (and the firmware takes): |n| < 2**53.
EXACT_INT = 1 << 53


def config_numbers(kind: str, config: Any) -> list[float]:
    """A learner config's fields as the runtime block holds them: every field of its
    dataclass, in order, as a float (ints and bools exactly, strings as their choice's
    index)."""
    out = []
    for f in dataclasses.fields(_CONFIG_CLASSES[kind]):
        v = getattr(config, f.name)
        if isinstance(v, str):
            v = _CHOICES[f.name].index(v)
        elif isinstance(v, int) and not isinstance(v, bool) and not -EXACT_INT < v < EXACT_INT:
            raise ValueError(
                f"{kind} config {f.name}={v}: the binary holds config numbers as doubles, "
                f"exact only below 2**53 ({EXACT_INT}); use a smaller value (an XCS's GA stays "
                "off at theta_ga=2**52)"
            )
        out.append(float(v))
    return out


def runtime_block(ruleset: Mapping[str, Any]) -> bytes:
    """The runtime block of a (valid) rule set: what the firmware needs to run it without
    reading the JSON metadata (format version 3; see the module docstring)."""
    from controllers.architectures import EXCITATION_LEVELS, from_dict

    names = list(ruleset["modules"])
    try:
        ctrl = from_dict(ruleset, np.random.default_rng(0))
        used = [s.name for s in ctrl.specs] + [c for c in [ctrl.coordinator_name] if c]
        tinbergen = ctrl.architecture == "tinbergen"
        if tinbergen:
            used += [c.name for c in ctrl.centers]
        runs = (
            ctrl.architecture in ARCH_CODES
            and sorted(used) == sorted(names)
            and all(
                len(spec.inputs) <= BLOCK_MAX_INPUTS
                and all(m in MODALITY_CODES for m, _ in spec.inputs)
                for spec in ctrl.specs
            )
            and (
                not tinbergen
                or (
                    len(ctrl.specs) <= 32  # a center's field: a 32-bit mask of leaves
                    and all(m in INTERNAL_CODES for m, _ in ctrl.motivations.values())
                )
            )
        )
    except ValueError:
        runs = False
    if not runs:  # learners of no architecture, or inputs no robot sends: code 0xFF
        learners = ruleset_from_dict(ruleset, np.random.default_rng(0)).modules
        head = struct.pack("<IBBBBd4d", 0, NO_ARCH, 0xFF, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return _block(bytearray(head), ruleset, names, learners)
    coord = ctrl.coordinator_name
    params = ctrl.params
    levels = params.get("excitation_levels", EXCITATION_LEVELS)
    if tinbergen:  # no excitation levels: its parents' levels are in its own section
        levels = (0.0, 0.0, 0.0, 0.0)
    out = bytearray(
        struct.pack(
            "<IBBBBd4d",
            0,
            ARCH_CODES[ctrl.architecture],
            names.index(coord) if coord is not None else 0xFF,
            len(ctrl.specs),
            0,
            float(params.get("stay_below", 0.0)),
            *(float(v) for v in levels),
        )
    )
    for spec in ctrl.specs:
        rec = bytes([names.index(spec.name), len(spec.inputs)])
        for modality, bits in spec.inputs:
            rec += bytes([MODALITY_CODES[modality], bits])
        out += rec.ljust(BLOCK_LAYOUT_RECORD, b"\0")
    tail = tinbergen_section(ctrl, names) if tinbergen else b""
    return _block(out, ruleset, names, ctrl.learners, tail)  # every table is one of them


def tinbergen_section(ctrl: Any, names: list[str]) -> bytes:
    """The runtime block's tinbergen section of a loaded :class:`controllers.tinbergen.
    Tinbergen` (module docstring): its parameters, centers and motivations, as the C
    runtime reads them. ``names`` are the tables in descriptor order."""
    leaves = [s.name for s in ctrl.specs]
    centers = list(ctrl.centers)
    index = {n: k for k, n in enumerate([*leaves, *(c.name for c in centers)])}
    mots = sorted(ctrl.motivations.items(), key=lambda kv: leaves.index(kv[0]))
    nums = (
        ctrl.threshold,
        ctrl.hysteresis,
        ctrl.inhibition,
        ctrl.stimulus_gain,
        ctrl.motivation_gain,
        ctrl.parent_gain,
        *ctrl.parent_levels,
        ctrl.stay_below,
    )
    if len(centers) > 0xFF or len(mots) > 0xFF or len(leaves) + len(centers) > 0xFF:
        raise ValueError("tinbergen: more centers than the runtime block counts (255)")
    out = bytearray(
        struct.pack("<IBBBB11d", 0, len(centers), len(mots), ctrl.top, ctrl.settle, *nums)
    )
    for c in centers:
        field = 0
        for leaf in ctrl.field[c.name]:
            field |= 1 << leaves.index(leaf)
        rec = bytes([names.index(c.name), c.level, len(c.children), 0])
        rec += struct.pack("<I", field)
        rec += bytes(index[ch] for ch in c.children).ljust(TINBERGEN_MAX_CHILDREN, b"\0")
        out += rec
    for leaf, (modality, bits) in mots:
        rec = bytes([leaves.index(leaf), INTERNAL_CODES[modality], bits])
        out += rec.ljust(TINBERGEN_MOTIVATION, b"\0")
    for k, spec in enumerate(ctrl.specs):
        values = ctrl.domains.get(spec.name)
        if values is not None:
            mask = sum(1 << v for v in values)
            source = ctrl.split_from.get(spec.name)
            src = 0xFF if source is None else leaves.index(source)
            out += struct.pack("<BBBxI", k, spec.inputs[0][1], src, mask)
    struct.pack_into("<I", out, 0, len(out))
    return bytes(out)


def _block(
    out: bytearray, ruleset: Mapping[str, Any], names: list[str], learners, tail: bytes = b""
) -> bytes:
    """The block from its head and layout records: the parameter records, the
    architecture's own section (``tail``: tinbergen's), padding, size."""
    for name in names:
        kind = ruleset["modules"][name].get("kind", DEFAULT_KIND)
        nums = config_numbers(kind, learners[name].config)
        out += struct.pack(f"<BB6x{len(nums)}d", KIND_CODES[kind], len(nums), *nums)
    out += tail
    out += b"\0" * (-len(out) % 8)
    struct.pack_into("<I", out, 0, len(out))
    return bytes(out)


class BinaryTooLarge(ValueError):
    """The packed rule set is larger than :data:`MAX_BINARY_SIZE` (what the node accepts)."""


def pack_ruleset(ruleset: Mapping[str, Any]) -> bytes:
    """Pack a rule set into the binary (see the module docstring for the layout).

    Args:
        ruleset: The rule-set envelope (validated here with the controllers' loader).

    Returns:
        The binary (format :data:`FORMAT_VERSION`), CRC included.

    Raises:
        ValueError: If the rule set is invalid, has a module of a kind the binary does not
            carry, a name does not fit the header, or a number does not fit its fixed-point
            or integer field (naming the module, the classifier and the field).
    """
    rs = validate_ruleset(ruleset)
    arch = _ascii_field(rs["architecture"], "architecture")
    modules = rs["modules"]
    if len(modules) > 0xFFFF:
        raise ValueError("too many modules for the binary (at most 65535)")
    descs: list[bytes] = []
    tables: list[bytes] = []
    configs: list[dict[str, Any]] = []
    offset = HEADER_SIZE + DESCRIPTOR_SIZE * len(modules)
    for name, mod in modules.items():
        kind = mod.get("kind", DEFAULT_KIND)
        if kind not in KIND_CODES:
            raise ValueError(
                f"modules.{name}: a {kind!r} module does not fit the binary yet (it carries "
                f"{', '.join(KIND_CODES)} modules)"
            )
        configs.append(dict(mod["config"]))
        lay, table = _table(name, mod)
        pop = len(mod["classifiers"])
        descs.append(
            _DESC.pack(
                _ascii_field(name, "module name"),
                KIND_CODES[kind],
                0,
                lay.record,
                pop,
                lay.shape,
                offset,
                len(table),
            )
        )
        tables.append(table)
        offset += len(table)
    block = runtime_block(rs)
    offset += len(block)
    extra = {k: v for k, v in rs.items() if k not in ENVELOPE_KEYS}
    meta = json.dumps(
        {"configs": configs, "extra": extra}, sort_keys=True, separators=(",", ":")
    ).encode("utf-8")
    total = offset + len(meta)
    if total > MAX_BINARY_SIZE:
        raise BinaryTooLarge(
            f"the packed rule set has {total} bytes; the node accepts at most {MAX_BINARY_SIZE}"
        )
    header = _HEADER.pack(
        MAGIC,
        FORMAT_VERSION,
        HEADER_SIZE,
        total,
        0,
        arch,
        len(modules),
        STRENGTH_FRAC_BITS,
        0,
        len(meta),
    )
    blob = bytearray(header + b"".join(descs) + b"".join(tables) + block + meta)
    struct.pack_into("<I", blob, _CRC_OFFSET, zlib.crc32(blob))
    return bytes(blob)


def with_strength_tables(
    blob: bytes, learned: Callable[[str], tuple[bytes, Sequence[float]]]
) -> bytes:
    """``blob`` (a version-3 binary) with each strength table's records replaced by
    ``learned(name)``: the records' packed rules (conditions, action, flags; ``population x
    (record - 4)`` bytes) and their strengths (written as unsigned Q16.16); the header's
    CRC recomputed. Other kinds' tables stay as they are. What a learning C runtime holds,
    written back into the binary it was deployed from (a pull from the firmware engine).

    Raises:
        ValueError: If ``learned`` gives a table of another size than the descriptor's.
    """
    version, n_mod, _ = check_header(blob)
    out = bytearray(blob)
    tables, _ = _tables(blob, version, n_mod)
    for t in tables:
        if t.kind != "strength":
            continue
        rules, strengths = learned(t.name)
        record = t.layout.record
        body = record - 4
        if len(rules) != t.population * body or len(strengths) != t.population:
            raise ValueError(
                f"module {t.name!r}: the runtime holds {len(rules)} bytes of rules and "
                f"{len(strengths)} strengths for {t.population} records of {record} bytes"
            )
        for i in range(t.population):
            at = t.offset + i * record
            out[at : at + body] = rules[i * body : (i + 1) * body]
            struct.pack_into("<I", out, at + body, strength_to_fixed(float(strengths[i])))
    struct.pack_into("<I", out, _CRC_OFFSET, binary_crc(bytes(out)))
    return bytes(out)


def with_accuracy_classifiers(
    ruleset: Mapping[str, Any], learned: Callable[[str], tuple[Any, Any]]
) -> dict[str, Any]:
    """A copy of ``ruleset`` whose accuracy modules' classifiers are ``learned(name)``:
    what a learning C runtime holds (``FirmwareController.accuracy_table``: rows of
    prediction, error, fitness, action-set size, and of care, value, action, numerosity,
    experience, time stamp, in population order), as the Python XCS's ``to_dict`` lists
    them (its resumable ``state`` dropped). An XCS's table grows and shrinks as it learns, so
    the rule set is packed anew (a pull from the firmware engine: strength tables then go
    in with :func:`with_strength_tables`)."""
    from controllers.rules import unmask

    out = dict(ruleset)
    out["modules"] = modules = {}
    for name, mod in ruleset["modules"].items():
        if mod.get("kind", "strength") != "accuracy":
            modules[name] = mod
            continue
        cfg = mod["config"]
        cb, ab = cfg["condition_bits"], cfg["action_bits"]
        nums, ints = learned(name)
        classifiers = []
        for (p, e, f, a), (care, value, act, num, exp, ts) in zip(
            (tuple(map(float, r)) for r in nums), (tuple(map(int, r)) for r in ints),
            strict=True,
        ):  # fmt: skip
            classifiers.append({
                "rule": f"{unmask(care, value, cb)} -> {act:0{ab}b}", "prediction": p,
                "error": e, "fitness": f, "numerosity": num, "experience": exp, "as_size": a,
                "time_stamp": ts,
            })  # fmt: skip
        modules[name] = {k: v for k, v in mod.items() if k != "state"}
        modules[name]["classifiers"] = classifiers
    return out


def binary_crc(blob: bytes) -> int:
    """The CRC-32 the header must hold: over the whole binary with the CRC field as zero."""
    b = bytearray(blob)
    b[_CRC_OFFSET : _CRC_OFFSET + 4] = b"\0\0\0\0"
    return zlib.crc32(b)


def header_crc(blob: bytes) -> int:
    """The CRC-32 a binary's header holds (the rule set's identity in exports and C)."""
    return struct.unpack_from("<I", blob, _CRC_OFFSET)[0]


def header_version(blob: bytes) -> int:
    """The format version a binary's header holds (read, not checked: see
    :func:`check_header`)."""
    return _HEADER.unpack_from(blob)[1]


# ----------------------------------------------------------------------------------------
# unpacking (the node's checks)
# ----------------------------------------------------------------------------------------


class _Table(NamedTuple):
    """One module descriptor, as read."""

    name: str
    kind: str
    population: int
    layout: StrengthLayout | AccuracyLayout
    offset: int
    size: int


def _text(raw: bytes, what: str) -> str:
    s = raw.rstrip(b"\0")
    if not s or b"\0" in s:
        raise PackError("bad_layout", f"{what} is empty or not NUL-padded")
    try:
        return s.decode("ascii")
    except UnicodeDecodeError:
        raise PackError("bad_layout", f"{what} is not ASCII") from None


def check_header(blob: bytes) -> tuple[int, int, int]:
    """The checks of the header: length, magic, version, sizes and CRC.

    Returns:
        ``(format version, number of modules, metadata size)``.

    Raises:
        PackError: With the reason of the first failed check.
    """
    if len(blob) < HEADER_SIZE:
        raise PackError(
            "truncated",
            f"truncated: {len(blob)} bytes, less than the {HEADER_SIZE}-byte header",
            len(blob),
        )
    magic, version, hsize, total, crc, _arch, n_mod, frac, flags, meta_size = _HEADER.unpack_from(
        blob
    )
    if magic != MAGIC:
        raise PackError("bad_magic", f"bad magic {magic!r}: not an animat rule-set binary")
    if version not in READ_VERSIONS:
        raise PackError(
            "unsupported_version",
            f"unsupported format version {version}; this node reads versions "
            f"{', '.join(map(str, READ_VERSIONS))}",
            version,
        )
    if hsize != HEADER_SIZE:
        raise PackError("bad_size", f"header size {hsize}, expected {HEADER_SIZE}", hsize)
    if total > len(blob):
        raise PackError(
            "truncated",
            f"truncated: the header says {total} bytes, got {len(blob)}",
            min(len(blob), 0xFFFF),
        )
    if total < len(blob):
        raise PackError(
            "bad_size",
            f"the header says {total} bytes, got {len(blob)} ({len(blob) - total} extra)",
            min(len(blob), 0xFFFF),
        )
    if crc != binary_crc(blob):
        raise PackError(
            "crc_mismatch",
            f"CRC-32 mismatch: header 0x{crc:08x}, computed 0x{binary_crc(blob):08x}",
        )
    if frac != STRENGTH_FRAC_BITS or flags != 0 or n_mod < 1:
        raise PackError(
            "bad_layout",
            f"bad header fields: {n_mod} modules, {frac} fraction bits, flags {flags}",
        )
    return version, n_mod, meta_size


def _descriptor_v1(blob: bytes, pos: int, k: int) -> _Table:
    name_raw, pop, n, cb, ab, cond_bytes, act_bytes, record, off, size = _DESC_V1.unpack_from(
        blob, pos
    )
    name = _text(name_raw, f"module {k} name")
    lay = StrengthLayout(n, cb, ab)
    lay.check(f"module {name!r}")
    if (cond_bytes, act_bytes, record) != (lay.cond_bytes, lay.act_bytes, lay.record):
        raise PackError("bad_layout", f"module {name!r}: record layout does not match sizes")
    return _Table(name, DEFAULT_KIND, pop, lay, off, size)


def _descriptor(blob: bytes, pos: int, k: int) -> _Table:
    name_raw, code, reserved, record, pop, shape, off, size = _DESC.unpack_from(blob, pos)
    name = _text(name_raw, f"module {k} name")
    if code not in _KIND_NAMES:
        known = ", ".join(f"{c} = {kind}" for c, kind in _KIND_NAMES.items())
        raise PackError(
            "bad_layout",
            f"module {name!r}: learner kind code {code} is not one this node reads ({known})",
        )
    kind = _KIND_NAMES[code]
    lay = _CODECS[kind].layout.from_shape(shape)
    lay.check(f"module {name!r}")
    if reserved or shape != lay.shape or record != lay.record:
        raise PackError("bad_layout", f"module {name!r}: record layout does not match sizes")
    return _Table(name, kind, pop, lay, off, size)


def _tables(blob: bytes, version: int, n_mod: int) -> tuple[list[_Table], int]:
    """The module descriptors, checked to tile the binary; and where the metadata starts."""
    read, size = (_descriptor_v1, _DESC_V1.size) if version == 1 else (_descriptor, _DESC.size)
    expect = HEADER_SIZE + size * n_mod
    if expect > len(blob):
        raise PackError("bad_layout", f"{n_mod} module descriptors do not fit the binary")
    tables = []
    for k in range(n_mod):
        t = read(blob, HEADER_SIZE + size * k, k)
        if t.population < _CODECS[t.kind].min_population:
            raise PackError("bad_layout", f"module {t.name!r}: no classifiers")
        end = t.offset + t.size
        if t.offset != expect or t.size != t.population * t.layout.record or end > len(blob):
            raise PackError(
                "bad_layout",
                f"module {t.name!r}: table at {t.offset}+{t.size} does not fit the binary",
            )
        expect = end
        tables.append(t)
    return tables, expect


def unpack_ruleset(blob: bytes) -> dict[str, Any]:
    """Check a rule-set binary (format version 1 or 2) and read it back into the envelope.

    Returns:
        The rule set (validated by the controllers' loader), every module with its
        ``kind``, its numbers rounded to their fixed-point precision (strengths clamped into
        each module's strength bounds) and no ``state``.

    Raises:
        PackError: A ValueError whose ``reason`` names the failed check.
    """
    blob = bytes(blob)
    version, n_mod, meta_size = check_header(blob)
    arch = _text(blob[16:32], "architecture")
    tables, meta_at = _tables(blob, version, n_mod)
    block_at = meta_at
    if version >= 3:
        meta_at += _block_size(blob, block_at, meta_size)
    if meta_at + meta_size != len(blob):
        raise PackError(
            "bad_layout", f"metadata of {meta_size} bytes at {meta_at} does not end the binary"
        )
    try:
        meta = json.loads(blob[meta_at:].decode("utf-8"))
        configs = meta["configs"]
        extra = meta["extra"]
        if not isinstance(configs, list) or not isinstance(extra, dict):
            raise TypeError("configs must be a list and extra an object")
    except (UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise PackError("invalid_ruleset", f"metadata is not valid: {exc}") from None
    except RecursionError:
        raise PackError(
            "invalid_ruleset", f"metadata nests too deep (at most {MAX_DEPTH} levels)"
        ) from None
    if len(configs) != n_mod:
        raise PackError(
            "invalid_ruleset", f"metadata has {len(configs)} configs for {n_mod} modules"
        )
    names = [t.name for t in tables]
    if len(set(names)) != len(names):
        raise PackError("invalid_ruleset", f"module names repeat: {names}")
    clash = [k for k in extra if k in ENVELOPE_KEYS]
    if clash:
        raise PackError(
            "invalid_ruleset", f"metadata extra fields clash with the envelope: {clash}"
        )
    modules: dict[str, Any] = {}
    for t, cfg in zip(tables, configs, strict=True):
        if not isinstance(cfg, dict):
            raise PackError("invalid_ruleset", f"module {t.name!r}: config is not an object")
        modules[t.name] = {
            "kind": t.kind,
            "config": cfg,
            "classifiers": _CODECS[t.kind].classifiers(t, cfg, blob),
        }
    out: dict[str, Any] = {
        "format": RULESET_FORMAT,
        "version": RULESET_VERSION,
        "architecture": arch,
        "modules": modules,
        **extra,
    }
    try:
        validate_ruleset(out)
    except ValueError as exc:
        raise PackError("invalid_ruleset", f"invalid rule set: {exc}") from None
    if version >= 3:
        try:
            expected = runtime_block(out)
        except ValueError as exc:
            raise PackError("bad_layout", f"runtime block: {exc}") from None
        if blob[block_at:meta_at] != expected:
            raise PackError(
                "bad_layout", "the runtime block does not match the rule set it comes with"
            )
    return out


def _block_size(blob: bytes, at: int, meta_size: int) -> int:
    """The size a version-3 runtime block at ``at`` says it has, checked to fit."""
    if at + 4 > len(blob):
        raise PackError("bad_layout", "no runtime block after the tables")
    (size,) = struct.unpack_from("<I", blob, at)
    if size < BLOCK_HEAD or size % 8 or at + size + meta_size != len(blob):
        raise PackError(
            "bad_layout", f"a runtime block of {size} bytes at {at} does not fit the binary"
        )
    return size
