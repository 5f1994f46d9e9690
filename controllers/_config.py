"""Validation helpers shared by the learners' frozen configs and rule-set loaders."""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping
from dataclasses import asdict, fields
from typing import Any

import numpy as np


class ValidatedConfig:
    """Mixin of the learners' frozen configs: type-checks every field, then runs the
    subclass's ``_check`` (which calls :meth:`_need`), and serialises to a dict."""

    def __post_init__(self) -> None:
        coerce_fields(self)
        self._check()

    def _check(self) -> None:  # pragma: no cover - every config defines its checks
        raise NotImplementedError

    def _need(self, ok: bool, name: str, msg: str) -> None:
        """Raise ``ValueError("<Class>.<name>=<value>: <msg>")`` unless ``ok``."""
        if not ok:
            raise ValueError(f"{type(self).__name__}.{name}={getattr(self, name)!r}: {msg}")

    def to_dict(self) -> dict[str, Any]:
        """All fields as a JSON-able dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Any:
        """Build from :meth:`to_dict`'s output; every field must be present.

        Raises:
            ValueError: naming the missing, unknown or bad field as ``config.<name>``.
        """
        name = cls.__name__
        if not isinstance(d, Mapping):
            raise ValueError(f"config: must be a dict of {name} fields, got {type(d).__name__}")
        names = [f.name for f in fields(cls)]
        for key in d:
            if key not in names:
                raise ValueError(f"config.{key}: unknown field; {name} has {', '.join(names)}")
        for n in names:
            if n not in d:
                raise ValueError(f"config.{n}: missing (every {name} field is saved)")
        try:
            return cls(**{n: d[n] for n in names})
        except (TypeError, ValueError) as exc:
            m = re.search(rf"{name}\.(\w+)", str(exc))
            raise ValueError(f"config.{m.group(1) if m else '?'}: {exc}") from None


#: The deepest nesting of objects and lists a rule set may have (its own fields nest 7 deep).
MAX_DEPTH = 64


def check_depth(obj: Any, what: str = "rule set", limit: int = MAX_DEPTH) -> None:
    """Refuse objects and lists nested deeper than ``limit`` (checked without recursion).

    Raises:
        ValueError: Saying how deep the nesting may be.
    """
    stack = [(obj, 1)]
    pop, push = stack.pop, stack.append
    while stack:
        o, depth = pop()
        if isinstance(o, dict | list | tuple):
            children = o.values() if isinstance(o, dict) else o
        elif isinstance(o, Mapping):
            children = o.values()
        else:
            continue
        if depth > limit:
            raise ValueError(
                f"{what}: objects and lists nest deeper than {limit} levels; a rule set's own "
                "fields nest at most 7 deep"
            )
        for c in children:
            if not isinstance(c, str | int | float | bool | None):
                push((c, depth + 1))


def check_module_keys(d: Any, what: str) -> None:
    """A saved learner module has ``config`` and ``classifiers`` (and maybe ``state``).

    Raises:
        ValueError: ``"<what>: missing key 'config'"`` and the like.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"an {what} must be a dict, got {type(d).__name__}")
    check_depth(d, what)
    check_keys(d, what, ("config", "classifiers"), ("state",))


def check_keys(d: Mapping, where: str, required: tuple[str, ...], optional: tuple = ()) -> None:
    """``d`` has every key of ``required`` and none beyond them and ``optional``.

    Raises:
        ValueError: ``"<where>: missing key 'x'"`` or ``"<where>: unknown key(s) [...]"``.
    """
    for key in required:
        if key not in d:
            raise ValueError(f"{where}: missing key {key!r}")
    unknown = sorted(str(k) for k in d if k not in required and k not in optional)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}")


def check_classifier_entry(entry: Any, where: str, keys: tuple[str, ...], example: str) -> None:
    """One saved classifier is a dict with exactly ``keys``, its ``rule`` rule text.

    Raises:
        ValueError: ``"<where>: missing key 'rule'"`` and the like; ``example`` shows the
            rule text expected.
    """
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where}: must be a dict with keys {list(keys)}")
    check_keys(entry, where, keys)
    if not isinstance(entry["rule"], str):
        raise ValueError(f"{where}.rule: must be rule text like {example!r}")


def check_learner_args(config: Any, config_class: type, rng: Any) -> None:
    """The TypeErrors of a learner's constructor: its config class and a numpy Generator."""
    if not isinstance(config, config_class):
        raise TypeError(f"config must be an {config_class.__name__}, got {type(config).__name__}")
    from controllers.onboard_random import OnboardRandom

    if not isinstance(rng, np.random.Generator | OnboardRandom):
        raise TypeError(
            "rng must be a numpy.random.Generator, e.g. np.random.default_rng(seed) (or a "
            f"controllers.onboard_random.OnboardRandom); got {type(rng).__name__}"
        )


def coerce_fields(cfg: Any) -> None:
    """Type-check every field of a frozen config dataclass in place (``__post_init__``).

    Raises:
        TypeError: naming the field and the type it needs.
        ValueError: for a non-finite float.
    """
    owner = type(cfg).__name__
    for f in fields(cfg):
        kind = f.type if isinstance(f.type, str) else f.type.__name__
        object.__setattr__(cfg, f.name, _coerce(owner, f.name, getattr(cfg, f.name), kind))


def _coerce(owner: str, name: str, value: Any, kind: str) -> Any:
    """Type-check one config field, normalising numpy scalars to Python ones."""
    if kind == "bool":
        if isinstance(value, bool | np.bool_):
            return bool(value)
        raise TypeError(f"{owner}.{name} must be True or False, got {value!r}")
    if kind == "int":
        if isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_):
            return int(value)
        raise TypeError(f"{owner}.{name} must be an int, got {type(value).__name__} {value!r}")
    if kind == "float":
        if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
            try:
                out = float(value)
            except OverflowError:
                out = math.inf
            if not math.isfinite(out):
                raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
            return out
        raise TypeError(f"{owner}.{name} must be a number, got {type(value).__name__} {value!r}")
    if kind == "str":
        if isinstance(value, str):
            return value
        raise TypeError(f"{owner}.{name} must be a string, got {type(value).__name__}")
    raise AssertionError(kind)  # pragma: no cover - every field has one of the kinds above


def check_int(x: Any, where: str, lo: int | None, hi: int | None) -> int:
    """``x`` as an int within ``[lo, hi]`` (None: unbounded), else ValueError naming ``where``."""
    if not isinstance(x, int) or isinstance(x, bool):
        raise ValueError(f"{where}: must be an integer, got {type(x).__name__}")
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise ValueError(f"{where}: {x} is out of range [{lo}, {hi}]")
    return x


def check_finite(
    x: Any, where: str, lo: float = -math.inf, hi: float = math.inf, bounds: str = ""
) -> float:
    """``x`` as a finite float within ``[lo, hi]``, else ValueError naming ``where`` (and
    what the bounds are, e.g. ``"[min_strength, max_strength]"``)."""
    if not isinstance(x, int | float) or isinstance(x, bool):
        raise ValueError(f"{where}: must be a number, got {type(x).__name__}")
    try:
        v = float(x)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f"{where}: must be finite, got {x!r}")
    if not lo <= v <= hi:
        named = f"{bounds} = " if bounds else ""
        raise ValueError(f"{where}: {v} lies outside {named}[{lo}, {hi}]")
    return v
