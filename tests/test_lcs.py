"""The classifier system: config, cycle mechanics, freezing, determinism, serialisation,
backends, and the robot controller wrapper."""

import copy
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers import (
    ClassifierSystem,
    Controller,
    LCSConfig,
    ModuleSpec,
    architectures,
    ruleset_from_dict,
    ruleset_to_dict,
)
from controllers import _kernels as K
from controllers.architectures import Monolithic

MUX = dict(condition_bits=6, action_bits=1, population_size=400, message_list_size=1)
CHAIN8 = dict(condition_bits=4, action_bits=4, population_size=300, message_list_size=8)

needs_numba = pytest.mark.skipif(not K.numba_available(), reason="numba not importable")


def rng(seed=0):
    return np.random.default_rng(seed)


def drive(lcs, steps, seed=1, n_msgs=(1, 2), reset_every=0):
    """Random messages and payoffs; returns the action sequence."""
    env = np.random.default_rng(seed)
    top = 1 << lcs.config.condition_bits
    actions = []
    for k in range(steps):
        msgs = [int(x) for x in env.integers(top, size=int(env.integers(*n_msgs, endpoint=True)))]
        a = lcs.step(msgs)
        actions.append(a)
        lcs.reward(float(env.choice([-1.0, 0.0, 1.0, 2.5])))
        if reset_every and k % reset_every == reset_every - 1:
            lcs.reset()
    return actions


def from_rules(rules, strengths=None, **cfg):
    """A classifier system with exactly these rules (via from_dict)."""
    base = LCSConfig(population_size=len(rules), ga_replace=0, **cfg).to_dict()
    strengths = strengths or [10.0] * len(rules)
    d = {
        "config": base,
        "classifiers": [{"rule": r, "strength": s} for r, s in zip(rules, strengths, strict=True)],
    }
    return ClassifierSystem.from_dict(d, rng=rng())


# ------------------------------------------------------------------ config


def test_default_config_is_valid_and_documented():
    cfg = LCSConfig()
    assert cfg.population_size == 300 and cfg.message_list_size == 1 and cfg.n_conditions == 2
    doc = LCSConfig.__doc__
    for name in cfg.to_dict():
        assert f"{name}:" in doc, f"field {name} is not documented"


@pytest.mark.parametrize(
    "field, value",
    [
        ("population_size", "300"),
        ("population_size", 3.5),
        ("population_size", True),
        ("bid_noise", "0.1"),
        ("env_chain", 1),
        ("payment", 1),
    ],
)
def test_config_wrong_type_is_type_error(field, value):
    with pytest.raises(TypeError, match=field):
        LCSConfig(**{field: value})


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"population_size": 0}, ["population_size", "1..1000000"]),
        ({"condition_bits": 63}, ["condition_bits", "1..62"]),
        ({"message_list_size": 0}, ["message_list_size"]),
        ({"n_conditions": 0}, ["n_conditions"]),
        ({"ga_period": 0}, ["ga_period"]),
        ({"ga_replace": 301}, ["ga_replace", "population_size"]),
        ({"bid_coefficient": 0.0}, ["bid_coefficient", "(0, 1]"]),
        ({"bid_coefficient": 0.9, "bid_tax": 0.2}, ["must not exceed 1"]),
        ({"bid_noise": -0.1}, ["bid_noise"]),
        ({"p_mutation": 1.5}, ["p_mutation", "[0, 1]"]),
        ({"payment": "bogus"}, ["payment", "winner", "action_set"]),
        ({"effector_choice": "best"}, ["effector_choice", "roulette"]),
        ({"min_strength": 5.0, "max_strength": 1.0}, ["min_strength"]),
        ({"initial_strength": 1e9}, ["initial_strength", "max_strength"]),
        ({"bid_noise": math.nan}, ["bid_noise", "finite"]),
        ({"crowding_subpop": 0}, ["crowding_subpop"]),
    ],
)
def test_config_bad_value_is_value_error_with_a_hint(kwargs, words):
    with pytest.raises(ValueError) as exc:
        LCSConfig(**kwargs)
    for w in words:
        assert w in str(exc.value)


