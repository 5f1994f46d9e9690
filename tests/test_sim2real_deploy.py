"""Deploying rule sets over ISO-TP: verification, atomic swap, rejection reasons, onboard runs."""

from __future__ import annotations

import struct
import time
import zlib

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robot
from controllers import LCSConfig, LCSController
from sim2real import CanRobot, DeployError, RobotNode, deploy, pack_ruleset, unpack_ruleset
from sim2real.packing import binary_crc
from sim2real.protocol import Protocol
from sim2real.testing import no_open_buses, unique_channel, wait_until  # noqa: F401


def lcs_ruleset(seed: int, population: int = 300) -> dict:
    cfg = LCSConfig(condition_bits=4, action_bits=4, population_size=population)
    return LCSController(("light",), rng=np.random.default_rng(seed), config=cfg).to_dict()


RS_A = lcs_ruleset(1)
RS_B = lcs_ruleset(2)
BIN_A = pack_ruleset(RS_A)
BIN_B = pack_ruleset(RS_B)


@pytest.fixture(scope="module")
def sim():
    with robot.make("light-circle", seed=0) as r:
        yield r


@pytest.fixture
def rig(sim):
    """A lockstep node holding rule set A, and the host's bus."""
    ch = unique_channel("deploy")
    node_bus = can.Bus(interface="virtual", channel=ch)
    host = can.Bus(interface="virtual", channel=ch)
    node = RobotNode(node_bus, sim, mode="lockstep").start()
    try:
        crc = deploy(RS_A, host)
        assert crc == node.active_crc == zlib.crc32(BIN_A)
        yield node, host
    finally:
        node.stop()
        host.shutdown()
        node_bus.shutdown()


def _with_crc(blob: bytearray) -> bytes:
    struct.pack_into("<I", blob, 12, binary_crc(bytes(blob)))
    return bytes(blob)


def test_deploy_swaps_in_the_verified_rule_set(rig):
    node, host = rig
    assert node.active_ruleset == unpack_ruleset(BIN_A)
    crc = deploy(BIN_B, host)
    assert node.active_crc == crc == zlib.crc32(BIN_B)
    assert (
        node.active_ruleset["modules"]["lcs"]["classifiers"]
        == (unpack_ruleset(BIN_B)["modules"]["lcs"]["classifiers"])
    )
    assert node.stats["deploys_ok"] == 2


def test_deploy_from_a_path(rig, tmp_path):
    node, host = rig
    path = tmp_path / "b.bin"
    path.write_bytes(BIN_B)
    assert deploy(path, host) == node.active_crc == zlib.crc32(BIN_B)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(index=st.integers(0, len(BIN_B) - 1), flip=st.integers(1, 255))
def test_any_flipped_byte_is_rejected_and_the_old_rule_set_kept(rig, index, flip):
    node, host = rig
    bad = bytearray(BIN_B)
    bad[index] ^= flip
    with pytest.raises(DeployError) as err:
        deploy(bytes(bad), host)
    assert err.value.reason in {
        "bad_magic",
        "unsupported_version",
        "bad_size",
        "truncated",
        "crc_mismatch",
    }
    assert "rejected" in str(err.value) and err.value.reason in str(err.value)
    assert node.active_crc == zlib.crc32(BIN_A), "the old rule set stays active"
    assert node.active_ruleset == unpack_ruleset(BIN_A)


@pytest.mark.parametrize("keep", [1, 10, 39, 40, 200, len(BIN_B) - 1])
def test_truncated_binary_is_rejected(rig, keep):
    node, host = rig
    with pytest.raises(DeployError, match="truncated") as err:
        deploy(BIN_B[:keep], host)
    assert err.value.reason == "truncated"
    assert node.active_crc == zlib.crc32(BIN_A)


def test_wrong_version_is_rejected_with_the_version(rig):
    node, host = rig
    bad = bytearray(BIN_B)
    struct.pack_into("<H", bad, 4, 2)
    with pytest.raises(DeployError, match="version 2") as err:
        deploy(_with_crc(bad), host)
    assert err.value.reason == "unsupported_version" and err.value.detail == 2
    assert node.active_crc == zlib.crc32(BIN_A)


def test_inconsistent_content_with_a_good_crc_is_rejected(rig):
    node, host = rig
    bad = bytearray(BIN_B)
    # module descriptor: population 300 -> 299 (the table no longer fits its size)
    struct.pack_into("<H", bad, 40 + 16, 299)
    with pytest.raises(DeployError) as err:
        deploy(_with_crc(bad), host)
    assert err.value.reason == "bad_layout"
    assert node.active_crc == zlib.crc32(BIN_A)


def test_unknown_architecture_is_rejected(rig):
    node, host = rig
    rs = dict(RS_B)
    rs.pop("inputs", None)
    rs.pop("layout", None)
    rs.pop("modalities", None)
    with pytest.raises(DeployError) as err:
        deploy(rs, host)
    assert err.value.reason == "unsupported_architecture"
    assert node.active_crc == zlib.crc32(BIN_A)


