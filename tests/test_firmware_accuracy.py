"""Onboard learning of the accuracy kind (XCS) in the C99 firmware against the Python
onboard reference.

With learning on, the runtime (``firmware/``, host build: ``AFW_LEARNING`` and ``AFW_GA``)
and :func:`sim2real.firmware.onboard_controller` (the Python XCS drawing its blocks of
uniforms from ``OnboardRandom``) must make the same motor messages and hold the same
classifiers, bit for bit, after every decision and every payoff: population membership and
order, conditions, actions, prediction, error, fitness, action-set size (float64),
numerosity, experience and time stamp, and the clock and counters (covering, GA,
subsumption, deletion). Covered: monolithic, vectorial, hierarchical and switch rule sets
with accuracy modules and an accuracy coordinator or switch, a strength switch over
accuracy modules, tinbergen with accuracy centers and leaves, untrained XCS configs drawn by
hypothesis (selection, crossover, multi-step gamma, exploration, theta_mna, subsumption),
payoffs for all and per module, episode resets, ``afw_pow`` against Python's ``**``, the
host program against ``animat decide --learn``, the sanitised build, a build without the GA
(refused unless theta_ga keeps the GA off), and the Cortex-M4 build under QEMU.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_firmware import FW, _run, library, random_stream, sanitised_host, trained
from test_firmware_learning import _reward_lines, host_and_decide_agree, payoffs, recorded_episode

import controllers
from controllers import ModuleSpec, XCSConfig
from controllers import _xcs_kernels as X
from sim2real.firmware import (
    XCS_GA_OFF,
    FirmwareController,
    UnsupportedOnboard,
    check_onboard_learning,
    library_path,
    onboard_controller,
)
from sim2real.packing import pack_ruleset, unpack_ruleset

pytestmark = pytest.mark.skipif(
    not (FW / "Makefile").exists(), reason="the firmware sources are not in this checkout"
)

#: Short-trained rule sets of test_firmware's with accuracy learners.
ACCURACY = ["monolithic-accuracy", "hierarchical-accuracy", "vectorial-accuracy",
            "switch-accuracy", "switch-mixed"]  # fmt: skip


def with_xcs(blob: bytes, **changes) -> bytes:
    """The rule set with every accuracy learner's config changed."""
    rs = unpack_ruleset(blob)
    for mod in rs["modules"].values():
        if mod.get("kind") == "accuracy":
            mod["config"].update(changes)
    return pack_ruleset(rs)


class XLockstep:
    """The firmware and the Python reference on one rule set, learning, stepped together;
    every decision and payoff compared: motors, then every accuracy learner's classifiers
    and counters (and every strength learner's strengths)."""

    def __init__(self, blob: bytes, seed: int, learning: bool = True):
        library()
        rs = unpack_ruleset(blob)
        self.py = onboard_controller(rs, seed, learning=learning)
        self.fw = FirmwareController(rs, seed)
        self.fw.learning = learning
        self.names = list(self.py.learners)
        self.xcs = [n for n in self.names if self.py.learners[n].kind == "accuracy"]
        self.steps = 0

    def check(self, where) -> None:
        for name in self.names:
            lr = self.py.learners[name]
            if lr.kind != "accuracy":
                want, got = lr.strengths, self.fw.strengths(name)
                assert np.array_equal(want.view(np.uint64), got.view(np.uint64)), (where, name)
                continue
            n = lr.n_macro
            nums = np.column_stack([lr.prediction, lr.error, lr.fitness, lr.as_size])
            ints = lr._ci[:n, :6].astype(np.uint64)  # care, value, action, num, exp, ts
            got_nums, got_ints = self.fw.accuracy_table(name)
            if got_nums.shape != nums.shape:
                raise AssertionError(f"{where}: {name} holds {len(got_nums)} classifiers in C, "
                                     f"{n} in Python")  # fmt: skip
            bad = np.flatnonzero((got_nums.view(np.uint64) != nums.view(np.uint64)).any(1)
                                 | (got_ints != ints).any(1))  # fmt: skip
            if bad.size:
                i = int(bad[0])
                raise AssertionError(
                    f"{where}: {name} classifier {i} differs: python {nums[i].tolist()} "
                    f"{ints[i].tolist()}, firmware {got_nums[i].tolist()} {got_ints[i].tolist()}"
                )
            stats = self.fw.accuracy_stats(name)
            want = {"time": lr.time, "micro": lr.n_micro, "covered": lr.n_covered,
                    "ga_events": lr.n_ga, "subsumed": lr.n_subsumed, "deleted": lr.n_deleted,
                    "explored": int(lr.explored), "matched": lr.n_matched,
                    "action_set": len(lr.action_set),
                    "pending": int(lr._iv[X.I_PENDING])}  # fmt: skip
            assert stats == want, (where, name, stats, want)

    def step(self, messages, payoff=None, check: bool = True) -> int:
        motor = self.py.decide(messages).motor
        got = self.fw.decide(messages).motor
        assert got == motor, (self.steps, motor, got)
        if check:
            self.check(f"decision {self.steps}")
        if payoff is not None:
            self.py.reward(payoff)
            self.fw.reward(payoff)
            if check:
                self.check(f"payoff {self.steps}")
        self.steps += 1
        return motor

    def reset(self) -> None:
        self.py.reset()
        self.fw.reset()
        self.check(f"reset {self.steps}")

    def events(self) -> dict[str, tuple[int, int]]:
        return {n: (self.py.learners[n].n_covered, self.py.learners[n].n_ga) for n in self.xcs}


