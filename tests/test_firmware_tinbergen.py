"""The C99 firmware runs ``tinbergen`` rule sets (Tinbergen's instinct centers) bit for bit.

A frozen (or, with the host build's ``AFW_LEARNING``, learning) tinbergen rule set in the
compiled runtime (``firmware/src/afw_tinbergen.c``, through :mod:`sim2real.firmware`) makes
the Python onboard controller's (:func:`sim2real.firmware.onboard_controller`) decisions:
the same motor messages, the same proposals (leaves' and acted centers'), the same learners
acting, the same leaf in control and the same state of the shared generator after every
decision, on streams of random messages with the robot's ``hunger`` level (the motivation
message, ``afw_decide_ext``). The runtime block carries the hierarchy in its tinbergen
section (:func:`sim2real.packing.tinbergen_section`); the other architectures' blocks are
what they were.
"""

from __future__ import annotations

import functools
import struct
import subprocess

import numpy as np
import pytest
from test_firmware import (
    ARM,
    FW,
    QEMU,
    SYSTEMS,
    _Frame,
    _make,
    _python_reason,
    _run,
    _with_crc,
    library,
    random_stream,
    trained,
)

from contract import MODALITY_WIDTHS
from controllers.learner import DEFAULT_KIND
from sim2real.firmware import FirmwareController, onboard_controller
from sim2real.packing import (
    ARCH_CODES,
    BLOCK_HEAD,
    KIND_CODES,
    NO_ARCH,
    TINBERGEN_CENTER,
    TINBERGEN_DOMAIN,
    TINBERGEN_HEAD,
    config_numbers,
    pack_ruleset,
    runtime_block,
    unpack_ruleset,
)

#: Short-trained tinbergen rule sets: preset, cycles, overrides. ``three-grown``'s
#: hierarchy grew by association (a window of 50 cycles; three-tinbergen's own window of
#: 500 grows none this early), to three levels: a center over all three leaves on top
#: (``light+food+preda``: a grown name is cut to the binary's 16-character module names).
TINBERGEN = {
    "three-grown": ("three-tinbergen", 400, ["arch.associate=50"]),
    "three": ("three-tinbergen", 300, []),
    "four": ("four-tinbergen", 400, []),
    "four-accuracy": ("four-tinbergen", 400, ["lcs.kind=accuracy", "coordinator.kind=accuracy"]),
    # a candidate module (the predator, to appear at cycle 20,000) still in the rule set
    "novel": ("novel-tinbergen", 300, []),
    # both competitions whatever the presets choose: the previous cycle's inhibition, and
    # three rounds within the cycle
    "four-settle0": ("four-tinbergen", 400, ["arch.settle=0"]),
    "four-settle3": ("four-tinbergen", 400, ["arch.settle=3"]),
    # extendibility on messages: the light leaf split (a domain each), accuracy learners
    "moved": ("moved-tinbergen", 700, ["light.switch_cycle=400", "arch.novelty=150"]),
}


@functools.cache
def tinbergen(system: str) -> bytes:
    """A short-trained tinbergen rule set's binary (the loaded one no longer grows)."""
    from animat.runner import run_episode

    preset, cycles, sets = TINBERGEN[system]
    res = run_episode(preset, cycles=cycles, seed=3, overrides=sets, progress=False)
    if system == "three-grown":
        grown = [c for c in res.metrics["centers"] if c["created_at"] > 0]
        assert len(grown) >= 3 and grown[-1]["name"] == "light+food+preda", grown
        assert grown[-1]["level"] == 3, grown
    if system == "moved":
        assert "light'" in res.ruleset["layout"]["params"]["domains"], res.metrics["centers"]
    return pack_ruleset(res.ruleset)


def hunger_stream(rng: np.random.Generator, n: int, bits: int = 2) -> list[dict[str, int]]:
    """test_firmware's random messages with the robot's hunger level (``bits`` wide)."""
    stream = random_stream(rng, n)
    for m in stream:
        m["hunger"] = int(rng.integers(1 << bits))
    return stream


