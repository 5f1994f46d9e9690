"""The rule-set envelope: a trained controller's learners as versioned JSON.

Shape (see ``docs/architecture.md``, "Rule sets")::

    {"format": "animat-ruleset", "version": 1, "architecture": "hierarchical",
     "modules": {name: {"kind": "strength" | "accuracy", "config": {...},
                        "classifiers": [...], "state": {...}}},
     ...extra fields (an architecture's "layout")}

Each module says its learner kind; a module without ``kind`` is a strength LCS (rule sets
written before the accuracy kind existed). :func:`ruleset_to_dict` writes it and
:func:`ruleset_from_dict` validates and loads it, raising ``ValueError`` naming the field:
also the ``layout`` of one of :mod:`controllers.architectures`' architectures (or a
monolithic rule set's older ``inputs``), by building the architecture, and no input nests
deeper than :data:`MAX_DEPTH` (so a crafted file cannot exhaust the interpreter's stack).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers._config import MAX_DEPTH, check_depth  # noqa: F401 - MAX_DEPTH: public here
from controllers.learner import Learner, learner_from_dict

#: The envelope's ``format`` value.
RULESET_FORMAT = "animat-ruleset"
#: The envelope version this code writes and reads.
RULESET_VERSION = 1
#: The envelope's own keys; everything else is an extra field.
ENVELOPE_KEYS = ("format", "version", "architecture", "modules")


@dataclass
class RuleSet:
    """A loaded rule set: the architecture's name, its learners and any extra fields."""

    architecture: str
    modules: dict[str, Learner]
    extra: dict[str, Any]


def ruleset_to_dict(
    modules: Mapping[str, Learner], architecture: str, **extra: Any
) -> dict[str, Any]:
    """The versioned rule-set envelope.

    Args:
        modules: Module name -> learner (either kind).
        architecture: The architecture's name, e.g. ``"monolithic"``.
        **extra: Further JSON-able top-level fields (not one of the envelope's own keys).

    Raises:
        ValueError: For an empty or malformed ``modules`` or a clashing extra field.
    """
    if not isinstance(architecture, str) or not architecture:
        raise ValueError("architecture must be a non-empty string like 'monolithic'")
    if not isinstance(modules, Mapping) or not modules:
        raise ValueError("modules must be a non-empty dict {name: learner}")
    clash = [k for k in extra if k in ENVELOPE_KEYS]
    if clash:
        raise ValueError(f"extra field(s) {clash} clash with the envelope's own keys")
    out: dict[str, Any] = {
        "format": RULESET_FORMAT,
        "version": RULESET_VERSION,
        "architecture": architecture,
        "modules": {},
    }
    for name, learner in modules.items():
        if not isinstance(name, str) or not isinstance(learner, Learner):
            raise ValueError(f"modules[{name!r}] must map a str to a learner")
        out["modules"][name] = {"kind": learner.kind, **learner.to_dict()}
    out.update(extra)
    return out


def ruleset_from_dict(
    d: Mapping[str, Any],
    rng: np.random.Generator | Mapping[str, np.random.Generator],
    *,
    backend: str | None = None,
) -> RuleSet:
    """Load and validate a rule-set envelope.

    Args:
        d: The envelope (as from :func:`ruleset_to_dict`, possibly through JSON).
        rng: One Generator shared by all modules, or one per module name.
        backend: Passed to the learners' ``from_dict``.

    Returns:
        The :class:`RuleSet`; modules keep the envelope's order.

    An envelope of one of the architectures (``controllers.ARCHITECTURES``) that has a
    ``layout`` (or, monolithic, the older ``inputs``) must describe that architecture
    fully: it is built from the loaded learners (as ``controllers.from_dict`` does), so a
    bad layout is refused here. The layout of another architecture is kept as it is.

    Raises:
        ValueError: Naming the bad field (``format``, ``version``, ``modules.<name>...``,
            ``layout...``), or for nesting deeper than :data:`MAX_DEPTH`.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"a rule set must be a dict, got {type(d).__name__}")
    check_depth(d)
    for key in ENVELOPE_KEYS:
        if key not in d:
            raise ValueError(f"rule set: missing key {key!r}")
    if d["format"] != RULESET_FORMAT:
        raise ValueError(f"format: expected {RULESET_FORMAT!r}, got {d['format']!r}")
    if not isinstance(d["version"], int) or isinstance(d["version"], bool):
        raise ValueError(f"version: must be the integer {RULESET_VERSION}")
    if d["version"] != RULESET_VERSION:
        raise ValueError(
            f"version: this code reads version {RULESET_VERSION}, got {d['version']!r}"
        )
    arch = d["architecture"]
    if not isinstance(arch, str) or not arch:
        raise ValueError("architecture: must be a non-empty string")
    mods = d["modules"]
    if not isinstance(mods, Mapping) or not mods:
        raise ValueError("modules: must be a non-empty dict {name: module state}")
    out: dict[str, Learner] = {}
    for name, state in mods.items():
        if not isinstance(name, str):
            raise ValueError(f"modules: names must be strings, got {name!r}")
        if isinstance(rng, Mapping):
            if name not in rng:
                raise ValueError(f"modules.{name}: no rng given for this module")
            r = rng[name]
        else:
            r = rng
        try:
            out[name] = learner_from_dict(state, r, backend=backend)
        except ValueError as exc:
            raise ValueError(f"modules.{name}: {exc}") from None
    extra = {k: v for k, v in d.items() if k not in ENVELOPE_KEYS}
    rs = RuleSet(arch, out, extra)
    from controllers import architectures  # here: architectures imports this module

    if arch in architectures.ARCHITECTURES and (
        "layout" in extra or (arch == "monolithic" and "inputs" in extra)
    ):
        architectures.from_ruleset(rs)  # the layout must build the architecture
    return rs