def test_interrupted_transfer_times_out(rig):
    """DeployBegin, the first ISO-TP frames, then silence: the node gives up, keeps A."""
    node, host = rig
    p = Protocol(1)
    host.send(p.encode("DeployBegin", Size=len(BIN_B), Crc=zlib.crc32(BIN_B)))
    tx = p.frame_id("IsoTpToRobot")
    n = len(BIN_B)
    host.send(can.Message(arbitration_id=tx, is_extended_id=False,
                          data=bytes([0x10 | (n >> 8), n & 0xFF]) + BIN_B[:6]))  # fmt: skip
    fc = host.recv(1.0)
    while fc is not None and fc.arbitration_id != p.frame_id("IsoTpToHost"):
        fc = host.recv(1.0)
    assert fc is not None and fc.data[0] >> 4 == 3, "the node answers with flow control"
    for k in range(3):
        chunk = BIN_B[6 + 7 * k : 13 + 7 * k]
        host.send(can.Message(arbitration_id=tx, is_extended_id=False,
                              data=bytes([0x20 | (k + 1)]) + chunk))  # fmt: skip
    result_id = p.frame_id("DeployResult")
    deadline = time.monotonic() + 5
    verdict = None
    while verdict is None and time.monotonic() < deadline:
        m = host.recv(0.5)
        if m is not None and m.arbitration_id == result_id:
            verdict = p.decode(m)[1]
    assert verdict is not None and verdict["Accepted"] == 0
    assert verdict["Reason"] == 9  # transfer_timeout
    assert verdict["Detail"] == 27  # bytes received before the silence
    assert node.active_crc == zlib.crc32(BIN_A)


def test_too_large_for_the_node(sim):
    ch = unique_channel("small")
    with (
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
    ):
        with RobotNode(nb, sim, mode="lockstep", max_ruleset_bytes=1000) as node:
            with pytest.raises(DeployError, match="too_large"):
                deploy(BIN_A, hb)
            assert node.active_ruleset is None


def test_large_rule_set_uses_the_2016_length_format(sim):
    rs = lcs_ruleset(3, population=1200)
    blob = pack_ruleset(rs)
    assert len(blob) > 4095
    ch = unique_channel("large")
    with (
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
    ):
        with RobotNode(nb, sim, mode="lockstep") as node:
            assert deploy(rs, hb) == node.active_crc
            assert len(node.active_ruleset["modules"]["lcs"]["classifiers"]) == 1200


def test_deploy_without_a_node_says_so():
    ch = unique_channel("alone")
    with can.Bus(interface="virtual", channel=ch) as hb, pytest.raises(DeployError, match="answer"):
        deploy(BIN_A, hb, timeout_s=0.3)


# ----------------------------------------------------------------------------------------
# onboard execution
# ----------------------------------------------------------------------------------------


def test_onboard_decisions_are_the_rule_sets(sim):
    """Frozen onboard rule set == the same rule set run locally, decision by decision."""
    ch = unique_channel("onboard")
    local = LCSController.from_dict(unpack_ruleset(BIN_A), np.random.default_rng(7))
    local.learning = False
    with (
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
    ):
        with RobotNode(nb, sim, mode="lockstep") as node:
            r = CanRobot(hb, 1)
            try:
                r.deploy(BIN_A)
                r.set_onboard(True, learning=False, seed=7)
                obs = r.observe()
                for _ in range(40):
                    motor = r.decide()
                    assert motor == local.act(obs.messages)
                    obs = r.step(motor)
                strengths = [
                    c["strength"] for c in node.active_ruleset["modules"]["lcs"]["classifiers"]
                ]
                assert np.allclose(node.controller.lcs.strength, strengths), "frozen: no learning"
            finally:
                r.close()


def test_onboard_learning_uses_the_rewards(sim):
    ch = unique_channel("learn")
    with (
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
    ):
        with RobotNode(nb, sim, mode="lockstep") as node:
            r = CanRobot(hb, 1)
            try:
                r.deploy(BIN_A)
                r.set_onboard(True, learning=True, seed=1)
                before = None
                for _ in range(20):
                    motor = r.decide()
                    if before is None:
                        before = node.controller.lcs.strength.copy()
                    r.step(motor)
                    r.send_reward(1.0)
                assert wait_until(lambda: node.stats["rewards"] == 20, 2)
                assert not np.allclose(node.controller.lcs.strength, before)
            finally:
                r.close()


def test_decide_without_a_rule_set_is_a_clear_error(sim):
    from sim2real import NodeError

    ch = unique_channel("norules")
    with (
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
    ):
        with RobotNode(nb, sim, mode="lockstep"):
            r = CanRobot(hb, 1)
            try:
                with pytest.raises(NodeError, match="no rule set"):
                    r.decide()
            finally:
                r.close()
