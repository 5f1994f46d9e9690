"""The C header of a rule set: its packed tables as typed C arrays, for firmware.

:func:`ruleset_to_c` writes a C99 header (stb style: declarations always, definitions under
``<PREFIX>_RULESET_IMPLEMENTATION``) holding per module the tables of its
:mod:`sim2real.packing` records, the module's kind, sizes and config as ``#define`` s, and
the binary itself exactly as deployed over CAN, with its CRC-32:

- a ``strength`` module: condition and action masks, the flags and the Q16.16 strengths;
- an ``accuracy`` (XCS) module: condition masks, the actions, the signed Q16.16
  predictions, the Q16.16 errors, the Q1.31 fitnesses, the Q20.12 action-set sizes, the
  numerosities, experiences and time stamps.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from controllers.xcs_config import XCSConfig
from sim2real.packing import (
    AS_SIZE_FRAC_BITS,
    FITNESS_FRAC_BITS,
    KIND_CODES,
    PREDICTION_FRAC_BITS,
    STRENGTH_FRAC_BITS,
    AccuracyLayout,
    AccuracyRecord,
    StrengthLayout,
    StrengthRecord,
    header_crc,
    header_version,
    module_records,
    pack_ruleset,
    unpack_ruleset,
)

#: One array of a module: its C declaration (without ``extern``), its initialisers and how
#: many go on a line.
_Array = tuple[str, list[str], int]


def _c_ident(name: str) -> str:
    ident = re.sub(r"[^0-9A-Za-z_]", "_", name)
    if not ident or ident[0].isdigit():
        ident = "m_" + ident
    return ident


def _c_type(bits: int) -> str:
    for width in (8, 16, 32, 64):
        if bits <= width:
            return f"uint{width}_t"
    raise ValueError(f"{bits} bits do not fit a C integer")  # pragma: no cover


def _c_int(v: int, bits: int) -> str:
    suffix = "ull" if bits > 32 else ("u" if bits > 16 else "")
    return f"0x{v:x}{suffix}" if bits > 8 else str(v)


def _c_int32(v: int) -> str:
    """A signed 32-bit initialiser (``INT32_MIN`` has no literal of its own)."""
    return "(-2147483647 - 1)" if v == -(2**31) else str(v)


def _c_rows(values: list[str], per_line: int = 12, indent: str = "    ") -> str:
    lines = []
    for i in range(0, len(values), per_line):
        lines.append(indent + ", ".join(values[i : i + per_line]) + ",")
    return "\n".join(lines)


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _config_defines(macro: str, config: Mapping[str, Any]) -> list[str]:
    """``#define`` s of a module config's numeric, boolean and string fields."""
    out = []
    for key, value in config.items():
        k = re.sub(r"[^0-9A-Za-z_]", "_", str(key)).upper()
        if isinstance(value, bool):
            out.append(f"#define {macro}_CFG_{k} {int(value)}")
        elif isinstance(value, int):
            out.append(f"#define {macro}_CFG_{k} {value}")
        elif isinstance(value, float):
            out.append(f"#define {macro}_CFG_{k} {value!r}")
        elif isinstance(value, str):
            out.append(f"#define {macro}_CFG_{k} {_c_string(value)}")
    return out


def _strength_tables(
    m: str, M: str, config: Mapping[str, Any], lay: StrengthLayout, records: list[StrengthRecord]
) -> tuple[list[str], list[_Array]]:
    """The ``#define`` s and arrays of a strength module (its config adds nothing)."""
    n, cb, ab = lay
    pop = len(records)
    ct, at = _c_type(cb), _c_type(ab)
    care_rows = ["{" + ", ".join(_c_int(c, cb) for c in r.care) + "}" for r in records]
    val_rows = ["{" + ", ".join(_c_int(v, cb) for v in r.value) + "}" for r in records]
    defines = [f"#define {M}_N_CONDITIONS {n}"]
    arrays = [
        (f"const {ct} {m}_care[{pop}][{n}]", care_rows, 4),
        (f"const {ct} {m}_value[{pop}][{n}]", val_rows, 4),
        (f"const {at} {m}_action_care[{pop}]", [_c_int(r.action_care, ab) for r in records], 12),
        (f"const {at} {m}_action_value[{pop}]", [_c_int(r.action_value, ab) for r in records], 12),
        (f"const uint32_t {m}_flags[{pop}]", [f"0x{r.flags:x}u" for r in records], 8),
        (f"const uint32_t {m}_strength_q16[{pop}]", [f"{r.strength}u" for r in records], 8),
    ]
    return defines, arrays