def test_config_accepts_numpy_scalars_and_round_trips():
    cfg = LCSConfig(population_size=np.int64(50), bid_noise=np.float32(0.25), env_chain=np.bool_(1))
    assert type(cfg.population_size) is int and type(cfg.bid_noise) is float
    assert LCSConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_internal_messages_only_when_widths_match_and_list_is_longer():
    assert LCSConfig(condition_bits=4, action_bits=4, message_list_size=8).internal_enabled
    assert not LCSConfig(condition_bits=4, action_bits=4, message_list_size=1).internal_enabled
    assert not LCSConfig(condition_bits=6, action_bits=1, message_list_size=8).internal_enabled
    lcs = ClassifierSystem(LCSConfig(condition_bits=6, action_bits=1, message_list_size=8), rng())
    assert not any(r.internal or any(r.sources) for r in lcs.rules)


# ------------------------------------------------------------------ the cycle


def test_step_returns_an_action_in_range_and_validates_messages():
    lcs = ClassifierSystem(LCSConfig(**CHAIN8), rng())
    for m in range(16):
        a = lcs.step([m])
        assert isinstance(a, int) and 0 <= a < 16
    assert 0 <= lcs.step(np.int64(3)) < 16  # a single (numpy) int is a list of one
    assert 0 <= lcs.step((np.uint8(1), 2)) < 16
    with pytest.raises(ValueError, match="0..15"):
        lcs.step([16])
    with pytest.raises(ValueError, match="0..15"):
        lcs.step([-1])
    with pytest.raises(ValueError, match="at least one"):
        lcs.step([])
    with pytest.raises(ValueError, match="finite"):
        lcs.reward(math.nan)
    with pytest.raises(TypeError):
        ClassifierSystem(LCSConfig(), rng=42)


def test_strengths_stay_bounded_and_finite():
    lcs = ClassifierSystem(LCSConfig(**CHAIN8, max_strength=100.0), rng())
    env = rng(5)
    for _ in range(3000):
        lcs.step([int(env.integers(16))])
        lcs.reward(float(env.choice([1e6, -1e6, 3.0])))
        s = lcs.strength
        assert np.isfinite(s).all() and s.min() >= 0.01 and s.max() <= 100.0


def test_reward_goes_to_the_action_set_split_equally():
    # two identical matchers advocating the same action; one other action
    rules = ["1*;** -> 1", "1*;** -> 1", "1*;** -> 0"]
    for payment, expect in (("winner", 1), ("action_set", 2)):
        lcs = from_rules(
            rules,
            [10.0, 10.0, 1.0],
            condition_bits=2,
            action_bits=1,
            payment=payment,
            bid_noise=0.0,
            bid_tax=0.0,
            cover_threshold=0.0,
        )
        assert lcs.step([0b10]) == 1
        assert lcs.action_set.tolist() == list(range(expect))
        before = lcs.strength.copy()
        lcs.reward(3.0)
        gain = lcs.strength - before
        assert np.allclose(gain[:expect], 3.0 / expect) and np.allclose(gain[expect:], 0.0)


def test_an_overruled_strength_lcs_is_paid_all_the_same():
    """The paper's black-box reward: ``executed=False`` pays the action set as usual."""
    kw = dict(condition_bits=2, action_bits=1, bid_noise=0.0, bid_tax=0.0, cover_threshold=0.0)
    paid = []
    for executed in (True, False):
        lcs = from_rules(["1*;** -> 1", "1*;** -> 0"], [10.0, 1.0], **kw)
        lcs.step([0b10])
        before = lcs.strength.copy()
        lcs.reward(3.0, executed=executed)
        paid.append(lcs.strength - before)
    assert paid[0][0] > 0 and np.array_equal(paid[0], paid[1])


def test_bids_and_taxes():
    lcs = from_rules(
        ["1*;** -> 1", "0*;** -> 0", "**;** -> 0"],
        [10.0, 10.0, 5.0],
        condition_bits=2,
        action_bits=1,
        bid_coefficient=0.1,
        bid_tax=0.01,
        life_tax=0.001,
        bid_noise=0.0,
        cover_threshold=0.0,
    )
    assert lcs.step([0b10]) == 1
    # winner 0 pays its bid 1.0 (no supplier: a detector message, env_chain off) and the bid
    # tax; matcher 2 pays the bid tax; non-matcher 1 pays only the life tax
    assert lcs.strength[0] == pytest.approx(10 - 0.01 - 0.1 - 1.0)
    assert lcs.strength[1] == pytest.approx(10 - 0.01)
    assert lcs.strength[2] == pytest.approx(5 - 0.005 - 0.05)


