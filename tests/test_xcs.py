"""XCS, the accuracy learner: config, each mechanism on hand-built populations, freezing,
multi-step payoff, serialisation, the learner contract and the two backends."""

import copy
import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from animat.bench_lcs import multiplexer, xcs_mux_config
from controllers import _xcs_kernels as X
from controllers.learner import KINDS, Learner, learner_from_dict, make_learner, sized
from controllers.rules import Rule
from controllers.xcs import UNIFORM_BLOCK, XCSClassifierSystem
from controllers.xcs_config import XCSConfig

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not X.numba_available(), reason="numba not importable or ANIMAT_NO_NUMBA set"))]  # fmt: skip
#: Small hand-built populations: no GA, no subsumption unless a test turns them on.
QUIET = dict(theta_ga=10**6, do_as_subsumption=False, do_ga_subsumption=False)


def rng(seed=0):
    return np.random.default_rng(seed)


def cl(rule, p=0.0, e=0.0, f=0.01, n=1, exp=0, a=1.0, ts=0):
    return {
        "rule": rule,
        "prediction": p,
        "error": e,
        "fitness": f,
        "numerosity": n,
        "experience": exp,
        "as_size": a,
        "time_stamp": ts,
    }


def build(classifiers, backend="numpy", seed=0, **cfg):
    """An XCS with exactly these classifiers (a bare rule set through from_dict)."""
    d = {"config": XCSConfig(**cfg).to_dict(), "classifiers": classifiers}
    return XCSClassifierSystem.from_dict(d, rng(seed), backend=backend)


def table(xcs):
    """Rule text -> row of the rule table."""
    return {row["rule"]: row for row in xcs.rule_table()}


def mux_run(xcs, xs, mux, resets=0, payoff=(1000.0, 0.0)):
    actions = []
    for k, x in enumerate(xs):
        a = xcs.step(x)
        actions.append(a)
        xcs.reward(payoff[0] if a == mux(x) else payoff[1])
        if resets and k % resets == resets - 1:
            xcs.reset()
    return actions


# ------------------------------------------------------------------ config


def test_default_config_is_valid_and_documented():
    cfg = XCSConfig()
    assert (cfg.beta, cfg.alpha, cfg.nu, cfg.theta_ga, cfg.tau) == (0.2, 0.1, 5.0, 25, 0.4)
    assert cfg.error_threshold == pytest.approx(10.0) and cfg.actions_used == 16
    assert cfg.min_actions == 16 and cfg.gamma == 0.0
    for name in cfg.to_dict():
        assert f"{name}:" in XCSConfig.__doc__, f"field {name} is not documented"


@pytest.mark.parametrize(
    "field, value",
    [
        ("population_size", "800"),
        ("population_size", 8.5),
        ("theta_ga", True),
        ("beta", "0.2"),
        ("nu", None),
        ("do_ga_subsumption", 1),
        ("crossover", 1),
    ],
)
def test_config_wrong_type_is_type_error(field, value):
    with pytest.raises(TypeError, match=f"XCSConfig.{field}"):
        XCSConfig(**{field: value})


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(beta=0.0), ["XCSConfig.beta", "(0, 1]"]),
        (dict(p_explr=1.5), ["XCSConfig.p_explr", "probability"]),
        (dict(epsilon_0=0.0), ["XCSConfig.epsilon_0", "payoff_range"]),
        (dict(payoff_range=-3.0), ["XCSConfig.payoff_range", "positive"]),
        (dict(gamma=1.0), ["XCSConfig.gamma", "single-step"]),
        (dict(crossover="one_point"), ["XCSConfig.crossover", "uniform", "two_point"]),
        (dict(selection="best"), ["XCSConfig.selection", "tournament", "roulette"]),
        (dict(action_bits=13), ["XCSConfig.action_bits", "1..12"]),
        (dict(condition_bits=0), ["XCSConfig.condition_bits", "1..62"]),
        (dict(action_bits=2, n_actions=5), ["XCSConfig.n_actions", "1..4"]),
        (dict(action_bits=2, n_actions=3, theta_mna=4), ["XCSConfig.theta_mna", "1..3"]),
        (dict(fitness_init=0.0), ["XCSConfig.fitness_init", "(0, 1]"]),
        (dict(fitness_init=1.5), ["XCSConfig.fitness_init", "(0, 1]"]),
        (dict(population_size=0), ["XCSConfig.population_size"]),
        # fewer micro-classifiers than actions to cover: covering would never end
        (dict(population_size=8), ["XCSConfig.population_size=8", "at least 16", "theta_mna"]),
        (dict(population_size=3, n_actions=4), ["XCSConfig.population_size", "at least 4"]),
        (dict(theta_sub=-1), ["XCSConfig.theta_sub", "non-negative"]),
        (dict(nu=math.inf), ["XCSConfig.nu", "finite"]),
    ],
)
def test_config_bad_value_is_value_error_naming_the_field(kwargs, words):
    with pytest.raises(ValueError) as exc:
        XCSConfig(**kwargs)
    for w in words:
        assert w in str(exc.value)


def test_a_small_population_with_few_actions_to_cover_learns_without_hanging():
    """theta_mna below the actions in use lets a population smaller than them learn."""
    xcs = XCSClassifierSystem(XCSConfig(condition_bits=4, population_size=4, theta_mna=2),
                              np.random.default_rng(0))  # fmt: skip
    for t in range(50):
        xcs.step([t % 16])
        xcs.reward(1.0)
    assert 0 < xcs.telemetry()["micro"] <= 4


