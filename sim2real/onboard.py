"""Onboard execution of a deployed rule set: the node rebuilds the controller it describes.

The rule-set envelope says which controller class reads it (a registry, imported lazily):
an envelope with a ``layout`` is one of the paper's architectures
(``controllers.architectures.from_dict``), one with ``inputs`` (or the older
``modalities``) is a single ``controllers.LCSController``.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

import numpy as np

#: Envelope key -> "module:attribute.path" of the loader ``f(ruleset, rng) -> Controller``.
LOADERS: dict[str, str] = {
    "layout": "controllers.architectures:from_dict",
    "inputs": "controllers.lcs:LCSController.from_dict",
    "modalities": "controllers.lcs:LCSController.from_dict",
}


class UnsupportedRuleset(ValueError):
    """The rule set is valid but no onboard loader reads it."""


def _resolve(spec: str):
    module, _, attr = spec.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def build_controller(ruleset: Mapping[str, Any], seed: int = 0):
    """The controller a rule set describes, learning on, its generator seeded with ``seed``.

    Raises:
        UnsupportedRuleset: If no loader of :data:`LOADERS` applies.
        ValueError: If the loader rejects the rule set (naming the field).
    """
    for key, spec in LOADERS.items():
        if key in ruleset:
            try:
                loader = _resolve(spec)
            except (ImportError, AttributeError) as exc:
                raise UnsupportedRuleset(
                    f"no onboard loader for {key!r} rule sets: {exc}"
                ) from None
            return loader(ruleset, np.random.default_rng(int(seed)))
    raise UnsupportedRuleset(
        f"architecture {ruleset.get('architecture')!r}: the envelope has none of "
        f"{', '.join(LOADERS)}, so the node does not know which controller runs it"
    )


def module_names(ruleset: Mapping[str, Any]) -> list[str]:
    """Module names in envelope order (``Reward.Module`` indexes this list)."""
    return list(ruleset["modules"])
