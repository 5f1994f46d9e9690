"""Validated configuration dataclasses and ``--set a.b=value`` overrides.

Every parameter of a world (and, in ``animat``, of a run) is a field of a dataclass that
validates itself in ``__post_init__`` with a message saying how to fix the value. Nested
dataclasses form a tree addressed by dotted keys: ``light.radius``, ``sensors.noise_std``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration key or value a user gave is wrong; the message says how to fix it."""


def check_range(
    owner: str,
    name: str,
    value: float,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    whole: str = "",
) -> None:
    """Raise :class:`ConfigError` unless ``lo <= value <= hi`` (``lo < value`` if ``lo_open``)
    and, given ``whole`` (a unit such as ``"cycles"``), ``value`` is a whole number of it."""
    key = f"{owner}.{name}" if owner else name
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{key} must be finite, got {value!r}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        op = ">" if lo_open else ">="
        raise ConfigError(f"{key} must be {op} {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise ConfigError(f"{key} must be <= {hi}, got {value!r}")
    if whole and not float(value).is_integer():
        raise ConfigError(f"{key} takes a whole number of {whole}, got {value!r}")


def check_choice(owner: str, name: str, value: str, choices: typing.Iterable[str]) -> None:
    """Raise :class:`ConfigError` unless ``value`` is one of ``choices``."""
    choices = tuple(choices)
    if value not in choices:
        raise ConfigError(f"{owner}.{name} must be one of {', '.join(choices)}; got {value!r}")


def _field_type(cls: type, name: str) -> Any:
    hints = typing.get_type_hints(cls)
    return hints[name]


def _parse_value(key: str, text: str, typ: Any) -> Any:
    """Parse a ``--set`` value string into the field's declared type."""
    origin = typing.get_origin(typ)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(typ) if a is not type(None)]
        if text.lower() in ("none", "null", "") and len(args) < len(typing.get_args(typ)):
            return None
        errors = []
        for arg in args:
            try:
                return _parse_value(key, text, arg)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0])
    if typ is bool:
        low = text.strip().lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"{key} takes true or false, got {text!r}")
    if typ is int:
        try:
            return int(text)
        except ValueError:
            raise ConfigError(f"{key} takes a whole number, got {text!r}") from None
    if typ is float:
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"{key} takes a number, got {text!r}") from None
    if typ is str:
        return text
    if origin is tuple:
        args = typing.get_args(typ)
        parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_parse_value(key, p.strip(), args[0]) for p in parts)
        if len(parts) != len(args):
            raise ConfigError(f"{key} takes {len(args)} comma-separated values, got {text!r}")
        return tuple(_parse_value(key, p.strip(), a) for p, a in zip(parts, args, strict=True))
    raise ConfigError(f"{key} cannot be set from the command line")


def keys(cfg: Any, prefix: str = "") -> list[str]:
    """All dotted keys of a config tree, leaves only."""
    out = []
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            out.extend(keys(value, f"{prefix}{f.name}."))
        else:
            out.append(prefix + f.name)
    return out


def override(cfg: T, assignments: typing.Iterable[str]) -> T:
    """Return a copy of ``cfg`` with ``key=value`` assignments applied (dotted keys).

    Raises:
        ConfigError: for a malformed assignment, an unknown key (with the closest known
            keys as a hint) or a value the field rejects.
    """
    changes: dict[str, str] = {}
    for item in assignments:
        if "=" not in item:
            raise ConfigError(f"--set takes key=value (for example light.radius=0.8), got {item!r}")
        key, value = item.split("=", 1)
        changes[key.strip()] = value.strip()
    known = keys(cfg)
    for key in changes:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ConfigError(
                f"unknown config key {key!r}{hint} (`animat config PRESET` lists them)"
            )
    return _apply(cfg, changes, "")


def _apply(cfg: Any, changes: dict[str, str], prefix: str) -> Any:
    updates: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        key = prefix + f.name
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            sub = {k: v for k, v in changes.items() if k.startswith(key + ".")}
            if sub:
                updates[f.name] = _apply(value, sub, key + ".")
        elif key in changes:
            updates[f.name] = _parse_value(key, changes[key], _field_type(type(cfg), f.name))
    return dataclasses.replace(cfg, **updates) if updates else cfg


def to_dict(cfg: Any) -> dict[str, Any]:
    """A JSON-able dict of a config tree (tuples become lists)."""
    return dataclasses.asdict(cfg)


def from_dict(cls: type[T], data: dict[str, Any], prefix: str = "") -> T:
    """Build a config dataclass from :func:`to_dict` output, validating every field."""
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or 'config'} must be an object, got {type(data).__name__}")
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(names)
    if unknown:
        raise ConfigError(f"unknown config key {prefix}{sorted(unknown)[0]!r}")
    kwargs = {}
    for name, value in data.items():
        typ = _field_type(cls, name)
        if dataclasses.is_dataclass(typ):
            kwargs[name] = from_dict(typ, value, f"{prefix}{name}.")
        elif typing.get_origin(typ) is tuple and isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{prefix or 'config'}: {exc}") from None
