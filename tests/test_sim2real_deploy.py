"""Deploying rule sets over ISO-TP: verification, atomic swap, rejection reasons, onboard runs."""

from __future__ import annotations

import contextlib
import struct
import time
import zlib

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import controllers
import robot
from controllers import LCSConfig, ModuleSpec
from sim2real import (
    CanRobot,
    DeployError,
    NodeError,
    OnboardController,
    RobotNode,
    deploy,
    pack_ruleset,
    unpack_ruleset,
)
from sim2real.onboard import OnboardRuntime, RewardOutcome, RewardRefused, build_controller
from sim2real.packing import HEADER_SIZE, binary_crc
from sim2real.protocol import ALL_MODULES, REASONS, Protocol
from sim2real.testing import no_open_buses, unique_channel, wait_until  # noqa: F401


def lcs_ruleset(seed: int, population: int = 300) -> dict:
    """A fresh monolithic light rule set."""
    spec = ModuleSpec("lcs", (("light", 4),), "")
    cfg = LCSConfig(population_size=population)
    return controllers.build("monolithic", [spec], cfg, np.random.default_rng(seed)).to_dict()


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
    struct.pack_into("<H", bad, 4, 4)
    with pytest.raises(DeployError, match="version 4") as err:
        deploy(_with_crc(bad), host)
    assert err.value.reason == "unsupported_version" and err.value.detail == 4
    assert node.active_crc == zlib.crc32(BIN_A)


def test_inconsistent_content_with_a_good_crc_is_rejected(rig):
    node, host = rig
    bad = bytearray(BIN_B)
    # module descriptor: population 300 -> 299 (the table no longer fits its size)
    assert struct.unpack_from("<I", bad, HEADER_SIZE + 20) == (300,)
    struct.pack_into("<I", bad, HEADER_SIZE + 20, 299)
    with pytest.raises(DeployError) as err:
        deploy(_with_crc(bad), host)
    assert err.value.reason == "bad_layout"
    assert node.active_crc == zlib.crc32(BIN_A)


def test_unknown_architecture_is_rejected(rig):
    """A valid envelope (the packer takes it) of an architecture the node does not run."""
    node, host = rig
    rs = {**RS_B, "architecture": "subsumption"}
    with pytest.raises(DeployError) as err:
        deploy(rs, host)
    assert err.value.reason == "unsupported_architecture"
    assert "subsumption" in node.last_deploy_error
    assert node.active_crc == zlib.crc32(BIN_A)


def test_a_rule_set_that_does_not_describe_its_architecture_is_invalid(rig):
    """Monolithic, but neither a layout nor the older inputs: no controller to build."""
    node, host = rig
    rs = {k: v for k, v in RS_B.items() if k != "layout"}
    with pytest.raises(DeployError) as err:
        deploy(rs, host)
    assert err.value.reason == "invalid_ruleset"
    assert "layout" in node.last_deploy_error
    assert node.active_crc == zlib.crc32(BIN_A) and node.stats["deploys_rejected"] == 1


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
    assert verdict["Reason"] == REASONS["transfer_timeout"]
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


def _local(blob: bytes, seed: int, learning: bool):
    """The rule set of ``blob`` run here, as the node runs it: the onboard semantics
    (``OnboardRandom(seed)``, the exact direction rule)."""
    ctrl = build_controller(unpack_ruleset(blob), seed)
    ctrl.learning = learning
    return ctrl


def _strengths(ctrl) -> np.ndarray:
    return ctrl.learners["lcs"].strength.copy()


def test_onboard_decisions_are_the_rule_sets(sim):
    """Frozen onboard rule set == the same rule set run locally, decision by decision."""
    ch = unique_channel("onboard")
    local = _local(BIN_A, 7, learning=False)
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
                motors = []
                for _ in range(40):
                    motor = r.decide()
                    assert motor == local.act(obs.messages)
                    motors.append(motor)
                    obs = r.step(motor)
                strengths = [
                    c["strength"] for c in node.active_ruleset["modules"]["lcs"]["classifiers"]
                ]
                assert np.allclose(_strengths(node.controller), strengths), "frozen: no learning"
                assert node.stats["decisions"] == 40
            finally:
                r.close()
    assert len(set(motors)) > 1, "the comparison saw more than one move"


def test_onboard_learning_uses_the_rewards(sim):
    """Learning onboard == learning locally from the same rewards; and the rewards count
    (learning alone changes strengths too, through the bid tax)."""
    ch = unique_channel("learn")
    local = _local(BIN_A, 1, learning=True)
    unrewarded = _local(BIN_A, 1, learning=True)
    with (
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
    ):
        with RobotNode(nb, sim, mode="lockstep") as node:
            r = CanRobot(hb, 1)
            try:
                r.deploy(BIN_A)
                r.set_onboard(True, learning=True, seed=1)
                obs = r.observe()
                for _ in range(20):
                    motor = r.decide()
                    assert motor == local.act(obs.messages)
                    unrewarded.act(obs.messages)
                    obs = r.step(motor)
                    r.send_reward(1.0)
                    local.reward(1.0)
                assert wait_until(lambda: node.stats["rewards"] == 20, 5)
                onboard = _strengths(node.controller)
            finally:
                r.close()
    assert np.allclose(onboard, _strengths(local))
    assert not np.allclose(onboard, _strengths(unrewarded))