def _accuracy_tables(
    m: str, M: str, config: Mapping[str, Any], lay: AccuracyLayout, records: list[AccuracyRecord]
) -> tuple[list[str], list[_Array]]:
    """The ``#define`` s and arrays of an accuracy module (one zero entry per array when
    it has no classifiers: C has no empty arrays)."""
    cb, ab = lay
    ct, at = _c_type(cb), _c_type(ab)
    rows = [
        [_c_int(r.care, cb), _c_int(r.value, cb), _c_int(r.action, ab), _c_int32(r.prediction)]
        + [f"{x}u" for x in r[4:]]  # error .. time_stamp, unsigned
        for r in records
    ] or [["0"] * len(AccuracyRecord._fields)]
    cols = [list(col) for col in zip(*rows, strict=True)]
    dim = len(rows)
    micro = sum(r.numerosity for r in records)
    defines = [
        f"#define {M}_N_CONDITIONS 1",
        f"#define {M}_MICRO {micro}",
        f"#define {M}_ACTIONS_USED {XCSConfig.from_dict(config).actions_used}",
    ]
    names = [
        (ct, "care", 12),
        (ct, "value", 12),
        (at, "action", 12),
        ("int32_t", "prediction_q16", 8),
        ("uint32_t", "error_q16", 8),
        ("uint32_t", "fitness_q31", 6),
        ("uint32_t", "as_size_q12", 8),
        ("uint32_t", "numerosity", 12),
        ("uint32_t", "experience", 12),
        ("uint32_t", "time_stamp", 12),
    ]
    arrays = [
        (f"const {t} {m}_{nm}[{dim}]", col, per)
        for (t, nm, per), col in zip(names, cols, strict=True)
    ]
    return defines, arrays


_TABLES = {"strength": _strength_tables, "accuracy": _accuracy_tables}


