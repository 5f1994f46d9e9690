"""Classifier rules: the text form ``*1*;011 -> 010`` and its bitmask encoding.

A rule (a *classifier* without its strength) has ``n_conditions`` conditions and one
action/message part, each a string over ``{0, 1, *}`` written most significant bit first
(the message conventions of ``docs/architecture.md``). The text form is::

    *1*;011 -> 010        two conditions, external action 010 (goes to the effectors)
    *1*;011 => 010        the same rule posting an *internal* message (to the message list)
    *1*;@011 -> 010       condition 2 reads internal messages (posted by classifiers)
    ~1**;0*1 -> 01*       condition 1 negated (CFS-C "not-match"); action bit 0 passed through

- ``#`` is accepted for ``*`` on input; printing always writes ``*``.
- Messages on the list are tagged with their source. A plain condition matches detector
  (environment) messages only; ``@`` before a condition makes it match internal messages
  (those posted by classifiers) only. Without internal messages every condition is plain.
- ``~`` before a condition negates it: the condition is satisfied when *no* message of its
  source on the list matches it. Both prefixes together are written ``~@``.
- ``*`` in the action is a pass-through: that bit is copied from the message that satisfied
  the first non-negated condition (condition 1 unless it is negated). A rule whose
  conditions are all negated passes through 0 bits.
- ``->`` marks an external classifier (its action goes to the effectors), ``=>`` an internal
  one (its message goes on the next message list).

Spaces around ``;``, ``->`` and ``=>`` are optional on input. :meth:`Rule.parse` and
``str(rule)`` round-trip. Matching uses masks: a condition is ``(care, value)`` with a care
bit set where the condition has 0 or 1; a message ``m`` matches when
``m & care == value``. This module imports nothing beyond the standard library.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The most bits a condition or action may have (masks are int64 in the kernels).
MAX_BITS = 62

_COND_CHARS = {"0": "0", "1": "1", "*": "*", "#": "*"}


def _check_symbols(part: str, what: str, text: str) -> str:
    """Canonicalise a 0/1/* string (``#`` -> ``*``) or raise a ValueError naming the bad symbol."""
    if not part:
        raise ValueError(f"rule {text!r}: {what} is empty; write it as 0, 1 and * like '01*'")
    out = []
    for pos, ch in enumerate(part):
        sym = _COND_CHARS.get(ch)
        if sym is None:
            raise ValueError(
                f"rule {text!r}: {what} {part!r} has {ch!r} at position {pos + 1}; "
                "use only 0, 1 or * (# is read as *)"
            )
        out.append(sym)
    return "".join(out)


@dataclass(frozen=True)
class Rule:
    """One classifier rule: conditions, negation flags, action and its tag.

    Attributes:
        conditions: Condition strings over ``0``, ``1``, ``*``, MSB first, all of one length.
        action: The action/message string over ``0``, ``1``, ``*`` (``*`` = pass-through).
        negated: One flag per condition; True for a CFS-C not-match condition.
        internal: True if the rule posts to the message list, False if it drives the effectors.
        sources: One flag per condition; True if it reads internal messages (``@``), False
            for detector messages.
    """

    conditions: tuple[str, ...]
    action: str
    negated: tuple[bool, ...] = ()
    internal: bool = False
    sources: tuple[bool, ...] = ()

    def __post_init__(self) -> None:
        conds = tuple(self.conditions)
        neg = tuple(bool(x) for x in self.negated) if self.negated else (False,) * len(conds)
        src = tuple(bool(x) for x in self.sources) if self.sources else (False,) * len(conds)
        if not conds:
            raise ValueError("a rule needs at least one condition, like '*1*;011 -> 010'")
        for name, flags in (("negated", neg), ("sources", src)):
            if len(flags) != len(conds):
                raise ValueError(
                    f"{name} has {len(flags)} flags for {len(conds)} conditions; give one per "
                    "condition"
                )
        text = _format(conds, self.action, neg, self.internal, src)
        canon = tuple(_check_symbols(c, f"condition {i + 1}", text) for i, c in enumerate(conds))
        if len({len(c) for c in canon}) != 1:
            raise ValueError(
                f"rule {text!r}: conditions have different lengths "
                f"{[len(c) for c in canon]}; all conditions need the same number of bits"
            )
        action = _check_symbols(self.action, "the action", text)
        for name, value in (("condition", canon[0]), ("action", action)):
            if len(value) > MAX_BITS:
                raise ValueError(
                    f"rule {text!r}: the {name} has {len(value)} bits; at most "
                    f"{MAX_BITS} are supported"
                )
        object.__setattr__(self, "conditions", canon)
        object.__setattr__(self, "action", action)
        object.__setattr__(self, "negated", neg)
        object.__setattr__(self, "internal", bool(self.internal))
        object.__setattr__(self, "sources", src)

    @classmethod
    def parse(
        cls,
        text: str,
        *,
        condition_bits: int | None = None,
        action_bits: int | None = None,
        n_conditions: int | None = None,
        allow_internal: bool = True,
        allow_pass_through: bool = True,
        allow_negation: bool = True,
    ) -> Rule:
        """Parse ``'*1*;011 -> 010'`` (see the module docstring for the grammar).

        Args:
            text: The rule text.
            condition_bits: Required length of every condition, or None for any.
            action_bits: Required length of the action, or None for any.
            n_conditions: Required number of conditions, or None for any.
            allow_internal: Whether ``=>`` (internal message) and ``@`` (a condition reading
                internal messages) are acceptable.
            allow_pass_through: Whether ``*`` in the action is acceptable.
            allow_negation: Whether ``~`` before a condition is acceptable.

        Returns:
            The rule.

        Raises:
            ValueError: With a message naming what is wrong and how to write it instead.
        """
        if not isinstance(text, str):
            raise ValueError(f"a rule is text like '*1*;011 -> 010', got {type(text).__name__}")
        n_ext, n_int = text.count("->"), text.count("=>")
        if n_ext + n_int != 1:
            raise ValueError(
                f"rule {text!r}: needs exactly one arrow, '->' (external action) or '=>' "
                "(internal message), like '*1*;011 -> 010'"
            )
        internal = n_int == 1
        if internal and not allow_internal:
            raise ValueError(
                f"rule {text!r}: '=>' posts an internal message, but internal messages are off "
                "here (they need action_bits == condition_bits, message_list_size > 1 and "
                "internal_messages=True); write '->' instead"
            )
        left, right = text.split("=>" if internal else "->")
        conds: list[str] = []
        negs: list[bool] = []
        srcs: list[bool] = []
        for i, raw in enumerate(left.split(";")):
            part = raw.strip()
            neg = src = False
            while part[:1] in ("~", "@"):
                flag = part[0]
                if (flag == "~" and neg) or (flag == "@" and src):
                    raise ValueError(f"rule {text!r}: condition {i + 1} repeats {flag!r}")
                if flag == "~":
                    neg = True
                else:
                    src = True
                part = part[1:].strip()
            if neg and not allow_negation:
                raise ValueError(
                    f"rule {text!r}: condition {i + 1} is negated ('~') but negated "
                    "conditions are off here (p_negation=0); remove the '~'"
                )
            if src and not allow_internal:
                raise ValueError(
                    f"rule {text!r}: condition {i + 1} reads internal messages ('@') but "
                    "internal messages are off here; remove the '@'"
                )
            conds.append(_check_symbols(part, f"condition {i + 1}", text))
            negs.append(neg)
            srcs.append(src)
        action = _check_symbols(right.strip(), "the action", text)
        if n_conditions is not None and len(conds) != n_conditions:
            raise ValueError(
                f"rule {text!r}: has {len(conds)} condition(s), expected {n_conditions} "
                "separated by ';'"
            )
        for i, c in enumerate(conds):
            if condition_bits is not None and len(c) != condition_bits:
                raise ValueError(
                    f"rule {text!r}: condition {i + 1} {c!r} has {len(c)} bits, expected "
                    f"{condition_bits}"
                )
        if action_bits is not None and len(action) != action_bits:
            raise ValueError(
                f"rule {text!r}: the action {action!r} has {len(action)} bits, expected "
                f"{action_bits}"
            )
        if "*" in action and not allow_pass_through:
            raise ValueError(
                f"rule {text!r}: '*' in the action is a pass-through, which is off here (it "
                "needs action_bits == condition_bits and pass_through=True); use 0 or 1"
            )
        return cls(tuple(conds), action, tuple(negs), internal, tuple(srcs))

    def __str__(self) -> str:
        return _format(self.conditions, self.action, self.negated, self.internal, self.sources)

    @property
    def specificity(self) -> float:
        """Fraction of condition positions that are not ``*`` (0 = fully general, 1 = exact)."""
        total = sum(len(c) for c in self.conditions)
        return sum(ch != "*" for c in self.conditions for ch in c) / total

    def masks(self) -> tuple[list[int], list[int], int, int]:
        """The bitmask encoding.

        Returns:
            ``(care, value, action_care, action_value)``: per-condition care and value masks,
            and the action's care mask (bits set where the action is 0/1, clear for a
            pass-through ``*``) and value.
        """
        care, value = zip(*(_mask(c) for c in self.conditions), strict=True)
        a_care, a_value = _mask(self.action)
        return list(care), list(value), a_care, a_value


def _mask(bits: str) -> tuple[int, int]:
    care = value = 0
    for ch in bits:
        care <<= 1
        value <<= 1
        if ch != "*":
            care |= 1
            value |= ch == "1"
    return care, value


def unmask(care: int, value: int, nbits: int) -> str:
    """The 0/1/* string of a (care, value) mask pair, MSB first."""
    out = []
    for pos in range(nbits - 1, -1, -1):
        bit = 1 << pos
        out.append("*" if not care & bit else ("1" if value & bit else "0"))
    return "".join(out)


def _format(
    conds: tuple[str, ...],
    action: str,
    neg: tuple[bool, ...],
    internal: bool,
    src: tuple[bool, ...],
) -> str:
    left = ";".join(
        ("~" if n else "") + ("@" if r else "") + str(c)
        for c, n, r in zip(conds, neg, src, strict=False)
    )
    return f"{left} {'=>' if internal else '->'} {action}"