def test_decide_without_a_rule_set_or_onboard_off_is_a_clear_error(sim):
    ch = unique_channel("norules")
    with (
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
    ):
        with RobotNode(nb, sim, mode="lockstep") as node:
            r = CanRobot(hb, 1)
            try:
                with pytest.raises(NodeError, match="no rule set"):
                    r.decide()
                r.deploy(BIN_A)
                with pytest.raises(NodeError, match="onboard execution is off"):
                    r.decide()
                r.send_reward(1.0)  # nothing runs onboard: garbage to the node
                assert wait_until(lambda: "onboard execution is off" in node.last_garbage, 5)
                assert node.stats["decisions"] == node.stats["rewards"] == 0
            finally:
                r.close()


# ----------------------------------------------------------------------------------------
# the onboard runtime alone: rewards of several frames
# ----------------------------------------------------------------------------------------


class _Recorder(controllers.Controller):
    """Records the payoffs it gets."""

    def __init__(self) -> None:
        self.payoffs: list = []

    def decide(self, messages):
        return controllers.Decision(0)

    def reward(self, payoff) -> None:
        self.payoffs.append(payoff)


def two_lights_ruleset(population: int) -> dict:
    """A fresh vectorial rule set of two modules, ``light_a`` and ``light_b``."""
    specs = [
        ModuleSpec("light_a", (("light", 4),), "light_a"),
        ModuleSpec("light_b", (("light_b", 4),), "light_b"),
    ]
    cfg = LCSConfig(population_size=population, ga_replace=min(10, population))
    return controllers.build("vectorial", specs, cfg, np.random.default_rng(0)).to_dict()


def _runtime_with_two_modules() -> tuple[OnboardRuntime, _Recorder]:
    rt = OnboardRuntime()
    rt.control(enable=True, learning=True, seed=0)
    rec = _Recorder()
    rt.install(unpack_ruleset(pack_ruleset(two_lights_ruleset(4))), rec, 0x1234)
    return rt, rec


def test_reward_frames_of_one_cycle_make_one_payoff():
    rt, rec = _runtime_with_two_modules()
    assert rt.module_names == ["light_a", "light_b"]
    assert rt.reward(5, 1, 2, -1.0) is RewardOutcome.PENDING
    assert rec.payoffs == []
    assert rt.reward(5, 0, 2, 0.5) is RewardOutcome.GIVEN
    assert rec.payoffs == [{"light_b": -1.0, "light_a": 0.5}]
    assert rt.reward(5, 0, 2, 0.5) is RewardOutcome.REPEATED, "a retransmitted frame"
    assert rt.reward(6, ALL_MODULES, 1, 2.0) is RewardOutcome.GIVEN
    assert rec.payoffs[-1] == 2.0
    with pytest.raises(RewardRefused, match="2 modules"):
        rt.reward(7, 2, 1, 1.0)
    # a cycle whose frames never all came is dropped when a later one completes
    assert rt.reward(8, 0, 2, 1.0) is RewardOutcome.PENDING
    assert rt.reward(9, ALL_MODULES, 1, 3.0) is RewardOutcome.GIVEN
    assert rt.reward(8, 1, 2, 1.0) is RewardOutcome.PENDING
    assert rec.payoffs[-1] == 3.0 and len(rec.payoffs) == 3
    rt.control(enable=False, learning=False, seed=0)
    with pytest.raises(RewardRefused, match="off"):
        rt.reward(10, ALL_MODULES, 1, 1.0)


def test_per_module_rewards_over_can():
    rs = two_lights_ruleset(20)
    ch = unique_channel("permodule")
    with (
        robot.make("two-lights", seed=0) as sim,
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
        RobotNode(nb, sim, mode="lockstep") as node,
    ):
        r = CanRobot(hb, 1)
        try:
            r.deploy(rs)
            ctrl = OnboardController(r, learning=True, modules=list(rs["modules"]))
            decision = ctrl.decide(r.observe().messages)
            assert isinstance(decision, controllers.Decision)
            r.step(decision.motor)
            ctrl.reward({"light_b": 1.0, "light_a": -1.0})
            assert wait_until(lambda: node.stats["rewards"] == 1, 5)
            with pytest.raises(ValueError, match="unknown module"):
                ctrl.reward({"food": 1.0})
        finally:
            r.close()


# ----------------------------------------------------------------------------------------
# accuracy (XCS) rule sets, and rule sets that mix the kinds
# ----------------------------------------------------------------------------------------

#: (preset, lcs.kind, coordinator.kind) of the rule sets deployed below.
KINDS = {
    "accuracy": ("light-circle", "accuracy", "strength"),
    "accuracy-coordinator": ("heat-light", "strength", "accuracy"),
    "accuracy-modules": ("heat-light", "accuracy", "strength"),
}


