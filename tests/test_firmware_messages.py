"""The strength LCS's message list in the C99 firmware against the Python onboard reference.

A strength module whose internal messages are on (``message_list_size`` > 1,
``internal_messages``, ``condition_bits == action_bits``) reads, after its detector
message, the internal messages its internal classifiers posted on the previous step; the
classifiers whose conditions read internal messages (``@``) match against them, the
internal winners post the next list, and learning, the bucket brigade pays each message's
poster. The runtime (``firmware/``, host build) and :func:`sim2real.firmware.onboard_controller`
must make the same motor messages, hold the same strengths (float64, bit for bit), the
same rules and the same pending messages (with their posters) after every decision and
every payoff, frozen and learning, the GA on and off, over trained rule sets (monolithic
light-circle, hierarchical heat-light, three-switch, trained with
``--set lcs.message_list_size=8``), generated configs and streams, the host program, the
frozen build (``make host LEARN=``: the records read in place) and the sanitised build.
"""

from __future__ import annotations

import functools
import os
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_firmware import FW, _run, library, random_stream, sanitised_host
from test_firmware_learning import (
    ARM,
    M4_GA,
    M4_LEARN,
    QEMU,
    Lockstep,
    _fresh_ruleset,
    _m4_sizes,
    _reward_lines,
    host_and_decide_agree,
    no_ga,
    payoffs,
    reward_streams,
    with_config,
)

from controllers import LCSConfig
from sim2real.firmware import (
    FirmwareController,
    UnsupportedOnboard,
    onboard_controller,
)
from sim2real.packing import pack_ruleset, unpack_ruleset

pytestmark = pytest.mark.skipif(
    not (FW / "Makefile").exists(), reason="the firmware sources are not in this checkout"
)

#: Presets trained with a message list of 8 (the switch's own too: 3 condition and action
#: bits, its internal messages on).
SYSTEMS = {
    "monolithic": ("light-circle", ["lcs.message_list_size=8"]),
    "hierarchical": ("heat-light", ["lcs.message_list_size=8"]),
    "switch": ("three-switch", ["lcs.message_list_size=8", "coordinator.message_list_size=8"]),
    "monolithic-pass": ("light-circle", ["lcs.message_list_size=8", "lcs.pass_through=true"]),
}


@functools.cache
def trained(system: str) -> bytes:
    """A short-trained rule set with message lists (the GA on: ga_replace 10 every 50)."""
    from animat.runner import run_episode

    preset, sets = SYSTEMS[system]
    res = run_episode(preset, cycles=600, seed=3, overrides=sets, progress=False)
    return pack_ruleset(res.ruleset)


@functools.cache
def learnable(system: str) -> bytes:
    """The trained rule set redeployed with the GA off (ga_replace 0)."""
    return pack_ruleset(no_ga(unpack_ruleset(trained(system))))


def internal_modules(blob: bytes) -> list[str]:
    rs = unpack_ruleset(blob)
    return [n for n, m in rs["modules"].items()
            if m.get("kind", "strength") == "strength"
            and LCSConfig.from_dict(m["config"]).internal_enabled]  # fmt: skip


