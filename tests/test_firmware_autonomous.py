"""The C node skeleton deciding by itself (``AutonomousControl``, ``afw_node_tick``), against
the Python node twin's rules for autonomous execution (``sim2real/node.py``): every control
period the rule set decides from the latest sensor messages, the node numbers its own
``Decision`` frames 1, 2, ... (modulo 256) from the switch on, ``Decide`` is answered with
status ``autonomous``, and a ``Reward`` is taken only for the latest ok decision. The
reference is :class:`sim2real.onboard.OnboardRuntime` (the Python node's engine) fed what
the Python node feeds it in autonomous execution."""

from __future__ import annotations

import ctypes

import can
import numpy as np
from test_firmware import (
    MODALITIES_ORDER,
    _Frame,
    _frame,
    node_library,
    node_with,
    pytestmark,  # noqa: F401 - skipped where there is no C compiler, as test_firmware
    python_motors,
    random_stream,
    trained,
)
from test_firmware_learning import learnable

from sim2real.onboard import OnboardRuntime
from sim2real.packing import unpack_ruleset
from sim2real.protocol import ALL_MODULES, AUTONOMOUS_REASONS, DECISIONS, Protocol

PROTO = Protocol(3)
AUTONOMOUS = DECISIONS["autonomous"]


class CNode:
    """The C node skeleton over a rule set, with frames in and out through the DBC."""

    def __init__(self, blob: bytes):
        self.lib = lib = node_library()
        lib.afw_node_tick.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Frame),
                                      ctypes.POINTER(ctypes.c_uint8)]  # fmt: skip
        lib.afw_node_count.argtypes = [ctypes.c_void_p, ctypes.c_int]
        lib.afw_node_count.restype = ctypes.c_uint32
        self.node, self._keep = node_with(lib, blob)

    def send(self, name: str, **sig) -> tuple[int, str | None, dict | None]:
        reply = _Frame()
        rc = self.lib.afw_node_receive(self.node, _frame(PROTO.encode(name, **sig)), reply)
        if rc != 1:
            return rc, None, None
        return (rc, *self._decode(reply))

    def sense(self, messages: dict[str, int]) -> None:
        values = (ctypes.c_uint32 * 10)(*[messages[n] for n in MODALITIES_ORDER])
        self.lib.afw_node_sense(self.node, values, 0x3FF)

    def tick(self) -> tuple[int, dict | None, int]:
        """``(rc, the Decision frame's signals, the motor to apply)``."""
        out, motor = _Frame(), ctypes.c_uint8(99)
        rc = self.lib.afw_node_tick(self.node, ctypes.byref(out), ctypes.byref(motor))
        if rc != 1:
            return rc, None, motor.value
        name, sig = self._decode(out)
        assert name == "Decision"
        return rc, sig, motor.value

    def count(self, which: str) -> int:
        k = ["rewards", "garbage", "late_rewards", "autonomous_periods"].index(which)
        return int(self.lib.afw_node_count(self.node, k))

    @staticmethod
    def _decode(f: _Frame) -> tuple[str, dict]:
        msg = can.Message(arbitration_id=f.id, data=bytes(f.data[: f.len]), is_extended_id=False)
        return PROTO.decode(msg, sender="Robot")


def learning_pair(blob: bytes, seed: int) -> tuple[CNode, OnboardRuntime]:
    """The C node and the Python node's engine on one rule set, onboard and learning."""
    rs = unpack_ruleset(blob)
    c = CNode(blob)
    py = OnboardRuntime()
    py.install(rs, py.build(rs), crc=0)
    c.send("OnboardControl", Enable=1, Learning=1, Seed=seed)
    py.control(True, True, seed)
    return c, py


def test_the_c_node_decides_by_itself_every_tick_as_python():
    """Frozen: nothing before AutonomousControl; then one Decision per tick, numbered by
    the node, with the Python reference's motors; Decide refused meanwhile; off again,
    ticks send nothing."""
    blob = trained("switch-mixed")
    c = CNode(blob)
    assert c.tick() == (0, None, 0)  # not autonomous: nothing to send, "stay"
    c.send("OnboardControl", Enable=1, Learning=0, Seed=41)
    rc, name, sig = c.send("AutonomousControl", Enable=1)
    assert (rc, name) == (1, "AutonomousResult")
    assert sig == {"Autonomous": 1, "Reason": AUTONOMOUS_REASONS["ok"], "Seq": 0}
    stream = random_stream(np.random.default_rng(5), 600)
    want = python_motors(blob, 41, stream)
    for k, m in enumerate(stream):
        c.sense(m)
        rc, sig, motor = c.tick()
        assert rc == 1 and sig == {"Seq": (k + 1) & 0xFF, "Motor": want[k], "Status": 0}, k
        assert motor == want[k]
        if k % 50 == 7:  # the host may not decide for the node meanwhile
            _rc, name, d = c.send("Decide", Seq=200)
            assert (name, d["Status"], d["Motor"]) == ("Decision", AUTONOMOUS, 0)
    assert c.count("autonomous_periods") == len(stream)
    _rc, _name, sig = c.send("AutonomousControl", Enable=0)
    assert sig["Autonomous"] == 0 and sig["Seq"] == len(stream) & 0xFF
    assert c.tick() == (0, None, 0)
    _rc, _name, d = c.send("Decide", Seq=1)  # host-driven again: it decides when asked
    assert d["Status"] == 0


