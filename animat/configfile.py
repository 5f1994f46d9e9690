"""Config files: a run's settings in TOML or JSON (``animat run PRESET --config FILE``).

A config file is the tree ``animat config PRESET --format toml|json`` prints: one table per
section (``[lcs]``, ``[arch]``, ``[light]``...) with the keys ``animat config PRESET`` lists.
It may set every key (``metrics.json``'s ``config`` is such a file, and so is a whole
``metrics.json``: its ``config`` is read) or only some: the keys it leaves out keep the
preset's values. Its keys apply after the preset's and before ``--set``, which wins; a
key is checked exactly as ``--set`` checks it (:func:`config_assignments` turns the file
into ``key=value`` assignments). TOML has no "none": a key left out of a TOML file keeps
the preset's value, and ``"none"`` (a string) sets an optional key to none.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from collections.abc import Mapping
from typing import Any

from robot.config import ConfigError

FORMATS = ("toml", "json")


def _suffix_format(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext == ".toml":
        return "toml"
    if ext == ".json":
        return "json"
    raise ConfigError(
        f"--config takes a .toml or .json file, got {path!r} (rename it, or write it with "
        "`animat config PRESET --format toml > FILE.toml`)"
    )


def read_config_file(path: str | os.PathLike) -> dict[str, Any]:
    """The config tree of a TOML or JSON file (a whole ``metrics.json``: its ``config``).

    Raises:
        FileNotFoundError, PermissionError: the file cannot be read (named).
        ConfigError: it is not a .toml/.json file, does not parse, or is not a tree of
            sections.
    """
    from sim2real.packing import read_regular_file

    name = os.fspath(path)
    fmt = _suffix_format(name)
    data = read_regular_file(name, "config")
    try:
        text = data.decode("utf-8")
        tree = tomllib.loads(text) if fmt == "toml" else json.loads(text)
    except UnicodeDecodeError:
        raise ConfigError(f"{name} is not UTF-8 text; a config file is TOML or JSON") from None
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ConfigError(f"{name} is not valid {fmt.upper()}: {exc}") from None
    if not isinstance(tree, dict):
        raise ConfigError(f"{name} must hold a table of config sections, not a value")
    if "config" in tree and isinstance(tree["config"], dict) and "preset" in tree:
        tree = tree["config"]  # a run's metrics.json
    return tree


def value_text(key: str, value: Any) -> str:
    """One value of ``key`` as ``--set`` takes it (``ConfigError`` for one it cannot)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return value
    if isinstance(value, list | tuple):
        if not all(isinstance(v, int | float | str) and not isinstance(v, bool) for v in value):
            raise ConfigError(f"config key {key} takes a list of numbers or names")
        return ",".join(value_text(key, v) for v in value)
    raise ConfigError(f"config key {key} takes a value, got a {type(value).__name__}")


def config_assignments(tree: Mapping[str, Any], prefix: str = "") -> list[str]:
    """A config tree as ``key=value`` assignments (dotted keys, values as ``--set`` takes
    them), in the tree's order."""
    out: list[str] = []
    for name, value in tree.items():
        key = f"{prefix}{name}"
        if key == "randomize.ranges":  # [[KEY, LO, HI], ...] -> randomize.KEY=LO:HI
            out.extend(_ranges(value))
            continue
        if isinstance(value, dict):
            if prefix.count(".") > 8:
                raise ConfigError(f"config key {key} is nested too deeply")
            out.extend(config_assignments(value, key + "."))
        else:
            out.append(f"{key}={value_text(key, value)}")
    return out


def _ranges(value: Any) -> list[str]:
    ok = isinstance(value, list | tuple) and all(
        isinstance(r, list | tuple) and len(r) == 3 and isinstance(r[0], str)
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in r[1:])
        for r in value
    )  # fmt: skip
    if not ok:
        raise ConfigError('randomize.ranges takes [["KEY", LO, HI], ...]')
    return [f"randomize.{k}={lo!r}:{hi!r}" for k, lo, hi in value]


def config_file_assignments(path: str | os.PathLike) -> list[str]:
    """The ``key=value`` assignments of a config file (:func:`read_config_file`)."""
    return config_assignments(read_config_file(path))


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML for {type(value).__name__}")


def to_toml(tree: Mapping[str, Any], preset: str | None = None) -> str:
    """A config tree as TOML: a table per section; a key whose value is none is written as a
    comment (TOML has no none; left out, it keeps the preset's)."""
    lines = [f"# animat config of {preset}" if preset else "# animat config"]
    lines.append("# every key `animat config PRESET` lists; leave out any to keep the preset's")

    def table(name: str, body: Mapping[str, Any]) -> None:
        subs = {k: v for k, v in body.items() if isinstance(v, dict)}
        lines.extend(["", f"[{name}]"])
        for key, value in body.items():
            if key in subs:
                continue
            if value is None:
                lines.append(f"# {key}: none")
            else:
                lines.append(f"{key} = {_toml_value(value)}")
        for key, value in subs.items():
            table(f"{name}.{key}", value)

    for name, body in tree.items():
        table(name, body)
    return "\n".join(lines) + "\n"
