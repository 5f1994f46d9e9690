"""The paper's architectures (controllers/architectures.py): composition and rewards."""

import json

import numpy as np
import pytest

from controllers import LCSConfig, ModuleSpec
from controllers import architectures as A

N, NE, E, S, W, STAY = 0b0001, 0b0011, 0b0101, 0b1001, 0b1101, 0b0000
TWO = [ModuleSpec("a", (("la", 4),), "light"), ModuleSpec("b", (("lb", 4),), "light_b")]
THREE = [
    ModuleSpec("light", (("light", 4),), "light"),
    ModuleSpec("food", (("food", 4),), "food"),
    ModuleSpec("predator", (("predator", 4),), "predator"),
]


class Fixed:
    """A stand-in learner that always answers ``action``, backing it with ``weight``."""

    def __init__(self, action, weight):
        self.action, self.w, self.calls = action, weight, []

    def step(self, msgs):
        self.calls.append(list(msgs))
        return self.action

    def weight(self):
        return self.w


def fixed(arch, name, action, strength=10.0):
    """Make one learner of an architecture always answer ``action`` with that weight (the
    strength of its acting classifier); returns the messages it will be given."""
    stand_in = Fixed(action, strength)
    arch.learners[name] = stand_in
    return stand_in.calls


def build(kind, specs=TWO, **kw):
    return A.build(kind, specs, LCSConfig(population_size=50), np.random.default_rng(0), **kw)


def test_vectorial_sums_directions():
    arch = build("vectorial")
    fixed(arch, "a", N)
    fixed(arch, "b", E)
    assert arch.act({"la": 8, "lb": 4}) == NE
    fixed(arch, "b", S)
    assert arch.act({"la": 8, "lb": 2}) == STAY  # opposite moves cancel
    fixed(arch, "b", STAY)
    assert arch.act({"la": 8, "lb": 2}) == N


def test_inactive_module_does_not_step():
    arch = build("vectorial")
    fixed(arch, "a", N)
    calls_b = fixed(arch, "b", E)
    assert arch.act({"la": 8, "lb": 0}) == N
    assert calls_b == [] and arch.last.acted == ("a",)
    assert arch.act({"la": 0, "lb": 0}) == STAY


def test_hierarchical_weights_by_strength_and_excitation():
    arch = build("hierarchical", params={"stay_below": 0.3})
    fixed(arch, "a", N, strength=10.0)
    fixed(arch, "b", E, strength=10.0)
    seen = fixed(arch, "coordinator", 0b1100)  # a fully excited, b at the lowest level
    assert arch.act({"la": 8, "lb": 4}) == N
    assert seen == [[(N << 4) | E]]  # the proposals, concatenated in module order
    assert arch.last.excitation == {"a": 1.0, "b": 0.25}
    fixed(arch, "coordinator", 0b0011)
    assert arch.act({"la": 8, "lb": 4}) == E
    fixed(arch, "coordinator", 0b1111)
    assert arch.act({"la": 8, "lb": 4}) == NE
    fixed(arch, "a", N, strength=1.0)  # now the strength tips the balance
    assert arch.act({"la": 8, "lb": 4}) == E
    assert "coordinator" in arch.last.acted


def test_hierarchical_proposals_nobody_backs_make_a_stay():
    """An accuracy learner's weight is 0 when its chosen action predicts no gain; with every
    proposer at 0 the move is "stay" whatever the coordinator answers (the README's
    measurements: weighing such proposals by the excitation alone cost heat-light 0.08, the
    stay being right near the heat); one backed proposal decides alone."""
    arch = build("hierarchical", params={"stay_below": 0.3})
    fixed(arch, "a", N, strength=0.0)
    fixed(arch, "b", E, strength=0.0)
    for code in (0b1100, 0b0011, 0b1111):
        fixed(arch, "coordinator", code)
        assert arch.act({"la": 8, "lb": 4}) == STAY
    fixed(arch, "a", N, strength=0.2)
    fixed(arch, "coordinator", 0b0011)  # b fully excited, but it backs nothing
    assert arch.act({"la": 8, "lb": 4}) == N


def test_hierarchical_single_proposal_skips_the_coordinator():
    arch = build("hierarchical")
    fixed(arch, "a", W)
    seen = fixed(arch, "coordinator", 0)
    assert arch.act({"la": 1, "lb": 0}) == W
    assert seen == [] and arch.last.acted == ("a",)


def test_switch_gives_control():
    arch = build("switch", THREE)
    fixed(arch, "light", N, strength=5)
    fixed(arch, "food", E, strength=8)
    fixed(arch, "predator", S, strength=2)
    seen = fixed(arch, "switch", 0b001)  # predator
    msgs = {"light": 8, "food": 4, "predator": 8}
    assert arch.act(msgs) == S and arch.last.in_control == "predator"
    assert seen == [[0b111]]
    fixed(arch, "switch", 0b000)  # names nobody: the strongest proposal acts
    assert arch.act(msgs) == E and arch.last.in_control == "food"
    fixed(arch, "switch", 0b110)  # light or food: the stronger of the two
    assert arch.act(msgs) == E
    seen = fixed(arch, "switch", 0b001)
    assert arch.act({"light": 8, "food": 0, "predator": 0}) == N  # alone: no switch
    assert seen == [] and arch.last.in_control == "light"