class Lockstep:
    """The firmware and the Python onboard controller on one rule set, stepped together."""

    def __init__(self, blob: bytes, seed: int, learning: bool = False):
        library()
        rs = unpack_ruleset(blob)
        self.names = list(rs["modules"])
        self.py = onboard_controller(rs, seed, learning)
        self.rng = next(iter(self.py.learners.values())).rng  # the shared OnboardRandom
        self.fw = FirmwareController(rs, seed)
        self.fw.learning = learning
        self.centers_acted = 0

    def step(self, messages: dict[str, int], where) -> int:
        d = self.py.decide(messages)
        motor = self.fw.decide(messages).motor
        props, acted, in_control = self.fw.last()
        assert motor == d.motor, where
        assert props == {n: p.motor for n, p in d.proposals.items()}, where
        assert acted == set(d.acted), where
        assert in_control == d.in_control, where
        assert self.fw.rng_state() == self.rng.state, where
        self.centers_acted += any(n in acted for n in self.names[len(self.py.specs) :])
        return motor

    def reward(self, payoff) -> None:
        self.py.reward(payoff)
        self.fw.reward(payoff)

    def reset(self) -> None:
        self.py.reset()
        self.fw.reset()

    def check_strengths(self, where) -> None:
        for n in self.names:
            assert np.array_equal(self.fw.strengths(n), self.py.learners[n].strength), (n, where)


# ---- (a) lockstep, frozen ---------------------------------------------------------------


@pytest.mark.parametrize("system", list(TINBERGEN))
def test_tinbergen_decides_as_python_bit_for_bit(system):
    blob = tinbergen(system)
    for seed in (0, 2**64 - 1):
        ls = Lockstep(blob, seed)
        stream = hunger_stream(np.random.default_rng(seed % 97), 2500)
        centers = list(ls.py.centers)
        motors = [ls.step(m, (system, seed, k)) for k, m in enumerate(stream)]
        assert len(set(motors)) > 4
        # loaded, it grows nothing (no Growth), association window or candidates alike
        assert list(ls.py.centers) == centers and len(ls.py.specs) == len(ls.py.learners) - len(
            centers
        )
        if system != "three":  # three-tinbergen trained from none has no centers yet
            assert ls.centers_acted > 100, "the centers must take part"


def test_a_grown_hierarchy_has_centers_on_two_levels_and_they_send_signals():
    """four-tinbergen's given hierarchy has a center on level 3 (``drive``), whose codes
    excite or inhibit the level-2 centers; the grown one of three-tinbergen has two
    centers of level 2 sharing a leaf (the predator, with two parents) and one of level 3
    over them."""
    for system, n in (("four", 3), ("three-grown", 3)):
        rs = unpack_ruleset(tinbergen(system))
        ctrl = onboard_controller(rs)
        assert ctrl.top == 3 and len(ctrl.centers) == n
        assert struct.unpack_from("<B", runtime_block(rs), 4)[0] == ARCH_CODES["tinbergen"] == 4


def test_episode_reset_and_a_fresh_seed_forget_the_activations():
    """afw_reset (Tinbergen.reset: no activation, nothing released) and afw_seed."""
    ls = Lockstep(tinbergen("four"), 7)
    stream = hunger_stream(np.random.default_rng(3), 900)
    for k, m in enumerate(stream):
        if k % 100 == 50:
            ls.reset()
        ls.step(m, k)