def _run_lockstep(ls: XLockstep, stream, pays, reset_every: int = 0) -> None:
    for i, (m, p) in enumerate(zip(stream, pays, strict=True)):
        ls.step(m, p)
        if reset_every and i % reset_every == reset_every - 1:
            ls.reset()


# ---- the exact power ------------------------------------------------------------------------


@functools.cache
def _pow():
    lib = ctypes.CDLL(library_path())
    lib.afw_pow.restype = ctypes.c_double
    lib.afw_pow.argtypes = [ctypes.c_double, ctypes.c_double]
    return lib.afw_pow


def test_afw_pow_is_pythons_power_bit_for_bit():
    """kappa = alpha (e / eps0) ** -nu and the tournament's (1 - tau) ** n: afw_pow (no
    maths library) gives the host C library's pow that Python's ** calls, bit for bit, over
    the learner's domain (x >= 1 with a negative exponent; x in [0, 1) with a positive
    whole one) and beyond."""
    library()
    pw = _pow()
    rng = np.random.default_rng(3)
    xs = np.concatenate([1.0 + rng.random(6000) * 1e-3, 1.0 + rng.random(6000) * 10.0,
                         np.exp(rng.random(6000) * 40.0), rng.random(6000),
                         np.exp(-rng.random(3000) * 700.0),
                         [1.0, 0.5, 2.0, 1e300, 0.0]])  # fmt: skip
    ys = [-5.0, -1.0, -0.5, -2.5, -17.0, -123.456, 1.0, 2.0, 3.0, 7.0, 40.0, 0.0]
    ys += (-rng.random(4) * 20.0).tolist() + rng.random(2).tolist()

    def power(x, y):
        try:
            return x**y
        except OverflowError:
            return math.inf
        except ZeroDivisionError:  # 0 ** negative
            return math.inf

    bad = []
    for y in ys:
        for x in xs.tolist():
            want, got = power(x, y), pw(x, y)
            if got != want or math.copysign(1.0, got) != math.copysign(1.0, want):
                bad.append((x, y, want, got))
    assert not bad, bad[:5]
    # y log x beyond 512 (the results near overflow, and near and below the subnormal range)
    for lx in (rng.random(4000) * 20.0 + 0.5).tolist():
        x, y = float(np.exp(lx)), float((512.0 + rng.random() * 240.0) / lx)
        for yy in (y, -y):
            want, got = power(x, yy), pw(x, yy)
            assert got == want, (x, yy, want, got)
    # every whole numerosity of the tournament's (1 - tau) ** n
    for q in (0.0, 0.6, 0.9, 1.0 - 1e-9, 0.3):
        for n in range(1, 400):
            assert pw(q, float(n)) == q ** float(n), (q, n)


def test_the_pow_tables_are_their_generators_output(tmp_path):
    """firmware/src/afw_pow_tables.h is what tools/gen_pow_tables.py computes from the
    tables' definitions (decimal arithmetic, 80 digits)."""
    out = tmp_path / "tables.h"
    proc = _run([sys.executable, str(FW / "tools" / "gen_pow_tables.py"), str(out)], "")
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes() == (FW / "src" / "afw_pow_tables.h").read_bytes()