class Messages(Lockstep):
    """Lockstep that also compares every strength learner's pending messages and posters
    (the next step's list after its detector message) after every decision."""

    def __init__(self, blob: bytes, seed: int, learning: bool = True, library_path=None):
        if library_path is None:
            super().__init__(blob, seed, learning)
        else:  # another build of the runtime (the frozen one)
            rs = unpack_ruleset(blob)
            self.py = onboard_controller(rs, seed, learning=learning)
            self.fw = FirmwareController(rs, seed, library=library_path)
            self.fw.learning = learning
            self.names = list(self.py.learners)
            self.steps = 0
        self.internal = internal_modules(blob)
        refusal = self.fw._lib.afw_learning_refusal(self.fw._rt) or b""
        self.keeps_posters = b"-DAFW_LEARNING" not in refusal  # a frozen build keeps none
        self.posted = 0  # decisions after which some list held internal messages
        self.longest = 0  # the most pending messages seen
        self.gone = 0  # list messages whose poster the GA replaced before they were read
        self.read = 0  # decisions in which an '@' condition matched an internal message

    def check_messages(self, where) -> None:
        for name in self.names:
            lr = self.py.learners[name]
            if getattr(lr, "kind", "") != "strength":
                continue
            want = list(zip(lr._pend_msgs.tolist(), lr._pend_posters.tolist(), strict=True))
            got = self.fw.messages(name)
            if not self.keeps_posters:
                want = [(m, -2) for m, _ in want]
            assert got == want, f"{where}: {name} message lists differ: {got} != {want}"

    def step(self, messages, payoff=None, check: bool = True) -> int:
        stepped = {n: self.py.learners[n].cycle for n in self.internal}
        pending = {n: self.py.learners[n]._pend_msgs.size for n in self.internal}
        motor = super().step(messages, payoff, check)
        if check:
            self.check_messages(f"decision {self.steps - 1}")
        for n in self.internal:
            lr = self.py.learners[n]
            self.posted += lr._pend_msgs.size > 0
            self.longest = max(self.longest, int(lr._pend_msgs.size))
            if lr.cycle != stepped[n]:  # it stepped: did a non-negated '@' condition match?
                # the list it read: a poster the GA replaced first (-2) is paid nothing
                self.gone += int(np.count_nonzero(lr._posters[1 : 1 + pending[n]] == -2))
                act = lr._active[: lr.n_matched]
                src = (lr.val[act] & lr._tag) != 0
                self.read += bool((src & (lr.neg[act] == 0)).any())
        return motor


def test_the_refusal_is_lifted_and_the_python_reference_runs_message_lists():
    """Internal messages are no longer refused; the Python onboard reference
    (OnboardRandom-drawing ClassifierSystem) runs the list: internal messages are posted."""
    for system in SYSTEMS:
        rs = unpack_ruleset(trained(system))
        assert internal_modules(trained(system))
        ctrl = onboard_controller(rs, 0)
        for m in random_stream(np.random.default_rng(0), 50):
            ctrl.decide(m)
        name = internal_modules(trained(system))[0]
        assert ctrl.learners[name]._pend_msgs.size > 0


# ---- lockstep over trained rule sets --------------------------------------------------------


@pytest.mark.parametrize(("ga", "learning"), [(False, False), (False, True), (True, True)])
@pytest.mark.parametrize("system", list(SYSTEMS))
def test_trained_message_lists_agree_bit_for_bit(system, ga, learning):
    """Frozen, learning without the GA and with it (every 7 learning cycles): motors,
    strengths, pending messages and posters after every decision and payoff; rules every
    100 decisions; covering and GA runs counted alike."""
    blob = trained(system) if ga else learnable(system)
    if ga:
        blob = with_config(blob, ga_period=7)
    stream = random_stream(np.random.default_rng(41), 1200)
    ls = Messages(blob, 11, learning=learning)
    pays = payoffs(np.random.default_rng(12), ls.names, len(stream))
    for i, (m, p) in enumerate(zip(stream, pays, strict=True)):
        ls.step(m, p)
        if i % 100 == 99:
            ls.check_rules(f"decision {i}")
        if i % 401 == 400:  # an episode ends: the lists are emptied
            ls.py.reset()
            ls.fw.reset()
            assert all(ls.fw.messages(n) == [] for n in ls.internal)
    assert ls.posted > 100 and ls.read > 100, (ls.posted, ls.read)
    if learning:
        ls.covered()
        runs = {n: ls.fw.ga_runs(n) for n in ls.names}
        assert runs == {n: ls.py.learners[n].n_ga for n in ls.names}
        assert (min(runs.values()) > 0) if ga else not any(runs.values()), runs
        if ga:
            assert ls.gone > 0  # the GA replaced a poster: its message was paid to nobody