def test_specificity_enters_the_bid():
    lcs = from_rules(
        ["1*;** -> 1", "10;10 -> 0"],
        [10.0, 9.0],
        condition_bits=2,
        action_bits=1,
        bid_noise=0.0,
        bid_specificity=1.0,
        cover_threshold=0.0,
    )
    assert lcs.step([0b10]) == 0  # the specific rule outbids the stronger general one
    lcs = from_rules(
        ["1*;** -> 1", "10;10 -> 0"],
        [10.0, 9.0],
        condition_bits=2,
        action_bits=1,
        bid_noise=0.0,
        bid_specificity=0.0,
        cover_threshold=0.0,
    )
    assert lcs.step([0b10]) == 1


def test_negated_condition():
    lcs = from_rules(
        ["~11;** -> 1", "11;** -> 0"],
        condition_bits=2,
        action_bits=1,
        p_negation=0.1,
        bid_noise=0.0,
        cover_threshold=0.0,
    )
    assert lcs.step([0b00]) == 1
    assert lcs.step([0b11]) == 0
    assert lcs.step([0b01, 0b11]) == 0  # 11 is on the list: the negated condition fails


def test_pass_through_copies_bits_from_the_first_condition_s_message():
    lcs = from_rules(
        ["1*;** -> *1", "~0*;** -> **"],
        [10.0, 5.0],
        condition_bits=2,
        action_bits=2,
        pass_through=True,
        p_negation=0.1,
        bid_noise=0.0,
        cover_threshold=0.0,
    )
    assert lcs.step([0b10]) == 0b11  # rule 0: MSB copied (1), LSB 1
    assert lcs.step([0b11]) == 0b11
    lcs2 = from_rules(
        ["~0*;** -> **"],
        condition_bits=2,
        action_bits=2,
        pass_through=True,
        p_negation=0.1,
        bid_noise=0.0,
        cover_threshold=0.0,
    )
    # condition 1 negated: pass-through bits come from the message matching condition 2
    assert lcs2.step([0b11]) == 0b11
    assert lcs2.step([0b10]) == 0b10


def test_internal_messages_chain_and_are_tagged_apart_from_detector_messages():
    rules = ["00;00 => 11", "01;@11 -> 01", "01;11 -> 10", "01;01 -> 00"]
    lcs = from_rules(
        rules,
        [10.0, 10.0, 10.0, 1.0],
        condition_bits=2,
        action_bits=2,
        message_list_size=2,
        bid_noise=0.0,
        cover_threshold=0.0,
    )
    lcs.step([0b00])  # the internal classifier posts 11 (the external one acts too)
    assert lcs.to_dict()["state"]["pending"] == [[0b11, 0]]
    # 11 is on the list as an internal message: "01;@11" matches, the detector-only
    # "01;11" does not (no detector message 11)
    assert lcs.step([0b01]) == 0b01
    assert lcs.step([0b01]) == 0b00  # no internal message now: only "01;01" matches


def test_bucket_brigade_pays_the_supplier_of_an_internal_message():
    rules = ["00;00 => 11", "01;@11 -> 01", "00;** -> 00"]
    lcs = from_rules(
        rules,
        [10.0, 10.0, 10.0],
        condition_bits=2,
        action_bits=2,
        message_list_size=2,
        bid_noise=0.0,
        bid_tax=0.0,
        cover_threshold=0.0,
    )
    lcs.step([0b00])  # rule 0 posts (pays 1.0 to nobody), rule 2 acts (pays 1.0)
    assert lcs.strength[0] == pytest.approx(9.0)
    lcs.step([0b01])  # rule 1 matched the detector message and rule 0's message: 2 shares
    assert lcs.strength[1] == pytest.approx(9.0)
    assert lcs.strength[0] == pytest.approx(9.0 + 0.5)


def test_covering_when_nothing_matches():
    lcs = from_rules(["11;11 -> 1"] * 4, condition_bits=2, action_bits=1)
    lcs.step([0b00])
    assert lcs.n_covered == 1
    assert len(lcs.rules) == 4
    covered = [r for r in lcs.rules if str(r) != "11;11 -> 1"]
    assert len(covered) == 1
    cond = covered[0].conditions
    assert all(c[k] in ("0", "*") for c in cond for k in range(2))  # matches 00


def test_covering_on_weak_match_set_picks_an_unadvocated_action():
    # matchers of 00 are weak and all advocate 0; the rest of the population is strong
    rules = ["00;** -> 0", "0*;** -> 0", "11;11 -> 1", "11;11 -> 1", "11;11 -> 0"]
    lcs = from_rules(
        rules, [0.1, 0.1, 10.0, 10.0, 10.0], condition_bits=2, action_bits=1, cover_threshold=0.5
    )
    assert lcs.step([0b00]) == 1  # the new classifier (mean strength) acts
    assert lcs.n_covered == 1
    lcs2 = from_rules(
        rules, [0.1, 0.1, 10.0, 10.0, 10.0], condition_bits=2, action_bits=1, cover_threshold=0.0
    )
    assert lcs2.step([0b00]) == 0 and lcs2.n_covered == 0