def ruleset_to_c(source: Mapping[str, Any] | bytes, prefix: str = "animat") -> str:
    """A C99 header with the packed tables of a rule set, for firmware.

    Declarations are always visible; define ``<PREFIX>_RULESET_IMPLEMENTATION`` in exactly one
    translation unit to get the definitions (stb style), so the header compiles warning-free
    with ``cc -std=c99 -Wall -Wextra -pedantic``. Per module ``m``, ``#define`` s of its
    kind (``<PREFIX>_M_KIND``, one of ``<PREFIX>_KIND_STRENGTH``/``_ACCURACY``), sizes
    (``_POPULATION``: records, ``_N_CONDITIONS``, ``_CONDITION_BITS``, ``_ACTION_BITS``) and
    numeric/boolean/string config fields (``_CFG_<FIELD>``), and its tables:

    - strength: ``<prefix>_m_care`` and ``<prefix>_m_value`` ``[population][n_conditions]``
      condition masks, ``_action_care`` and ``_action_value``, ``_flags`` (the binary's flag
      bits) and ``_strength_q16`` (Q16.16);
    - accuracy: ``_care`` and ``_value`` ``[population]`` (one condition per rule),
      ``_action``, ``_prediction_q16`` (``int32_t``, signed Q16.16), ``_error_q16``
      (Q16.16), ``_fitness_q31`` (Q1.31), ``_as_size_q12`` (Q20.12), ``_numerosity``,
      ``_experience`` and ``_time_stamp``; plus ``_MICRO`` (the numerosities' sum) and
      ``_ACTIONS_USED``. A module without classifiers has ``_POPULATION`` 0 and one zero
      entry per array.

    Plus ``<prefix>_ruleset_bin``, the binary exactly as deployed over CAN, with its CRC-32.

    Args:
        source: A rule-set dict (packed first) or its binary (used as it is).
        prefix: C identifier prefix (letters, digits, underscores).

    Raises:
        ValueError: If the rule set is invalid or the prefix is not a C identifier.
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix or ""):
        raise ValueError(f"prefix must be a C identifier like 'animat', got {prefix!r}")
    blob = bytes(source) if isinstance(source, bytes | bytearray) else pack_ruleset(source)
    rs = unpack_ruleset(blob)  # checks the header too
    version = header_version(blob)
    P = prefix.upper()
    crc = header_crc(blob)
    guard = f"{P}_RULESET_H"
    impl = f"{P}_RULESET_IMPLEMENTATION"
    decl: list[str] = []
    defs: list[str] = []
    head = [
        f"/* Generated by animat (sim2real.ruleset_to_c): architecture {rs['architecture']!s},",
        f" * {len(rs['modules'])} module(s), binary format {version}, CRC-32 0x{crc:08x}.",
        " * Condition j of rule i matches message m when (m & care[i][j]) == value[i][j]",
        " * (accuracy modules, one condition per rule: (m & care[i]) == value[i]).",
        " * Strength modules: strengths unsigned Q16.16 (value / 65536); flags (n conditions):",
        " * bit j negated, bit n+j reads internal messages, bit 2n internal classifier.",
        " * Accuracy modules: predictions signed Q16.16, errors Q16.16, fitnesses Q1.31",
        " * (value / 2^31), action-set sizes Q20.12 (value / 4096). Define",
        f" * {impl} in one .c file for the definitions. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <stdint.h>",
        "",
        f"#define {P}_RULESET_FORMAT_VERSION {version}",
        f"#define {P}_RULESET_CRC32 0x{crc:08x}u",
        f"#define {P}_RULESET_SIZE {len(blob)}u",
        f"#define {P}_RULESET_ARCHITECTURE {_c_string(rs['architecture'])}",
        f"#define {P}_RULESET_N_MODULES {len(rs['modules'])}",
        f"#define {P}_STRENGTH_FRAC_BITS {STRENGTH_FRAC_BITS}",
        f"#define {P}_PREDICTION_FRAC_BITS {PREDICTION_FRAC_BITS}",
        f"#define {P}_ERROR_FRAC_BITS {PREDICTION_FRAC_BITS}",
        f"#define {P}_FITNESS_FRAC_BITS {FITNESS_FRAC_BITS}",
        f"#define {P}_AS_SIZE_FRAC_BITS {AS_SIZE_FRAC_BITS}",
        *(f"#define {P}_KIND_{kind.upper()} {code}" for kind, code in KIND_CODES.items()),
        "",
    ]
    seen: set[str] = set()
    for idx, (name, mod) in enumerate(rs["modules"].items()):
        ident = _c_ident(name)
        if ident in seen:
            ident = f"{ident}_{idx}"
        seen.add(ident)
        cfg = mod["config"]
        M = f"{P}_{ident.upper()}"
        lay, records = module_records(name, mod)
        defines, arrays = _TABLES[mod["kind"]](f"{prefix}_{ident}", M, cfg, lay, records)
        head.append(f"/* module {idx}: {_c_string(name)} ({mod['kind']}) */")
        head += [
            f"#define {M}_INDEX {idx}",
            f"#define {M}_KIND {P}_KIND_{mod['kind'].upper()}",
            f"#define {M}_POPULATION {len(mod['classifiers'])}",
            *defines,
            f"#define {M}_CONDITION_BITS {int(cfg['condition_bits'])}",
            f"#define {M}_ACTION_BITS {int(cfg['action_bits'])}",
            *_config_defines(M, cfg),
        ]
        for sig, values, per in arrays:
            decl.append(f"extern {sig};")
            defs.append(f"{sig} = {{\n{_c_rows(values, per)}\n}};")
        head.append("")
    decl.append(f"extern const uint8_t {prefix}_ruleset_bin[{len(blob)}];")
    defs.append(
        f"const uint8_t {prefix}_ruleset_bin[{len(blob)}] = {{\n"
        + _c_rows([f"0x{b:02x}" for b in blob], 16)
        + "\n};"
    )
    text = "\n".join(head + decl) + f"\n\n#ifdef {impl}\n" + "\n".join(defs)
    return text + f"\n#endif /* {impl} */\n\n#endif /* {guard} */\n"