def test_the_hunger_message_is_read_and_checked_as_python_reads_it():
    """hunger drives the food leaf's motivation: the decisions differ with it; missing or
    too wide it is refused by both, and nothing is stepped or drawn."""
    blob = tinbergen("four")
    stream = hunger_stream(np.random.default_rng(5), 400)
    ls = Lockstep(blob, 1)
    for k, m in enumerate(stream):
        ls.step(m, k)
    full = [dict(m, hunger=3) for m in stream]
    none = [dict(m, hunger=0) for m in stream]
    a, b = FirmwareController(unpack_ruleset(blob), 1), FirmwareController(unpack_ruleset(blob), 1)
    assert [a.decide(m).motor for m in full] != [b.decide(m).motor for m in none]
    fw = FirmwareController(unpack_ruleset(blob), 1)
    py = onboard_controller(unpack_ruleset(blob), 1)
    before = fw.rng_state()
    for bad in ({k: v for k, v in stream[0].items() if k != "hunger"}, dict(stream[0], hunger=4)):
        with pytest.raises(ValueError):
            py.decide(bad)
        with pytest.raises(ValueError):
            fw.decide(bad)
        assert fw.rng_state() == before


# ---- (e) lockstep, learning ------------------------------------------------------------


@pytest.mark.parametrize("system", ["three-grown", "four", "four-settle0", "four-settle3"])
def test_tinbergen_learns_as_python_bit_for_bit(system):
    """Learning on (the strength kind, the GA included): payoffs for all learners that
    acted, per learner (rewards="modules"), episode resets; motors, proposals and the
    generator after every decision, every learner's strengths after every payoff."""
    ls = Lockstep(tinbergen(system), 11, learning=True)
    rng = np.random.default_rng(4)
    for k, m in enumerate(hunger_stream(np.random.default_rng(12), 3000)):
        ls.step(m, k)
        if k % 3 == 0:
            ls.reward(float(rng.normal()))
        elif k % 3 == 1:
            ls.reward({n: float(rng.normal()) for n in ls.names if rng.random() < 0.5})
        if k % 3 != 2:
            ls.check_strengths(k)
        if k % 700 == 699:
            ls.reset()
    assert sum(ls.fw.ga_runs(n) for n in ls.names) > 0, "the GA must run"


# ---- (b) the runtime block --------------------------------------------------------------


def _old_block(rs: dict) -> bytes:
    """The runtime block as it was before tinbergen had a code, for the other
    architectures: head, layout records, parameter records, padding (written out here)."""
    from controllers.architectures import EXCITATION_LEVELS, from_dict

    ctrl = from_dict(rs, np.random.default_rng(0))
    names = list(rs["modules"])
    coord = ctrl.coordinator_name
    levels = ctrl.params.get("excitation_levels", EXCITATION_LEVELS)
    out = bytearray(struct.pack("<IBBBBd4d", 0, ARCH_CODES[ctrl.architecture],
                                names.index(coord) if coord else 0xFF, len(ctrl.specs), 0,
                                float(ctrl.params.get("stay_below", 0.0)), *levels))  # fmt: skip
    for spec in ctrl.specs:
        rec = bytes([names.index(spec.name), len(spec.inputs)])
        for modality, bits in spec.inputs:
            rec += bytes([list(MODALITY_WIDTHS).index(modality), bits])
        out += rec.ljust(16, b"\0")
    for n in names:
        kind = rs["modules"][n].get("kind", DEFAULT_KIND)
        nums = config_numbers(kind, ctrl.learners[n].config)
        out += struct.pack(f"<BB6x{len(nums)}d", KIND_CODES[kind], len(nums), *nums)
    out += b"\0" * (-len(out) % 8)
    struct.pack_into("<I", out, 0, len(out))
    return bytes(out)


@pytest.mark.parametrize("system", list(SYSTEMS))
def test_the_other_architectures_blocks_are_unchanged(system):
    rs = unpack_ruleset(trained(system))
    assert runtime_block(rs) == _old_block(rs)


def _block_at(blob: bytes) -> int:
    """Where the runtime block starts: after the last table."""
    n = struct.unpack_from("<H", blob, 32)[0]
    ends = [struct.unpack_from("<II", blob, 40 + 40 * k + 32) for k in range(n)]
    return max(off + size for off, size in ends)


def _section_at(rs: dict) -> int:
    """Where the tinbergen section starts in the block: after the parameter records."""
    b = runtime_block(rs)
    pos = BLOCK_HEAD + 16 * b[6]
    for _ in rs["modules"]:
        pos += 8 + 8 * b[pos + 1]
    return pos


