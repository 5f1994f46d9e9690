"""``animat export``: a rule set as versioned JSON, the compact binary, or a C header.

The input is a rule set as ``animat run`` writes it (``ruleset.json``, its modules of the
``strength`` or the ``accuracy`` kind, in any mix) or a binary from a previous export
(recognised by its magic), so ``json -> bin -> json`` round-trips. Output
is written to a temporary file and renamed, so an interrupted export never leaves a
half-written file. The formats are :mod:`sim2real.packing`'s (binary) and
:mod:`sim2real.cheader`'s (C header).
"""

from __future__ import annotations

import json
import os
from typing import Any

from animat.files import write_atomic

#: Export formats and the file suffix each is inferred from.
FORMATS = {"json": ".json", "bin": ".bin", "c": ".h"}


def infer_format(out: str) -> str:
    """The format named by an output file's suffix (``.json``, ``.bin``, ``.h``)."""
    found = _suffix_format(out)
    if found is None:
        raise ValueError(
            f"cannot tell the format from {out!r}: pass --format json|bin|c or name the file "
            "*.json, *.bin or *.h"
        )
    return found


def _suffix_format(out: str) -> str | None:
    for fmt, suffix in FORMATS.items():
        if out.lower().endswith(suffix):
            return fmt
    return None


def check_output(out: str, fmt: str) -> None:
    """Refuse an output path that cannot take the file, before anything is converted.

    Raises:
        ValueError: ``out`` names a folder, its folder is a file, or its suffix names
            another format than ``fmt`` (a hint says which name or ``--format`` fits).
    """
    named = _suffix_format(out)
    if named is not None and named != fmt:
        stem = out[: -len(FORMATS[named])]
        raise ValueError(
            f"--format {fmt} writes {_WHAT[fmt]}, but {out} ends in {FORMATS[named]} "
            f"({_WHAT[named]}); name it {stem}{FORMATS[fmt]} or pass --format {named}"
        )
    if not out or out.endswith(("/", os.sep)) or os.path.isdir(out):
        raise ValueError(
            f"-o {out!r} is a folder; -o takes the file to write, e.g. "
            f"{os.path.join(out or '.', 'rules' + FORMATS[fmt])}"
        )
    parent = os.path.dirname(os.path.abspath(out))
    while not os.path.exists(parent):  # the nearest folder that exists must be a folder
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ValueError(f"cannot write {out}: {parent} is a file, not a folder")


#: What each format is, for messages.
_WHAT = {"json": "rule-set JSON", "bin": "the rule-set binary", "c": "a C header"}


def export_ruleset(
    source: str, fmt: str | None, out: str, prefix: str = "animat"
) -> dict[str, Any]:
    """Convert the rule set at ``source`` into ``fmt`` and write it to ``out``.

    Args:
        source: A JSON rule set or a rule-set binary (a regular file).
        fmt: ``json``, ``bin`` or ``c`` (None: from ``out``'s suffix, which must not name
            another format).
        out: The output file (not a folder; its folder is created).
        prefix: The C identifiers' prefix (format ``c``).

    Returns:
        ``{"format", "path", "bytes", "crc32", "architecture", "modules", "kinds",
        "classifiers"}`` (``kinds``: module name -> learner kind).

    Raises:
        ValueError: For an unknown format, an output path that cannot take the file or
            whose suffix contradicts ``fmt``, a source that is not a regular file, or a
            rule set that is invalid or does not fit.
        FileNotFoundError: If ``source`` does not exist.
        PermissionError: If ``source`` cannot be read.
    """
    from sim2real.cheader import ruleset_to_c
    from sim2real.packing import header_crc, load_ruleset, pack_ruleset

    fmt = infer_format(out) if fmt is None else fmt
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    check_output(out, fmt)
    rs = load_ruleset(source)
    blob = pack_ruleset(rs)
    if fmt == "json":
        data = (json.dumps(rs, indent=1) + "\n").encode("utf-8")
    elif fmt == "bin":
        data = blob
    else:
        data = ruleset_to_c(blob, prefix=prefix).encode("ascii")
    try:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        write_atomic(out, data)
    except OSError as exc:
        raise ValueError(f"cannot write {out}: {exc.strerror or exc}") from None
    return {
        "format": fmt,
        "path": out,
        "bytes": len(data),
        "crc32": header_crc(blob),
        "architecture": rs["architecture"],
        "modules": list(rs["modules"]),
        "kinds": {name: m.get("kind", "strength") for name, m in rs["modules"].items()},
        "classifiers": sum(len(m["classifiers"]) for m in rs["modules"].values()),
    }


def add_export_parser(sub: Any) -> None:
    """Register ``animat export`` on the CLI's subparsers."""
    p = sub.add_parser(
        "export", help="export a rule set as versioned JSON, compact binary or a C header"
    )
    p.add_argument("ruleset", metavar="RULESET", help="a ruleset.json (or a binary export)")
    p.add_argument(
        "--format",
        choices=list(FORMATS),
        default=None,
        help="json, bin or c (default: from the -o suffix .json/.bin/.h)",
    )
    p.add_argument("-o", "--out", required=True, metavar="FILE", help="the file to write")
    p.add_argument("--prefix", default="animat", help="C identifier prefix (format c)")
    p.set_defaults(func=cmd_export)


def cmd_export(args: Any) -> int:
    """``animat export``: convert and print one line about what was written."""
    info = export_ruleset(args.ruleset, args.format, args.out, prefix=args.prefix)
    print(
        f"wrote {info['path']} ({info['format']}, {info['bytes']} bytes): "
        f"{info['architecture']}, {len(info['modules'])} module(s) "
        f"({', '.join(sorted(set(info['kinds'].values())))}), {info['classifiers']} "
        f"classifiers, CRC-32 0x{info['crc32']:08x}"
    )
    return 0