def test_without_a_rule_set_a_tick_announces_it_and_stays():
    lib = node_library()
    lib.afw_node_tick.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Frame),
                                  ctypes.POINTER(ctypes.c_uint8)]  # fmt: skip
    rt = ctypes.create_string_buffer(lib.afw_runtime_size())
    node = ctypes.create_string_buffer(lib.afw_node_size())
    lib.afw_node_init(node, rt, 3, 0)
    reply, out, motor = _Frame(), _Frame(), ctypes.c_uint8(9)
    assert lib.afw_node_receive(node, _frame(PROTO.encode("AutonomousControl", Enable=1)),
                                reply) == 1  # fmt: skip
    assert lib.afw_node_tick(node, ctypes.byref(out), ctypes.byref(motor)) == 1
    sig = CNode._decode(out)[1]
    assert sig == {"Seq": 1, "Motor": 0, "Status": DECISIONS["no_ruleset"]} and motor.value == 0


def test_the_c_node_learns_by_itself_from_rewards_for_its_latest_decision():
    """Learning: a Reward for the node's latest decision is taken (one for the whole
    controller, or Count frames of single modules), one for an older Seq is late and
    dropped, on both sides; the motors stay the Python engine's all along (they would part
    if one side learned from a payoff the other did not), and so do the counts."""
    blob = learnable("hierarchical-strength")
    names = list(unpack_ruleset(blob)["modules"])
    c, py = learning_pair(blob, 77)
    c.send("AutonomousControl", Enable=1)
    py.restart_numbering()  # what the Python node does at the switch on
    rng = np.random.default_rng(3)
    stream = random_stream(np.random.default_rng(4), 900)
    late = given = 0
    for k, m in enumerate(stream):
        c.sense(m)
        _rc, sig, motor = c.tick()
        seq = (k + 1) & 0xFF
        want = py.decide(seq, m)
        assert (sig["Seq"], sig["Status"], sig["Motor"], motor) == (seq, 0, want.motor,
                                                                    want.motor), k  # fmt: skip
        if k % 5 == 4:  # the payoff of the decision before: too late, dropped by both
            c.send("Reward", Seq=(seq - 1) & 0xFF, Module=ALL_MODULES, Count=1, Payoff=9.0)
            late += 1
        if k % 3 == 0:
            frames = [(ALL_MODULES, 1, float(rng.normal(0, 3)))]
        elif k % 3 == 1:
            mods = [int(i) for i in rng.choice(len(names), size=2, replace=False)]
            frames = [(i, 2, float(rng.normal(0, 3))) for i in mods]
        else:
            frames = []
        for module, count, payoff in frames:
            sent = PROTO.decode(PROTO.encode("Reward", Seq=seq, Module=module, Count=count,
                                             Payoff=payoff))[1]  # fmt: skip
            c.send("Reward", **sent)
            py.reward(seq, int(sent["Module"]), int(sent["Count"]), float(sent["Payoff"]))
        given += bool(frames)
    assert c.count("late_rewards") == late and c.count("rewards") == given
    assert c.count("garbage") == 0


def test_the_c_node_gives_module_payoffs_in_the_order_their_frames_came():
    """Per-module Reward frames go to the learners in the order they came, as the Python
    node's mapping does (an XCS's GA draws from the one stream, so the order counts): XCS
    modules and an XCS switch rewarded in reverse table order, the same motors as the
    Python engine on every decision (in table order they part at decision 1,706, when two
    modules' payoffs both start a new block of uniforms)."""
    blob = trained("switch-accuracy")
    n = len(unpack_ruleset(blob)["modules"])
    c, py = learning_pair(blob, 9)
    rng = np.random.default_rng(8)
    for k, m in enumerate(random_stream(np.random.default_rng(7), 3000)):
        seq = k & 0xFF
        c.sense(m)
        _rc, _name, sig = c.send("Decide", Seq=seq)
        want = py.decide(seq, m)
        assert (sig["Status"], sig["Motor"]) == (0, want.motor), k
        for module in reversed(range(n)):  # out of table order
            sent = PROTO.decode(PROTO.encode("Reward", Seq=seq, Module=module, Count=n,
                                             Payoff=float(rng.normal(0, 2))))[1]  # fmt: skip
            c.send("Reward", **sent)
            py.reward(seq, module, n, float(sent["Payoff"]))
    assert c.count("rewards") == 3000