# ---- lockstep over trained rule sets ---------------------------------------------------------


@pytest.mark.parametrize("system", ACCURACY)
def test_every_accuracy_architecture_learns_as_python_bit_for_bit(system):
    """Trained rule sets (their GA every theta_ga = 25 steps of an action set), payoffs of
    every shape (for all, per module, none), an episode reset every 250 decisions."""
    blob = trained(system)
    stream = random_stream(np.random.default_rng(41), 1200)
    for seed in (0, 77):
        ls = XLockstep(blob, seed)
        pays = payoffs(np.random.default_rng(seed + 5), ls.names, len(stream))
        _run_lockstep(ls, stream, pays, reset_every=250)
        events = ls.events()
        assert all(ga > 0 for _, ga in events.values()), events  # the GA ran, and agreed
        assert sum(cov for cov, _ in events.values()) > 0, events
    deployed = FirmwareController(unpack_ruleset(blob), 0).accuracy_table(ls.xcs[0])[0]
    learned = ls.fw.accuracy_table(ls.xcs[0])[0]
    assert learned.shape != deployed.shape or not np.array_equal(learned, deployed)  # learned


@pytest.mark.parametrize("system", ACCURACY)
def test_recorded_episodes_learn_accuracy_as_python(system, tmp_path):
    """The messages and rewards an episode of that architecture actually produced
    (episode.csv's msg_ and reward columns), with accuracy learners: the rewards once for
    the whole controller and once per module, compared after every decision and payoff."""
    blob = trained(system)
    stream, rewards = recorded_episode(system, 800, tmp_path)
    for per_module in (False, True):
        ls = XLockstep(blob, 5)
        for m, r in zip(stream, rewards, strict=True):
            ls.step(m, {nm: r for nm in ls.names} if per_module else r)
        assert sum(ga for _, ga in ls.events().values()) > 0  # the GAs ran, and agreed


XVARIANTS = [
    {"selection": "roulette", "crossover": "two_point"},
    {"gamma": 0.71, "p_explr": 0.3},  # multi-step: [A]-1 paid r + gamma max PA, resets
    {"gamma": 0.5, "selection": "roulette", "theta_ga": 3},
    {"theta_mna": 2, "p_explr": 0.0, "do_as_subsumption": False},
    {"tau": 1.0, "mu": 0.3, "chi": 1.0, "theta_ga": 1},  # (1 - tau) ** n = 0 ** n
    {"theta_sub": 0, "epsilon_0": 0.5, "do_ga_subsumption": True, "theta_ga": 2},
    {"theta_del": 0, "delta": 0.9, "population_size": 60, "p_hash": 0.6},
    {"nu": 2.5, "alpha": 0.3, "beta": 0.05, "fitness_init": 0.5, "error_init": 1.0,
     "prediction_init": -1.0},
]  # fmt: skip


@pytest.mark.parametrize("variant", range(len(XVARIANTS)))
@pytest.mark.parametrize("system", ["hierarchical-accuracy", "switch-accuracy"])
def test_every_xcs_choice_learns_as_python(system, variant):
    """Selection, crossover, multi-step gamma, exploration, theta_mna, both subsumptions,
    a tournament of tau = 1, deletion votes, small populations (deletion under covering),
    the initial values."""
    changes = dict(XVARIANTS[variant])
    rs = unpack_ruleset(trained(system))
    for mod in rs["modules"].values():
        if mod.get("kind") == "accuracy" and "population_size" in changes:
            keep = []  # a smaller population: keep the first classifiers that fit
            total = 0
            for c in mod["classifiers"]:
                if total + c["numerosity"] <= changes["population_size"]:
                    keep.append(c)
                    total += c["numerosity"]
            mod["classifiers"] = keep
    blob = with_xcs(pack_ruleset(rs), **changes)
    stream = random_stream(np.random.default_rng(50 + variant), 700)
    ls = XLockstep(blob, variant)
    pays = payoffs(np.random.default_rng(variant), ls.names, len(stream))
    _run_lockstep(ls, stream, pays, reset_every=90)
    assert any(ga for _, ga in ls.events().values()), ls.events()