def test_config_accepts_numpy_scalars_round_trips_and_resizes():
    cfg = XCSConfig(condition_bits=np.int64(11), beta=np.float64(0.25), nu=4, action_bits=1)
    assert type(cfg.condition_bits) is int and type(cfg.nu) is float
    assert XCSConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.beta = 0.3  # type: ignore[misc]
    big = sized(cfg, 8, 4)  # the architectures' resize
    assert (big.condition_bits, big.action_bits, big.beta) == (8, 4, 0.25)
    with pytest.raises(ValueError, match="XCSConfig.theta_mna"):
        dataclasses.replace(XCSConfig(action_bits=4, theta_mna=16), action_bits=2)


@pytest.mark.parametrize(
    "mangle, words",
    [
        (lambda d: d.pop("beta"), "config.beta: missing"),
        (lambda d: d.update(gain=1.0), "config.gain: unknown field"),
        (lambda d: d.update(mu=2.0), "config.mu: XCSConfig.mu=2.0"),
        (lambda d: d.update(selection=3), "config.selection: XCSConfig.selection must be"),
    ],
)
def test_config_from_dict_names_the_field(mangle, words):
    d = XCSConfig().to_dict()
    mangle(d)
    with pytest.raises(ValueError) as exc:
        XCSConfig.from_dict(d)
    assert words in str(exc.value)


# ------------------------------------------------------------------ input checks


@pytest.mark.parametrize("bad", [[1, 2], [], "3", 64, -1, [True], 1.5, [2.0], None])
def test_step_needs_exactly_one_message_in_range(bad):
    xcs = XCSClassifierSystem(XCSConfig(condition_bits=6, action_bits=1), rng())
    with pytest.raises(ValueError):
        xcs.step(bad)
    assert xcs.n_macro == 0  # nothing happened


def test_step_accepts_a_list_of_one_a_bare_int_and_numpy_ints():
    xcs = XCSClassifierSystem(XCSConfig(condition_bits=6, action_bits=1), rng())
    for m in ([5], 5, np.int64(5), (5,), [np.uint8(5)]):
        assert xcs.step(m) in (0, 1)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "1", None, 10**400])
def test_reward_must_be_finite(bad):
    xcs = XCSClassifierSystem(XCSConfig(condition_bits=6, action_bits=1), rng())
    xcs.step(5)
    before = xcs.to_dict()
    with pytest.raises(ValueError, match="finite"):
        xcs.reward(bad)
    assert xcs.to_dict() == before


def test_a_reward_for_a_move_it_did_not_make_changes_nothing():
    xcs = XCSClassifierSystem(XCSConfig(condition_bits=6, action_bits=1), rng())
    xcs.step(5)
    before = xcs.to_dict()
    xcs.reward(1000.0, executed=False)
    assert xcs.to_dict() == before
    xcs.reward(1000.0)
    assert xcs.to_dict() != before  # a performed move is learned from


def test_constructor_checks_its_arguments():
    with pytest.raises(TypeError, match="XCSConfig"):
        XCSClassifierSystem({"condition_bits": 4}, rng())  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="Generator"):
        XCSClassifierSystem(XCSConfig(), 0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="backend"):
        XCSClassifierSystem(XCSConfig(), rng(), backend="cuda")


# ------------------------------------------------------------------ covering


@pytest.mark.parametrize("backend", BACKENDS)
def test_covering_adds_one_matching_classifier_per_missing_action(backend):
    xcs = XCSClassifierSystem(
        XCSConfig(
            condition_bits=4, action_bits=2, prediction_init=5.0, error_init=1.0,
            fitness_init=0.02, **QUIET,
        ),
        rng(), backend=backend,
    )  # fmt: skip
    msg = 0b1010
    xcs.step(msg)
    assert xcs.n_covered == xcs.n_macro == xcs.n_micro == 4
    rules = xcs.rules
    assert sorted(int(r.action, 2) for r in rules) == [0, 1, 2, 3]
    for r in rules:
        care, val, _, _ = r.masks()
        assert msg & care[0] == val[0], f"{r} does not match {msg:04b}"
    assert list(xcs.prediction) == [5.0] * 4 and list(xcs.error) == [1.0] * 4
    assert list(xcs.fitness) == [0.02] * 4 and list(xcs.as_size) == [1.0] * 4
    assert list(xcs.numerosity) == [1] * 4 and list(xcs.experience) == [0] * 4
    assert list(xcs.time_stamp) == [1] * 4 and xcs.time == 1
    xcs.step(msg)  # every action is present now
    assert xcs.n_covered == 4 and xcs.n_matched == 4


@pytest.mark.parametrize("backend", BACKENDS)
def test_covering_stops_at_theta_mna_and_uses_only_the_actions_in_use(backend):
    cfg = XCSConfig(condition_bits=4, action_bits=2, theta_mna=2, **QUIET)
    xcs = XCSClassifierSystem(cfg, rng(), backend=backend)
    xcs.step(0b0110)
    assert xcs.n_covered == 2 and len({r.action for r in xcs.rules}) == 2
    xcs = XCSClassifierSystem(dataclasses.replace(cfg, theta_mna=0, n_actions=3), rng())
    for m in range(16):
        assert xcs.step(m) in (0, 1, 2)
    assert {int(r.action, 2) for r in xcs.rules} == {0, 1, 2}