@pytest.mark.parametrize("system", list(TINBERGEN))
def test_tinbergen_block_round_trip_and_layout(system):
    """bin -> json -> bin is the same bytes; the block's head has code 4, no coordinator,
    the leaves; its section the counts, parameters, centers and motivations."""
    blob = tinbergen(system)
    rs = unpack_ruleset(blob)
    assert pack_ruleset(rs) == blob
    block = runtime_block(rs)
    at = _block_at(blob)
    assert blob[at : at + len(block)] == block and len(block) % 8 == 0
    ctrl = onboard_controller(rs)
    assert block[4:7] == bytes([4, 0xFF, len(ctrl.specs)])
    assert struct.unpack_from("<4d", block, 16) == (0.0,) * 4
    s = _section_at(rs)
    size, n_c, n_m, top, settle = struct.unpack_from("<IBBBB", block, s)
    assert (n_c, n_m, top) == (len(ctrl.centers), len(ctrl.motivations), ctrl.top)
    assert settle == ctrl.settle == (0 if system == "four-settle0" else 3)  # presets: 3
    n_d = len(ctrl.domains)
    assert n_d == (2 if system == "moved" else 0)
    want = TINBERGEN_HEAD + TINBERGEN_CENTER * n_c + 8 * n_m + TINBERGEN_DOMAIN * n_d
    assert size == want == len(block) - s
    params = struct.unpack_from("<11d", block, s + 8)
    assert params == (ctrl.threshold, ctrl.hysteresis, ctrl.inhibition, ctrl.stimulus_gain,
                      ctrl.motivation_gain, ctrl.parent_gain, *ctrl.parent_levels,
                      ctrl.stay_below)  # fmt: skip
    leaves = [sp.name for sp in ctrl.specs]
    names = list(rs["modules"])
    for k, c in enumerate(ctrl.centers):
        r = block[s + TINBERGEN_HEAD + 16 * k : s + TINBERGEN_HEAD + 16 * (k + 1)]
        assert r[0] == names.index(c.name) and r[1] == c.level and r[2] == len(c.children)
        field = struct.unpack_from("<I", r, 4)[0]
        assert field == sum(1 << leaves.index(x) for x in ctrl.field[c.name])
        order = [*leaves, *(x.name for x in ctrl.centers)]
        assert list(r[8 : 8 + len(c.children)]) == [order.index(x) for x in c.children]
    m = block[s + TINBERGEN_HEAD + 16 * n_c :]
    assert m[:3] == bytes([leaves.index("food"), 0, 2]), "food's motivation: hunger, 2 bits"
    d = m[8 * n_m :]
    for k, leaf in enumerate(x for x in leaves if x in ctrl.domains):  # leaf order
        index, bits, mask = struct.unpack_from("<BB2xI", d, 8 * k)
        assert (index, bits) == (leaves.index(leaf), 4)
        assert mask == sum(1 << v for v in ctrl.domains[leaf])


def _c_takes_domains(records: bytes, layout: list[dict]) -> bool:
    """What the runtime's checks of the domain records accept (afw_image.c)."""
    inputs = [[tuple(i) for i in m["inputs"]] for m in layout]
    masks: dict[int, int] = {}
    split: set[int] = set()
    sources: set[int] = set()
    last = -1
    for k in range(0, len(records), 8):
        leaf, bits, src, zero, mask = struct.unpack_from("<BBBBI", records, k)
        if leaf >= len(layout) or leaf <= last or bits != inputs[leaf][0][1] or zero:
            return False
        if mask == 0 or mask & 1 or mask >> (1 << bits):
            return False
        if src != 0xFF:
            if src >= leaf or src not in masks or src in split or src in sources:
                return False
            if inputs[src] != inputs[leaf] or masks[src] & mask:
                return False
            split.add(leaf)
            sources.add(src)
        masks[leaf], last = mask, leaf
    return True