def test_frozen_fallback_when_nothing_matches_leaves_the_population_alone():
    lcs = from_rules(["11;11 -> 1010"] * 3, condition_bits=2, action_bits=4)
    lcs.learning = False
    before = lcs.to_dict()["classifiers"]
    acts = [lcs.step([0b00]) for _ in range(200)]
    assert all(0 <= a < 16 for a in acts) and len(set(acts)) > 4  # drawn from the rng
    lcs.reward(5.0)
    assert lcs.to_dict()["classifiers"] == before and lcs.n_covered == 0


@pytest.mark.parametrize("crowding", [0, 3])
def test_ga_replaces_weak_classifiers(crowding):
    cfg = LCSConfig(
        **dict(CHAIN8, message_list_size=1),
        ga_period=1,
        ga_replace=6,
        crowding_factor=crowding,
        cover_threshold=0.0,
        p_mutation=0.2,
    )
    lcs = ClassifierSystem(cfg, rng(3))
    lcs.strength[:] = 50.0
    weak = np.arange(20, 26) if crowding == 0 else np.arange(20, 260)  # crowding: a weak region
    lcs.strength[weak] = 0.01
    lcs.step([1])  # no GA yet (ga_clock 0)
    assert lcs.n_ga == 0
    lcs.step([2])  # the GA first, then the cycle
    assert lcs.n_ga == 1 and lcs.n_covered == 0
    # offspring start at half their (strong) parents' mean strength, 25, and pay at most a
    # bid and the bid tax in the cycle after the GA; the weak that were not replaced stay weak
    s = lcs.strength
    replaced = np.flatnonzero(s[weak] > 1.0)
    assert len(replaced) == 6
    assert np.all((s[weak][replaced] > 25.0 - 2.5 - 0.25 - 1e-9) & (s[weak][replaced] <= 25.0))
    strong = np.setdiff1d(np.arange(300), weak)
    # a strong one pays at most bid + tax (11 %) per cycle: none was replaced
    assert np.all(s[strong] >= 50.0 * 0.89 * 0.89 - 1e-9)
    assert len(lcs.rules) == 300


def test_ga_period():
    lcs = ClassifierSystem(LCSConfig(**MUX, ga_period=50, ga_replace=10), rng())
    drive(lcs, 501)
    assert lcs.n_ga == 10
    lcs = ClassifierSystem(LCSConfig(**MUX, ga_replace=0), rng())
    drive(lcs, 200)
    assert lcs.n_ga == 0


# ------------------------------------------------------------------ freezing


@pytest.mark.parametrize("kw", [MUX, CHAIN8])
def test_freezing_keeps_rules_and_strengths_over_thousands_of_steps(kw):
    lcs = ClassifierSystem(LCSConfig(**kw), rng())
    drive(lcs, 500)
    lcs.learning = False
    frozen = lcs.to_dict()["classifiers"]
    covers, gas = lcs.n_covered, lcs.n_ga
    drive(lcs, 3000, seed=7, reset_every=50)
    assert lcs.to_dict()["classifiers"] == frozen
    assert (lcs.n_covered, lcs.n_ga) == (covers, gas)
    lcs.learning = True
    drive(lcs, 200, seed=8)
    assert lcs.to_dict()["classifiers"] != frozen
    with pytest.raises(TypeError):
        lcs.learning = "no"


# ------------------------------------------------------------------ determinism, state


@pytest.mark.parametrize("kw", [MUX, CHAIN8])
def test_same_seed_same_actions(kw):
    runs = [drive(ClassifierSystem(LCSConfig(**kw), rng(11)), 1500) for _ in range(2)]
    assert runs[0] == runs[1]
    other = drive(ClassifierSystem(LCSConfig(**kw), rng(12)), 1500)
    assert other != runs[0]