@pytest.mark.parametrize("learning", [False, True])
def test_tinbergen_leaves_with_message_lists_agree(learning):
    """three-tinbergen trained with message lists of 8 (its three leaves' lists), the
    robot's hunger level given: motors, strengths and messages after every decision and
    payoff, rules at the end."""
    from animat.runner import run_episode

    res = run_episode("three-tinbergen", cycles=300, seed=3,
                      overrides=["lcs.message_list_size=8"], progress=False)  # fmt: skip
    blob = pack_ruleset(res.ruleset)
    ls = Messages(blob, 4, learning=learning)
    assert len(ls.internal) == 3
    rng = np.random.default_rng(5)
    stream = random_stream(np.random.default_rng(1), 1000)
    pays = payoffs(np.random.default_rng(2), ls.names, len(stream))
    for m, p in zip(stream, pays, strict=True):
        ls.step({**m, "hunger": int(rng.integers(4))}, p)
    ls.check_rules("end")
    assert ls.posted > 100 and ls.read > 100, (ls.posted, ls.read)


VARIANTS = [
    {"payment": "action_set", "env_chain": True},
    {"effector_choice": "roulette", "bid_noise": 0.0},
    {"env_chain": True, "life_tax": 0.01, "bid_tax": 0.02, "bid_specificity": 0.7},
    {"ga_replace": 12, "ga_period": 3, "p_mutation": 0.3, "p_crossover": 1.0},
    {"ga_replace": 6, "ga_period": 2, "crowding_factor": 3, "crowding_subpop": 4,
     "p_negation": 0.4, "p_mutation": 0.2},
    {"message_list_size": 2, "env_chain": True},
    {"message_list_size": 5, "payment": "action_set", "effector_choice": "roulette"},
]  # fmt: skip


@pytest.mark.parametrize("variant", range(len(VARIANTS)))
def test_config_choices_with_message_lists_agree(variant):
    """payment, effector choice, env_chain along a list, taxes, the GA's sources and tags
    (mutation and crossover rates, crowding, negation), shorter lists."""
    system = ["hierarchical", "switch", "monolithic-pass"][variant % 3]
    blob = with_config(learnable(system), **VARIANTS[variant])
    stream = random_stream(np.random.default_rng(60 + variant), 500)
    ls = Messages(blob, variant)
    pays = payoffs(np.random.default_rng(variant), ls.names, len(stream))
    for m, p in zip(stream, pays, strict=True):
        ls.step(m, p)
    ls.check_rules("end")
    ls.covered()
    assert ls.posted > 0


# ---- generated configs and streams ---------------------------------------------------------

configs = st.builds(
    LCSConfig,
    population_size=st.integers(12, 60),
    message_list_size=st.integers(2, 8),
    internal_messages=st.just(True),
    pass_through=st.booleans(),
    n_conditions=st.integers(1, 2),
    p_internal=st.sampled_from([0.0, 0.3, 0.5, 0.9, 1.0]),
    ga_replace=st.integers(0, 10),
    ga_period=st.integers(1, 12),
    p_crossover=st.sampled_from([0.0, 0.8, 1.0]),
    p_mutation=st.sampled_from([0.0, 0.05, 0.3]),
    crowding_factor=st.integers(0, 2),
    crowding_subpop=st.integers(1, 4),
    bid_coefficient=st.sampled_from([0.05, 0.1, 0.5]),
    bid_specificity=st.sampled_from([0.0, 0.5]),
    bid_noise=st.sampled_from([0.0, 0.05, 0.5]),
    bid_tax=st.sampled_from([0.0, 0.01]),
    life_tax=st.sampled_from([0.0, 0.005]),
    payment=st.sampled_from(["winner", "action_set"]),
    effector_choice=st.sampled_from(["max", "roulette"]),
    env_chain=st.booleans(),
    p_negation=st.sampled_from([0.0, 0.3]),
    p_wildcard=st.sampled_from([0.3, 0.6, 0.9]),
    cover_wildcard=st.sampled_from([0.0, 0.33, 1.0]),
    cover_threshold=st.sampled_from([0.0, 0.5, 2.0]),
    min_strength=st.sampled_from([0.01, 0.4]),
    max_strength=st.sampled_from([150.0, 10000.0]),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    arch=st.sampled_from(["monolithic", "vectorial", "hierarchical", "switch"]),
    n_modules=st.integers(1, 3),
    cfg=configs,
    seed=st.integers(0, 2**64 - 1),
    stream=reward_streams,
    learning=st.sampled_from([True, True, False]),
    resets=st.integers(0, 2**16 - 1),
)
def test_hypothesis_message_list_configs_and_streams_agree(
    arch, n_modules, cfg, seed, stream, learning, resets
):
    """Generated configs (message_list_size 2..8, pass-through on and off, one or two
    conditions, p_internal from none to all, every other strength option, the GA's
    included), rule sets, message and payoff streams, frozen or learning, resets at
    generated points; motors, strengths and messages after every decision and payoff,
    rules at the end."""
    if arch == "monolithic":
        n_modules = 1  # condition bits = action bits: one 4-bit input
    elif arch == "hierarchical":
        n_modules = 2  # the coordinator's 4 condition bits (2 per module) act with 4
    elif arch == "switch":
        n_modules = max(n_modules, 2)
    blob = _fresh_ruleset(arch, n_modules, cfg, seed & 0xFFFF)
    ls = Messages(blob, seed, learning=learning)
    assert ls.internal
    for k, (messages, pay, pick) in enumerate(stream):
        if pay is not None and pick:
            chosen = [nm for j, nm in enumerate(ls.names) if pick >> (j % 8) & 1]
            pay = {nm: float(pay) for nm in chosen} or float(pay)
        ls.step(messages, None if pay is None else pay)
        if resets >> (k % 16) & 1 and k % 7 == 3:
            ls.py.reset()
            ls.fw.reset()
            ls.check_messages(f"reset {k}")
    if learning:
        ls.covered()
    ls.check_rules("end")