def test_a_bad_domain_record_is_refused_by_python_and_c():
    """The leaves' domains and the leaf split off the light (extendibility on messages), in
    the section's last records: any byte changed, Python refuses the block (it is not the
    rule set's); the runtime refuses a record that names no leaf or leaves leaf order, a
    width that is not the leaf's stimulus field, non-zero padding, a mask with bit 0 or
    bits above the field's 15 values, and a split leaf whose source is not an earlier leaf
    with a domain, reads other inputs or shares a value with it; it takes any other change
    (a valid hierarchy, Python's to catch)."""
    from test_firmware import Firmware

    blob = tinbergen("moved")
    rs = unpack_ruleset(blob)
    layout = rs["layout"]["modules"]
    s = _block_at(blob) + _section_at(rs)
    n_c, n_m = blob[s + 4], blob[s + 5]
    first = s + TINBERGEN_HEAD + TINBERGEN_CENTER * n_c + 8 * n_m
    assert Firmware(blob).reason == "ok" and _c_takes_domains(blob[first : first + 16], layout)
    assert blob[first + 10] == 0  # light' was split off leaf 0, the light
    takes = 0
    for pos in range(first, first + 16):
        for flip in (0x01, 0x02, 0x10, 0x80):
            b = bytearray(blob)
            b[pos] ^= flip
            bad = _with_crc(b)
            assert _python_reason(bad) == "bad_layout", (pos - first, flip)
            valid = _c_takes_domains(bytes(b[first : first + 16]), layout)
            assert (Firmware(bad).reason == "ok") == valid, (pos - first, flip)
            takes += valid
    assert 0 < takes < 48


def test_a_block_that_disagrees_with_its_rule_set_is_refused_by_python_and_c():
    """Any byte of the tinbergen section changed (CRC fixed up): Python's reader recomputes
    the block and refuses it (bad_layout). The runtime, which reads no JSON, refuses
    (bad_layout) every change of the section's structure: its size, counts, top level,
    the centers' records (table, level, children, field: each must follow from the
    children) and a motivation's message code and padding; of the f64 parameters, of the
    rounds of competition (byte 7, at most 20) and of
    which leaf a motivation drives and its width it checks the ranges only, as of the
    parameter records (a change within them is Python's to catch)."""
    from test_firmware import Firmware

    blob = tinbergen("four")
    rs = unpack_ruleset(blob)
    s = _block_at(blob) + _section_at(rs)
    end = _block_at(blob) + len(runtime_block(rs))
    n_c = blob[s + 4]
    motivations = s + TINBERGEN_HEAD + TINBERGEN_CENTER * n_c
    for pos in range(s, end):
        flip = 0x01 if pos % 2 else 0x40
        b = bytearray(blob)
        b[pos] ^= flip
        bad = _with_crc(b)
        assert _python_reason(bad) == "bad_layout", pos - s
        in_motivations = pos >= motivations and (pos - motivations) % 8 not in (0, 2)
        if pos == s + 7:  # settle: a parameter, checked for its range (at most 20 rounds)
            assert (Firmware(bad).reason == "bad_layout") == (b[pos] > 20), b[pos]
        elif pos < s + 8 or s + TINBERGEN_HEAD <= pos < motivations or in_motivations:
            assert Firmware(bad).reason == "bad_layout", (pos - s, flip)


# ---- (c) refusals: what does not fit the compile-time sizes, or no architecture -----------


def _grow(rs: dict, n_leaves: int) -> dict:
    """four-tinbergen's rule set with leaves added (copies of ``light``, reading ``us``)."""
    import copy

    rs = copy.deepcopy(rs)
    spec = next(m for m in rs["layout"]["modules"] if m["name"] == "light")
    for k in range(n_leaves):
        name = f"extra{k}"
        rs["layout"]["modules"].append(dict(spec, name=name, inputs=[["us", 4]]))
        rs["modules"][name] = copy.deepcopy(rs["modules"]["light"])
    return rs