def test_the_numpy_twin_of_the_python_reference_learns_alike(monkeypatch):
    """With ANIMAT_NO_NUMBA=1 the Python XCS runs its numpy kernels (vectorised matching,
    deletion votes, updates): the firmware equals that reference too."""
    monkeypatch.setenv("ANIMAT_NO_NUMBA", "1")
    blob = trained("switch-accuracy")
    ls = XLockstep(blob, 21)
    assert all(ls.py.learners[n].backend == "numpy" for n in ls.xcs)
    stream = random_stream(np.random.default_rng(22), 500)
    _run_lockstep(ls, stream, payoffs(np.random.default_rng(23), ls.names, len(stream)), 120)
    assert all(ga for _, ga in ls.events().values()), ls.events()


def test_tinbergen_with_accuracy_learners_learns_as_python():
    """four-tinbergen trained with accuracy leaves and centers: Decision.acted's order
    (leaves, then centers) for payoffs to all, the unreleased leaves overruled (their XCS
    ignores a payoff for all), per-module payoffs, resets."""
    from test_firmware_tinbergen import hunger_stream, tinbergen

    stream = hunger_stream(np.random.default_rng(8), 1500)
    for k, changes in enumerate([{}, {"gamma": 0.71}]):  # multi-step: resets pay, in order
        blob = with_xcs(tinbergen("four-accuracy"), **changes)
        ls = XLockstep(blob, 4 + k)
        pays = payoffs(np.random.default_rng(9 + k), ls.names, len(stream))
        _run_lockstep(ls, stream, pays, reset_every=300 if k == 0 else 37)
        assert sum(ga for _, ga in ls.events().values()) > 0, ls.events()


def test_tinbergen_with_a_split_leaf_learns_as_python():
    """moved-tinbergen's light split (accuracy leaves with domains, strength centers): the
    split leaf stepped on its values only, its source's parents' signals and subtree moves,
    learning with per-module and all-learner payoffs, bit for bit."""
    from test_firmware_tinbergen import hunger_stream, tinbergen

    blob = tinbergen("moved")
    ls = XLockstep(blob, 6)
    stream = hunger_stream(np.random.default_rng(14), 1500)
    _run_lockstep(ls, stream, payoffs(np.random.default_rng(15), ls.names, len(stream)), 300)
    assert "light'" in ls.xcs and ls.py.split_from == {"light'": "light"}


def test_hierarchical_proposals_nobody_backs_stay_as_in_python():
    """Every payoff a punishment: the accuracy modules' predictions fall to 0 and below, so
    on many cycles no proposer backs its proposal (weight 0); the move is then "stay", in C
    as in Python (``Hierarchical.fuse``), and the learners stay equal bit for bit."""
    blob = trained("hierarchical-accuracy")
    ls = XLockstep(blob, 3)
    unbacked = 0
    for k, m in enumerate(random_stream(np.random.default_rng(9), 800, sparse=0.1)):
        d = ls.py.decide(m)
        assert ls.fw.decide(m).motor == d.motor, k
        if len(d.proposals) >= 2 and all(ls.py.learners[n].weight() == 0 for n in d.proposals):
            unbacked += 1
            assert d.motor == 0, k
        ls.py.reward(-0.5)
        ls.fw.reward(-0.5)
    ls.check("the end")
    assert unbacked > 100, unbacked


def test_frozen_and_switched_off_learning_and_a_fresh_seed():
    """Learning off (as deployed, or switched off after learning): the learned population,
    nothing changes, payoffs ignored, the frozen step's draws; afw_seed is a fresh start."""
    blob = trained("hierarchical-accuracy")
    stream = random_stream(np.random.default_rng(12), 900)
    ls = XLockstep(blob, 6)
    for k, m in enumerate(stream):
        if k == 300:
            ls.py.learning = False
            ls.fw.learning = False
        if k == 600:
            ls.py.learning = True
            ls.fw.learning = True
        ls.step(m, 1.0 if k % 2 else -2.0)
    learned = ls.fw.accuracy_table("light")
    ls.fw._lib.afw_seed(ls.fw._rt, 6)
    fresh = FirmwareController(unpack_ruleset(blob), 6).accuracy_table("light")
    now = ls.fw.accuracy_table("light")
    assert all(np.array_equal(a, b) for a, b in zip(now, fresh, strict=True))
    assert learned[0].shape != fresh[0].shape or not np.array_equal(learned[0], fresh[0])


# ---- untrained XCS rule sets, hypothesis-generated ----------------------------------------