# ---- limits ----------------------------------------------------------------------------------


def test_a_list_beyond_afw_max_messages_is_refused_by_the_build_only(tmp_path):
    """message_list_size 9 exceeds the default AFW_MAX_MESSAGES (8): the firmware refuses
    it (unsupported_architecture, naming the option), the Python reference runs it, and a
    build with -DAFW_MAX_MESSAGES=16 runs it as Python does."""
    library()
    blob = with_config(learnable("monolithic"), message_list_size=9)
    rs = unpack_ruleset(blob)
    with pytest.raises(UnsupportedOnboard, match="AFW_MAX_MESSAGES"):
        FirmwareController(rs, 0)
    build = tmp_path / "m16"
    proc = _run(["make", "-s", "-C", str(FW), "host", f"B={build}",
                 "DEFS=-DAFW_MAX_MESSAGES=16"], "", timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    ls = Messages(blob, 3, library_path=str(build / "libanimat_fw.so"))
    stream = random_stream(np.random.default_rng(8), 400)
    for m, p in zip(stream, payoffs(np.random.default_rng(9), ls.names, 400), strict=True):
        ls.step(m, p)
    assert ls.longest == 8  # beyond the default build's AFW_MAX_MESSAGES - 1 pending


# ---- other builds, the host program ----------------------------------------------------------


def test_the_frozen_build_reads_the_list_from_the_image_records(tmp_path):
    """`make host LEARN=` (no AFW_LEARNING): the records are read in place from the image,
    the pending messages kept per module; the same motors and messages as Python, and the
    host program prints the lines of `animat decide`."""
    build = tmp_path / "frozen"
    proc = _run(["make", "-s", "-C", str(FW), "host", "LEARN=", f"B={build}"], "", timeout=600)
    assert proc.returncode == 0, proc.stderr
    for k, system in enumerate(SYSTEMS):
        blob = trained(system)
        ls = Messages(blob, k, learning=False, library_path=str(build / "libanimat_fw.so"))
        assert not ls.keeps_posters  # no AFW_LEARNING: the records read in place
        for i, m in enumerate(random_stream(np.random.default_rng(k), 600)):
            ls.step(m, 1.0)
            if i == 300:
                ls.py.reset()
                ls.fw.reset()
        assert ls.posted > 100 and ls.read > 50
        path = tmp_path / f"{system}.bin"
        path.write_bytes(blob)
        names = list(unpack_ruleset(blob)["modules"])
        text = _reward_lines(random_stream(np.random.default_rng(3), 500), names,
                             np.random.default_rng(4))  # fmt: skip
        host = _run([str(build / "animat_fw_host"), "--seed", "5", str(path)], text)
        ref = _run([sys.executable, "-m", "animat", "decide", "--seed", "5", str(path)], text)
        assert host.returncode == 0 and ref.returncode == 0, (host.stderr, ref.stderr)
        assert host.stdout == ref.stdout and len(host.stdout.splitlines()) == 500


@pytest.mark.parametrize("system", ["monolithic", "hierarchical+ga", "switch+ga"])
def test_host_program_and_animat_decide_print_the_same_lines(system, tmp_path):
    """`animat_fw_host [--learn]` and `animat decide [--learn]` on a message-list rule set:
    the same motor lines, learning (the GA on for two) and frozen."""
    blob = trained(system[:-3]) if system.endswith("+ga") else learnable(system)
    host_and_decide_agree(blob, tmp_path, 1500, stream_seed=6, seed=8)


def test_sanitised_build_runs_message_lists_as_python(tmp_path):
    """The host program under AddressSanitizer and UBSan, learning with the GA (crowding
    for one) and frozen: the Python reference's lines and no report."""
    host = sanitised_host()
    env = {**os.environ, "ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}  # fmt: skip
    for k, system in enumerate(SYSTEMS):
        blob = with_config(trained(system), env_chain=True, payment="action_set", ga_period=5,
                           crowding_factor=2 * (k % 2))  # fmt: skip
        path = tmp_path / f"{system}.bin"
        path.write_bytes(blob)
        names = list(unpack_ruleset(blob)["modules"])
        text = _reward_lines(random_stream(np.random.default_rng(9), 500), names,
                             np.random.default_rng(10))  # fmt: skip
        for learn in (["--learn"], []):
            proc = _run([host, *learn, "--seed", "2", str(path)], text, env=env)
            assert proc.returncode == 0, proc.stderr
            ref = _run([sys.executable, "-m", "animat", "decide", *learn, "--seed", "2",
                        str(path)], text)  # fmt: skip
            assert ref.returncode == 0, ref.stderr
            assert proc.stdout == ref.stdout


@pytest.mark.slow
def test_a_million_message_list_lockstep_decisions():
    """10**6 decisions with message lists, learning (the GA on and off) and frozen, every
    payoff shape: motors compared at every decision, strengths, messages every 1000 and
    rules at the end of each run."""
    total = 0
    for k, system in enumerate(SYSTEMS):
        for part in range(5):
            blob = learnable(system) if part % 2 else trained(system)
            stream = random_stream(np.random.default_rng(700 + 10 * k + part), 50_000)
            ls = Messages(blob, 100 * k + part, learning=part != 4)
            pays = payoffs(np.random.default_rng(part), ls.names, len(stream))
            for i, (m, p) in enumerate(zip(stream, pays, strict=True)):
                ls.step(m, p, check=i % 1000 == 999)
            ls.check_strengths("end")
            ls.check_messages("end")
            ls.check_rules("end")
            if part != 4:
                ls.covered()
            total += len(stream)
    assert total >= 1_000_000


# ---- the Cortex-M4 ----------------------------------------------------------------------------


@pytest.mark.firmware
@pytest.mark.skipif(ARM is None, reason="needs arm-none-eabi-gcc: apt-get install "
                    "gcc-arm-none-eabi libnewlib-arm-none-eabi")  # fmt: skip
def test_cortex_m4_builds_with_message_lists(tmp_path):
    """Three-switch trained with message lists of 8 (four modules with internal messages):
    the frozen firmware fits 16 KiB of RAM and 64 KiB of flash; learning with the GA it
    fits the flash, and the list's storage (AFW_MAX_MESSAGES - 1 pending messages per
    module, with their posters) is what it adds over a build without lists."""
    image = tmp_path / "rules.bin"
    image.write_bytes(trained("switch"))
    sized = [d for d in M4_LEARN if "MAX_MESSAGES" not in d]
    frozen = _m4_sizes(image, sized[:1], tmp_path / "frozen")
    frozen1 = _m4_sizes(image, sized[:1] + ["-DAFW_MAX_MESSAGES=1"], tmp_path / "frozen1")
    ga = _m4_sizes(image, sized + M4_GA, tmp_path / "ga")
    ga1 = _m4_sizes(image, sized + M4_GA + ["-DAFW_MAX_MESSAGES=1"], tmp_path / "ga1")
    assert frozen["text"] + frozen["data"] <= 64 * 1024, frozen
    assert frozen["data"] + frozen["bss"] <= 16 * 1024, frozen
    assert ga["text"] + ga["data"] <= 64 * 1024, ga
    # 9 modules x 7 pending messages: 8 bytes each frozen, 12 learning (the poster too; the
    # posters' 28 bytes padded to 32 in the module's record)
    assert frozen["runtime"] - frozen1["runtime"] == 9 * 7 * 8, (frozen, frozen1)
    assert ga["runtime"] - ga1["runtime"] == 9 * (7 * 8 + 32), (ga, ga1)


@pytest.mark.firmware
@pytest.mark.skipif(ARM is None or QEMU is None, reason="needs arm-none-eabi-gcc and "
                    "qemu-system-arm: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi "
                    "qemu-system-arm")  # fmt: skip
def test_message_lists_lockstep_under_qemu_on_a_cortex_m4(tmp_path):
    """The host program built for a Cortex-M4 with AFW_LEARNING and AFW_GA (software double)
    on QEMU's mps2-an386: animat decide's lines for three-switch with message lists,
    learning (with its GA) and frozen."""
    build = tmp_path / "m4"
    proc = _run(["make", "-s", "-C", str(FW), "qemu", f"B={build}",
                 f"DEFS={' '.join(M4_LEARN[:4] + M4_GA)}"], "", timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    elf = str(build / "m4" / "animat_fw_host.elf")
    blob = trained("switch")
    path = tmp_path / "switch.bin"
    path.write_bytes(blob)
    names = list(unpack_ruleset(blob)["modules"])
    text = _reward_lines(random_stream(np.random.default_rng(70), 1000), names,
                         np.random.default_rng(71))  # fmt: skip
    for learn in (["--learn"], []):
        args = "".join(f"arg={a}," for a in learn)
        cmd = [QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
               "-semihosting-config",
               f"enable=on,target=native,arg=animat_fw_host,{args}arg=--seed,arg=4,arg={path}",
               "-kernel", elf]  # fmt: skip
        got = _run(cmd, text, timeout=300)
        assert got.returncode == 0, got.stderr
        ref = _run([sys.executable, "-m", "animat", "decide", *learn, "--seed", "4", str(path)],
                   text)  # fmt: skip
        assert ref.returncode == 0, ref.stderr
        assert got.stdout == ref.stdout and len(got.stdout.split()) == 1000


# ---- a refined rule set read back ---------------------------------------------------------------


def test_hil_firmware_learning_pull_keeps_the_message_list(tmp_path):
    """`animat hil light-circle --ruleset R --learning --pull OUT` with R trained with a
    message list of 8: the C engine (--firmware) and the Python node's engine pull the same
    JSON; its rules still read internal messages ('@') and post them ('=>'), and it loads."""
    import json

    from animat.hil import run_hil

    library()
    rs = unpack_ruleset(learnable("monolithic"))
    src = tmp_path / "rules.json"
    src.write_text(json.dumps(rs))
    for engine in ("python", "firmware"):
        run_hil("light-circle", cycles=150, seed=2, ruleset=str(src), learning=True,
                pull=tmp_path / f"{engine}.json", progress=False,
                firmware=engine == "firmware")  # fmt: skip
    py, fw = (tmp_path / "python.json").read_bytes(), (tmp_path / "firmware.json").read_bytes()
    assert py == fw
    pulled = json.loads(fw)
    mod = pulled["modules"]["lcs"]
    assert mod["config"]["message_list_size"] == 8
    rules = [c["rule"] for c in mod["classifiers"]]
    assert any("@" in r for r in rules) and any("=>" in r for r in rules)
    assert [c["strength"] for c in mod["classifiers"]] != [
        c["strength"] for c in rs["modules"]["lcs"]["classifiers"]
    ]
    onboard_controller(pulled, 0)  # it loads, and runs onboard