def test_more_tables_than_the_runtime_holds_are_refused_as_bad_layout():
    """AFW_MAX_MODULES (9) tables: four-tinbergen has 7 (4 leaves, 3 centers); three more
    leaves make 10, which Python packs and runs and the runtime refuses (bad_layout, the
    existing reason for more tables than it holds)."""
    from test_firmware import Firmware

    library()
    rs = unpack_ruleset(tinbergen("four"))
    fits = pack_ruleset(_grow(rs, 2))
    assert Firmware(fits).reason == "ok"
    too_many = pack_ruleset(_grow(rs, 3))
    assert _python_reason(too_many) == "ok"
    assert Firmware(too_many).reason == "bad_layout"


def test_a_motivation_no_robot_sends_has_no_architecture_code():
    """A motivation that reads a message other than hunger: NO_ARCH (the Python node's
    controller runs it; the runtime refuses it, unsupported_architecture)."""
    from test_firmware import Firmware

    rs = unpack_ruleset(tinbergen("four"))
    rs["layout"]["params"]["motivations"] = {"food": ["thirst", 2]}
    blob = pack_ruleset(rs)
    assert runtime_block(unpack_ruleset(blob))[4] == NO_ARCH
    assert Firmware(blob).reason == "unsupported_architecture"
    with pytest.raises(ValueError, match="unsupported_architecture"):
        FirmwareController(unpack_ruleset(blob))


def test_the_python_nodes_runtime_runs_tinbergen_with_either_engine():
    """OnboardRuntime(engine="firmware") builds a tinbergen rule set (it refused it
    before) and decides as engine "python"."""
    from sim2real.onboard import OnboardRuntime

    library()
    rs = unpack_ruleset(tinbergen("three-grown"))
    stream = hunger_stream(np.random.default_rng(8), 300)
    motors = {}
    for engine in ("python", "firmware"):
        rt = OnboardRuntime(engine=engine)
        rt.install(rs, rt.build(rs), crc=1)
        rt.control(True, False, 3)
        motors[engine] = [rt.decide(k, m).motor for k, m in enumerate(stream)]
    assert motors["firmware"] == motors["python"]


def test_host_program_reads_hunger_as_animat_decide_does(tmp_path):
    """firmware/build/animat_fw_host and `animat decide` on lines with hunger=BITS."""
    import sys

    _make("host")
    blob = tinbergen("four")
    path = tmp_path / "rules.bin"
    path.write_bytes(blob)
    text = _hunger_lines(hunger_stream(np.random.default_rng(9), 500))
    host = _run([str(FW / "build" / "animat_fw_host"), "--seed", "2", str(path)], text)
    ref = _run([sys.executable, "-m", "animat", "decide", "--seed", "2", str(path)], text)
    assert host.returncode == 0 and ref.returncode == 0, host.stderr + ref.stderr
    assert host.stdout == ref.stdout and len(host.stdout.split()) == 500
    first = hunger_stream(np.random.default_rng(9), 1)[0]
    lacking = " ".join(
        f"{n}={v:0{MODALITY_WIDTHS[n]}b}" for n, v in first.items() if n in MODALITY_WIDTHS
    )
    got = _run([str(FW / "build" / "animat_fw_host"), str(path)], lacking + "\n")
    assert got.returncode == 2 and "hunger" in got.stderr, got.stderr


def _hunger_lines(stream: list[dict[str, int]]) -> str:
    out = []
    for m in stream:
        toks = [f"{n}={v:0{MODALITY_WIDTHS[n]}b}" for n, v in m.items() if n != "hunger"]
        toks.append(f"hunger={m['hunger']:02b}")
        out.append(" ".join(toks))
    return "\n".join(out) + "\n"


# ---- (d) the Cortex-M4 build under QEMU ---------------------------------------------------