@pytest.mark.parametrize(
    "kw",
    [
        MUX,
        CHAIN8,
        dict(
            CHAIN8,
            env_chain=True,
            payment="action_set",
            effector_choice="roulette",
            pass_through=True,
            p_negation=0.1,
            crowding_factor=2,
        ),
    ],
)
def test_from_dict_continues_exactly(kw):
    cfg = LCSConfig(**kw, ga_period=37)
    a = ClassifierSystem(cfg, rng(4))
    drive(a, 1234, seed=2)
    state = json.loads(json.dumps(a.to_dict()))  # through JSON, as a file would
    b = ClassifierSystem.from_dict(state, rng=copy.deepcopy(a.rng))
    assert b.to_dict() == a.to_dict()
    acts_a = drive(a, 1500, seed=3, reset_every=97)
    acts_b = drive(b, 1500, seed=3, reset_every=97)
    assert acts_a == acts_b
    assert np.array_equal(a.strength, b.strength)
    assert a.to_dict() == b.to_dict()


def test_to_dict_is_the_rule_set_contract():
    lcs = ClassifierSystem(LCSConfig(**CHAIN8), rng())
    drive(lcs, 100)
    d = lcs.to_dict()
    json.dumps(d)
    assert d["config"] == LCSConfig(**CHAIN8).to_dict()
    assert len(d["classifiers"]) == 300
    assert set(d["classifiers"][0]) == {"rule", "strength"}
    assert isinstance(d["classifiers"][0]["strength"], float)
    assert set(d["state"]) == {
        "cycle", "ga_clock", "learning", "pending", "action_set", "experience"
    }  # fmt: skip
    bare = {"config": d["config"], "classifiers": d["classifiers"]}  # no state: fresh episode
    fresh = ClassifierSystem.from_dict(bare, rng())
    assert (
        fresh.cycle == 0
        and fresh.learning
        and [str(r) for r in fresh.rules] == [c["rule"] for c in d["classifiers"]]
    )


def _small_state():
    cfg = LCSConfig(
        condition_bits=3, action_bits=3, population_size=6, message_list_size=3, ga_replace=2
    )
    lcs = ClassifierSystem(cfg, rng(1))
    drive(lcs, 40)
    d = lcs.to_dict()
    d["state"]["pending"] = [[5, 2], [1, -2]]
    d["state"]["action_set"] = [0, 3]
    d["classifiers"][0]["rule"] = "0*1;@1** => 010"
    ClassifierSystem.from_dict(d, rng())  # valid
    return d


