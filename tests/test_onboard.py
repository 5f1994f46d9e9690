"""The Python side of the onboard semantics: the generator, the direction rule, the
runtime block and ``animat decide`` (the firmware itself: ``tests/test_firmware.py``)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from controllers import ClassifierSystem, LCSConfig, XCSClassifierSystem, XCSConfig
from controllers.architectures import nearest_direction, nearest_direction_exact
from controllers.onboard_random import OnboardRandom
from sim2real.firmware import onboard_controller
from sim2real.packing import (
    HEADER_SIZE,
    NO_ARCH,
    PackError,
    binary_crc,
    pack_ruleset,
    runtime_block,
    unpack_ruleset,
)


def test_splitmix64_gives_its_reference_outputs():
    """The published first outputs of splitmix64 from state 0 (Vigna's splitmix64.c)."""
    g = OnboardRandom(0)
    assert [g.next_u64() for _ in range(2)] == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4]


def test_draws_are_the_documented_functions_of_the_stream():
    g, h = OnboardRandom(42), OnboardRandom(42)
    u = g.uniform()
    assert u == (h.next_u64() >> 11) * 2.0**-53 and 0.0 <= u < 1.0
    s = 0.0
    for _ in range(12):
        s += h.uniform()
    assert g.normal() == s - 6.0
    assert g.below(16) == min(int(h.uniform() * 16), 15)
    block = np.empty(5)
    g.random(out=block)
    assert block.tolist() == [h.uniform() for _ in range(5)]
    assert g.integers(3, 7, size=4).tolist() == [3 + h.below(4) for _ in range(4)]
    assert g.standard_normal(2).tolist() == [h.normal() for _ in range(2)]


def test_normals_have_mean_0_and_variance_1():
    g = OnboardRandom(7)
    x = g.standard_normal(60_000)
    assert abs(x.mean()) < 0.02 and abs(x.var() - 1.0) < 0.03 and np.abs(x).max() <= 6.0


def test_seed_is_checked():
    with pytest.raises(TypeError, match="whole number"):
        OnboardRandom(1.5)
    with pytest.raises(ValueError, match="2\\*\\*64"):
        OnboardRandom(-1)
    with pytest.raises(ValueError, match="high"):
        OnboardRandom(0).integers(3, 3)


def test_learners_take_the_onboard_generator():
    lcs = ClassifierSystem(LCSConfig(population_size=20), OnboardRandom(1))
    xcs = XCSClassifierSystem(XCSConfig(population_size=20), OnboardRandom(1))
    assert 0 <= lcs.step([5]) < 16 and 0 <= xcs.step([5]) < 16
    with pytest.raises(TypeError, match="OnboardRandom"):
        ClassifierSystem(LCSConfig(), rng=object())


def test_the_exact_direction_rule_agrees_with_the_arctangent_off_the_boundaries():
    rng = np.random.default_rng(3)
    for vx, vy in rng.uniform(-2, 2, size=(50_000, 2)):
        assert nearest_direction_exact(vx, vy, 0.3) == nearest_direction(vx, vy, 0.3)
    assert nearest_direction_exact(0.1, 0.1, 0.3) == 0  # shorter than stay_below: stay
    # on the N/NE boundary to within rounding the two rules may differ; the exact one is
    # the comparison it documents
    t = 0.41421356237309503
    vy = 2.603218874814671
    vx = 1.078288563773865
    assert abs(vx / vy - t) < 1e-15
    assert vx <= t * vy  # on the north side of the boundary by the documented comparison
    assert nearest_direction_exact(vx, vy) == 0b0001  # N, move
    assert nearest_direction(vx, vy) == 0b0011  # the arctangent rounds it to NE


def _hier(kind="strength"):
    from controllers import ModuleSpec, build

    specs = [ModuleSpec("light", (("light", 4),), "light"),
             ModuleSpec("danger", (("heat", 4),), "heat")]  # fmt: skip
    cfg = LCSConfig(population_size=30) if kind == "strength" else XCSConfig(population_size=30)
    return build("hierarchical", specs, cfg, np.random.default_rng(0),
                 coordinator=LCSConfig(population_size=10)).to_dict()  # fmt: skip


def test_the_runtime_block_describes_the_architecture():
    rs = _hier()
    block = runtime_block(rs)
    size, arch, coord, n_layout, zero = struct.unpack_from("<IBBBB", block)
    assert (size, arch, coord, n_layout, zero) == (len(block), 2, 2, 2, 0)
    stay, *levels = struct.unpack_from("<d4d", block, 8)
    assert stay == 0.3 and levels == [0.25, 0.5, 0.75, 1.0]
    assert block[48:52] == bytes([0, 1, 3, 4])  # table 0, one input: light (code 3), 4 bits
    assert block[64:68] == bytes([1, 1, 7, 4])  # table 1: heat (code 7)
    kind, fields = struct.unpack_from("<BB", block, 80)
    assert (kind, fields) == (0, 30)
    first = struct.unpack_from("<3d", block, 88)  # condition_bits, action_bits, population
    assert first == (4.0, 4.0, 30.0)


def test_a_rule_set_of_no_architecture_packs_with_code_0xff():
    rs = _hier()
    rs["architecture"] = "test"
    rs.pop("layout")
    assert runtime_block(rs)[4] == NO_ARCH
    assert unpack_ruleset(pack_ruleset(rs))["architecture"] == "test"


def test_a_block_that_disagrees_with_the_rule_set_is_refused():
    blob = bytearray(pack_ruleset(_hier()))
    at = blob.index(runtime_block(_hier()))
    struct.pack_into("<d", blob, at + 8, 0.5)  # stay_below 0.3 -> 0.5
    struct.pack_into("<I", blob, 12, binary_crc(bytes(blob)))
    with pytest.raises(PackError, match="runtime block does not match") as err:
        unpack_ruleset(bytes(blob))
    assert err.value.reason == "bad_layout"
    assert at > HEADER_SIZE


def test_internal_messages_run_onboard():
    """The message list is built onboard (tests/test_firmware_messages.py): a strength
    module with internal messages is no longer refused, and it posts them."""
    from controllers import ModuleSpec, build

    specs = [ModuleSpec("lcs", (("light", 4),), "light")]
    rs = build("monolithic", specs, LCSConfig(population_size=20, message_list_size=4,
                                              p_internal=0.8, p_wildcard=0.9),
               np.random.default_rng(0)).to_dict()  # fmt: skip
    ctrl = onboard_controller(rs, learning=True)
    posted = 0
    for k in range(60):
        ctrl.decide({"light": k % 16})
        ctrl.reward(1.0)
        posted += ctrl.learners["lcs"].to_dict()["state"]["pending"] != []
    assert posted > 0
