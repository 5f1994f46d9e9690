"""Rule sets to the robot: the compact binary and the C header.

A rule set is ARCHITECTURE.md's versioned JSON envelope (``{"format": "animat-ruleset",
"version": 1, "architecture": ..., "modules": {name: {"config": ..., "classifiers": [...]}},
...}``). :func:`pack_ruleset` turns it into the binary that :func:`sim2real.deploy` sends
over ISO-TP, :func:`unpack_ruleset` checks and reads it back, :func:`ruleset_to_c` writes a
C header holding the same tables for a microcontroller.

Binary format, version 1 (all integers little-endian):

========  =====  ==============================================================
offset    bytes  field
========  =====  ==============================================================
0         4      magic ``b"ANRS"``
4         2      format version (1)
6         2      header size (40)
8         4      total size in bytes
12        4      CRC-32 (zlib/IEEE) of the whole binary with these 4 bytes as zero
16        16     architecture name, ASCII, NUL-padded
32        2      number of modules
34        1      strength fraction bits (16)
35        1      flags (0)
36        4      metadata size (bytes of JSON at the end)
40        32 n   module descriptors: name (16, ASCII, NUL-padded), population (2),
                 conditions per rule (1), condition bits (1), action bits (1),
                 bytes per condition (1), bytes per action (1), record size (1),
                 table offset (4), table size (4)
...              one table per module: ``population`` records of
                 ``n_conditions x cond_bytes`` packed conditions, ``act_bytes`` packed
                 action, ``flag_bytes`` flags, 4 bytes strength
...              metadata: compact JSON ``{"configs": [module config, ...], "extra": {...}}``
========  =====  ==============================================================

A condition of ``b`` bits packs its care and value masks into one integer
``care << b | value`` of ``ceil(2 b / 8)`` bytes (``care`` has a bit set where the condition
has 0 or 1, ``value`` the bits that must be 1): a 4-bit condition is one byte. The action
packs the same way (a clear care bit is a pass-through ``*``). Flags, for ``n`` conditions:
bit ``j`` = condition ``j`` negated (``~``), bit ``n + j`` = condition ``j`` reads internal
messages (``@``), bit ``2 n`` = internal classifier (``=>``), in ``ceil((2 n + 1) / 8)``
bytes (one byte for up to 3 conditions).

**Fixed-point strengths**: unsigned Q16.16 (``round(strength * 65536)`` in 32 bits), so
strengths up to 65535.99998 are exact to within half a step, ``2**-17`` (7.6e-6) absolute;
an unpacked strength is clamped into the module's ``[min_strength, max_strength]`` (it can
only get closer to the original). ``json -> bin -> json`` is lossless otherwise: rules,
configs and the envelope's extra fields (``modalities``, ``layout``...) come back exactly;
a module's resumable ``state`` (message list, last action set) is not carried: a deployed
rule set starts a fresh episode.
"""

from __future__ import annotations

import json
import math
import os
import re
import struct
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: First bytes of every rule-set binary.
MAGIC = b"ANRS"
#: The binary format version this code writes and reads.
FORMAT_VERSION = 1
#: Fraction bits of the fixed-point strengths (Q16.16).
STRENGTH_FRAC_BITS = 16
#: One step of the fixed-point strengths; packing rounds to the nearest step.
STRENGTH_STEP = 2.0**-STRENGTH_FRAC_BITS
#: Largest strength the binary can hold.
STRENGTH_MAX = (2**32 - 1) * STRENGTH_STEP
#: Largest binary the node accepts (ISO-TP's 2016 length format carries it).
MAX_BINARY_SIZE = 1 << 20

_HEADER = struct.Struct("<4sHHII16sHBBI")
_DESC = struct.Struct("<16sHBBBBBBII")
HEADER_SIZE = _HEADER.size  # 40
DESCRIPTOR_SIZE = _DESC.size  # 32
_CRC_OFFSET = 12
_ENVELOPE = ("format", "version", "architecture", "modules")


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
    from controllers import ruleset_from_dict

    if not isinstance(ruleset, Mapping):
        raise ValueError(f"a rule set is a JSON object, got {type(ruleset).__name__}")
    ruleset_from_dict(ruleset, np.random.default_rng(0))
    return dict(ruleset)