def _set(path, value):
    def f(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        return d

    return f


def _delete(path):
    def f(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
        return d

    return f


@pytest.mark.parametrize(
    "mangle, words",
    [
        (_set(("classifiers", 1, "rule"), "0*2;1** -> 010"), ["classifiers[1].rule", "'2'"]),
        (_set(("classifiers", 2, "rule"), "0*;1** -> 010"), ["classifiers[2].rule", "bits"]),
        (_set(("classifiers", 2, "rule"), "0**;1** -> 0101"), ["classifiers[2].rule", "action"]),
        (_set(("classifiers", 2, "rule"), "0** -> 010"), ["classifiers[2].rule", "condition"]),
        (_set(("classifiers", 2, "rule"), 7), ["classifiers[2].rule", "rule text"]),
        (_set(("classifiers", 3, "strength"), math.inf), ["classifiers[3].strength", "finite"]),
        (_set(("classifiers", 3, "strength"), math.nan), ["classifiers[3].strength", "finite"]),
        (_set(("classifiers", 3, "strength"), "1.0"), ["classifiers[3].strength", "number"]),
        (_set(("classifiers", 3, "strength"), 10**400), ["classifiers[3].strength", "finite"]),
        (_set(("classifiers", 3, "strength"), -1.0), ["classifiers[3].strength", "min_strength"]),
        (_delete(("classifiers", 4, "strength")), ["classifiers[4]", "missing key 'strength'"]),
        (_set(("classifiers", 4, "extra"), 1), ["classifiers[4]", "unknown"]),
        (_delete(("classifiers", 5)), ["classifiers", "population_size"]),
        (_set(("classifiers",), {}), ["classifiers", "list"]),
        (_delete(("config",)), ["missing key 'config'"]),
        (_delete(("classifiers",)), ["missing key 'classifiers'"]),
        (_delete(("config", "bid_noise")), ["config", "missing", "bid_noise"]),
        (_set(("config", "bid_noise"), "x"), ["config", "bid_noise"]),
        (_set(("config", "colour"), "red"), ["config", "unknown", "colour"]),
        (_set(("config", "message_list_size"), 1), ["=>"]),
        (_set(("state", "cycle"), -1), ["state.cycle"]),
        (_set(("state", "ga_clock"), 1.5), ["state.ga_clock", "integer"]),
        (_set(("state", "learning"), "yes"), ["state.learning"]),
        (_set(("state", "pending", 0, 1), 6), ["state.pending[0][1]"]),
        (_set(("state", "pending", 0, 1), -1), ["state.pending[0][1]", "detector"]),
        (_set(("state", "pending", 0, 0), 8), ["state.pending[0][0]"]),
        (_set(("state", "pending", 0), [1]), ["state.pending[0]", "pair"]),
        (_set(("state", "pending"), [[1, 0]] * 4), ["state.pending", "message_list_size"]),
        (_set(("state", "action_set"), [1, 1]), ["state.action_set", "distinct"]),
        (_set(("state", "action_set", 0), 99), ["state.action_set[0]", "range"]),
        (_delete(("state", "cycle")), ["state", "missing key 'cycle'"]),
        (_set(("state", "x"), 1), ["state", "unknown"]),
        (_set(("extra",), 1), ["unknown key"]),
    ],
)
def test_bad_state_raises_value_error_naming_the_field(mangle, words):
    d = mangle(_small_state())
    with pytest.raises(ValueError) as exc:
        ClassifierSystem.from_dict(d, rng())
    for w in words:
        assert w in str(exc.value), str(exc.value)


JSONISH = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(alphabet="01*#~@;-> =>ab", max_size=20),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=8,
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_mangled_states_raise_only_value_error(data):
    d = _small_state()
    if data.draw(st.booleans()):
        d = ruleset_to_dict({"m": ClassifierSystem.from_dict(d, rng())}, "monolithic")
    for _ in range(data.draw(st.integers(1, 3))):
        paths = list(_paths(d))
        path = data.draw(st.sampled_from(paths))
        action = data.draw(st.sampled_from(["set", "delete", "insert"]))
        if not path:
            d = data.draw(JSONISH)
            continue
        parent = d
        for key in path[:-1]:
            parent = parent[key]
        if action == "delete":
            del parent[path[-1]]
        elif action == "insert" and isinstance(parent, dict):
            parent[data.draw(st.text(max_size=6))] = data.draw(JSONISH)
        else:
            parent[path[-1]] = data.draw(JSONISH)
    try:
        if isinstance(d, dict) and "format" in d:
            ruleset_from_dict(d, rng())
        else:
            ClassifierSystem.from_dict(d, rng())
    except ValueError:
        pass


def test_ruleset_envelope_round_trip_and_errors():
    a = ClassifierSystem(LCSConfig(**dict(MUX, population_size=20)), rng(1))
    b = ClassifierSystem(LCSConfig(**CHAIN8), rng(2))
    drive(b, 50)
    env = ruleset_to_dict({"light": a, "coord": b}, "custom", layout={"x": 1})
    assert env["format"] == "animat-ruleset" and env["version"] == 1
    assert env["architecture"] == "custom" and env["layout"] == {"x": 1}
    rs = ruleset_from_dict(json.loads(json.dumps(env)), {"light": rng(), "coord": rng()})
    assert rs.architecture == "custom" and list(rs.modules) == ["light", "coord"]
    assert rs.extra == {"layout": {"x": 1}}  # another architecture's layout is kept as it is
    with pytest.raises(ValueError, match="layout: a rule set of an architecture needs"):
        ruleset_from_dict(dict(env, architecture="hierarchical"), rng())  # one of ours: built
    assert rs.modules["coord"].to_dict() == b.to_dict()
    with pytest.raises(ValueError, match="clash"):
        ruleset_to_dict({"a": a}, "x", version=2)
    for key, value, word in [
        ("format", "other", "format"),
        ("version", 2, "version"),
        ("version", "1", "version"),
        ("architecture", "", "architecture"),
        ("modules", {}, "modules"),
    ]:
        bad = dict(env, **{key: value})
        with pytest.raises(ValueError, match=word):
            ruleset_from_dict(bad, rng())
    bad = copy.deepcopy(env)
    bad["modules"]["coord"]["classifiers"][7]["rule"] = "1*1;**** -> 0101"
    with pytest.raises(ValueError, match=r"modules\.coord: classifiers\[7\]\.rule"):
        ruleset_from_dict(bad, rng())
    with pytest.raises(ValueError, match="no rng"):
        ruleset_from_dict(env, {"light": rng()})
    bad = dict(env)
    del bad["modules"]
    with pytest.raises(ValueError, match="missing key 'modules'"):
        ruleset_from_dict(bad, rng())


# ------------------------------------------------------------------ backends


CONFIGS = {
    "mux": MUX,
    "list8": CHAIN8,
    "everything": dict(
        CHAIN8,
        payment="action_set",
        effector_choice="roulette",
        env_chain=True,
        pass_through=True,
        p_negation=0.2,
        life_tax=0.01,
        bid_specificity=0.5,
        crowding_factor=3,
    ),
    "3cond-noiseless": dict(
        condition_bits=4,
        action_bits=4,
        population_size=50,
        message_list_size=4,
        n_conditions=3,
        bid_noise=0.0,
        payment="action_set",
        env_chain=True,
        pass_through=True,
        p_negation=0.3,
    ),
}


@needs_numba
@pytest.mark.parametrize("name", list(CONFIGS))
def test_numba_and_numpy_backends_agree_exactly(name):
    cfg = LCSConfig(**CONFIGS[name])
    out = {}
    for backend in ("numba", "numpy"):
        lcs = ClassifierSystem(cfg, rng(3), backend=backend)
        assert lcs.backend == backend
        acts = drive(lcs, 1500, seed=9, reset_every=97)
        out[backend] = (acts, lcs.strength.copy(), lcs.to_dict())
    assert out["numba"][0] == out["numpy"][0]
    assert np.array_equal(out["numba"][1], out["numpy"][1])  # bit for bit
    assert out["numba"][2] == out["numpy"][2]


def test_no_numba_env_var_forces_numpy(monkeypatch):
    monkeypatch.setenv("ANIMAT_NO_NUMBA", "1")
    assert K.default_backend() == "numpy"
    assert ClassifierSystem(LCSConfig(), rng()).backend == "numpy"
    with pytest.raises(ValueError, match="numba"):
        ClassifierSystem(LCSConfig(), rng(), backend="numba")
    monkeypatch.setenv("ANIMAT_NO_NUMBA", "0")
    assert K.numba_disabled() is False
    with pytest.raises(ValueError, match="backend"):
        ClassifierSystem(LCSConfig(), rng(), backend="cuda")


def test_importing_controllers_does_not_import_numba():
    import subprocess
    import sys

    code = "import controllers, sys; assert 'numba' not in sys.modules, 'numba imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


# ------------------------------------------------------------------ the learner contract


def test_monolithic_concatenates_modalities_msb_first():
    lcs = from_rules(
        ["11000001;******** -> 0101", "00011100;******** -> 1010"],
        condition_bits=8,
        action_bits=4,
        bid_noise=0.0,
    )
    ctl = Monolithic([ModuleSpec("lcs", (("light", 4), ("heat", 4)))], {"lcs": lcs})
    assert isinstance(ctl, Controller) and ctl.name == "lcs"
    assert ctl.act({"light": 0b1100, "heat": 0b0001, "food": 3}) == 0b0101
    d = ctl.decide({"heat": 0b1100, "light": 0b0001})
    assert d.motor == 0b1010 and d.acted == ("lcs",) and d.proposals["lcs"].motor == 0b1010
    with pytest.raises(ValueError, match="heat"):
        ctl.act({"light": 1})
    with pytest.raises(ValueError, match="4-bit"):
        ctl.act({"light": 16, "heat": 0})


def test_monolithic_forwards_learning_reward_and_serialises():
    spec = ModuleSpec("lcs", (("light", 4),))
    ctl = architectures.build("monolithic", [spec], LCSConfig(population_size=50), rng())
    lcs = ctl.learners["lcs"]
    assert lcs.config.condition_bits == 4 and lcs.config.population_size == 50
    assert 0 <= ctl.act({"light": 0b1000}) < 16
    s0 = lcs.strength.copy()
    ctl.reward({"lcs": 1.0})
    assert not np.array_equal(s0, lcs.strength)
    with pytest.raises(ValueError, match="unknown learner"):
        ctl.reward({"light": 1.0})
    ctl.learning = False
    assert lcs.learning is False and ctl.learning is False
    ctl.learning = True
    ctl.reset()
    assert lcs.action_set.size == 0
    d = json.loads(json.dumps(ctl.to_dict()))
    assert d["format"] == "animat-ruleset" and d["architecture"] == "monolithic"
    assert list(d["modules"]) == ["lcs"] and d["modules"]["lcs"]["kind"] == "strength"
    assert d["layout"]["modules"] == [{"name": "lcs", "inputs": [["light", 4]], "behaviour": ""}]
    back = architectures.from_dict(d, rng())
    assert back.specs == ctl.specs and back.learners["lcs"].to_dict() == lcs.to_dict()
    with pytest.raises(ValueError, match="exactly one module"):
        architectures.build("monolithic", [spec, spec], LCSConfig(), rng())


def test_a_module_without_kind_loads_as_strength():
    lcs = ClassifierSystem(LCSConfig(population_size=20), rng(1))
    env = ruleset_to_dict({"m": lcs}, "monolithic")
    assert env["modules"]["m"]["kind"] == "strength"
    del env["modules"]["m"]["kind"]
    assert ruleset_from_dict(env, rng()).modules["m"].to_dict() == lcs.to_dict()
    env["modules"]["m"]["kind"] = "neural"
    with pytest.raises(ValueError, match=r"modules\.m: unknown learner kind 'neural'"):
        ruleset_from_dict(env, rng())


def test_weight_is_the_strongest_acting_strength_and_telemetry_ranks_rules_that_acted():
    lcs = from_rules(
        ["1***;**** -> 0101", "1***;**** -> 0101", "0***;**** -> 1000", "0000;0000 -> 0001"],
        strengths=[5.0, 7.0, 3.0, 9.0],
        bid_noise=0.0,
        payment="action_set",
    )
    assert lcs.weight() == 0.0 and lcs.telemetry()["top_rules"] == []
    assert lcs.step([0b1000]) == 0b0101
    assert lcs.weight() == pytest.approx(max(lcs.strength[[0, 1]]))
    t = lcs.telemetry()
    assert t["matched"] == 2 and t["winner"] == "1***;**** -> 0101"
    # only the two classifiers that acted are ranked, although the strongest (9) never did
    assert [r for r, _ in t["top_rules"]] == ["1***;**** -> 0101", "1***;**** -> 0101"]
    assert [v for _, v in t["top_rules"]] == [lcs.strength[1], lcs.strength[0]]  # best first
    assert lcs.experience.tolist() == [1, 1, 0, 0]
    rows = lcs.rule_table()
    assert rows[3] == {"rule": "0000;0000 -> 0001", "strength": 9.0, "experience": 0}
    back = ClassifierSystem.from_dict(json.loads(json.dumps(lcs.to_dict())), rng())
    assert back.experience.tolist() == [1, 1, 0, 0]


def test_rule_sets_saved_before_kinds_still_load_and_decide_identically():
    """Rule sets written at af4333a (no kind, and the single-LCS ``inputs`` envelope) give the
    decisions recorded then, frozen and learning (tests/data/rulesets_v1, made by that code)."""
    import hashlib
    import pathlib

    data = pathlib.Path(__file__).parent / "data" / "rulesets_v1"
    cases = json.loads((data / "decisions.json").read_text())
    for name, case in cases.items():
        rs = json.loads((data / case["ruleset"]).read_text())
        if "env_seed" in case:  # learning on: decisions and the strengths after
            ctrl = architectures.from_dict(rs, np.random.default_rng(case["rng_seed"]))
            env = np.random.default_rng(case["env_seed"])
            acts = []
            for _ in range(len(case["actions"])):
                a = ctrl.act({"light": int(env.integers(16))})
                acts.append(a)
                ctrl.reward(1.0 if a & 1 else -2.0)
            digest = hashlib.sha256(ctrl.learners["lcs"].strength.tobytes()).hexdigest()
            assert acts == case["actions"] and digest == case["strength_sha256"], name
            continue
        ctrl = architectures.from_dict(rs, np.random.default_rng(7))
        ctrl.learning = False
        assert [ctrl.act(m) for m in case["messages"]] == case["actions"], name


def test_config_is_immutable():
    import dataclasses

    cfg = LCSConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.bid_noise = 0.5  # type: ignore[misc]
    assert dataclasses.replace(cfg, bid_noise=0.5).bid_noise == 0.5
    with pytest.raises(ValueError, match="bid_noise"):
        dataclasses.replace(cfg, bid_noise=-1.0)


def test_a_learner_without_a_ga_reloads_after_more_cycles_than_its_period():
    # ga_replace 0: the GA never runs and its clock counts on past ga_period
    cfg = LCSConfig(population_size=30, ga_replace=0, ga_period=5)
    lcs = ClassifierSystem(cfg, np.random.default_rng(0))
    for t in range(40):
        lcs.step([t % 16])
        lcs.reward(1.0)
    saved = lcs.to_dict()
    assert saved["state"]["ga_clock"] > cfg.ga_period
    again = ClassifierSystem.from_dict(saved, np.random.default_rng(1))
    assert again.to_dict() == saved
