"""Rule text: parsing, printing, round trip, errors, and the bitmask encoding."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.rules import Rule, unmask


def test_paper_example_parses_and_prints():
    r = Rule.parse("*1*;011 -> 010")
    assert r.conditions == ("*1*", "011")
    assert r.action == "010"
    assert r.negated == (False, False)
    assert r.sources == (False, False)
    assert not r.internal
    assert str(r) == "*1*;011 -> 010"


@pytest.mark.parametrize(
    "text, canonical",
    [
        ("#1#;011->010", "*1*;011 -> 010"),
        ("  *1* ; 011  ->  010 ", "*1*;011 -> 010"),
        ("~1**;0*1 -> 01*", "~1**;0*1 -> 01*"),
        ("*1*;@011 => 010", "*1*;@011 => 010"),
        ("@~11;00 -> 1", "~@11;00 -> 1"),
        ("~ @ 11;00 -> 1", "~@11;00 -> 1"),
        ("1 -> 0", "1 -> 0"),
    ],
)
def test_canonical_form(text, canonical):
    r = Rule.parse(text)
    assert str(r) == canonical
    assert Rule.parse(str(r)) == r


def test_flags():
    r = Rule.parse("~@1#*;0*1 => 01*")
    assert r.negated == (True, False)
    assert r.sources == (True, False)
    assert r.internal
    assert r.conditions == ("1**", "0*1")


@pytest.mark.parametrize(
    "text, words",
    [
        ("*2*;011 -> 010", ["'2'", "position 2"]),
        ("*1*;011 010", ["arrow"]),
        ("*1*;011 -> 010 -> 1", ["arrow"]),
        ("*1*;011 => 010 -> 1", ["arrow"]),
        ("*1*;01 -> 010", ["different lengths"]),
        (";011 -> 010", ["condition 1", "empty"]),
        ("*1*;011 -> ", ["action", "empty"]),
        ("*1*;011 -> 0x0", ["'x'"]),
        ("~~1*;011 -> 1", ["repeats"]),
        ("", ["arrow"]),
    ],
)
def test_bad_text_raises_value_error_naming_the_problem(text, words):
    with pytest.raises(ValueError) as exc:
        Rule.parse(text)
    for w in words:
        assert w in str(exc.value)


def test_constraints_from_the_config():
    with pytest.raises(ValueError, match="expected 3"):
        Rule.parse("*1*;011 -> 010", condition_bits=3, action_bits=3, n_conditions=3)
    with pytest.raises(ValueError, match="condition 2 '0111' has 4 bits, expected 3"):
        Rule.parse("*1*;0111 -> 010", condition_bits=3)
    with pytest.raises(ValueError, match="action '010' has 3 bits, expected 1"):
        Rule.parse("*1*;011 -> 010", action_bits=1)
    with pytest.raises(ValueError, match="internal messages are off"):
        Rule.parse("*1*;011 => 010", allow_internal=False)
    with pytest.raises(ValueError, match="internal messages are off"):
        Rule.parse("*1*;@011 -> 010", allow_internal=False)
    with pytest.raises(ValueError, match="pass-through"):
        Rule.parse("*1*;011 -> 01*", allow_pass_through=False)
    with pytest.raises(ValueError, match="negated"):
        Rule.parse("~*1*;011 -> 010", allow_negation=False)
    with pytest.raises(ValueError, match="at most 62"):
        Rule.parse("*" * 63 + " -> 1")
    with pytest.raises(ValueError, match="rule is text"):
        Rule.parse(None)  # type: ignore[arg-type]


def test_masks_and_unmask():
    r = Rule.parse("*1*;011 -> 01*")
    care, val, acare, aval = r.masks()
    assert care == [0b010, 0b111] and val == [0b010, 0b011]
    assert (acare, aval) == (0b110, 0b010)
    assert unmask(0b010, 0b010, 3) == "*1*"
    assert unmask(0b110, 0b010, 3) == "01*"
    assert r.specificity == pytest.approx(4 / 6)


def _naive_match(cond: str, msg: int) -> bool:
    bits = format(msg, f"0{len(cond)}b")
    return all(c == "*" or c == b for c, b in zip(cond, bits, strict=True))


@given(st.text(alphabet="01*", min_size=1, max_size=12), st.integers(0, 4095))
def test_mask_matching_equals_string_matching(cond, msg):
    msg &= (1 << len(cond)) - 1
    care, val, _, _ = Rule.parse(f"{cond} -> 0").masks()
    assert ((msg & care[0]) == val[0]) == _naive_match(cond, msg)


SYMBOLS = st.sampled_from(list("01*#~@;-> =>\t2x") + ["->", "=>", ";", "~@"])


@settings(max_examples=400, deadline=None)
@given(st.lists(SYMBOLS, max_size=30).map("".join))
def test_random_text_raises_only_value_error_and_round_trips(text):
    try:
        r = Rule.parse(text)
    except ValueError:
        return
    assert Rule.parse(str(r)) == r
    assert str(Rule.parse(str(r))) == str(r)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_arbitrary_unicode_raises_only_value_error(text):
    try:
        Rule.parse(text)
    except ValueError:
        pass


@given(
    st.lists(st.text(alphabet="01*", min_size=3, max_size=3), min_size=1, max_size=4),
    st.text(alphabet="01*", min_size=1, max_size=5),
    st.data(),
)
def test_constructed_rules_round_trip(conds, action, data):
    n = len(conds)
    neg = tuple(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    src = tuple(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    internal = data.draw(st.booleans())
    r = Rule(tuple(conds), action, neg, internal, src)
    assert Rule.parse(str(r)) == r
