"""Onboard learning in the C99 firmware (strength kind) against the Python onboard reference.

With learning on, the runtime (``firmware/``, host build, ``AFW_LEARNING``) and
:func:`sim2real.firmware.onboard_controller` (the Python learners drawing from
``OnboardRandom``) must make the same motor messages and hold the same strengths, bit for
bit (float64), after every decision and every payoff, and the same rules (covering and
the GA rewrite them): covering, bids, taxes, the bucket brigade, the GA (``-DAFW_GA``, the
host build's default), payoffs to the learners that acted (one for all, or per module),
over generated and recorded streams of every strength architecture. Refused for learning:
``ga_replace`` > 0 in a build without the GA. The accuracy kind learning onboard:
``tests/test_firmware_accuracy.py``.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_firmware import (
    FW,
    SYSTEMS,
    _lines,
    _run,
    library,
    random_stream,
    sanitised_host,
    trained,
)

import controllers
from contract import MODALITY_WIDTHS
from controllers import LCSConfig, ModuleSpec
from sim2real.firmware import (
    FirmwareController,
    UnsupportedOnboard,
    check_onboard_learning,
    onboard_controller,
)
from sim2real.packing import pack_ruleset, unpack_ruleset

pytestmark = pytest.mark.skipif(
    not (FW / "Makefile").exists(), reason="the firmware sources are not in this checkout"
)

#: The architectures whose learners are all of the strength kind.
STRENGTH = ["monolithic-strength", "hierarchical-strength", "vectorial-strength",
            "switch-strength"]  # fmt: skip


def no_ga(ruleset: dict) -> dict:
    """The rule set deployed with ``--set lcs.ga_replace=0`` (every strength learner's)."""
    rs = unpack_ruleset(pack_ruleset(ruleset))
    for mod in rs["modules"].values():
        if mod.get("kind", "strength") == "strength":
            mod["config"]["ga_replace"] = 0
    return unpack_ruleset(pack_ruleset(rs))


@functools.cache
def learnable(system: str) -> bytes:
    """A short-trained rule set of test_firmware's, redeployed with the GA off."""
    return pack_ruleset(no_ga(unpack_ruleset(trained(system))))


def with_config(blob: bytes, **changes) -> bytes:
    """The rule set with every strength learner's config changed (e.g. payment); strengths
    outside new bounds are clamped by the packing, as a deploy would."""
    rs = unpack_ruleset(blob)
    for mod in rs["modules"].values():
        mod["config"].update(changes)
        lo, hi = mod["config"]["min_strength"], mod["config"]["max_strength"]
        for c in mod["classifiers"]:
            c["strength"] = min(max(c["strength"], lo), hi)
    return pack_ruleset(rs)


class Lockstep:
    """The firmware and the Python reference on one rule set, learning, stepped together;
    every decision and payoff compared (motors, then every learner's strengths)."""

    def __init__(self, blob: bytes, seed: int, learning: bool = True):
        library()
        rs = unpack_ruleset(blob)
        self.py = onboard_controller(rs, seed, learning=learning)
        self.fw = FirmwareController(rs, seed)
        self.fw.learning = learning
        self.names = list(self.py.learners)
        self.steps = 0

    def check_strengths(self, where) -> None:
        for name in self.names:
            want = self.py.learners[name].strengths
            got = self.fw.strengths(name)
            if not np.array_equal(want.view(np.uint64), got.view(np.uint64)):
                bad = np.flatnonzero(want.view(np.uint64) != got.view(np.uint64))
                raise AssertionError(
                    f"{where}: {name} strengths differ at {bad[:5].tolist()}: "
                    f"python {want[bad[:5]].tolist()} firmware {got[bad[:5]].tolist()}"
                )

    def check_rules(self, where) -> None:
        """Every learner's rules (covering and the GA rewrite them): the records the Python
        learners pack to, without their strengths, against the runtime's."""
        rs = self.py.to_dict()
        for mod in rs["modules"].values():  # the rules only (see the report on ga_clock)
            mod.pop("state", None)
        img = pack_ruleset(rs)
        for k, name in enumerate(self.names):
            d = 40 + 40 * k
            assert img[d : d + 16].rstrip(b"\0").decode() == name
            (record,) = struct.unpack_from("<H", img, d + 18)
            (pop,) = struct.unpack_from("<I", img, d + 20)
            (off,) = struct.unpack_from("<I", img, d + 32)
            want = b"".join(img[off + i * record : off + (i + 1) * record - 4] for i in range(pop))
            assert self.fw.rules(name) == want, f"{where}: {name} rules differ"

    def step(self, messages: dict[str, int], payoff=None, check: bool = True) -> int:
        motor = self.py.decide(messages).motor
        got = self.fw.decide(messages).motor
        assert got == motor, (self.steps, motor, got)
        if check:
            self.check_strengths(f"decision {self.steps}")
        if payoff is not None:
            self.py.reward(payoff)
            self.fw.reward(payoff)
            if check:
                self.check_strengths(f"payoff {self.steps}")
        self.steps += 1
        return motor

    def covered(self) -> dict[str, int]:
        out = {}
        for name in self.names:
            assert self.fw.covered(name) == self.py.learners[name].n_covered, name
            out[name] = self.fw.covered(name)
        return out


def payoffs(rng: np.random.Generator, names: list[str], n: int) -> list:
    """Payoffs of every shape: none, one float (any sign), or per learner (some of them;
    a learner that did not act must ignore its own)."""
    out = []
    for _ in range(n):
        k = rng.random()
        if k < 0.2:
            out.append(None)
        elif k < 0.7:
            out.append(float(np.round(rng.normal(0.0, 5.0), 3)))
        else:
            chosen = [nm for nm in names if rng.random() < 0.6] or names[:1]
            out.append({nm: float(np.round(rng.normal(0.0, 5.0), 3)) for nm in chosen})
    return out


# ---- lockstep over generated and recorded streams ----------------------------------------


@pytest.mark.parametrize("ga", [False, True])
@pytest.mark.parametrize("system", STRENGTH)
def test_every_strength_architecture_learns_as_python_bit_for_bit(system, ga):
    """Without the GA (deployed with ga_replace=0) and with it (as trained: ga_replace 10,
    every 50 learning cycles; and every 7)."""
    blob = learnable(system)
    stream = random_stream(np.random.default_rng(21), 1500)
    for seed in (0, 99):
        if ga:
            blob = trained(system) if seed == 0 else with_config(trained(system), ga_period=7)
        ls = Lockstep(blob, seed)
        pays = payoffs(np.random.default_rng(seed + 1), ls.names, len(stream))
        for i, (m, p) in enumerate(zip(stream, pays, strict=True)):
            ls.step(m, p)
            if i % 100 == 99:
                ls.check_rules(f"decision {i}")
        covered = ls.covered()
        assert sum(covered.values()) > 0, covered  # covering happened, and agreed
        runs = {n: ls.fw.ga_runs(n) for n in ls.names}
        assert runs == {n: ls.py.learners[n].n_ga for n in ls.names}
        assert (min(runs.values()) > 0) if ga else not any(runs.values()), runs
    # learning changed the strengths (the check above is not of frozen tables)
    deployed = Lockstep(blob, 0, learning=False).fw.strengths(ls.names[0])
    assert not np.array_equal(ls.fw.strengths(ls.names[0]), deployed)


VARIANTS = [
    {"payment": "action_set"},
    {"effector_choice": "roulette"},
    {"env_chain": True, "payment": "action_set"},
    {"env_chain": True, "life_tax": 0.01, "bid_tax": 0.02},
    {"bid_noise": 0.0, "bid_specificity": 0.7, "cover_threshold": 0.0},
    {"max_strength": 12.0, "min_strength": 0.5, "cover_wildcard": 0.0, "cover_threshold": 3.0},
    {"effector_choice": "roulette", "payment": "action_set", "env_chain": True,
     "cover_wildcard": 1.0},
    # the GA: crossover and mutation rates, crowding, negation flags, offspring strength
    {"ga_replace": 10, "ga_period": 4, "p_mutation": 0.2, "p_crossover": 1.0},
    {"ga_replace": 7, "ga_period": 3, "crowding_factor": 3, "crowding_subpop": 5},
    {"ga_replace": 4, "ga_period": 2, "p_negation": 0.5, "p_mutation": 0.3,
     "offspring_strength": 1.7, "max_strength": 30.0},
    {"ga_replace": 60, "ga_period": 25, "crowding_factor": 40, "crowding_subpop": 1},
]  # fmt: skip


@pytest.mark.parametrize("variant", range(len(VARIANTS)))
@pytest.mark.parametrize("system", ["hierarchical-strength", "switch-strength"])
def test_every_config_choice_learns_as_python(system, variant):
    """payment, effector choice, env_chain (the bucket brigade to the last action set),
    the taxes, specificity, no noise, clipping at both bounds, covering's wildcards and
    threshold; the GA's options (a switch of 60 classifiers with ga_replace 60: the whole
    population replaced, crowding with every draw already chosen)."""
    blob = with_config(learnable(system), **VARIANTS[variant])
    stream = random_stream(np.random.default_rng(30 + variant), 600)
    ls = Lockstep(blob, variant)
    pays = payoffs(np.random.default_rng(variant), ls.names, len(stream))
    for i, (m, p) in enumerate(zip(stream, pays, strict=True)):
        ls.step(m, p)
        if i % 150 == 149:
            ls.check_rules(f"decision {i}")
    ls.covered()


def _fresh_ruleset(arch: str, n_modules: int, cfg: LCSConfig, seed: int) -> bytes:
    """An untrained rule set built from a config (random rules: negations, pass-through,
    wildcards as the config draws them)."""
    inputs = [("light", 4), ("heat", 4), ("food", 4), ("predator", 4), ("us", 4), ("ir", 4),
              ("touch", 4), ("light_b", 4)]  # fmt: skip
    if arch == "monolithic":
        specs = [ModuleSpec("lcs", tuple(inputs[:n_modules]), "")]
    else:
        specs = [ModuleSpec(f"m{k}", (inputs[k],), "") for k in range(n_modules)]
    ctrl = controllers.build(arch, specs, cfg, np.random.default_rng(seed))
    return pack_ruleset(ctrl.to_dict())


configs = st.builds(
    LCSConfig,
    population_size=st.integers(12, 60),
    ga_replace=st.integers(0, 12),
    ga_period=st.integers(1, 20),
    p_crossover=st.sampled_from([0.0, 0.8, 1.0]),
    p_mutation=st.sampled_from([0.0, 0.01, 0.3]),
    offspring_strength=st.sampled_from([0.5, 1.5]),
    crowding_factor=st.integers(0, 3),
    crowding_subpop=st.integers(1, 6),
    n_conditions=st.integers(1, 3),
    initial_strength=st.sampled_from([0.5, 10.0, 100.0]),
    bid_coefficient=st.sampled_from([0.05, 0.1, 0.5]),
    bid_specificity=st.sampled_from([0.0, 0.3, 1.0]),
    bid_noise=st.sampled_from([0.0, 0.05, 0.5]),
    bid_tax=st.sampled_from([0.0, 0.01, 0.1]),
    life_tax=st.sampled_from([0.0, 0.005]),
    payment=st.sampled_from(["winner", "action_set"]),
    effector_choice=st.sampled_from(["max", "roulette"]),
    env_chain=st.booleans(),
    pass_through=st.booleans(),
    p_negation=st.sampled_from([0.0, 0.3]),
    p_wildcard=st.sampled_from([0.0, 0.5, 0.9]),
    cover_wildcard=st.sampled_from([0.0, 0.33, 1.0]),
    cover_threshold=st.sampled_from([0.0, 0.5, 2.0]),
    min_strength=st.sampled_from([0.01, 0.4]),
    max_strength=st.sampled_from([150.0, 10000.0]),
)
reward_streams = st.lists(
    st.tuples(
        st.fixed_dictionaries(
            {name: st.integers(0, (1 << bits) - 1) for name, bits in MODALITY_WIDTHS.items()}
        ),
        st.one_of(st.none(), st.floats(-50, 50, allow_nan=False, width=32)),
        st.integers(0, 255),  # which learners a per-module payoff names (bits), 0: the float
    ),
    min_size=1,
    max_size=120,
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    arch=st.sampled_from(["monolithic", "vectorial", "hierarchical", "switch"]),
    n_modules=st.integers(1, 7),
    cfg=configs,
    seed=st.integers(0, 2**64 - 1),
    stream=reward_streams,
)
def test_hypothesis_configs_and_reward_streams_agree(arch, n_modules, cfg, seed, stream):
    """Generated configs (every strength option, the GA's included; hierarchical
    coordinators of up to 7 modules act with 14 bits, covering's draw among all actions),
    rule sets, message and payoff streams (floats of any sign, per-module payoffs naming
    any learners); rules compared at the end."""
    if arch == "monolithic":
        n_modules = min(n_modules, 4)
    elif arch != "vectorial":
        n_modules = max(n_modules, 2)
    blob = _fresh_ruleset(arch, n_modules, cfg, seed & 0xFFFF)
    ls = Lockstep(blob, seed)
    for messages, pay, pick in stream:
        if pay is not None and pick:
            chosen = [nm for k, nm in enumerate(ls.names) if pick >> (k % 8) & 1]
            pay = {nm: float(pay) for nm in chosen} or float(pay)
        ls.step(messages, None if pay is None else pay)
    ls.covered()
    ls.check_rules("end")


@pytest.mark.parametrize(
    ("arch", "n_modules", "cfg"),
    [
        # a coordinator of 8 modules acts with 16 bits: covering draws among all 2**16
        ("hierarchical", 8, LCSConfig(population_size=40, ga_replace=0, p_wildcard=0.8)),
        # a switch of 2 acts with 2 bits: covering (a high threshold makes it fire while
        # others match) often finds 3 of the 4 actions advocated, or all 4
        ("switch", 2, LCSConfig(population_size=30, ga_replace=0, p_wildcard=0.9,
                                cover_threshold=5.0, cover_wildcard=0.9)),
        ("vectorial", 1, LCSConfig(population_size=12, ga_replace=0, p_wildcard=0.9,
                                   cover_threshold=5.0, cover_wildcard=0.9, pass_through=True,
                                   p_negation=0.3)),
        # the GA mutating pass-through actions ('*' in the action) and negation flags
        ("vectorial", 2, LCSConfig(population_size=40, ga_replace=6, ga_period=3,
                                   p_mutation=0.3, pass_through=True, p_negation=0.3)),
        ("monolithic", 1, LCSConfig(population_size=40, ga_replace=6, ga_period=3,
                                    p_mutation=0.3, pass_through=True, crowding_factor=2)),
    ],
)  # fmt: skip
def test_covering_draws_its_action_as_python(arch, n_modules, cfg):
    """Covering's action: among those no matching classifier advocates (one left, or
    none: then among all), or among all when the action has more than 12 bits; the GA on
    pass-through actions."""
    blob = _fresh_ruleset(arch, n_modules, cfg, 4)
    stream = random_stream(np.random.default_rng(3), 1500, sparse=0.2)
    ls = Lockstep(blob, 17)
    pays = payoffs(np.random.default_rng(4), ls.names, len(stream))
    for m, p in zip(stream, pays, strict=True):
        ls.step(m, p)
    covered = ls.covered()
    assert all(covered.values()), covered
    ls.check_rules("end")


def recorded_episode(system: str, cycles: int, tmp_path) -> tuple[list[dict], list[float]]:
    """The messages and rewards an episode of ``system``'s preset actually produced
    (episode.csv's msg_ and reward columns)."""
    from animat.runner import run_episode

    preset, sets = SYSTEMS[system]
    run_episode(preset, cycles=cycles, seed=13, overrides=sets, out_dir=str(tmp_path),
                progress=False)  # fmt: skip
    with open(tmp_path / "episode.csv") as f:
        rows = list(csv.DictReader(f))
    names = set(MODALITY_WIDTHS)
    stream = [{k[4:]: int(v, 2) for k, v in r.items() if k.startswith("msg_") and k[4:] in names}
              for r in rows]  # fmt: skip
    rewards = [float(r["reward"]) for r in rows]
    assert len(stream) == cycles and any(rewards)
    return stream, rewards


@pytest.mark.parametrize("system", STRENGTH)
def test_recorded_episodes_learn_as_python(system, tmp_path):
    """The messages and rewards an episode actually produced (episode.csv's msg_ and
    reward columns), the rewards once for the whole controller and once per module."""
    blob = learnable(system)
    stream, rewards = recorded_episode(system, 1200, tmp_path)
    for per_module in (False, True):
        ls = Lockstep(blob, 5)
        for m, r in zip(stream, rewards, strict=True):
            ls.step(m, {nm: r for nm in ls.names} if per_module else r)
        assert sum(ls.covered().values()) > 0


def test_learning_switched_off_and_on_reset_and_a_fresh_seed():
    """Frozen after learning decides with what was learned; learning resumes from it;
    reset() forgets the last action set (a payoff then pays nobody); afw_seed is a fresh
    start of the deployed rule set."""
    blob = learnable("switch-strength")
    stream = random_stream(np.random.default_rng(5), 900)
    ls = Lockstep(blob, 3)
    for k, m in enumerate(stream):
        if k % 150 == 50:
            ls.py.learning = ls.fw.learning = False
        if k % 150 == 100:
            ls.py.learning = ls.fw.learning = True
        if k % 97 == 0:
            ls.py.reset()
            ls.fw.reset()
            ls.py.reward(3.0)  # after a reset: nobody is paid
            ls.fw.reward(3.0)
        ls.step(m, 1.0 if k % 3 else -2.0)
    assert ls.fw.learning and ls.py.learning
    learned = ls.fw.strengths("light")
    ls.fw._lib.afw_seed(ls.fw._rt, 3)  # a fresh start: the deployed strengths again
    fresh = FirmwareController(unpack_ruleset(blob), 3)
    assert np.array_equal(ls.fw.strengths("light"), fresh.strengths("light"))
    assert not np.array_equal(learned, fresh.strengths("light"))


# ---- refusals ------------------------------------------------------------------------------


def test_learning_is_refused_only_for_a_ga_the_build_lacks():
    """Both kinds learn onboard (the accuracy kind: test_firmware_accuracy.py); a firmware
    built without the GA refuses a strength learner with ga_replace > 0."""
    library()
    for system in ("hierarchical-accuracy", "switch-mixed", "switch-strength"):
        rs = unpack_ruleset(trained(system))
        check_onboard_learning(rs)  # no complaint
        fw = FirmwareController(rs, 0)
        fw.learning = True
        assert fw.learning and fw._lib.afw_learning_refusal(fw._rt) is None
    with pytest.raises(UnsupportedOnboard, match="ga_replace.*-DAFW_GA"):  # a no-GA build's
        check_onboard_learning(unpack_ruleset(trained("switch-strength")), ga=False)
    check_onboard_learning(unpack_ruleset(learnable("switch-strength")), ga=False)


def test_ga_replace_zero_is_what_disables_the_ga_in_python():
    """What the refusal tells to deploy: with ga_replace=0 the Python learner never runs
    its GA (controllers/lcs_config.py: "0 disables the GA"), so the firmware without a GA
    is the same learner."""
    rs = unpack_ruleset(learnable("monolithic-strength"))
    ctrl = onboard_controller(rs, 1, learning=True)
    for m in random_stream(np.random.default_rng(0), 400):
        ctrl.decide(m)
        ctrl.reward(1.0)
    assert ctrl.learners["lcs"].n_ga == 0 and rs["modules"]["lcs"]["config"]["ga_period"] < 400


# ---- the host program and animat decide --learn -------------------------------------------


def _reward_lines(stream, names, rng) -> str:
    out = []
    for k, line in enumerate(_lines(stream).splitlines()):
        r = rng.random()
        if r < 0.45:
            line += f" r={rng.normal(0, 4):.4f}"
        elif r < 0.8:
            chosen = [nm for nm in names if rng.random() < 0.6] or names[-1:]
            if k % 5 == 0:
                chosen = chosen + chosen[:1]  # a name twice: the last payoff counts
            line += " r=" + ",".join(f"{nm}:{rng.normal(0, 4):.3f}" for nm in chosen)
        out.append(line)
    return "\n".join(out) + "\n"


@pytest.mark.parametrize(
    "system", ["hierarchical-strength", "switch-strength", "vectorial-strength+ga"]
)
def test_host_program_and_animat_decide_learn_print_the_same_lines(system, tmp_path):
    """Including the GA (a rule set as trained, ga_replace 10 every 50 cycles)."""
    blob = trained(system[:-3]) if system.endswith("+ga") else learnable(system)
    host_and_decide_agree(blob, tmp_path, 1500, stream_seed=6, seed=8)


def host_and_decide_agree(blob: bytes, tmp_path, n: int, stream_seed: int, seed: int) -> None:
    """``animat_fw_host [--learn]`` and ``animat decide [--learn]`` print the same ``n``
    lines for ``blob`` over a random stream with payoffs, learning and frozen; and the
    payoffs mattered (learning, other lines than frozen)."""
    library()
    path = tmp_path / "rules.bin"
    path.write_bytes(blob)
    names = list(unpack_ruleset(blob)["modules"])
    text = _reward_lines(random_stream(np.random.default_rng(stream_seed), n), names,
                         np.random.default_rng(stream_seed + 1))  # fmt: skip
    outs = {}
    for learn in (["--learn"], []):
        args = [*learn, "--seed", str(seed), str(path)]
        host = _run([str(FW / "build" / "animat_fw_host"), *args], text)
        ref = _run([sys.executable, "-m", "animat", "decide", *args], text)
        assert host.returncode == 0 and ref.returncode == 0, (host.stderr, ref.stderr)
        assert host.stdout == ref.stdout and len(host.stdout.splitlines()) == n
        outs[bool(learn)] = host.stdout
    assert outs[True] != outs[False]  # the payoffs mattered


def test_host_program_reads_payoffs_as_python_floats(tmp_path):
    """The payoff's syntax is Python's float() (underscores between digits, no hex): each
    spelling is taken, with the same effect, or refused, by both programs."""
    library()
    path = tmp_path / "rules.bin"
    path.write_bytes(learnable("monolithic-strength"))
    spellings = ["0x10", "1_0", "1__0", "_1", "1_", "1e5", "1e400", ".5", "5.", ".", "-1.5e-3",
                 "+2", "1e", "1e+", "1_0.2_5e-1_0", "inf", "nan", "1.2.3", "1,5",
                 "0." + "0" * 80 + "1", "lcs:2_5", "lcs:0x1"]  # fmt: skip
    for r in spellings:
        text = f"light=1100 r={r}\nlight=0011 r=1\nlight=1100\n" * 40
        host = _run([str(FW / "build" / "animat_fw_host"), "--learn", str(path)], text)
        ref = _run([sys.executable, "-m", "animat", "decide", "--learn", str(path)], text)
        assert host.returncode == ref.returncode, (r, host.stderr, ref.stderr)
        assert host.stdout == ref.stdout, r


def test_sanitised_build_learns_as_python(tmp_path):
    """The host program under AddressSanitizer and UBSan, learning (with the GA, crowding
    included, for half of the rule sets): the Python reference's lines and no report."""
    host = sanitised_host()
    env = {**os.environ, "ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}  # fmt: skip
    for k, system in enumerate(STRENGTH):
        base = trained(system) if k % 2 else learnable(system)  # half of them with the GA
        blob = with_config(base, env_chain=True, payment="action_set", ga_period=5,
                           crowding_factor=2 * (k // 2))  # fmt: skip
        path = tmp_path / f"{system}.bin"
        path.write_bytes(blob)
        names = list(unpack_ruleset(blob)["modules"])
        text = _reward_lines(random_stream(np.random.default_rng(9), 500), names,
                             np.random.default_rng(10))  # fmt: skip
        proc = _run([host, "--learn", "--seed", "2", str(path)], text, env=env)
        assert proc.returncode == 0, proc.stderr
        ref = _run([sys.executable, "-m", "animat", "decide", "--learn", "--seed", "2",
                    str(path)], text)  # fmt: skip
        assert ref.returncode == 0, ref.stderr
        assert proc.stdout == ref.stdout


def test_the_frozen_and_the_no_ga_builds_refuse_learning_saying_why(tmp_path):
    """`make host LEARN=` (no AFW_LEARNING): the frozen runtime, learning refused saying how
    to build it; `LEARN=-DAFW_LEARNING=1` (no AFW_GA): learning refused for ga_replace > 0
    only, saying how to deploy (ga_replace=0) or build (AFW_GA), and the same lines as
    the Python reference for a rule set deployed with ga_replace=0."""
    frozen, no_ga_build = tmp_path / "frozen", tmp_path / "no_ga"
    for out, learn in ((frozen, "LEARN="), (no_ga_build, "LEARN=-DAFW_LEARNING=1")):
        proc = _run(["make", "-s", "-C", str(FW), "host", learn, f"B={out}"], "", timeout=600)
        assert proc.returncode == 0, proc.stderr
    with_ga, without = tmp_path / "ga.bin", tmp_path / "no_ga.bin"
    with_ga.write_bytes(trained("monolithic-strength"))
    without.write_bytes(learnable("monolithic-strength"))
    res = _run([str(frozen / "animat_fw_host"), "--learn", str(without)], "light=1100\n")
    assert res.returncode == 3 and "AFW_LEARNING" in res.stderr, res.stderr
    res = _run([str(frozen / "animat_fw_host"), str(without)], "light=1100\n")
    assert res.returncode == 0 and res.stdout.strip() in {f"{m:04b}" for m in range(16)}
    res = _run([str(no_ga_build / "animat_fw_host"), "--learn", str(with_ga)], "light=1100\n")
    err = res.stderr.strip().splitlines()
    assert res.returncode == 3 and len(err) == 1, res.stderr
    assert "ga_replace" in err[0] and "AFW_GA" in err[0] and "unsupported_architecture" in err[0]
    text = _reward_lines(random_stream(np.random.default_rng(2), 800), ["lcs"],
                         np.random.default_rng(3))  # fmt: skip
    res = _run([str(no_ga_build / "animat_fw_host"), "--learn", str(without)], text)
    ref = _run([sys.executable, "-m", "animat", "decide", "--learn", str(without)], text)
    assert res.returncode == 0 and ref.returncode == 0 and res.stdout == ref.stdout


@pytest.mark.slow
def test_a_million_learning_lockstep_decisions():
    """10**6 decisions learning, every payoff shape: motors compared at every decision,
    strengths every 1000 decisions and at the end (the per-step comparison is the other
    tests')."""
    total = 0
    for k, system in enumerate(STRENGTH):
        for part in range(5):
            blob = learnable(system) if part % 2 else trained(system)  # with the GA
            stream = random_stream(np.random.default_rng(500 + 10 * k + part), 50_000)
            ls = Lockstep(blob, 1000 * k + part)
            pays = payoffs(np.random.default_rng(part), ls.names, len(stream))
            for i, (m, p) in enumerate(zip(stream, pays, strict=True)):
                ls.step(m, p, check=i % 1000 == 999)
            ls.check_strengths("end")
            ls.check_rules("end")
            ls.covered()
            total += len(stream)
    assert total >= 1_000_000


# ---- the node skeleton: OnboardControl Learning=1, Reward and Reset frames ----------------


def test_node_skeleton_learns_from_reward_frames_as_the_python_node():
    """The C node (frames packed by cantools' generated C) against
    sim2real.onboard.OnboardRuntime (the Python engine) fed the same frames: OnboardControl
    with Learning=1, Decide, Reward frames (one for the whole controller, or Count frames
    of single modules, some retransmitted), Reset; the same motors and, at the end, the
    same strengths."""
    import ctypes

    import can
    from test_firmware import MODALITIES_ORDER, _Frame, _frame, node_library, node_with

    from sim2real.onboard import OnboardRuntime
    from sim2real.protocol import ALL_MODULES, Protocol

    lib = node_library()
    proto = Protocol(3)
    blob = learnable("hierarchical-strength")
    rs = unpack_ruleset(blob)
    names = list(rs["modules"])
    node, (rt, _image) = node_with(lib, blob)
    py = OnboardRuntime()
    py.install(rs, py.build(rs), crc=0)
    reply = _Frame()

    def send(name, **sig):
        msg = proto.encode(name, **sig)
        rc = lib.afw_node_receive(node, _frame(msg), reply)
        decoded = proto.decode(
            can.Message(arbitration_id=msg.arbitration_id, data=msg.data, is_extended_id=False),
            sender="Host",
        )[1]
        return rc, decoded

    _rc, sig = send("OnboardControl", Enable=1, Learning=1, Seed=77)
    py.control(bool(sig["Enable"]), bool(sig["Learning"]), int(sig["Seed"]))
    rng = np.random.default_rng(14)
    stream = random_stream(np.random.default_rng(15), 800)
    for k, m in enumerate(stream):
        seq = k & 0xFF
        values = (ctypes.c_uint32 * 10)(*[m[n] for n in MODALITIES_ORDER])
        lib.afw_node_sense(node, values, 0x3FF)
        rc = lib.afw_node_receive(node, _frame(proto.encode("Decide", Seq=seq)), reply)
        assert rc == 1
        got = proto.decode(can.Message(arbitration_id=reply.id, data=bytes(reply.data[: reply.len]),
                                       is_extended_id=False), sender="Robot")[1]  # fmt: skip
        want = py.decide(seq, m)
        assert (got["Status"], got["Motor"]) == (want.status, want.motor) == (0, want.motor), k
        frames = []
        if k % 4 == 0:
            frames = [(ALL_MODULES, 1, float(rng.normal(0, 3)))]
        elif k % 4 == 1:
            mods = [int(i) for i in rng.choice(len(names), size=2, replace=False)]
            frames = [(i, 2, float(rng.normal(0, 3))) for i in mods]
        elif k % 4 == 2:
            frames = [(0, 1, 2.5), (0, 1, 2.5)]  # the second is a retransmission
        for module, count, payoff in frames:
            _rc, sig = send("Reward", Seq=seq, Module=module, Count=count, Payoff=payoff)
            py.reward(int(sig["Seq"]), int(sig["Module"]), int(sig["Count"]), float(sig["Payoff"]))
        if k % 111 == 110:
            for _ in range(2):  # the second is a retransmission
                send("Reset", Seq=seq, HasSeed=0, Seed=0)
            py.reset()
    out = np.zeros(1000)
    for t, name in enumerate(names):
        n = lib.afw_strengths(rt, t, out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 1000)
        want = py.controller.learners[name].strengths
        assert n == want.size and np.array_equal(out[:n], want), name
    deployed = FirmwareController(rs, 77).strengths(names[0])
    assert not np.array_equal(py.controller.learners[names[0]].strengths, deployed)


# ---- the Cortex-M4 build, learning -------------------------------------------------------

ARM = shutil.which("arm-none-eabi-gcc")
QEMU = shutil.which("qemu-system-arm")
#: The learning build sized to three-switch's rule set (960 classifiers, 4 bytes of rule
#: each) with no accuracy scratch, no XCS learning (a strength-only firmware) and no
#: message list (trained with message_list_size 1; tests/test_firmware_messages.py sizes
#: one with lists).
M4_LEARN = ["-DAFW_MAX_CLASSIFIERS=300", "-DAFW_LEARNING=1", "-DAFW_LEARN_CLASSIFIERS=960",
            "-DAFW_LEARN_RULE_BYTES=3840", "-DAFW_MAX_PA_SLOTS=1", "-DAFW_LEARN_XCS=0",
            "-DAFW_MAX_MESSAGES=1"]  # fmt: skip
#: ... with the GA sized to its ga_replace of 10 (10 parents of at most 12 genes).
M4_GA = ["-DAFW_GA=1", "-DAFW_GA_MAX_PARENTS=10", "-DAFW_GA_SCRATCH=144"]


def _m4_sizes(image: Path, defs: list[str], build: Path) -> dict:
    proc = subprocess.run(
        ["make", "-s", "-C", str(FW), "cortex-m4-size", f"IMAGE={image}",
         f"DEFS={' '.join(defs)}", f"B={build}"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.firmware
@pytest.mark.skipif(ARM is None, reason="needs arm-none-eabi-gcc: apt-get install "
                    "gcc-arm-none-eabi libnewlib-arm-none-eabi")  # fmt: skip
def test_cortex_m4_learning_build_fits_three_switch_in_16_kib_ram(tmp_path):
    """Learning costs RAM (a double strength, a flag byte and the rule's bytes per
    classifier) and some flash, the GA a little more; sized to three-switch's rule set
    (and its GA) it still fits the issue's 16 KiB of RAM and 64 KiB of flash."""
    image = tmp_path / "rules.bin"
    image.write_bytes(trained("switch-strength"))
    frozen = _m4_sizes(image, M4_LEARN[:1], tmp_path / "frozen")
    learn = _m4_sizes(image, M4_LEARN, tmp_path / "learn")
    ga = _m4_sizes(image, M4_LEARN + M4_GA, tmp_path / "ga")
    assert learn["text"] > frozen["text"] and learn["runtime"] > 960 * 13  # it is in there
    assert ga["text"] > learn["text"] and ga["runtime"] > learn["runtime"]
    for sizes in (learn, ga):
        assert sizes["text"] + sizes["data"] <= 64 * 1024, sizes
        assert sizes["data"] + sizes["bss"] <= 16 * 1024, sizes


@pytest.mark.firmware
@pytest.mark.skipif(ARM is None or QEMU is None, reason="needs arm-none-eabi-gcc and "
                    "qemu-system-arm: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi "
                    "qemu-system-arm")  # fmt: skip
def test_learning_lockstep_under_qemu_on_a_cortex_m4(tmp_path):
    """The host program built for a Cortex-M4 with AFW_LEARNING and AFW_GA (software
    double) on QEMU's mps2-an386, --learn: animat decide --learn's lines for three-switch
    (with its GA) and heat-light (deployed with ga_replace=0)."""
    build = tmp_path / "m4"
    proc = subprocess.run(
        ["make", "-s", "-C", str(FW), "qemu", f"B={build}",
         f"DEFS={' '.join(M4_LEARN[:4] + M4_GA)}"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    elf = str(build / "m4" / "animat_fw_host.elf")
    for k, system in enumerate(["switch-strength", "hierarchical-strength"]):
        blob = trained(system) if k == 0 else learnable(system)  # with the GA, without
        path = tmp_path / f"{system}.bin"
        path.write_bytes(blob)
        names = list(unpack_ruleset(blob)["modules"])
        text = _reward_lines(random_stream(np.random.default_rng(60 + k), 1500), names,
                             np.random.default_rng(61 + k))  # fmt: skip
        cmd = [QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
               "-semihosting-config",
               f"enable=on,target=native,arg=animat_fw_host,arg=--learn,arg=--seed,arg={k},"
               f"arg={path}", "-kernel", elf]  # fmt: skip
        got = _run(cmd, text, timeout=300)
        assert got.returncode == 0, got.stderr
        ref = _run([sys.executable, "-m", "animat", "decide", "--learn", "--seed", str(k),
                    str(path)], text)  # fmt: skip
        assert ref.returncode == 0, ref.stderr
        assert got.stdout == ref.stdout and len(got.stdout.split()) == 1500, system


def test_the_python_nodes_runtime_learns_alike_with_either_engine():
    """sim2real.onboard.OnboardRuntime with engine "firmware" (FirmwareController, learning
    on) and "python": the same decisions, payoffs (Reward frames of every shape) and
    resets give the same motors and strengths."""
    from sim2real.onboard import OnboardRuntime, RewardOutcome
    from sim2real.protocol import ALL_MODULES

    library()
    rs = unpack_ruleset(trained("switch-strength"))  # with its GA
    runtimes = {e: OnboardRuntime(engine=e) for e in ("python", "firmware")}
    for rt in runtimes.values():
        rt.install(rs, rt.build(rs), crc=0)
        rt.control(True, True, 5)
    rng = np.random.default_rng(8)
    n_mod = len(rs["modules"])
    given = 0
    for k, m in enumerate(random_stream(np.random.default_rng(9), 700)):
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
            given += out["python"] is RewardOutcome.GIVEN
        if k % 200 == 199:
            for rt in runtimes.values():
                rt.reset()
    assert given > 600
    fw, py = runtimes["firmware"].controller, runtimes["python"].controller
    assert fw.learning and py.learning
    for name in rs["modules"]:
        assert np.array_equal(fw.strengths(name), py.learners[name].strengths), name


# ---- firmware in the loop, learning --------------------------------------------------------


def test_hil_firmware_learning_writes_the_python_nodes_episode_byte_for_byte(tmp_path):
    """`animat hil PRESET --ruleset R --firmware --learning`: the compiled runtime learns on
    the node's side from the reward frames; episode.csv and the rule set it ends with are
    the Python node's, byte for byte."""
    from animat.hil import run_hil

    library()
    preset, _sets = SYSTEMS["hierarchical-strength"]
    rules = tmp_path / "rules.bin"
    rules.write_bytes(trained("hierarchical-strength"))
    runs = {}
    for engine in ("python", "firmware"):
        out = tmp_path / engine
        res = run_hil(preset, cycles=300, seed=4, ruleset=str(rules), out_dir=str(out),
                      progress=False, firmware=engine == "firmware", learning=True)  # fmt: skip
        assert res.metrics["hil"]["engine"] == engine and res.metrics["hil"]["learning"]
        runs[engine] = (out / "episode.csv").read_bytes()
    assert runs["firmware"] == runs["python"]
    frozen = run_hil(preset, cycles=300, seed=4, ruleset=str(rules), out_dir=str(tmp_path / "f"),
                     progress=False, firmware=True)  # fmt: skip
    assert frozen.metrics["hil"]["learning"] is False
    assert (tmp_path / "f" / "episode.csv").read_bytes() != runs["firmware"]  # it learned


def test_hil_firmware_learning_an_accuracy_rule_set_writes_the_python_nodes_episode(tmp_path):
    """`animat hil light-circle --ruleset R --firmware --learning` with an XCS rule set (once
    refused): the compiled runtime's episode.csv is the Python node's, byte for byte."""
    from animat.hil import run_hil

    library()
    rules = tmp_path / "rules.bin"
    rules.write_bytes(trained("monolithic-accuracy"))
    runs = {}
    for engine in ("python", "firmware"):
        out = tmp_path / engine
        res = run_hil("light-circle", cycles=300, seed=4, ruleset=str(rules), out_dir=str(out),
                      progress=False, firmware=engine == "firmware", learning=True)  # fmt: skip
        assert res.metrics["hil"]["engine"] == engine and res.metrics["hil"]["learning"]
        runs[engine] = (out / "episode.csv").read_bytes()
    assert runs["firmware"] == runs["python"]