@pytest.mark.firmware
@pytest.mark.skipif(
    ARM is None or QEMU is None,
    reason="the lockstep check under QEMU needs arm-none-eabi-gcc and qemu-system-arm: "
    "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm",
)
def test_tinbergen_lockstep_under_qemu_on_a_cortex_m4(tmp_path):
    """The host program for a Cortex-M4 (software double) on QEMU's mps2-an386 decides
    four-tinbergen's rule set as the Python onboard controller does, hunger included."""
    _make("qemu")
    elf = str(FW / "build" / "m4" / "animat_fw_host.elf")
    blob = tinbergen("four")
    path = tmp_path / "four.bin"
    path.write_bytes(blob)
    stream = hunger_stream(np.random.default_rng(41), 2000)
    cmd = [QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config",
           f"enable=on,target=native,arg=animat_fw_host,arg=--seed,arg=6,arg={path}",
           "-kernel", elf]  # fmt: skip
    proc = _run(cmd, _hunger_lines(stream), timeout=300)
    assert proc.returncode == 0, proc.stderr
    py = onboard_controller(unpack_ruleset(blob), 6)
    assert proc.stdout.split() == [f"{py.decide(m).motor:04b}" for m in stream]


@pytest.mark.firmware
@pytest.mark.skipif(ARM is None, reason="needs arm-none-eabi-gcc: apt-get install "
                    "gcc-arm-none-eabi libnewlib-arm-none-eabi")  # fmt: skip
def test_cortex_m4_build_fits_four_tinbergen_in_16_kib_ram_and_64_kib_flash(tmp_path):
    """A frozen firmware with four-tinbergen's image (seven tables of up to 300
    classifiers) fits 16 KiB of RAM and 64 KiB of flash."""
    import json

    blob = tinbergen("four")
    path = tmp_path / "rules.bin"
    path.write_bytes(blob)
    largest = max(len(m["classifiers"]) for m in unpack_ruleset(blob)["modules"].values())
    proc = subprocess.run(
        ["make", "-s", "-C", str(FW), "cortex-m4-size", f"IMAGE={path}", f"B={tmp_path}",
         f"DEFS=-DAFW_MAX_CLASSIFIERS={largest} -DAFW_MAX_PA_SLOTS=1"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    sizes = json.loads(proc.stdout.strip().splitlines()[-1])
    flash, ram = sizes["text"] + sizes["data"], sizes["data"] + sizes["bss"]
    assert len(blob) < flash <= 64 * 1024, sizes
    assert 0 < sizes["runtime"] and ram <= 16 * 1024, sizes


def test_hil_firmware_runs_tinbergen_as_the_python_node(tmp_path):
    """`animat hil four-tinbergen --ruleset R --firmware`: the compiled runtime decides on
    the node's side of the virtual bus (hunger from the robot's observation); episode.csv
    is the Python node's, byte for byte."""
    from animat.hil import run_hil

    library()
    rules = tmp_path / "rules.bin"
    rules.write_bytes(tinbergen("four"))
    runs = {}
    for engine in ("python", "firmware"):
        out = tmp_path / engine
        res = run_hil("four-tinbergen", cycles=300, seed=4, ruleset=str(rules),
                      out_dir=str(out), progress=False, firmware=engine == "firmware")  # fmt: skip
        assert res.metrics["hil"]["engine"] == engine
        runs[engine] = (out / "episode.csv").read_bytes()
    assert runs["firmware"] == runs["python"]
    motors = {line.split(b",")[3] for line in runs["firmware"].splitlines()[1:]}
    assert len(motors) > 1, "the episode saw more than one move"


def test_node_skeleton_decides_tinbergen_with_the_hunger_it_senses():
    """The C node skeleton (afw_node_sense_internal: the robot's hunger level) answers
    Decide frames with the Python onboard controller's motors for four-tinbergen."""
    import ctypes

    import can
    from test_firmware import _frame, node_library, node_with

    from sim2real.protocol import Protocol

    lib = node_library()
    lib.afw_node_sense_internal.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32),
                                            ctypes.c_uint32]  # fmt: skip
    proto = Protocol(3)
    blob = tinbergen("four")
    node, _keep = node_with(lib, blob)
    reply = _Frame()
    control = proto.encode("OnboardControl", Enable=1, Learning=0, Seed=21)
    assert lib.afw_node_receive(node, _frame(control), reply) == 0
    stream = hunger_stream(np.random.default_rng(13), 300)
    py = onboard_controller(unpack_ruleset(blob), 21)
    for k, m in enumerate(stream):
        values = (ctypes.c_uint32 * 10)(*[m[n] for n in MODALITY_WIDTHS])
        lib.afw_node_sense(node, values, 0x3FF)
        lib.afw_node_sense_internal(node, (ctypes.c_uint32 * 1)(m["hunger"]), 1)
        assert lib.afw_node_receive(node, _frame(proto.encode("Decide", Seq=k & 0xFF)), reply)
        msg = can.Message(arbitration_id=reply.id, data=bytes(reply.data[: reply.len]),
                          is_extended_id=False)  # fmt: skip
        name, sig = proto.decode(msg, sender="Robot")
        assert name == "Decision" and (sig["Status"], sig["Motor"]) == (0, py.decide(m).motor)
    lib.afw_node_sense_internal(node, (ctypes.c_uint32 * 1)(0), 0)  # no hunger: an error
    assert lib.afw_node_receive(node, _frame(proto.encode("Decide", Seq=1)), reply)
    msg = can.Message(arbitration_id=reply.id, data=bytes(reply.data[: reply.len]),
                      is_extended_id=False)  # fmt: skip
    assert proto.decode(msg, sender="Robot")[1]["Status"] == 3


