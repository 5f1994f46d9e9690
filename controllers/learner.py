"""The learner contract: what every classifier-system kind offers the architectures.

Two kinds implement :class:`Learner`:

- ``strength``: :class:`controllers.lcs.ClassifierSystem`, the paper's LCS (bids, bucket
  brigade, a GA that replaces the weakest);
- ``accuracy``: :class:`controllers.xcs.XCSClassifierSystem`, XCS after Wilson (1995) and
  Butz & Wilson (2001) (prediction, error, fitness from relative accuracy, a GA in the
  action set, subsumption).

An architecture (:mod:`controllers.architectures`) holds one learner per module and one
for its coordinator, of either kind, and talks to them only through this contract:
``step(messages) -> action``, ``reward(payoff)``, ``reset()``, ``learning``,
``action_set``, ``n_covered``, :meth:`Learner.weight`, :meth:`Learner.telemetry`,
``to_dict()`` / ``from_dict()``. The registry :data:`KINDS` maps a kind's name to its
class; :func:`learner_from_dict` reads a module of a rule set whichever its kind.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from typing import Any, ClassVar

import numpy as np


class Learner(ABC):
    """One classifier system: messages in, an action out, payoffs in.

    Attributes:
        kind: the kind's registry name (``"strength"`` or ``"accuracy"``).
        config: the frozen, validated config (``LCSConfig`` or ``XCSConfig``); it has at
            least ``condition_bits``, ``action_bits`` and ``population_size``.
        rng: the learner's only source of randomness.
        n_covered: how many times it has covered (made classifiers for a message its rules
            did not match) since it was made; the complete model's extendibility on
            messages reads it (``controllers.tinbergen``).
    """

    kind: ClassVar[str] = ""
    #: The kind's config dataclass (``LCSConfig``, ``XCSConfig``).
    config_class: ClassVar[type] = object
    config: Any
    rng: np.random.Generator

    @abstractmethod
    def step(self, messages: Sequence[int] | int) -> int:
        """Run one cycle on the detector messages; return the action."""

    @abstractmethod
    def reward(self, payoff: float, *, executed: bool = True) -> None:
        """Payoff (any sign) for the cycle just performed.

        ``executed`` is False when the learner's own action was not performed (a switch
        gave control to another module) and the payoff is the black box's, for a move it
        did not make: the strength kind is paid anyway (the paper's black-box reward, noise
        included); the accuracy kind learns nothing from it (its predictions are of its own
        actions' payoffs).
        """

    @abstractmethod
    def reset(self) -> None:
        """End an episode: forget per-episode state, keep what was learned."""

    _learning: bool = True

    @property
    def learning(self) -> bool:
        """Whether the learner changes itself (True by default). False freezes it: it only
        exploits (no exploration, covering, GA or update) and keeps its population."""
        return self._learning

    @learning.setter
    def learning(self, value: bool) -> None:
        if not isinstance(value, bool | np.bool_):
            raise TypeError(f"learning must be True or False, got {value!r}")
        self._learning = bool(value)
        self._learning_changed()

    def _learning_changed(self) -> None:
        """Called after :attr:`learning` is set (a kind mirrors it into its kernel state)."""
        return None

    @property
    @abstractmethod
    def action_set(self) -> np.ndarray:
        """Indices of the classifiers that acted on the last cycle (a copy)."""

    @abstractmethod
    def weight(self) -> float:
        """How much the learner backs its last action (>= 0; 0 when nothing backed it).

        The hierarchical architecture weighs a module's proposal by it and the switch lets
        the module with the largest weight act: the strength kind reports the strength of
        the strongest classifier of its action set (the paper's rule), the accuracy kind
        the prediction-array value of the chosen action.
        """

    @abstractmethod
    def telemetry(self, top: int = 3) -> dict[str, Any]:
        """Numbers and texts for recordings.

        Returns at least ``matched`` (classifiers matched last cycle), ``winner`` (the
        rule text of the strongest classifier that acted, ``""`` if none), ``winner_value``
        (its strength or prediction), ``top_rules`` (``[(text, value), ...]``: the
        ``top`` best classifiers among those that have acted at least once) and
        ``ga_events`` (GA invocations so far).
        """

    @abstractmethod
    def rule_table(self) -> list[dict[str, Any]]:
        """The population as rows (``rule`` plus the kind's numbers), for snapshots."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """``{"config": ..., "classifiers": [...], "state": ...}`` (JSON-able)."""

    @classmethod
    @abstractmethod
    def from_dict(
        cls, d: Mapping[str, Any], rng: np.random.Generator, *, backend: str | None = None
    ) -> Learner:
        """Rebuild from :meth:`to_dict`'s output; ``ValueError`` naming the bad field."""


#: Learner kinds by name; filled by :func:`register` when their modules are imported.
KINDS: dict[str, type[Learner]] = {}
#: The kind a rule-set module without a ``kind`` key has (rule sets before kinds existed).
DEFAULT_KIND = "strength"


def register(cls: type[Learner]) -> type[Learner]:
    """Class decorator: add a learner kind to :data:`KINDS` under its ``kind``."""
    if not cls.kind:
        raise ValueError(f"{cls.__name__} has no kind name")
    KINDS[cls.kind] = cls
    return cls


def kind_class(kind: str) -> type[Learner]:
    """The learner class of a kind; ``ValueError`` naming the known kinds otherwise."""
    _load_kinds()
    try:
        return KINDS[kind]
    except KeyError:
        raise ValueError(
            f"unknown learner kind {kind!r}; use one of {', '.join(sorted(KINDS))}"
        ) from None


def make_learner(config: Any, rng: np.random.Generator, *, backend: str | None = None) -> Learner:
    """A fresh learner of the kind whose config class ``config`` is."""
    _load_kinds()
    for cls in KINDS.values():
        if isinstance(config, cls.config_class):
            return cls(config, rng, backend=backend)
    known = " or ".join(cls.config_class.__name__ for cls in KINDS.values())
    raise TypeError(f"a learner config is an {known}, got {type(config).__name__}")


def sized(config: Any, condition_bits: int, action_bits: int, **only_if_field: Any) -> Any:
    """``config`` with these bit widths, and the other given fields where the kind has them.

    Example: ``sized(cfg, 8, 4, internal_messages=False)`` turns internal messages off for a
    strength LCS and is a plain resize for an accuracy one (which has no message list). An
    accuracy config's ``n_actions`` and ``theta_mna`` are reset to 0 (all actions) when they
    no longer fit the new width.
    """
    changes: dict[str, Any] = {"condition_bits": condition_bits, "action_bits": action_bits}
    for name in ("n_actions", "theta_mna"):
        if getattr(config, name, 0) > (1 << action_bits):
            changes[name] = 0
    names = {f.name for f in fields(config)}
    changes.update({k: v for k, v in only_if_field.items() if k in names})
    return replace(config, **changes)


def learner_from_dict(
    d: Mapping[str, Any], rng: np.random.Generator, *, backend: str | None = None
) -> Learner:
    """Load one rule-set module of either kind (``kind`` key; none means strength)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"a module must be a dict, got {type(d).__name__}")
    kind = d.get("kind", DEFAULT_KIND)
    if not isinstance(kind, str):
        raise ValueError(f"kind: must be a string like 'strength', got {kind!r}")
    cls = kind_class(kind)
    body = {k: v for k, v in d.items() if k != "kind"}
    return cls.from_dict(body, rng, backend=backend)


def _load_kinds() -> None:
    # The kinds register themselves on import; import them here so that loading a rule
    # set never depends on which module the caller happened to import first.
    import controllers.lcs  # noqa: F401
    import controllers.xcs  # noqa: F401