def test_rewards_black_box_and_per_module():
    arch = build("vectorial")
    arch.act({"la": 8, "lb": 0})  # only a acts
    sa, sb = arch.learners["a"].strength.copy(), arch.learners["b"].strength.copy()
    arch.reward(1.0)
    assert not np.array_equal(arch.learners["a"].strength, sa)
    assert np.array_equal(arch.learners["b"].strength, sb)
    arch.act({"la": 8, "lb": 4})
    sa, sb = arch.learners["a"].strength.copy(), arch.learners["b"].strength.copy()
    arch.reward({"a": 1.0})
    assert not np.array_equal(arch.learners["a"].strength, sa)
    assert np.array_equal(arch.learners["b"].strength, sb)
    with pytest.raises(ValueError, match="unknown learner"):
        arch.reward({"zzz": 1.0})


def test_bit_widths_and_monolithic():
    specs = [ModuleSpec("lcs", (("light", 4), ("light_dist", 6), ("light_b", 4),
                                ("light_b_dist", 6)), "")]  # fmt: skip
    arch = build("monolithic", specs)
    assert arch.learners["lcs"].config.condition_bits == 20
    with pytest.raises(ValueError, match="exactly one module"):
        build("monolithic", TWO)
    with pytest.raises(ValueError, match="expected a 6-bit message"):
        arch.act({"light": 8, "light_dist": 64, "light_b": 0, "light_b_dist": 0})
    with pytest.raises(ValueError, match="reads modality 'light_b'"):
        arch.act({"light": 8, "light_dist": 0})
    sw = build("switch", THREE)
    assert (
        sw.learners["switch"].config.condition_bits,
        sw.learners["switch"].config.action_bits,
    ) == (3, 3)
    h = build("hierarchical")
    assert (h.learners["coordinator"].config.condition_bits,) == (8,)


@pytest.mark.parametrize("kind", ["vectorial", "hierarchical", "switch"])
def test_rule_set_round_trip_continues_identically(kind):
    specs = THREE if kind == "switch" else TWO
    arch = build(kind, specs)
    rng = np.random.default_rng(5)
    names = [m for s in specs for m, _ in s.inputs]

    def drive(a, k, rng):
        acts = []
        for _ in range(k):
            msgs = {n: int(rng.integers(16)) for n in names}
            acts.append(a.act(msgs))
            a.reward({n: float(rng.normal()) for n in a.last.acted})
        return acts

    drive(arch, 200, rng)
    state = json.loads(json.dumps(arch.to_dict()))
    assert state["architecture"] == kind and "layout" in state
    clone = A.from_dict(state, np.random.default_rng(9))
    assert json.loads(json.dumps(clone.to_dict())) == state  # nothing lost in loading
    arch2 = A.from_dict(state, np.random.default_rng(9))
    assert drive(clone, 300, np.random.default_rng(1)) == drive(
        arch2, 300, np.random.default_rng(1)
    )


def test_parameters_are_checked_when_built_so_a_built_rule_set_always_loads():
    with pytest.raises(ValueError, match="stay_below"):
        A.build("vectorial", TWO, LCSConfig(population_size=30), np.random.default_rng(0),
                params={"stay_below": 3})  # fmt: skip


def test_from_dict_errors():
    arch = build("vectorial")
    d = arch.to_dict()
    d["layout"]["modules"][0] = {"name": "a"}
    with pytest.raises(ValueError, match="layout.modules"):
        A.from_dict(d, np.random.default_rng(0))
    d = arch.to_dict()
    d["architecture"] = "pyramid"
    with pytest.raises(ValueError, match="architecture"):
        A.from_dict(d, np.random.default_rng(0))


def test_set_learning_freezes_named_modules():
    arch = build("switch", THREE)
    arch.set_learning(["light", "food", "predator"], False)
    assert arch.learners["switch"].learning and not arch.learners["food"].learning
    with pytest.raises(ValueError, match="no learner 'x'"):
        arch.set_learning(["x"], False)


def test_a_switch_tells_an_overruled_module_its_move_was_not_performed():
    from controllers import XCSConfig

    specs = [
        ModuleSpec("light", (("light", 4),), "light"),
        ModuleSpec("food", (("food", 4),), "food"),
    ]
    arch = A.build("switch", specs, XCSConfig(population_size=60, p_explr=0.0),
                   np.random.default_rng(3), coordinator=LCSConfig(population_size=30))  # fmt: skip
    fixed(arch, "switch", 0b01)  # food in control
    d = arch.decide({"light": 8, "food": 4})
    assert d.in_control == "food" and d.overruled == ("light",)
    light, food = arch.learners["light"], arch.learners["food"]
    before_light, before_food = light.to_dict()["classifiers"], food.to_dict()["classifiers"]
    arch.learners["switch"] = LCSLike()
    arch.reward(1.0)
    assert light.to_dict()["classifiers"] == before_light  # XCS learns nothing from food's move
    assert food.to_dict()["classifiers"] != before_food  # the module in control is paid
    assert arch.learners["switch"].paid == (1.0, True)  # and the switch, for its choice


class LCSLike:
    """A stand-in switch that accepts any payoff."""

    def reward(self, payoff, executed=True):
        self.paid = (payoff, executed)