@pytest.mark.slow
def test_a_hundred_thousand_tinbergen_lockstep_decisions():
    total = 0
    for k, system in enumerate(TINBERGEN):
        ls = Lockstep(tinbergen(system), 1000 + k)
        for j, m in enumerate(hunger_stream(np.random.default_rng(200 + k), 25_500)):
            ls.step(m, (system, j))
            total += 1
    assert total >= 100_000


def test_sanitised_build_decides_and_learns_tinbergen_as_python(tmp_path):
    """The host program with -fsanitize=address,undefined on the grown three-tinbergen
    (frozen) and four-tinbergen (--learn, with payoffs): the Python reference's lines, no
    sanitiser report."""
    import os
    import sys

    from test_firmware import sanitised_host

    host = sanitised_host()
    env = {**os.environ, "ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}  # fmt: skip
    for k, system in enumerate(["three-grown", "four"]):
        path = tmp_path / f"{system}.bin"
        path.write_bytes(tinbergen(system))
        lines = _hunger_lines(hunger_stream(np.random.default_rng(30 + k), 400)).splitlines()
        text = "\n".join(f"{ln} r={(j % 5) - 2}" if j % 2 else ln
                         for j, ln in enumerate(lines)) + "\n"  # fmt: skip
        for learn in [["--learn"]] if k else [[]]:
            got = _run([host, *learn, "--seed", "3", str(path)], text, env=env)
            assert got.returncode == 0, got.stderr
            ref = _run([sys.executable, "-m", "animat", "decide", *learn, "--seed", "3",
                        str(path)], text)  # fmt: skip
            assert ref.returncode == 0, ref.stderr
            assert got.stdout == ref.stdout and len(got.stdout.split()) == 400, (system, learn)


def test_corrupted_tinbergen_images_are_rejected_as_python_rejects_them():
    """test_firmware's corruptions (bits flipped, cut, extended, header, descriptor and
    record fields changed with the CRC fixed) of tinbergen images: the same reason from C
    as from Python."""
    from test_firmware import Firmware, corrupt

    library()
    rng = np.random.default_rng(2027)
    blobs = [tinbergen(s) for s in ("three-grown", "four-accuracy")]
    seen: dict[str, int] = {}
    for i in range(300):
        bad = corrupt(blobs[i % len(blobs)], rng)
        py = _python_reason(bad)
        fw = Firmware(bad)
        assert fw.reason == py, (i, py, fw.reason, fw.detail)
        seen[py] = seen.get(py, 0) + 1
    assert {"crc_mismatch", "bad_layout"} <= set(seen), seen
