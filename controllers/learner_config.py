"""A run's learner settings of either kind: :class:`LearnerConfig`, one config section.

A run sets its low-level learners (``lcs``) and its coordinator or switch
(``coordinator``) each with one section: ``kind`` (``strength`` or ``accuracy``) plus every
field of :class:`~controllers.lcs_config.LCSConfig` and every further field of
:class:`~controllers.xcs_config.XCSConfig`, so ``--set lcs.kind=accuracy --set
lcs.beta=0.2`` works like ``--set lcs.bid_noise=0.1``. The bit widths are not in it: they
follow from each module's inputs. :meth:`LearnerConfig.learner_config` gives the kind's own
config; a field of the other kind is ignored.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, field, fields, make_dataclass
from typing import Any

from controllers.lcs_config import LCSConfig
from controllers.xcs_config import XCSConfig

#: Learner kinds by name and their config classes (the strength kind is the paper's LCS).
CONFIG_CLASSES: dict[str, type] = {"strength": LCSConfig, "accuracy": XCSConfig}
#: Fields a run never sets: they follow from a module's inputs.
WIDTHS = ("condition_bits", "action_bits")
_TYPES = {"int": int, "float": float, "bool": bool, "str": str}


def _own_fields(kind: str) -> tuple[str, ...]:
    return tuple(f.name for f in fields(CONFIG_CLASSES[kind]) if f.name not in WIDTHS)


def _post_init(self) -> None:
    if self.kind not in CONFIG_CLASSES:
        raise ValueError(
            f"kind must be one of {', '.join(CONFIG_CLASSES)} (strength: the paper's LCS; "
            f"accuracy: XCS), got {self.kind!r}"
        )
    self.learner_config()  # validates the kind's own fields (TypeError/ValueError)


def learner_config(self, condition_bits: int = 4, action_bits: int = 4) -> Any:
    """The kind's own config (``LCSConfig`` or ``XCSConfig``) with these bit widths."""
    cls = CONFIG_CLASSES[self.kind]
    values = {name: getattr(self, name) for name in _own_fields(self.kind)}
    return cls(condition_bits=condition_bits, action_bits=action_bits, **values)


def _fields() -> list[tuple[str, type, Any]]:
    out: list[tuple[str, type, Any]] = [("kind", str, field(default="strength"))]
    seen = {"kind", *WIDTHS}
    for cls in CONFIG_CLASSES.values():
        for f in fields(cls):
            if f.name in seen:
                continue
            seen.add(f.name)
            typ = _TYPES[f.type] if isinstance(f.type, str) else f.type
            default = f.default if f.default is not MISSING else f.default_factory()
            out.append((f.name, typ, field(default=default)))
    return out


LearnerConfig = make_dataclass(
    "LearnerConfig",
    _fields(),
    frozen=True,
    namespace={
        "__post_init__": _post_init,
        "learner_config": learner_config,
        "to_dict": lambda self: asdict(self),
        "__doc__": __doc__.split("\n\n", 1)[1],
    },
)
LearnerConfig.__module__ = __name__


def learner_settings(kind: str, **values: Any) -> Any:
    """A :class:`LearnerConfig` of ``kind`` with these fields set; the rest are the kind's
    own defaults (so ``population_size`` is 300 for strength and 800 for accuracy)."""
    if kind not in CONFIG_CLASSES:
        LearnerConfig(kind=kind)  # raises, naming the kinds
    own = {f.name: f.default for f in fields(CONFIG_CLASSES[kind]) if f.name not in WIDTHS}
    return LearnerConfig(kind=kind, **{**own, **values})