@pytest.mark.parametrize("p_hash, lo, hi", [(0.33, 0.30, 0.36), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)])
def test_covering_honours_p_hash(p_hash, lo, hi):
    cfg = XCSConfig(
        condition_bits=20, action_bits=1, n_actions=1, population_size=1000, p_hash=p_hash,
        **QUIET,
    )  # fmt: skip
    xcs = XCSClassifierSystem(cfg, rng(3))
    for m in rng(4).integers(1 << 20, size=400).tolist():
        xcs.step(m)
    conds = [r.conditions[0] for r in xcs.rules]
    share = sum(c.count("*") for c in conds) / (20 * len(conds))
    assert lo <= share <= hi
    assert len(conds) == xcs.n_covered and (len(conds) > 300 or p_hash == 1.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_covering_in_a_full_population_deletes_back_to_n(backend):
    xcs = build(
        [cl("00 -> 0"), cl("01 -> 0", n=2)], backend,
        condition_bits=2, action_bits=1, n_actions=1, population_size=3, **QUIET,
    )  # fmt: skip
    xcs.step(0b11)
    assert xcs.n_covered == 1 and xcs.n_deleted == 1 and xcs.n_micro == 3


# ------------------------------------------------------------------ deletion


def test_deletion_votes_by_hand():
    xcs = build(
        [
            cl("00 -> 0", f=0.3, n=1, exp=5, a=2.0),  # young: vote as * n = 2
            cl("01 -> 0", f=0.02, n=2, exp=30, a=1.0),  # experienced, F/n = 0.01 low
            cl("10 -> 0", f=0.5, n=1, exp=30, a=3.0),  # experienced, fit: 3
        ],
        condition_bits=2, action_bits=1, n_actions=1, population_size=4, **QUIET,
    )  # fmt: skip
    mean = (0.3 + 0.02 + 0.5) / 4
    assert 0.01 < 0.1 * mean  # the fitness factor applies to the second one only
    votes = X._votes_numpy(xcs._ci, xcs._cf, xcs._iv, xcs._fv)
    assert votes.tolist() == pytest.approx([2.0, 2.0 * mean / 0.01, 3.0], rel=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_deletion_is_a_roulette_over_the_votes(backend):
    pop = [
        cl("00 -> 0", f=0.3, n=1, exp=5, a=2.0),
        cl("01 -> 0", f=0.02, n=2, exp=30, a=1.0),
        cl("10 -> 0", f=0.5, n=1, exp=30, a=3.0),
    ]
    cfg = dict(condition_bits=2, action_bits=1, n_actions=1, population_size=4, **QUIET)
    # covering "11" adds a fourth classifier (vote 1, fitness 0.01) and one micro goes
    mean = (0.3 + 0.02 + 0.5 + 0.01) / 5
    votes = {"00": 2.0, "01": 2.0 * mean / 0.01, "10": 3.0, "new": 1.0}
    total = sum(votes.values())
    old = votes["00"] + votes["01"] + votes["10"]
    hits = dict.fromkeys(votes, 0)
    trials = 400
    for seed in range(trials):
        xcs = build(pop, backend, seed=seed, **cfg)
        xcs.step(0b11)
        t = table(xcs)
        # a deleted covering classifier leaves [M] empty: covering (and deletion) goes on
        # until one survives, so the last deletion hit one of the old three
        assert xcs.n_micro == 4 and xcs.n_deleted == xcs.n_covered
        hits["new"] += xcs.n_deleted - 1
        if t["01 -> 0"]["numerosity"] == 1:
            hits["01"] += 1
        else:
            hits[next(k for k in ("00", "10") if f"{k} -> 0" not in t)] += 1
    for k in ("00", "01", "10"):
        assert hits[k] / trials == pytest.approx(votes[k] / old, abs=0.06), (k, hits)
    events = trials + hits["new"]
    assert hits["new"] / events == pytest.approx(votes["new"] / total, abs=0.02), hits


# ------------------------------------------------------------------ updates


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_update_by_hand_mam_accuracy_and_fitness(backend):
    xcs = build(
        [
            cl("1* -> 0", p=500.0, e=100.0, f=0.5, n=2, exp=0, a=3.0),  # MAM (exp 1 < 5)
            cl("10 -> 0", p=0.0, e=0.0, f=0.1, n=1, exp=10, a=1.0),  # Widrow-Hoff
            cl("*0 -> 0", p=990.0, e=2.0, f=0.2, n=1, exp=10, a=1.0),  # stays accurate
            cl("0* -> 1", p=7.0, e=7.0, f=0.7, n=1, exp=7, a=7.0),  # not matched
        ],
        backend, condition_bits=2, action_bits=1, theta_mna=1, p_explr=0.0, **QUIET,
    )  # fmt: skip
    assert xcs.step(0b10) == 0
    xcs.reward(1000.0)
    P, beta, eps0, alpha, nu = 1000.0, 0.2, 10.0, 0.1, 5.0
    nsum = 4  # numerosity of [A]
    e1 = 100.0 + (abs(P - 500.0) - 100.0) / 1  # error first, against the old prediction
    p1 = 500.0 + (P - 500.0) / 1
    a1 = 3.0 + (nsum - 3.0) / 1
    e2 = 0.0 + beta * (abs(P - 0.0) - 0.0)
    p2 = 0.0 + beta * (P - 0.0)
    a2 = 1.0 + beta * (nsum - 1.0)
    e3 = 2.0 + beta * (abs(P - 990.0) - 2.0)
    p3 = 990.0 + beta * (P - 990.0)
    assert e3 < eps0
    k1, k2, k3 = alpha * (e1 / eps0) ** -nu, alpha * (e2 / eps0) ** -nu, 1.0
    acc = k1 * 2 + k2 * 1 + k3 * 1
    f1 = 0.5 + beta * (k1 * 2 / acc - 0.5)
    f2 = 0.1 + beta * (k2 / acc - 0.1)
    f3 = 0.2 + beta * (k3 / acc - 0.2)
    assert xcs.experience.tolist() == [1, 11, 11, 7]
    assert xcs.error.tolist() == pytest.approx([e1, e2, e3, 7.0], rel=1e-12)
    assert xcs.prediction.tolist() == pytest.approx([p1, p2, p3, 7.0], rel=1e-12)
    assert xcs.as_size.tolist() == pytest.approx([a1, a2, a2, 7.0], rel=1e-12)
    assert xcs.fitness.tolist() == pytest.approx([f1, f2, f3, 0.7], rel=1e-12)
    assert (e1, p1, e2, p2) == (500.0, 1000.0, 200.0, 200.0)


# ------------------------------------------------------------------ prediction array


@pytest.mark.parametrize("backend", BACKENDS)
def test_prediction_array_and_ties_to_more_fitness_then_the_lowest_action(backend):
    xcs = build(
        [
            cl("1* -> 00", p=100.0, f=0.2),
            cl("*0 -> 00", p=400.0, f=0.6),
            cl("10 -> 01", p=500.0, f=0.3),
            cl("## -> 11", p=500.0, f=0.3),
            cl("0* -> 10", p=900.0, f=0.9),  # does not match 10
        ],
        backend, condition_bits=2, action_bits=2, theta_mna=1, p_explr=0.0, **QUIET,
    )  # fmt: skip
    assert xcs.step(0b10) == 1  # actions 1 and 3 tie at 500: the lower one
    pa = xcs.prediction_array()
    assert pa[0] == pytest.approx((100.0 * 0.2 + 400.0 * 0.6) / (0.2 + 0.6))
    assert pa[1] == pa[3] == pytest.approx(500.0) and math.isnan(pa[2])
    assert xcs.weight() == pa[1] and xcs.n_matched == 4
    assert sorted(xcs.rule(i).action for i in xcs.action_set) == ["01"]
    # equal predictions, more fitness behind action 3: it wins the tie
    xcs = build(
        [cl("10 -> 01", p=500.0, f=0.3), cl("## -> 11", p=500.0, f=0.5)],
        backend, condition_bits=2, action_bits=2, theta_mna=1, p_explr=0.0, **QUIET,
    )  # fmt: skip
    assert xcs.step(0b10) == 3


def test_weight_is_clipped_at_zero_and_zero_when_nothing_matched():
    xcs = build(
        [cl("1* -> 0", p=-2.0, f=0.5)], condition_bits=2, action_bits=1, theta_mna=1, **QUIET
    )
    xcs.learning = False
    assert xcs.step(0b10) == 0 and xcs.prediction_array()[0] == -2.0 and xcs.weight() == 0.0
    xcs.step(0b01)
    assert xcs.weight() == 0.0 and xcs.action_set.size == 0 and xcs.n_matched == 0


# ------------------------------------------------------------------ exploration


@pytest.mark.parametrize("backend", BACKENDS)
def test_explore_with_p_explr_one_exploit_with_zero(backend):
    pop = [
        cl("1* -> 00", p=100.0, f=0.2),
        cl("10 -> 01", p=500.0, f=0.3),
        cl("## -> 11", p=400.0, f=0.3),
    ]
    cfg = dict(condition_bits=2, action_bits=2, theta_mna=1, **QUIET)
    greedy = build(pop, backend, p_explr=0.0, **cfg)
    assert {greedy.step(0b10) for _ in range(200)} == {1}
    assert not greedy.explored and not greedy.telemetry()["explore"]
    explorer = build(pop, backend, p_explr=1.0, **cfg)
    counts = np.zeros(4)
    for _ in range(3000):
        counts[explorer.step(0b10)] += 1
        assert explorer.explored
    assert counts[2] == 0  # only the actions present in [M]
    assert counts[[0, 1, 3]] / 3000 == pytest.approx([1 / 3] * 3, abs=0.04)
    explorer.learning = False  # frozen: never explores
    assert {explorer.step(0b10) for _ in range(100)} == {1} and not explorer.explored


@pytest.mark.parametrize("backend", BACKENDS)
def test_frozen_changes_nothing(backend):
    cfg = xcs_mux_config("mux6", population_size=200)
    mux = multiplexer(2)
    xcs = XCSClassifierSystem(cfg, rng(1), backend=backend)
    xs = rng(2).integers(64, size=3000).tolist()
    mux_run(xcs, xs[:1500], mux)
    xcs.learning = False
    before = xcs.to_dict()
    counts = (xcs.n_covered, xcs.n_ga, xcs.n_subsumed, xcs.n_deleted, xcs.time)
    by_input = {}
    for x in xs[1500:]:
        a = xcs.step(x)
        xcs.reward(1000.0 if a == mux(x) else 0.0)
        assert not xcs.explored
        if xcs.n_matched:  # exploiting: a matched input always gets the same action
            assert by_input.setdefault(x, a) == a
    assert xcs.to_dict()["classifiers"] == before["classifiers"]
    assert (xcs.n_covered, xcs.n_ga, xcs.n_subsumed, xcs.n_deleted, xcs.time) == counts
    assert len(by_input) > 50


def test_frozen_and_nothing_matches_a_uniformly_random_action():
    xcs = build([cl("11 -> 000")], condition_bits=2, action_bits=3, n_actions=5, **QUIET)
    xcs.learning = False
    before = xcs.to_dict()["classifiers"]
    counts = np.bincount([xcs.step(0b00) for _ in range(2500)], minlength=8)
    assert counts[5:].sum() == 0 and counts[:5] / 2500 == pytest.approx([0.2] * 5, abs=0.03)
    xcs.reward(1000.0)
    assert xcs.to_dict()["classifiers"] == before and xcs.n_covered == 0


# ------------------------------------------------------------------ GA


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "first, theta_ga, fires", [(70, 3, True), (70, 4, False), (76, 1, True), (76, 2, False)]
)
def test_ga_fires_only_when_the_mean_time_stamp_is_older_than_theta_ga(
    backend, first, theta_ga, fires
):
    xcs = build(
        [cl("1* -> 0", ts=first), cl("10 -> 0", n=3, ts=80), cl("0* -> 0", ts=5)],
        backend, condition_bits=2, action_bits=1, n_actions=1, population_size=20,
        theta_ga=theta_ga, chi=0.0, mu=0.0, do_ga_subsumption=False, do_as_subsumption=False,
    )  # fmt: skip
    # the clock resumes at the newest time stamp (80); this step is 81, and the numerosity-
    # weighted mean time stamp of [A] is (70 + 3 * 80) / 4 = 77.5: 81 - 77.5 = 3.5 (or,
    # from 76, exactly 79: 81 - 79 = 2, which is not older than theta_ga = 2)
    xcs.step(0b10)
    xcs.reward(1000.0)
    assert xcs.n_ga == int(fires)
    t = table(xcs)
    if fires:
        assert t["1* -> 0"]["time_stamp"] == t["10 -> 0"]["time_stamp"] == 81
        assert xcs.n_micro == 7  # two copies of the parents (no crossover, no mutation)
    else:
        assert (t["1* -> 0"]["time_stamp"], t["10 -> 0"]["time_stamp"]) == (first, 80)
    assert t["0* -> 0"]["time_stamp"] == 5


@pytest.mark.parametrize("backend", BACKENDS)
def test_identical_offspring_raise_numerosity_and_n_bounds_the_sum(backend):
    cfg = dict(
        condition_bits=2, action_bits=1, n_actions=1, theta_ga=0, chi=0.0, mu=0.0,
        do_ga_subsumption=False, do_as_subsumption=False,
    )  # fmt: skip
    xcs = build([cl("1* -> 0")], backend, population_size=10, **cfg)
    xcs.step(0b10)
    xcs.reward(1000.0)
    assert xcs.n_ga == 1 and xcs.n_macro == 1 and xcs.numerosity.tolist() == [3]
    # an accurate, experienced parent does not subsume a copy of itself (not more general)
    same = build([cl("1* -> 0", p=1000.0, exp=30)], backend, population_size=10,
                 **{**cfg, "do_ga_subsumption": True})  # fmt: skip
    same.step(0b10)
    same.reward(1000.0)
    assert same.numerosity.tolist() == [3] and same.n_subsumed == 0 and same.n_ga == 1
    small = build([cl("1* -> 0")], backend, population_size=2, **cfg)
    small.step(0b10)
    small.reward(1000.0)
    assert small.numerosity.tolist() == [2] and small.n_micro == 2 and small.n_deleted == 1


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("on, exp", [(True, 30), (False, 30), (True, 5)])
def test_ga_subsumption_by_an_accurate_experienced_more_general_parent(backend, on, exp):
    # mu = 1 turns every # of the parent into the message's bit: the child is "10 -> 0"
    xcs = build(
        [cl("** -> 0", p=1000.0, e=5.0, f=0.5, n=2, exp=exp, a=3.0)],
        backend, condition_bits=2, action_bits=1, n_actions=1, population_size=10,
        theta_ga=0, chi=0.0, mu=1.0, do_ga_subsumption=on, do_as_subsumption=False,
    )  # fmt: skip
    xcs.step(0b10)
    xcs.reward(1000.0)
    t = table(xcs)
    parent = t["** -> 0"]
    assert parent["error"] == 5.0 + 0.2 * (0.0 - 5.0) < 10.0  # accurate after the update
    if on and exp > 20:
        assert list(t) == ["** -> 0"] and parent["numerosity"] == 4
        assert xcs.n_subsumed == 2
    else:
        child = t["10 -> 0"]
        assert child["numerosity"] == 2 and parent["numerosity"] == 2 and xcs.n_subsumed == 0
        # a child without crossover: the parent's prediction, 0.25 x its error, 0.1 x its
        # fitness per micro-classifier, its action-set size; experience 0, stamped now
        assert child["prediction"] == parent["prediction"] == 1000.0
        assert child["error"] == 0.25 * parent["error"]
        assert child["fitness"] == 0.1 * (parent["fitness"] / 2)
        assert child["as_size"] == parent["as_size"]
        assert (child["experience"], child["time_stamp"]) == (0, 1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_action_set_subsumption(backend):
    cfg = dict(condition_bits=2, action_bits=1, n_actions=1, theta_ga=10**6)
    pop = [
        cl("1* -> 0", p=1000.0, e=0.0, f=0.3, exp=30),  # accurate, experienced
        cl("10 -> 0", p=1000.0, e=0.0, f=0.3, n=2, exp=30),
        cl("** -> 0", p=600.0, e=400.0, f=0.1, exp=30),  # more general, not accurate
        cl("11 -> 0", p=1000.0, e=0.0, f=0.3, exp=30),  # not in [A] for 10
    ]
    xcs = build(pop, backend, **cfg)
    xcs.step(0b10)
    xcs.reward(1000.0)
    t = table(xcs)
    assert sorted(t) == ["** -> 0", "1* -> 0", "11 -> 0"]
    assert t["1* -> 0"]["numerosity"] == 3 and xcs.n_subsumed == 2 and xcs.n_micro == 5
    assert sorted(xcs.rule(i).conditions[0] for i in xcs.action_set) == ["**", "1*"]
    # an accurate most general classifier absorbs both more specific ones
    pop[2] = cl("** -> 0", p=1000.0, e=0.0, f=0.1, exp=30)
    xcs = build(pop, backend, **cfg)
    xcs.step(0b10)
    xcs.reward(1000.0)
    t = table(xcs)
    assert sorted(t) == ["** -> 0", "11 -> 0"] and t["** -> 0"]["numerosity"] == 4
    # off: nothing is absorbed
    xcs = build(pop, backend, do_as_subsumption=False, **cfg)
    xcs.step(0b10)
    xcs.reward(1000.0)
    assert len(table(xcs)) == 4 and xcs.n_subsumed == 0


# ------------------------------------------------------------------ multi-step


@pytest.mark.parametrize("backend", BACKENDS)
def test_multi_step_pays_the_previous_action_set_r_plus_gamma_max_pa(backend):
    xcs = build(
        [
            cl("00 -> 0", p=0.0, f=0.1),
            cl("01 -> 1", p=300.0, f=0.1),
            cl("01 -> 0", p=100.0, f=0.1),
        ],
        backend, condition_bits=2, action_bits=1, theta_mna=1, gamma=0.5, p_explr=0.0,
        **QUIET,
    )  # fmt: skip
    assert xcs.step(0b00) == 0
    xcs.reward(10.0)
    xcs.reward(5.0)  # rewards of one step add up
    assert xcs.prediction.tolist() == [0.0, 300.0, 100.0]  # nothing paid yet
    assert xcs.step(0b01) == 1  # max PA = 300
    assert xcs.prediction[0] == 15.0 + 0.5 * 300.0 and xcs.experience.tolist() == [1, 0, 0]
    assert xcs.error[0] == 165.0  # |P - p| against the old prediction 0
    xcs.reward(20.0)
    xcs.reset()  # the episode ends: the last [A] gets its reward alone
    assert xcs.prediction[1] == 20.0 and xcs.experience.tolist() == [1, 1, 0]
    assert xcs.action_set.size == 0
    xcs.reward(99.0)  # after reset nobody is paid
    xcs.step(0b00)  # and no chain crosses the episode boundary
    assert xcs.prediction.tolist()[:2] == [165.0, 20.0] and xcs.experience.tolist() == [1, 1, 0]


def test_single_step_reset_forgets_the_action_set():
    xcs = build([cl("1* -> 0", p=5.0)], condition_bits=2, action_bits=1, theta_mna=1, **QUIET)
    xcs.step(0b10)
    xcs.reset()
    xcs.reward(1000.0)
    assert xcs.prediction.tolist() == [5.0] and xcs.experience.tolist() == [0]


# ------------------------------------------------------------------ serialisation


def test_to_dict_is_the_module_contract():
    cfg = xcs_mux_config("mux6")
    xcs = XCSClassifierSystem(cfg, rng(5))
    mux_run(xcs, rng(6).integers(64, size=500).tolist(), multiplexer(2))
    d = xcs.to_dict()
    assert set(d) == {"config", "classifiers", "state"} and "kind" not in d
    assert len(d["classifiers"]) == xcs.n_macro <= cfg.population_size
    assert sum(c["numerosity"] for c in d["classifiers"]) == xcs.n_micro <= 400
    row = d["classifiers"][0]
    assert set(row) == {"rule", "prediction", "error", "fitness", "numerosity",
                        "experience", "as_size", "time_stamp"}  # fmt: skip
    assert Rule.parse(row["rule"], condition_bits=6, action_bits=1, n_conditions=1)
    assert d["classifiers"] == xcs.rule_table()
    assert len(d["state"]["uniforms"]) <= UNIFORM_BLOCK
    assert json.loads(json.dumps(d)) == d


def _continue(xcs, xs, mux, resets):
    acts = mux_run(xcs, xs, mux, resets=resets)
    return acts, json.dumps(xcs.to_dict())


@pytest.mark.parametrize(
    "kw, resets",
    [(dict(), 0), (dict(gamma=0.7, selection="roulette", crossover="two_point"), 9)],
)
def test_json_round_trip_continues_exactly(kw, resets):
    cfg = xcs_mux_config("mux6", population_size=150, **kw)
    mux = multiplexer(2)
    xs = rng(8).integers(64, size=5000).tolist()
    a = XCSClassifierSystem(cfg, rng(7))
    mux_run(a, xs[:2500], mux, resets=resets)
    text = json.dumps(a.to_dict())
    b = XCSClassifierSystem.from_dict(json.loads(text), copy.deepcopy(a.rng))
    assert json.dumps(b.to_dict()) == text
    ga = a.n_ga
    run_a = _continue(a, xs[2500:], mux, resets)
    run_b = _continue(b, xs[2500:], mux, resets)
    assert run_a == run_b and a.n_ga > ga and a.n_deleted > 0


def test_a_bare_rule_set_starts_fresh_and_learns():
    xcs = XCSClassifierSystem(xcs_mux_config("mux6"), rng(1))
    mux_run(xcs, rng(2).integers(64, size=800).tolist(), multiplexer(2))
    xcs.learning = False
    d = xcs.to_dict()
    del d["state"]
    bare = XCSClassifierSystem.from_dict(d, rng(3))
    assert bare.learning and bare.time == max(c["time_stamp"] for c in d["classifiers"])
    assert bare.action_set.size == 0 and bare.weight() == 0.0
    assert bare.rule_table() == d["classifiers"]
    t0 = bare.time
    mux_run(bare, rng(4).integers(64, size=200).tolist(), multiplexer(2))
    assert bare.time == t0 + 200


def _module():
    xcs = XCSClassifierSystem(
        XCSConfig(condition_bits=3, action_bits=2, n_actions=3, population_size=20), rng(1)
    )
    for m in range(8):
        xcs.step(m)
        xcs.reward(1.0)
    return xcs.to_dict()


def _cl(i, **kw):
    return lambda d: d["classifiers"][i].update(**kw)


def _st(**kw):
    return lambda d: d["state"].update(**kw)


@pytest.mark.parametrize(
    "mangle, words",
    [
        (_cl(3, fitness=math.inf), "classifiers[3].fitness: must be finite"),
        (_cl(2, numerosity=0), "classifiers[2].numerosity"),
        (_cl(2, numerosity=1.0), "classifiers[2].numerosity: must be an integer"),
        (_cl(0, numerosity=20), "numerosities sum to more than"),
        (_cl(1, error=-1.0), "classifiers[1].error"),
        (_cl(1, experience=-1), "classifiers[1].experience"),
        (_cl(1, as_size="x"), "classifiers[1].as_size: must be a number"),
        (_cl(1, time_stamp=None), "classifiers[1].time_stamp"),
        (_cl(0, rule="1*01 -> 00"), "classifiers[0].rule"),
        (_cl(0, rule="1*;01* -> 00"), "classifiers[0].rule"),
        (_cl(0, rule="1*0 => 00"), "classifiers[0].rule"),
        (_cl(0, rule="1*0 -> 11"), "not in use"),
        (_cl(0, rule=3), "classifiers[0].rule: must be rule text"),
        (lambda d: _cl(1, rule=d["classifiers"][0]["rule"])(d), "repeats classifiers[0]"),
        (lambda d: d["classifiers"][0].pop("error"), "classifiers[0]: missing key 'error'"),
        (_cl(0, strength=1.0), "classifiers[0]: unknown key"),
        (lambda d: d["classifiers"].extend(d["classifiers"][:1] * 20), "exceed config.pop"),
        (lambda d: d.update(classifiers={}), "classifiers: must be a list"),
        (lambda d: d["config"].pop("beta"), "config.beta: missing"),
        (lambda d: d["config"].update(action_bits=1), "config.n_actions"),
        (lambda d: d.update(kind="accuracy"), "unknown key(s) ['kind']"),
        (lambda d: d.pop("classifiers"), "missing key 'classifiers'"),
        (lambda d: d["state"].pop("time"), "state: missing key 'time'"),
        (_st(extra=1), "state: unknown key(s) ['extra']"),
        (_st(time=0), "state.time"),
        (_st(learning=1), "state.learning"),
        (_st(action=3), "state.action"),
        (_st(action_set=[99]), "state.action_set[0]"),
        (_st(action_set=[0, 0]), "distinct"),
        (lambda d: _st(message=(d["state"]["message"] + 1) % 8)(d), "does not match"),
        (_st(prediction_array=[0.0]), "state.prediction_array"),
        (_st(pending=True), "state.pending"),
        (_st(reward=math.nan), "state.reward"),
        (_st(ga_events=-1), "state.ga_events"),
        (lambda d: d["state"]["uniforms"].append(1.0), "state.uniforms"),
        (_st(uniforms="0.5"), "state.uniforms"),
    ],
)
def test_from_dict_errors_name_the_field(mangle, words):
    d = _module()
    assert d["state"]["action_set"]  # the last step acted
    mangle(d)
    with pytest.raises(ValueError) as exc:
        XCSClassifierSystem.from_dict(d, rng())
    assert words in str(exc.value)


# ------------------------------------------------------------------ contract and backends


def test_learner_contract():
    cfg = XCSConfig(condition_bits=4, action_bits=4)
    xcs = make_learner(cfg, rng(1))
    assert isinstance(xcs, XCSClassifierSystem) and isinstance(xcs, Learner)
    assert KINDS["accuracy"] is XCSClassifierSystem and xcs.kind == "accuracy"
    assert xcs.config is cfg and isinstance(xcs.rng, np.random.Generator)
    a = xcs.step([0b1010])
    xcs.reward(1.0)
    tel = xcs.telemetry(top=2)
    assert set(tel) >= {"matched", "winner", "winner_value", "top_rules", "ga_events",
                        "macro", "micro", "explore", "mean_error"}  # fmt: skip
    assert tel["matched"] == 16 and tel["macro"] == tel["micro"] == 16 and tel["explore"]
    assert tel["winner"].endswith(f"-> {a:04b}") and tel["winner_value"] == 1.0
    assert len(tel["top_rules"]) == 1 and tel["top_rules"][0] == (tel["winner"], 1.0)
    assert tel["mean_error"] == 1.0 and tel["ga_events"] == 0
    s = xcs.action_set
    s[:] = -1
    assert (xcs.action_set >= 0).all()  # a copy
    loaded = learner_from_dict({"kind": "accuracy", **xcs.to_dict()}, rng(2))
    assert isinstance(loaded, XCSClassifierSystem) and loaded.to_dict() == xcs.to_dict()
    assert xcs.weight() >= 0.0 and str(xcs.rule(0)) == xcs.rule_table()[0]["rule"]
    assert [xcs.rule_text(i) for i in range(16)] == [str(r) for r in xcs.rules]
    assert xcs.rules[0] == xcs.rule(0) and len(xcs.rules[0].conditions) == 1
    with pytest.raises(IndexError):
        xcs.rule(16)
    with pytest.raises(IndexError):
        xcs.rule_text(-1)
    with pytest.raises(TypeError):
        xcs.learning = 1


def _drive(xcs, steps, seed, payoff, resets, frozen_every):
    """Random messages; payoffs from a fixed table; resets and frozen steps sprinkled in."""
    env = rng(seed)
    top = 1 << xcs.config.condition_bits
    msgs = env.integers(top, size=steps).tolist()
    trace = []
    for k, m in enumerate(msgs):
        xcs.learning = not (frozen_every and k % frozen_every == frozen_every - 1)
        a = xcs.step(m)
        xcs.reward(payoff(m, a))
        if resets and k % resets == resets - 1:
            xcs.reset()
        trace.append((a, xcs.weight(), xcs.n_macro))
        if k % 500 == 499:
            trace.append(json.dumps(xcs.to_dict()))
    return trace


@pytest.mark.skipif(not X.numba_available(), reason="numba not importable or ANIMAT_NO_NUMBA set")
@pytest.mark.parametrize("name", ["mux", "multi"])
def test_numba_and_numpy_agree_bit_for_bit(name):
    if name == "mux":
        cfg = xcs_mux_config("mux6", population_size=150)
        mux = multiplexer(2)

        def payoff(m, a):
            return 1000.0 if a == mux(m) else 0.0

        resets = frozen = 0
    else:
        cfg = XCSConfig(
            condition_bits=5, action_bits=3, n_actions=5, theta_mna=2, population_size=120,
            gamma=0.71, selection="roulette", crossover="two_point", p_explr=0.3,
            payoff_range=3.0, theta_ga=10,
        )  # fmt: skip

        def payoff(m, a):
            return 1.0 if (m * 7 + 3) % 5 == a else -2.0

        resets, frozen = 10, 97
    runs = {}
    for backend in ("numba", "numpy"):
        xcs = XCSClassifierSystem(cfg, rng(11), backend=backend)
        runs[backend] = (_drive(xcs, 3000, 12, payoff, resets, frozen), xcs)
    assert runs["numba"][0] == runs["numpy"][0]
    a, b = runs["numba"][1], runs["numpy"][1]
    for field in ("prediction", "error", "fitness", "numerosity", "experience", "as_size"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert np.array_equal(a.prediction_array(), b.prediction_array(), equal_nan=True)
    assert a.n_ga > 50 and a.n_deleted > 50 and a.n_covered > 10
    if name == "mux":
        assert a.n_subsumed > 50


def test_no_numba_env_var_forces_numpy(monkeypatch):
    monkeypatch.setenv("ANIMAT_NO_NUMBA", "1")
    assert XCSClassifierSystem(XCSConfig(), rng()).backend == "numpy"
    with pytest.raises(ValueError, match="numba"):
        XCSClassifierSystem(XCSConfig(), rng(), backend="numba")


def test_importing_the_xcs_does_not_import_numba_or_xcsf():
    code = (
        "import sys, controllers, controllers.xcs, controllers.xcs_config, animat.bench_lcs\n"
        "assert 'numba' not in sys.modules and 'xcsf' not in sys.modules, "
        "[m for m in sys.modules if m.startswith(('numba', 'xcsf'))]"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ------------------------------------------------------------------ acceptance (slow)


def _test_accuracy(xcs, mux, bits, seed, n=2000):
    xcs.learning = False
    ts = rng(seed).integers(1 << bits, size=n).tolist()
    return sum(xcs.step(t) == mux(t) for t in ts) / n


@pytest.mark.slow
def test_11_multiplexer_after_30000_steps_on_5_seeds():
    mux = multiplexer(3)
    accs = []
    for seed in range(5):
        xcs = XCSClassifierSystem(xcs_mux_config("mux11"), rng(seed))
        mux_run(xcs, rng(seed + 10_000).integers(2048, size=30_000).tolist(), mux)
        accs.append(_test_accuracy(xcs, mux, 11, seed + 20_000))
    assert min(accs) >= 0.99, accs


@pytest.mark.slow
def test_6_multiplexer_reaches_1_well_within_20000_steps():
    mux = multiplexer(2)
    for seed in range(5):
        xcs = XCSClassifierSystem(xcs_mux_config("mux6"), rng(seed))
        mux_run(xcs, rng(seed + 10_000).integers(64, size=10_000).tolist(), mux)
        assert _test_accuracy(xcs, mux, 6, seed + 20_000) == 1.0, seed