@pytest.fixture(scope="module")
def trained():
    """name -> a rule set trained by a short ``animat run`` of its preset and kinds."""
    from animat.runner import run_episode

    out = {}
    for name, (preset, lcs, coord) in KINDS.items():
        sets = [f"lcs.kind={lcs}", f"coordinator.kind={coord}"]
        out[name] = run_episode(preset, cycles=400, seed=0, overrides=sets, progress=False).ruleset
    return out


@contextlib.contextmanager
def _onboard_rig(preset: str, seed: int, name: str):
    """A lockstep node serving a fresh ``preset`` world, and the CAN robot that talks to it."""
    ch = unique_channel(name)
    with (
        robot.make(preset, seed=seed) as sim,
        can.Bus(interface="virtual", channel=ch) as nb,
        can.Bus(interface="virtual", channel=ch) as hb,
        RobotNode(nb, sim, mode="lockstep") as node,
    ):
        r = CanRobot(hb, 1)
        try:
            yield node, r
        finally:
            r.close()


def _kinds(rs) -> dict[str, str]:
    return {name: m["kind"] for name, m in rs["modules"].items()}


def _rule_tables(ctrl) -> dict:
    """Every learner's classifiers with what it learned (strengths; XCS's numbers)."""
    return {name: m["classifiers"] for name, m in ctrl.to_dict()["modules"].items()}


@pytest.mark.parametrize("name", list(KINDS))
def test_accuracy_rule_sets_decide_onboard_as_locally(trained, name):
    """Deployed over CAN and frozen, the node decides cycle by cycle like the same rule set
    run here after json -> bin -> json; the node's rule set is that round trip's."""
    preset, lcs, coord = KINDS[name]
    rs = trained[name]
    assert "accuracy" in _kinds(rs).values() and lcs in _kinds(rs).values()
    blob = pack_ruleset(rs)
    local = _local(blob, 5, learning=False)
    motors = []
    with _onboard_rig(preset, 1, "xcs") as (node, r):
        assert r.deploy(rs) == node.active_crc == zlib.crc32(blob)
        assert node.active_ruleset == unpack_ruleset(blob)
        assert _kinds(node.active_ruleset) == _kinds(rs)
        r.set_onboard(True, learning=False, seed=5)
        before = _rule_tables(node.controller)
        obs = r.observe()
        for _ in range(300):
            motor = r.decide()
            assert motor == local.act(obs.messages), f"cycle {len(motors)}"
            motors.append(motor)
            obs = r.step(motor)
        assert node.stats["decisions"] == 300
        assert _rule_tables(node.controller) == before, "frozen: nothing learned"
    assert len(set(motors)) > 1, "the comparison saw more than one move"


@pytest.mark.parametrize("name", ["accuracy", "accuracy-coordinator"])
def test_accuracy_rule_sets_learn_onboard_from_the_rewards(trained, name):
    """Learning onboard == learning here from the same rewards, number for number; and the
    rewards count (without them the predictions stay put)."""
    preset = KINDS[name][0]
    blob = pack_ruleset(trained[name])
    local = _local(blob, 2, learning=True)
    unrewarded = _local(blob, 2, learning=True)
    with _onboard_rig(preset, 2, "xcslearn") as (node, r):
        r.deploy(blob)
        r.set_onboard(True, learning=True, seed=2)
        obs = r.observe()
        for t in range(60):
            motor = r.decide()
            assert motor == local.act(obs.messages), f"cycle {t}"
            unrewarded.act(obs.messages)
            obs = r.step(motor)
            payoff = 1.0 if motor % 3 else -2.0
            r.send_reward(payoff)
            local.reward(payoff)
        assert wait_until(lambda: node.stats["rewards"] == 60, 5)
        onboard = _rule_tables(node.controller)
    assert onboard == _rule_tables(local)
    assert onboard != _rule_tables(unrewarded)


def test_a_corrupt_accuracy_binary_is_refused_and_the_old_rule_set_kept(rig, trained):
    node, host = rig
    blob = pack_ruleset(trained["accuracy"])
    assert struct.unpack_from("<BxH", blob, HEADER_SIZE + 16) == (1, 30)  # accuracy, 30 bytes
    table = struct.unpack_from("<I", blob, HEADER_SIZE + 32)[0]
    bad = bytearray(blob)
    struct.pack_into("<I", bad, table + 30 * 2 + 10, 2**31 + 5)  # rule 2's fitness > 1
    with pytest.raises(DeployError) as err:
        deploy(_with_crc(bad), host)
    assert err.value.reason == "invalid_ruleset"
    assert "module 'lcs' rule 2: fitness" in node.last_deploy_error
    assert node.active_crc == zlib.crc32(BIN_A)
    assert deploy(blob, host) == node.active_crc == zlib.crc32(blob)
    assert node.active_ruleset["modules"]["lcs"]["kind"] == "accuracy"