def _fresh_xcs(arch: str, n_modules: int, cfg: XCSConfig, coord: XCSConfig, seed: int) -> bytes:
    inputs = [("light", 4), ("heat", 4), ("food", 4), ("predator", 4)]
    if arch == "monolithic":
        specs = [ModuleSpec("xcs", tuple(inputs[:n_modules]), "")]
    else:
        specs = [ModuleSpec(f"m{k}", (inputs[k],), "") for k in range(n_modules)]
    ctrl = controllers.build(arch, specs, cfg, np.random.default_rng(seed), coordinator=coord)
    return pack_ruleset(ctrl.to_dict())


xcs_configs = st.builds(
    XCSConfig,
    population_size=st.integers(16, 120),
    beta=st.sampled_from([0.2, 0.05, 1.0]),
    gamma=st.sampled_from([0.0, 0.0, 0.71]),
    theta_ga=st.integers(0, 30),
    chi=st.sampled_from([0.0, 0.8, 1.0]),
    crossover=st.sampled_from(["uniform", "two_point"]),
    mu=st.sampled_from([0.0, 0.04, 0.4]),
    theta_del=st.integers(0, 25),
    theta_sub=st.integers(0, 25),
    p_hash=st.sampled_from([0.0, 0.33, 1.0]),
    p_explr=st.sampled_from([0.0, 0.5, 1.0]),
    theta_mna=st.integers(0, 3),
    do_ga_subsumption=st.booleans(),
    do_as_subsumption=st.booleans(),
    selection=st.sampled_from(["tournament", "roulette"]),
    tau=st.sampled_from([0.4, 1.0, 0.05]),
    epsilon_0=st.sampled_from([0.01, 0.3]),
    payoff_range=st.sampled_from([3.0, 10.0]),
)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    arch=st.sampled_from(["monolithic", "vectorial", "hierarchical", "switch"]),
    n_modules=st.integers(2, 3),
    cfg=xcs_configs,
    coord=xcs_configs.map(lambda c: dataclasses.replace(c, population_size=c.population_size + 64)),
    seed=st.integers(0, 2**64 - 1),
    stream_seed=st.integers(0, 2**32 - 1),
)
def test_hypothesis_xcs_configs_and_streams_agree(arch, n_modules, cfg, coord, seed, stream_seed):
    """Fresh (empty) XCS learners of drawn configs: everything is covered onboard, the
    population fills, deletion and the GA run; messages, payoffs, resets drawn too (the
    coordinator's population holds its up to 64 actions)."""
    blob = _fresh_xcs(arch, n_modules, cfg, coord, seed % 1000)
    rng = np.random.default_rng(stream_seed)
    stream = random_stream(rng, 250, sparse=float(rng.choice([0.0, 0.3, 0.6])))
    ls = XLockstep(blob, seed)
    pays = payoffs(rng, ls.names, len(stream))
    _run_lockstep(ls, stream, pays, reset_every=int(rng.integers(20, 120)))


# ---- refusals and the builds -----------------------------------------------------------------


def test_accuracy_learners_learn_and_a_no_ga_firmware_refuses_them_unless_the_ga_is_off():
    library()
    for system in ACCURACY:
        rs = unpack_ruleset(trained(system))
        check_onboard_learning(rs)  # no complaint: both kinds learn
        fw = FirmwareController(rs, 0)
        fw.learning = True
        assert fw.learning and fw._lib.afw_learning_refusal(fw._rt) is None
    rs = unpack_ruleset(trained("monolithic-accuracy"))
    with pytest.raises(UnsupportedOnboard, match="theta_ga.*-DAFW_GA"):
        check_onboard_learning(rs, ga=False)
    off = unpack_ruleset(with_xcs(trained("monolithic-accuracy"), theta_ga=XCS_GA_OFF))
    check_onboard_learning(off, ga=False)
    mixed = unpack_ruleset(trained("switch-mixed"))  # a strength switch's ga_replace first
    with pytest.raises(UnsupportedOnboard, match="ga_replace"):
        check_onboard_learning(mixed, ga=False)


def test_theta_ga_2_52_keeps_the_python_ga_off():
    """What the refusal tells to deploy: the Python XCS never runs its GA then."""
    rs = unpack_ruleset(with_xcs(trained("monolithic-accuracy"), theta_ga=XCS_GA_OFF))
    ctrl = onboard_controller(rs, 1, learning=True)
    for m in random_stream(np.random.default_rng(0), 600):
        ctrl.decide(m)
        ctrl.reward(1.0)
    assert ctrl.learners["lcs"].n_ga == 0 and ctrl.learners["lcs"].time > 600