def load_ruleset(source: str | os.PathLike | Mapping[str, Any] | bytes) -> dict[str, Any]:
    """A validated rule-set dict from a path (JSON or binary), a dict or packed bytes.

    Raises:
        ValueError: The file is not JSON nor a rule-set binary, or the rule set is invalid.
        FileNotFoundError: The path does not exist.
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
    data = path.read_bytes()
    if data[:4] == MAGIC:
        return unpack_ruleset(data)
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: neither a JSON rule set nor a rule-set binary ({exc})") from None
    try:
        return validate_ruleset(obj)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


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


def _nbytes(bits: int) -> int:
    return (bits + 7) // 8


def _layout(cfg: Mapping[str, Any]) -> tuple[int, int, int, int, int, int, int]:
    n = int(cfg["n_conditions"])
    cb = int(cfg["condition_bits"])
    ab = int(cfg["action_bits"])
    cond_bytes = _nbytes(2 * cb)
    act_bytes = _nbytes(2 * ab)
    flag_bytes = _nbytes(2 * n + 1)
    record = n * cond_bytes + act_bytes + flag_bytes + 4
    return n, cb, ab, cond_bytes, act_bytes, flag_bytes, record


def strength_to_fixed(strength: float) -> int:
    """Q16.16 of a strength (round to nearest).

    Raises:
        ValueError: If the strength is negative, not finite or too large for 32 bits.
    """
    s = float(strength)
    if not math.isfinite(s) or s < 0 or s > STRENGTH_MAX:
        raise ValueError(
            f"strength {strength!r} does not fit the binary's unsigned Q16.16 strengths "
            f"(0 .. {STRENGTH_MAX:.5f}); lower LCSConfig.max_strength"
        )
    return int(round(s * (1 << STRENGTH_FRAC_BITS)))


def pack_ruleset(ruleset: Mapping[str, Any]) -> bytes:
    """Pack a rule set into the binary (see the module docstring for the layout).

    Args:
        ruleset: The rule-set envelope (validated here with the controllers' loader).

    Returns:
        The binary, CRC included.

    Raises:
        ValueError: If the rule set is invalid, a name does not fit the header, or a
            strength does not fit the fixed-point format.
    """
    from controllers import Rule

    rs = validate_ruleset(ruleset)
    arch = _ascii_field(rs["architecture"], "architecture")
    modules = rs["modules"]
    names = list(modules)
    if len(names) > 0xFFFF:
        raise ValueError("too many modules for the binary (at most 65535)")
    descs: list[bytes] = []
    tables: list[bytes] = []
    configs: list[dict[str, Any]] = []
    offset = HEADER_SIZE + DESCRIPTOR_SIZE * len(names)
    for name in names:
        mod = modules[name]
        cfg = dict(mod["config"])
        configs.append(cfg)
        n, cb, ab, cond_bytes, act_bytes, flag_bytes, record = _layout(cfg)
        classifiers = mod["classifiers"]
        pop = len(classifiers)
        if pop > 0xFFFF:
            raise ValueError(f"modules.{name}: at most 65535 classifiers fit the binary")
        out = bytearray()
        for i, entry in enumerate(classifiers):
            rule = Rule.parse(entry["rule"], condition_bits=cb, action_bits=ab, n_conditions=n)
            care, value, a_care, a_value = rule.masks()
            for c, v in zip(care, value, strict=True):
                out += ((c << cb) | v).to_bytes(cond_bytes, "little")
            out += ((a_care << ab) | a_value).to_bytes(act_bytes, "little")
            flags = 0
            for j, neg in enumerate(rule.negated):
                flags |= int(neg) << j
            for j, src in enumerate(getattr(rule, "sources", ())):
                flags |= int(src) << (n + j)
            flags |= int(rule.internal) << (2 * n)
            out += flags.to_bytes(flag_bytes, "little")
            try:
                out += struct.pack("<I", strength_to_fixed(entry["strength"]))
            except ValueError as exc:
                raise ValueError(f"modules.{name}.classifiers[{i}]: {exc}") from None
        descs.append(
            _DESC.pack(
                _ascii_field(name, "module name"),
                pop,
                n,
                cb,
                ab,
                cond_bytes,
                act_bytes,
                record,
                offset,
                len(out),
            )
        )
        tables.append(bytes(out))
        offset += len(out)
    extra = {k: v for k, v in rs.items() if k not in _ENVELOPE}
    meta = json.dumps(
        {"configs": configs, "extra": extra}, sort_keys=True, separators=(",", ":")
    ).encode("utf-8")
    total = offset + len(meta)
    if total > MAX_BINARY_SIZE:
        raise ValueError(
            f"the packed rule set has {total} bytes; the node accepts at most {MAX_BINARY_SIZE}"
        )
    header = _HEADER.pack(
        MAGIC,
        FORMAT_VERSION,
        HEADER_SIZE,
        total,
        0,
        arch,
        len(names),
        STRENGTH_FRAC_BITS,
        0,
        len(meta),
    )
    blob = bytearray(header + b"".join(descs) + b"".join(tables) + meta)
    struct.pack_into("<I", blob, _CRC_OFFSET, zlib.crc32(blob))
    return bytes(blob)


def binary_crc(blob: bytes) -> int:
    """The CRC-32 the header must hold: over the whole binary with the CRC field as zero."""
    b = bytearray(blob)
    b[_CRC_OFFSET : _CRC_OFFSET + 4] = b"\0\0\0\0"
    return zlib.crc32(b)


# ----------------------------------------------------------------------------------------
# unpacking (the node's checks)
# ----------------------------------------------------------------------------------------


def _text(raw: bytes, what: str) -> str:
    s = raw.rstrip(b"\0")
    if not s or b"\0" in s:
        raise PackError("bad_layout", f"{what} is empty or not NUL-padded")
    try:
        return s.decode("ascii")
    except UnicodeDecodeError:
        raise PackError("bad_layout", f"{what} is not ASCII") from None


def check_header(blob: bytes) -> tuple[int, int]:
    """The checks of the header: length, magic, version, sizes and CRC.

    Returns:
        ``(number of modules, metadata size)``.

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
    if version != FORMAT_VERSION:
        raise PackError(
            "unsupported_version",
            f"unsupported format version {version}; this node reads version {FORMAT_VERSION}",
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
    return n_mod, meta_size


def unpack_ruleset(blob: bytes) -> dict[str, Any]:
    """Check a rule-set binary and read it back into the JSON envelope.

    Returns:
        The rule set (validated by the controllers' loader), strengths rounded to the
        fixed-point precision and clamped into each module's strength bounds.

    Raises:
        PackError: A ValueError whose ``reason`` names the failed check.
    """
    from controllers import Rule
    from controllers.rules import unmask

    blob = bytes(blob)
    n_mod, meta_size = check_header(blob)
    arch = _text(blob[16:32], "architecture")
    pos = HEADER_SIZE
    end_desc = HEADER_SIZE + DESCRIPTOR_SIZE * n_mod
    if end_desc > len(blob):
        raise PackError("bad_layout", f"{n_mod} module descriptors do not fit the binary")
    descs = []
    expect = end_desc
    for k in range(n_mod):
        name_raw, pop, n, cb, ab, cond_bytes, act_bytes, record, off, size = _DESC.unpack_from(
            blob, pos
        )
        pos += DESCRIPTOR_SIZE
        name = _text(name_raw, f"module {k} name")
        if not (1 <= n <= 8 and 1 <= cb <= 62 and 1 <= ab <= 62 and pop >= 1):
            raise PackError(
                "bad_layout",
                f"module {name!r}: bad sizes ({pop} rules, {n} conditions of {cb} bits, "
                f"{ab}-bit actions)",
            )
        flag_bytes = _nbytes(2 * n + 1)
        if (cond_bytes, act_bytes, record) != (
            _nbytes(2 * cb),
            _nbytes(2 * ab),
            n * _nbytes(2 * cb) + _nbytes(2 * ab) + flag_bytes + 4,
        ):
            raise PackError("bad_layout", f"module {name!r}: record layout does not match sizes")
        if off != expect or size != pop * record or off + size > len(blob):
            raise PackError(
                "bad_layout", f"module {name!r}: table at {off}+{size} does not fit the binary"
            )
        expect = off + size
        descs.append((name, pop, n, cb, ab, cond_bytes, act_bytes, flag_bytes, record, off))
    if expect + meta_size != len(blob):
        raise PackError(
            "bad_layout", f"metadata of {meta_size} bytes at {expect} does not end the binary"
        )
    try:
        meta = json.loads(blob[expect:].decode("utf-8"))
        configs = meta["configs"]
        extra = meta["extra"]
        if not isinstance(configs, list) or not isinstance(extra, dict):
            raise TypeError("configs must be a list and extra an object")
    except (UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise PackError("invalid_ruleset", f"metadata is not valid: {exc}") from None
    if len(configs) != n_mod:
        raise PackError(
            "invalid_ruleset", f"metadata has {len(configs)} configs for {n_mod} modules"
        )
    names = [d[0] for d in descs]
    if len(set(names)) != len(names):
        raise PackError("invalid_ruleset", f"module names repeat: {names}")
    modules: dict[str, Any] = {}
    for (name, pop, n, cb, ab, cond_bytes, act_bytes, flag_bytes, _rec, off), cfg in zip(
        descs, configs, strict=True
    ):
        if not isinstance(cfg, dict):
            raise PackError("invalid_ruleset", f"module {name!r}: config is not an object")
        sizes = (cfg.get("population_size"), cfg.get("n_conditions"),
                 cfg.get("condition_bits"), cfg.get("action_bits"))  # fmt: skip
        if sizes != (pop, n, cb, ab):
            raise PackError(
                "invalid_ruleset",
                f"module {name!r}: config sizes {sizes} differ from the table's "
                f"{(pop, n, cb, ab)} (population, conditions, condition bits, action bits)",
            )
        try:
            lo, hi = float(cfg["min_strength"]), float(cfg["max_strength"])
        except (KeyError, TypeError, ValueError):
            raise PackError(
                "invalid_ruleset", f"module {name!r}: config lacks min/max_strength"
            ) from None
        cmask, amask = (1 << cb) - 1, (1 << ab) - 1
        classifiers = []
        p = off
        for i in range(pop):
            conds = []
            for _j in range(n):
                word = int.from_bytes(blob[p : p + cond_bytes], "little")
                p += cond_bytes
                care, value = word >> cb, word & cmask
                if care > cmask or value & ~care:
                    raise PackError(
                        "invalid_ruleset", f"module {name!r} rule {i}: bad condition masks"
                    )
                conds.append(unmask(care, value, cb))
            word = int.from_bytes(blob[p : p + act_bytes], "little")
            p += act_bytes
            a_care, a_value = word >> ab, word & amask
            if a_care > amask or a_value & ~a_care:
                raise PackError("invalid_ruleset", f"module {name!r} rule {i}: bad action masks")
            flags = int.from_bytes(blob[p : p + flag_bytes], "little")
            p += flag_bytes
            if flags >> (2 * n + 1):
                raise PackError("invalid_ruleset", f"module {name!r} rule {i}: bad flag bits")
            (raw,) = struct.unpack_from("<I", blob, p)
            p += 4
            try:
                rule = Rule(
                    tuple(conds),
                    unmask(a_care, a_value, ab),
                    negated=tuple(bool(flags >> j & 1) for j in range(n)),
                    internal=bool(flags >> (2 * n) & 1),
                    sources=tuple(bool(flags >> (n + j) & 1) for j in range(n)),
                )
            except ValueError as exc:
                raise PackError("invalid_ruleset", f"module {name!r} rule {i}: {exc}") from None
            strength = min(max(raw * STRENGTH_STEP, lo), hi)
            classifiers.append({"rule": str(rule), "strength": strength})
        modules[name] = {"config": cfg, "classifiers": classifiers}
    clash = [k for k in extra if k in _ENVELOPE]
    if clash:
        raise PackError(
            "invalid_ruleset", f"metadata extra fields clash with the envelope: {clash}"
        )
    out: dict[str, Any] = {
        "format": "animat-ruleset",
        "version": 1,
        "architecture": arch,
        "modules": modules,
        **extra,
    }
    try:
        validate_ruleset(out)
    except ValueError as exc:
        raise PackError("invalid_ruleset", f"invalid rule set: {exc}") from None
    return out


# ----------------------------------------------------------------------------------------
# C header
# ----------------------------------------------------------------------------------------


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


def _c_rows(values: list[str], per_line: int = 12, indent: str = "    ") -> str:
    lines = []
    for i in range(0, len(values), per_line):
        lines.append(indent + ", ".join(values[i : i + per_line]) + ",")
    return "\n".join(lines)


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def ruleset_to_c(source: Mapping[str, Any] | bytes, prefix: str = "animat") -> str:
    """A C99 header with the packed tables of a rule set, for firmware.

    Declarations are always visible; define ``<PREFIX>_RULESET_IMPLEMENTATION`` in exactly one
    translation unit to get the definitions (stb style), so the header compiles warning-free
    with ``cc -std=c99 -Wall -Wextra -pedantic``. Per module ``m``: ``<prefix>_m_care`` and
    ``<prefix>_m_value`` ``[population][n_conditions]`` condition masks, ``_action_care`` and
    ``_action_value``, ``_flags`` (the binary's flag bits), ``_strength_q16`` (Q16.16), and
    ``#define`` s of its sizes and numeric/boolean/string config fields; plus
    ``<prefix>_ruleset_bin``, the binary exactly as deployed over CAN, with its CRC-32.

    Args:
        source: A rule-set dict or its binary.
        prefix: C identifier prefix (letters, digits, underscores).

    Raises:
        ValueError: If the rule set is invalid or the prefix is not a C identifier.
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix or ""):
        raise ValueError(f"prefix must be a C identifier like 'animat', got {prefix!r}")
    blob = bytes(source) if isinstance(source, bytes | bytearray) else pack_ruleset(source)
    rs = unpack_ruleset(blob)
    from controllers import Rule

    P = prefix.upper()
    crc = struct.unpack_from("<I", blob, _CRC_OFFSET)[0]
    guard = f"{P}_RULESET_H"
    impl = f"{P}_RULESET_IMPLEMENTATION"
    decl: list[str] = []
    defs: list[str] = []
    head = [
        f"/* Generated by animat (sim2real.ruleset_to_c): architecture {rs['architecture']!s},",
        f" * {len(rs['modules'])} module(s), binary format {FORMAT_VERSION}, CRC-32 0x{crc:08x}.",
        " * Strengths are unsigned Q16.16 (value / 65536). Condition j of rule i matches",
        " * message m when (m & care[i][j]) == value[i][j]; flags (n conditions): bit j",
        " * negated, bit n+j reads internal messages, bit 2n internal classifier. Define",
        f" * {impl} in one .c file for the definitions. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <stdint.h>",
        "",
        f"#define {P}_RULESET_FORMAT_VERSION {FORMAT_VERSION}",
        f"#define {P}_RULESET_CRC32 0x{crc:08x}u",
        f"#define {P}_RULESET_SIZE {len(blob)}u",
        f"#define {P}_RULESET_ARCHITECTURE {_c_string(rs['architecture'])}",
        f"#define {P}_RULESET_N_MODULES {len(rs['modules'])}",
        f"#define {P}_STRENGTH_FRAC_BITS {STRENGTH_FRAC_BITS}",
        "",
    ]
    seen: set[str] = set()
    for idx, (name, mod) in enumerate(rs["modules"].items()):
        ident = _c_ident(name)
        if ident in seen:
            ident = f"{ident}_{idx}"
        seen.add(ident)
        cfg = mod["config"]
        n, cb, ab = int(cfg["n_conditions"]), int(cfg["condition_bits"]), int(cfg["action_bits"])
        pop = len(mod["classifiers"])
        M = f"{P}_{ident.upper()}"
        m = f"{prefix}_{ident}"
        head.append(f"/* module {idx}: {_c_string(name)} */")
        head += [
            f"#define {M}_INDEX {idx}",
            f"#define {M}_POPULATION {pop}",
            f"#define {M}_N_CONDITIONS {n}",
            f"#define {M}_CONDITION_BITS {cb}",
            f"#define {M}_ACTION_BITS {ab}",
        ]
        for key, value in cfg.items():
            k = re.sub(r"[^0-9A-Za-z_]", "_", str(key)).upper()
            if isinstance(value, bool):
                head.append(f"#define {M}_CFG_{k} {int(value)}")
            elif isinstance(value, int):
                head.append(f"#define {M}_CFG_{k} {value}")
            elif isinstance(value, float):
                head.append(f"#define {M}_CFG_{k} {value!r}")
            elif isinstance(value, str):
                head.append(f"#define {M}_CFG_{k} {_c_string(value)}")
        ct, at = _c_type(cb), _c_type(ab)
        care_rows, val_rows, acare, aval, flags, strength = [], [], [], [], [], []
        for entry in mod["classifiers"]:
            rule = Rule.parse(entry["rule"], condition_bits=cb, action_bits=ab, n_conditions=n)
            care, value, a_care, a_value = rule.masks()
            care_rows.append("{" + ", ".join(_c_int(c, cb) for c in care) + "}")
            val_rows.append("{" + ", ".join(_c_int(v, cb) for v in value) + "}")
            acare.append(_c_int(a_care, ab))
            aval.append(_c_int(a_value, ab))
            f = sum(int(x) << j for j, x in enumerate(rule.negated))
            f |= sum(int(x) << (n + j) for j, x in enumerate(getattr(rule, "sources", ())))
            f |= int(rule.internal) << (2 * n)
            flags.append(f"0x{f:x}u")
            strength.append(f"{strength_to_fixed(entry['strength'])}u")
        arrays = [
            (f"const {ct} {m}_care[{pop}][{n}]", care_rows, 4),
            (f"const {ct} {m}_value[{pop}][{n}]", val_rows, 4),
            (f"const {at} {m}_action_care[{pop}]", acare, 12),
            (f"const {at} {m}_action_value[{pop}]", aval, 12),
            (f"const uint32_t {m}_flags[{pop}]", flags, 8),
            (f"const uint32_t {m}_strength_q16[{pop}]", strength, 8),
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