def test_a_config_number_the_binary_cannot_hold_exactly_is_refused_when_packing():
    """The runtime block holds config numbers as doubles and the firmware takes integers
    below 2**53 only: a larger one (valid in Python) is refused by the packing, naming the
    field, rather than deployed to a node that would refuse it (bad_layout)."""
    rs = unpack_ruleset(trained("monolithic-accuracy"))
    rs["modules"]["lcs"]["config"]["theta_ga"] = 2**53
    with pytest.raises(ValueError, match=r"theta_ga=9007199254740992.*2\*\*53"):
        pack_ruleset(rs)
    rs["modules"]["lcs"]["config"]["theta_ga"] = 2**53 - 1
    back = unpack_ruleset(pack_ruleset(rs))
    assert back["modules"]["lcs"]["config"]["theta_ga"] == 2**53 - 1
    FirmwareController(back, 0)  # and the C runtime loads it


def test_a_build_without_the_ga_refuses_an_xcs_whose_ga_can_run(tmp_path):
    """`make host LEARN=-DAFW_LEARNING=1` (no AFW_GA): learning refused for an XCS with
    theta_ga below 2**52, saying how to deploy or build; with theta_ga = 2**52 it learns
    and prints the Python reference's lines."""
    build = tmp_path / "no_ga"
    proc = _run(["make", "-s", "-C", str(FW), "host", "LEARN=-DAFW_LEARNING=1", f"B={build}"],
                "", timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    host = str(build / "animat_fw_host")
    with_ga, without = tmp_path / "ga.bin", tmp_path / "off.bin"
    with_ga.write_bytes(trained("monolithic-accuracy"))
    without.write_bytes(with_xcs(trained("monolithic-accuracy"), theta_ga=XCS_GA_OFF))
    res = _run([host, "--learn", str(with_ga)], "light=1100\n")
    err = res.stderr.strip().splitlines()
    assert res.returncode == 3 and len(err) == 1, res.stderr
    assert "theta_ga" in err[0] and "AFW_GA" in err[0] and "unsupported_architecture" in err[0]
    text = _reward_lines(random_stream(np.random.default_rng(2), 800), ["lcs"],
                         np.random.default_rng(3))  # fmt: skip
    res = _run([host, "--learn", str(without)], text)
    ref = _run([sys.executable, "-m", "animat", "decide", "--learn", str(without)], text)
    assert res.returncode == 0 and ref.returncode == 0 and res.stdout == ref.stdout


def test_a_rule_set_beyond_the_xcs_ram_runs_frozen_and_refuses_learning(tmp_path):
    build = tmp_path / "small"
    proc = _run(["make", "-s", "-C", str(FW), "host", f"B={build}",
                 "DEFS=-DAFW_LEARN_XCS=100"], "", timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "rules.bin"
    path.write_bytes(trained("monolithic-accuracy"))  # population_size 800: 802 slots
    res = _run([str(build / "animat_fw_host"), "--learn", str(path)], "light=1100\n")
    assert res.returncode == 3 and "AFW_LEARN_XCS" in res.stderr, res.stderr
    text = "light=1100\nlight=0011\n" * 50
    res = _run([str(build / "animat_fw_host"), "--seed", "4", str(path)], text)
    ref = _run([sys.executable, "-m", "animat", "decide", "--seed", "4", str(path)], text)
    assert res.returncode == 0 and res.stdout == ref.stdout


# ---- the host program, the sanitised build --------------------------------------------------


@pytest.mark.parametrize(
    "system", ["monolithic-accuracy", "vectorial-accuracy", "switch-accuracy", "switch-mixed"]
)
def test_host_program_and_animat_decide_learn_print_the_same_lines(system, tmp_path):
    host_and_decide_agree(trained(system), tmp_path, 1500, stream_seed=16, seed=9)


def test_sanitised_build_learns_accuracy_as_python(tmp_path):
    host = sanitised_host()
    env = {**os.environ, "ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}  # fmt: skip
    for k, system in enumerate(["vectorial-accuracy", "hierarchical-accuracy"]):
        blob = trained(system) if k == 0 else with_xcs(trained(system), gamma=0.71,
                                                        population_size=800)  # fmt: skip
        path = tmp_path / f"{system}.bin"
        path.write_bytes(blob)
        names = list(unpack_ruleset(blob)["modules"])
        text = _reward_lines(random_stream(np.random.default_rng(19), 600), names,
                             np.random.default_rng(20))  # fmt: skip
        proc = _run([host, "--learn", "--seed", "2", str(path)], text, env=env)
        assert proc.returncode == 0, proc.stderr
        ref = _run([sys.executable, "-m", "animat", "decide", "--learn", "--seed", "2",
                    str(path)], text)  # fmt: skip
        assert ref.returncode == 0, ref.stderr
        assert proc.stdout == ref.stdout


# ---- the Cortex-M4 build, learning ------------------------------------------------------------

ARM = shutil.which("arm-none-eabi-gcc")
QEMU = shutil.which("qemu-system-arm")
#: A learning build with the GA sized to an accuracy rule set of 800 micro-classifiers.
M4_XCS = ["-DAFW_MAX_CLASSIFIERS=300", "-DAFW_LEARNING=1", "-DAFW_GA=1",
          "-DAFW_LEARN_CLASSIFIERS=1", "-DAFW_LEARN_RULE_BYTES=4", "-DAFW_GA_MAX_PARENTS=2",
          "-DAFW_GA_SCRATCH=16", "-DAFW_LEARN_XCS=802", "-DAFW_XCS_MAX_SET=802",
          "-DAFW_MAX_PA_SLOTS=16"]  # fmt: skip


@pytest.mark.firmware
@pytest.mark.skipif(ARM is None, reason="needs arm-none-eabi-gcc: apt-get install "
                    "gcc-arm-none-eabi libnewlib-arm-none-eabi")  # fmt: skip
def test_cortex_m4_xcs_learning_build_fits_16_kib_ram_at_population_120(tmp_path):
    """light-circle's XCS deployed with population_size 120, learning with its GA on a
    Cortex-M4 (its 122 slots): within 16 KiB of RAM and 64 KiB of flash; the learning code
    is in there (larger than the frozen build)."""
    from test_firmware_learning import _m4_sizes

    from animat.runner import run_episode

    res = run_episode("light-circle", cycles=600, seed=3, progress=False,
                      overrides=["lcs.kind=accuracy", "lcs.population_size=120"])  # fmt: skip
    image = tmp_path / "rules.bin"
    image.write_bytes(pack_ruleset(res.ruleset))
    defs = [d.replace("=802", "=122") for d in M4_XCS] + ["-DAFW_XCS_TABLES=1"]
    learn = _m4_sizes(image, defs, tmp_path / "learn")
    frozen = _m4_sizes(image, ["-DAFW_MAX_CLASSIFIERS=300", "-DAFW_MAX_PA_SLOTS=16"],
                       tmp_path / "frozen")  # fmt: skip
    assert learn["text"] > frozen["text"] + 15000 and learn["runtime"] > 122 * 84, learn
    assert learn["text"] + learn["data"] <= 64 * 1024, learn
    assert learn["data"] + learn["bss"] <= 16 * 1024, learn


@pytest.mark.firmware
@pytest.mark.skipif(ARM is None or QEMU is None, reason="needs arm-none-eabi-gcc and "
                    "qemu-system-arm: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi "
                    "qemu-system-arm")  # fmt: skip
def test_accuracy_learning_lockstep_under_qemu_on_a_cortex_m4(tmp_path):
    """The host program for a Cortex-M4 (software double from libgcc, afw_pow's software
    fma) learning light-circle's XCS with its GA: animat decide --learn's lines."""
    build = tmp_path / "m4"
    proc = subprocess.run(["make", "-s", "-C", str(FW), "qemu", f"B={build}",
                           f"DEFS={' '.join(M4_XCS)}"],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "rules.bin"
    path.write_bytes(trained("monolithic-accuracy"))
    text = _reward_lines(random_stream(np.random.default_rng(70), 1500), ["lcs"],
                         np.random.default_rng(71))  # fmt: skip
    cmd = [QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config",
           f"enable=on,target=native,arg=animat_fw_host,arg=--learn,arg=--seed,arg=3,arg={path}",
           "-kernel", str(build / "m4" / "animat_fw_host.elf")]  # fmt: skip
    got = _run(cmd, text, timeout=300)
    assert got.returncode == 0, got.stderr
    ref = _run([sys.executable, "-m", "animat", "decide", "--learn", "--seed", "3", str(path)],
               text)  # fmt: skip
    assert ref.returncode == 0, ref.stderr
    assert got.stdout == ref.stdout and len(got.stdout.split()) == 1500


# ---- a million decisions ----------------------------------------------------------------------


@pytest.mark.slow
def test_a_million_accuracy_learning_lockstep_decisions():
    """10**6 decisions learning over the accuracy systems (and one multi-step variant):
    motors at every decision, the classifiers every 500 decisions and at the end."""
    total = 0
    systems = [(s, {}) for s in ACCURACY] + [("hierarchical-accuracy", {"gamma": 0.71})]
    per = 10**6 // len(systems) + 1
    for k, (system, changes) in enumerate(systems):
        blob = with_xcs(trained(system), **changes) if changes else trained(system)
        rng = np.random.default_rng(900 + k)
        ls = XLockstep(blob, 1000 + k)
        done = 0
        while done < per:
            stream = random_stream(rng, 2000)
            pays = payoffs(rng, ls.names, len(stream))
            for i, (m, p) in enumerate(zip(stream, pays, strict=True)):
                ls.step(m, p, check=(done + i) % 500 == 0)
            ls.reset()
            done += len(stream)
        ls.check("end")
        total += done
    assert total >= 10**6


# ---- the pull: the learned tables read back ---------------------------------------------------


@pytest.mark.parametrize("system", ["switch-mixed", "hierarchical-accuracy"])
def test_the_pulled_rule_set_is_the_python_nodes_with_either_engine(system):
    """sim2real.onboard.OnboardRuntime, learning with either engine (Reward frames for all
    and per module, resets): what a pull reads back (current_binary, the C runtime's XCS
    tables packed anew, its strength tables written in) is the Python node's, byte for
    byte, and not the deployed binary."""
    from sim2real.onboard import OnboardRuntime
    from sim2real.protocol import ALL_MODULES

    library()
    blob = trained(system)
    rs = unpack_ruleset(blob)
    runtimes = {e: OnboardRuntime(engine=e) for e in ("python", "firmware")}
    for rt in runtimes.values():
        rt.install(rs, rt.build(rs), crc=0)
        rt.control(True, True, 5)
    rng = np.random.default_rng(13)
    n_mod = len(rs["modules"])
    for k, m in enumerate(random_stream(np.random.default_rng(14), 600)):
        motors = {e: rt.decide(k & 0xFF, m).motor for e, rt in runtimes.items()}
        assert motors["python"] == motors["firmware"], k
        frames = (
            [(ALL_MODULES, 1, float(rng.normal()))]
            if k % 3
            else [(int(i), 2, float(rng.normal())) for i in rng.choice(n_mod, 2, replace=False)]
        )
        for module, count, payoff in frames:
            out = {e: rt.reward(k & 0xFF, module, count, payoff) for e, rt in runtimes.items()}
            assert out["python"] == out["firmware"], out
        if k % 200 == 199:
            for rt in runtimes.values():
                rt.reset()
    pulled = {e: rt.current_binary() for e, rt in runtimes.items()}
    assert pulled["firmware"] == pulled["python"]
    assert pulled["firmware"] != blob
    assert unpack_ruleset(pulled["firmware"])["modules"].keys() == rs["modules"].keys()


def test_hil_pull_of_a_learning_xcs_is_the_same_json_from_either_engine(tmp_path):
    """`animat hil light-circle --ruleset R --learning [--firmware] --pull OUT.json` with an
    XCS rule set: the C engine's pulled rule set is the Python engine's, byte for byte,
    and it holds what was learned (not the deployed classifiers)."""
    import json

    from animat.hil import run_hil

    library()
    rules = tmp_path / "rules.bin"
    rules.write_bytes(trained("monolithic-accuracy"))
    for engine in ("python", "firmware"):
        run_hil("light-circle", cycles=200, seed=2, ruleset=str(rules), learning=True,
                pull=tmp_path / f"{engine}.json", progress=False,
                firmware=engine == "firmware", out_dir=str(tmp_path / engine))  # fmt: skip
    py, fw = (tmp_path / "python.json").read_bytes(), (tmp_path / "firmware.json").read_bytes()
    assert py == fw
    pulled = json.loads(py)["modules"]["lcs"]["classifiers"]
    deployed = unpack_ruleset(rules.read_bytes())["modules"]["lcs"]["classifiers"]
    assert pulled != deployed
