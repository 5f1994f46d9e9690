"""Node hardening (issue 11): no rule set, controller or internal error kills or stalls the node.

- Fuzzed deploys of valid-CRC images with mutated content (and the issue's crafted rule sets):
  every one gets a ``DeployResult``, and after each the node's loop thread is alive, its
  heartbeats go on and an ``Estop`` is answered (a small run here, >= 1,000 as ``slow``).
- An injected internal error (checking, building, deciding, the loop body): motors stopped,
  the heartbeat reports ``internal_error``, ``Estop`` answered, ``ClearFaults`` recovers.
- Responsiveness while the worker checks a 1 MiB rule set and rebuilds its controller:
  ``Estop`` acted on within one control period of its arrival, heartbeats at most 1.5
  periods apart; the 1 MiB rule set deploys with the default timeouts.
- The deploy protocol: every announcement answered, a concurrent one refused ``busy``.

Timing is judged by bus timestamps (``msg.timestamp``: when the frame was sent, by the node
for its heartbeats, by the test for its ``Estop``). The machine is shared (2 loaded cores), so
a stall of the whole interpreter -- the cyclic garbage collector, the OS scheduler -- is not
the node's: a :class:`Canary` thread waking every few milliseconds measures such stalls, and
a bound is allowed the longest stall the canary saw over the same interval. Verification
on the loop thread (the old node) stalls only the loop, not the canary, and fails.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time
import zlib
from pathlib import Path
from types import SimpleNamespace

import can
import numpy as np
import pytest

import controllers
import robot
import sim2real.onboard
import sim2real.receiver
from controllers import LCSConfig, ModuleSpec
from sim2real import CanRobot, DeployError, NodeError, RobotNode, deploy, pack_ruleset
from sim2real.deploy import deploy_timeout
from sim2real.packing import MAX_BINARY_SIZE, binary_crc
from sim2real.protocol import DECISIONS, FAULTS, REASONS, STATES, Protocol
from sim2real.testing import (
    RecordingRobot,
    no_open_buses,  # noqa: F401 - autouse fixture
    unique_channel,
    wait_until,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "rulesets_v1"
P = Protocol(1)
IDS = {name: P.frame_id(name) for name in P.names()}
PERIOD = 0.1
WAIT = 10.0
#: Estop must be acted on within one control period; heartbeats at most 1.5 periods apart.
ESTOP_BOUND = PERIOD
HB_BOUND = 1.5 * PERIOD


def vbus(channel: str, **kw) -> can.BusABC:
    return can.Bus(interface="virtual", channel=channel, **kw)


class Watch(can.Listener):
    """Keeps the frames of the ids a test judges by (not every ISO-TP segment)."""

    KEPT = {
        IDS[n]
        for n in ("Heartbeat", "Estop", "ClearFaults", "DeployResult", "DeployReady", "Decision")
    }

    def __init__(self) -> None:
        self.frames: list[can.Message] = []
        self._lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id in self.KEPT:
            with self._lock:
                self.frames.append(msg)

    def of(self, name: str, since: float = 0.0) -> list[tuple[float, dict]]:
        """``(bus timestamp, signals)`` of the frames of message ``name`` sent at ``since`` or
        later."""
        with self._lock:
            frames = [m for m in self.frames if m.arbitration_id == IDS[name]]
        return [(m.timestamp, P.decode(m)[1]) for m in frames if m.timestamp >= since]


class Canary(threading.Thread):
    """Wakes every 2 ms and notes when: its gaps are the stalls of the whole interpreter."""

    def __init__(self) -> None:
        super().__init__(name="canary", daemon=True)
        self.times: list[float] = []
        self._stop_event = threading.Event()

    def run(self) -> None:
        while not self._stop_event.is_set():
            self.times.append(time.time())
            time.sleep(0.002)

    def stop(self) -> None:
        self._stop_event.set()
        self.join(5)

    def stall(self, t0: float, t1: float) -> float:
        """The longest canary gap overlapping ``[t0, t1]``."""
        ts = self.times
        gaps = [b - a for a, b in zip(ts, ts[1:], strict=False) if b > t0 and a < t1]
        return max(gaps, default=0.0)


@contextlib.contextmanager
def node_rig(body, mode: str = "lockstep", **kw):
    """A node serving ``body``, the host's bus, and a monitor (frames sent on it are logged
    too: the test's ``Estop`` frames carry their bus timestamps)."""
    ch = unique_channel("hard")
    with vbus(ch) as node_bus, vbus(ch) as host, vbus(ch, receive_own_messages=True) as mon:
        watch = Watch()
        node = RobotNode(node_bus, body, mode=mode, **kw)
        with node, can.Notifier(mon, [watch], timeout=0.05):
            assert wait_until(lambda: watch.of("Heartbeat"), WAIT)
            yield SimpleNamespace(node=node, host=host, mon=mon, watch=watch, channel=ch)


def estop_answered(rig) -> float:
    """Send ``Estop`` and wait for the node's heartbeat reporting it; the latency (s) from the
    Estop on the bus to that heartbeat."""
    t = time.time()
    rig.mon.send(P.encode("Estop"))
    assert wait_until(lambda: rig.watch.of("Estop", t), WAIT), "the Estop is on the bus"
    sent = rig.watch.of("Estop", t)[0][0]

    def answer():
        return [ts for ts, s in rig.watch.of("Heartbeat", sent) if s["State"] == STATES["estop"]]

    assert wait_until(answer, WAIT), f"no heartbeat reported the e-stop (state {rig.node.state})"
    assert rig.node.state == "estop"
    return answer()[0] - sent


def clear_faults(rig) -> None:
    rig.mon.send(P.encode("ClearFaults"))
    assert wait_until(lambda: rig.node.state == "ready", WAIT), rig.node.state


def heartbeat_fault(rig, since: float) -> list[int]:
    return [s["FaultCode"] for _t, s in rig.watch.of("Heartbeat", since)]


def deploy_outcome(rig, blob: bytes, **kw) -> str:
    try:
        deploy(blob, rig.host, **kw)
    except DeployError as exc:
        return exc.reason
    return "ok"


@pytest.fixture
def sim():
    with robot.make("light-circle", seed=0) as r:
        yield r


def lcs_ruleset(seed: int, population: int) -> dict:
    spec = ModuleSpec("lcs", (("light", 4),), "")
    cfg = LCSConfig(population_size=population)
    return controllers.build("monolithic", [spec], cfg, np.random.default_rng(seed)).to_dict()


# ----------------------------------------------------------------------------------------
# images with a valid CRC and mutated content
# ----------------------------------------------------------------------------------------

_META_SIZE = 36  # header: the metadata's size (u32); the total size is at 8, the CRC at 12


def with_crc(blob: bytes | bytearray) -> bytes:
    """The image with its header CRC fixed up (so only the content can be wrong)."""
    b = bytearray(blob)
    struct.pack_into("<I", b, 12, binary_crc(bytes(b)))
    return bytes(b)


def with_metadata(blob: bytes, meta: bytes) -> bytes:
    """The image with its trailing metadata JSON replaced (sizes and CRC fixed up)."""
    old = struct.unpack_from("<I", blob, _META_SIZE)[0]
    b = bytearray(blob[: len(blob) - old] + meta)
    struct.pack_into("<I", b, 8, len(b))
    struct.pack_into("<I", b, _META_SIZE, len(meta))
    return with_crc(b)


def metadata(blob: bytes) -> dict:
    size = struct.unpack_from("<I", blob, _META_SIZE)[0]
    return json.loads(blob[len(blob) - size :])


def crafted(blob: bytes) -> dict[str, bytes]:
    """The issue's crafted rule sets, each packed into a valid image of ``blob``'s rules."""
    meta = metadata(blob)
    out = {}

    def edit(name, fn):
        m = json.loads(json.dumps(meta))
        fn(m["extra"])
        out[name] = with_metadata(blob, json.dumps(m).encode())  # Infinity stays Infinity

    if "layout" in meta["extra"]:
        infinity = [["light", 1e999]]
        edit("inputs-infinity", lambda e: e["layout"]["modules"][0].update(inputs=infinity))
        edit("excitation-5", lambda e: e["layout"]["params"].update(excitation_levels=5))
        edit("excitation-empty", lambda e: e["layout"]["params"].update(excitation_levels=[]))
    else:  # the older envelope, with the inputs at the top
        edit("inputs-infinity", lambda e: e.update(inputs=[["light", 1e999]]))
    depth = 50_000
    deep = json.dumps(meta).encode()[:-2] + b',"deep":' + b"[" * depth + b"]" * depth + b"}}"
    out["metadata-50000-deep"] = with_metadata(blob, deep)
    return out


_VALUES = [None, True, 0, -1, 2**31, 2**64, 1e999, -1e999, float("nan"), 0.5, "", "x" * 300,
           [], {}, [[]], {"a": None}, ["light", 4], [["light", 99]], [0.25] * 5]  # fmt: skip


def _paths(node, path=()):
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:8]):
            yield from _paths(v, (*path, i))


def mutate(blob: bytes, rng: np.random.Generator) -> bytes:
    """A mutant of a valid image whose header CRC is valid again."""
    b = bytearray(blob)
    n = len(b)
    kind = int(rng.integers(6))
    if kind == 0:  # random bytes anywhere past the CRC field
        for pos in rng.integers(16, n, size=int(rng.integers(1, 9))):
            b[int(pos)] ^= int(rng.integers(1, 256))
    elif kind == 1:  # an extreme number in the header or the module descriptors
        end = min(n, 40 + 40 * struct.unpack_from("<H", b, 32)[0])
        pos = int(rng.integers(16, max(17, end - 4)))
        fmt = ["<I", "<H", "<B"][int(rng.integers(3))]
        extreme = [0, 1, 0xFF, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF][int(rng.integers(6))]
        struct.pack_into(fmt, b, pos, extreme & {"<I": 0xFFFFFFFF, "<H": 0xFFFF, "<B": 0xFF}[fmt])
    elif kind == 2:  # cut or extended, the header's sizes fixed up to match
        cut = int(rng.integers(41, n + 64))
        b = b[:cut] if cut <= n else b + bytearray(rng.integers(0, 256, cut - n, dtype=np.uint8))
        if len(b) >= 40:
            struct.pack_into("<I", b, 8, len(b))
    elif kind in (3, 4):  # one field of the metadata (configs, layout, extras) replaced
        meta = metadata(blob)
        paths = list(_paths(meta))[1:]
        path = paths[int(rng.integers(len(paths)))]
        node = meta
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = _VALUES[int(rng.integers(len(_VALUES)))]
        return with_metadata(blob, json.dumps(meta).encode())
    else:  # the issue's crafted rule sets
        made = crafted(blob)
        return made[sorted(made)[int(rng.integers(len(made)))]]
    return with_crc(b)


@pytest.fixture(scope="module")
def images() -> list[bytes]:
    """Real rule sets (tests/data/rulesets_v1), packed; the first (light-circle's) fits the
    light-circle robot of :func:`sim`, the others read messages it does not send."""
    out = []
    for path in sorted(DATA.glob("*.json"), key=lambda p: (p.name != "light-circle.json", p)):
        if path.name != "decisions.json":
            out.append(pack_ruleset(json.loads(path.read_text())))
    assert len(out) >= 5
    return out


def _survives(rig, blob: bytes) -> str:
    """Deploy ``blob``; the node must answer it, and go on serving: the outcome."""
    node = rig.node
    t = time.time()
    outcome = deploy_outcome(rig, blob, timeout_s=WAIT)
    assert outcome != "no_answer", "every transfer gets a DeployResult"
    assert node.running and not node.busy and node.deploy_phase == "idle"
    if outcome == "internal_error":  # the node tells the truth about it
        assert node.fault == "internal_error" and node.state == "fault"
        assert wait_until(lambda: FAULTS["internal_error"] in heartbeat_fault(rig, t), WAIT)
    else:
        assert node.fault == "none", node.last_error
    assert estop_answered(rig) < WAIT
    clear_faults(rig)
    assert node.fault == "none" and node.running
    return outcome


def _fuzz(sim, images, n: int, seed: int) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    outcomes: dict[str, int] = {}
    with node_rig(sim) as rig:
        hb0 = rig.node.stats["heartbeats"]
        for i in range(n):
            base = images[i % len(images)]
            outcome = _survives(rig, mutate(base, rng))
            outcomes[outcome] = outcomes.get(outcome, 0) + 1
        # still the node it was: a real rule set deploys and decides
        assert deploy_outcome(rig, images[0]) == "ok"
        assert rig.node.stats["heartbeats"] > hb0 and rig.node.running
    assert sum(outcomes.values()) == n
    return outcomes


def test_fuzzed_valid_crc_deploys_never_kill_the_node(sim, images):
    outcomes = _fuzz(sim, images, 40, seed=11)
    assert len(outcomes) >= 3, outcomes  # the mutants reach different checks


@pytest.mark.slow
def test_fuzzed_valid_crc_deploys_never_kill_the_node_full(sim, images):
    t0 = time.perf_counter()
    outcomes = _fuzz(sim, images, 1000, seed=12)
    print(f"1000 fuzzed deploys in {time.perf_counter() - t0:.1f} s: {outcomes}")


@pytest.mark.parametrize("name", ["inputs-infinity", "excitation-5", "excitation-empty",
                                  "metadata-50000-deep"])  # fmt: skip
def test_the_issues_crafted_rule_sets_are_refused_and_the_node_serves(sim, images, name):
    blob = crafted(images[0])[name]
    assert binary_crc(blob) == struct.unpack_from("<I", blob, 12)[0], "a valid CRC"
    with node_rig(sim) as rig:
        assert deploy_outcome(rig, images[0]) == "ok"
        good = rig.node.active_crc
        outcome = _survives(rig, blob)
        assert outcome not in ("ok", "no_answer")
        assert rig.node.active_crc == good, "the old rule set stays active"


def test_a_rule_set_reading_messages_the_robot_does_not_send_is_refused(sim, images):
    """heat-light's rules (light and heat) on light-circle's robot (no heat sensor): refused
    by the node itself, whatever path deployed them; one that fits is accepted after."""
    heat = json.loads((Path(__file__).parent / "data/rulesets_v1/heat-light.json").read_text())
    two = ModuleSpec("a", (("light", 4),), ""), ModuleSpec("b", (("light_b", 4),), "")
    wide = controllers.build("vectorial", list(two), LCSConfig(population_size=20),
                             np.random.default_rng(0)).to_dict()  # fmt: skip
    with node_rig(sim) as rig:
        for rs, word in ((heat, "danger reads heat:4"), (wide, "b reads light_b:4")):
            with pytest.raises(DeployError) as err:
                deploy(pack_ruleset(rs), rig.host)
            assert err.value.reason == "wrong_inputs" and "another world" in str(err.value)
            assert word in rig.node.last_deploy_error  # the node's log says which
            assert rig.node.active_ruleset is None and rig.node.fault == "none"
        assert deploy_outcome(rig, images[0]) == "ok"


# ----------------------------------------------------------------------------------------
# injected internal errors
# ----------------------------------------------------------------------------------------


class _Broken(Exception):
    """Not a documented refusal: what a bug would raise."""


def _raise(*_a, **_k):
    raise _Broken("injected")


class _BadDecisions(controllers.Controller):
    """A controller whose decisions raise."""

    def decide(self, messages):
        raise ZeroDivisionError("injected")


def _faulted(rig, since: float) -> None:
    node = rig.node
    assert wait_until(lambda: node.fault == "internal_error", WAIT), node.fault
    assert node.state == "fault" and node.running and node.error is not None
    assert wait_until(lambda: FAULTS["internal_error"] in heartbeat_fault(rig, since), WAIT)
    assert node.stats["internal_errors"] >= 1


def test_an_exception_while_checking_a_rule_set_is_refused_and_faults(sim, images, monkeypatch):
    with node_rig(sim) as rig:
        node = rig.node
        r = CanRobot(rig.host, 1)
        try:
            r.step(0b0101)
            t = time.time()
            monkeypatch.setattr(sim2real.receiver, "build_controller", _raise)
            with pytest.raises(DeployError) as err:
                r.deploy(images[0])
            assert err.value.reason == "internal_error" and "ClearFaults" in str(err.value)
            _faulted(rig, t)
            assert "_Broken" in node.last_error and node.active_ruleset is None
            # the motors stay stopped: a command is refused, the world advances without it
            r.step(0b0101)
            assert r.last_motor_applied == 0 and node.stats["refused"] >= 1
            x = sim.robot_position()[0]
            for _ in range(3):
                r.step(0b0101)
                assert r.last_motor_applied == 0
            assert sim.robot_position()[0] == pytest.approx(x, abs=1e-4)
            assert estop_answered(rig) < WAIT
            clear_faults(rig)
            monkeypatch.undo()
            assert r.deploy(images[0]) == node.active_crc
            r.step(0b0101)
            assert r.last_motor_applied == 0b0101 and node.fault == "none"
        finally:
            r.close()


def test_a_rebuild_that_raises_faults_and_decide_says_error(sim, images, monkeypatch):
    with node_rig(sim) as rig:
        r = CanRobot(rig.host, 1)
        try:
            r.deploy(images[0])
            t = time.time()
            monkeypatch.setattr(sim2real.onboard, "build_controller", _raise)
            r.set_onboard(True, learning=False, seed=3)
            _faulted(rig, t)
            with pytest.raises(NodeError, match="failed"):
                r.decide()
            assert estop_answered(rig) < WAIT
        finally:
            r.close()


def test_a_decide_that_raises_faults_with_the_motors_stopped(sim, images, monkeypatch):
    def bad_controller(ruleset, seed=0, engine="python"):
        return _BadDecisions()

    monkeypatch.setattr(sim2real.receiver, "build_controller", bad_controller)
    monkeypatch.setattr(sim2real.onboard, "build_controller", bad_controller)
    with node_rig(sim) as rig:
        r = CanRobot(rig.host, 1)
        try:
            r.deploy(images[0])
            r.set_onboard(True, learning=False, seed=0)
            t = time.time()
            with pytest.raises(NodeError, match="the onboard decision failed"):
                r.decide()
            _faulted(rig, t)
            assert "onboard decide" in rig.node.last_error
            r.step(0b0101)
            assert r.last_motor_applied == 0
            assert estop_answered(rig) < WAIT
        finally:
            r.close()


class _Unpublishable(RecordingRobot):
    """Once ``bad`` is set its observations cannot be published (a 4-bit message of 99):
    the node's loop body raises, as a bug in it would."""

    def __init__(self, inner):
        super().__init__(inner)
        self.bad = threading.Event()

    def step(self, motor):
        obs = super().step(motor)
        if self.bad.is_set():
            obs = dataclasses.replace(obs, messages={**obs.messages, "light": 99})
        return obs


def test_an_error_in_the_loop_body_stops_the_motors_and_the_node_goes_on(sim):
    body = _Unpublishable(sim)
    with node_rig(body, mode="realtime") as rig:
        node = rig.node
        task = rig.host.send_periodic(P.encode("MotorCmd", Motor=0b0001, Seq=1, Speed=0), 0.05)
        try:
            assert wait_until(lambda: sum(s[1] == 1 for s in body.snapshot()) >= 3, WAIT)
            t = time.time()
            body.bad.set()
            _faulted(rig, t)
            t_seen = time.monotonic()
            hb = node.stats["heartbeats"]
            assert wait_until(lambda: len([s for s in body.snapshot() if s[0] > t_seen]) >= 4, WAIT)
            after = [s for s in body.snapshot() if s[0] > t_seen]
            assert all(s[1] == 0 for s in after), "every period after the fault applied stay"
            assert node.stats["heartbeats"] >= hb + 2 and node.stats["refused"] >= 1
            assert node.running and node.state == "fault"
            assert estop_answered(rig) < WAIT
            body.bad.clear()
            rig.mon.send(P.encode("ClearFaults"))
            assert wait_until(lambda: node.state == "running", WAIT), node.state
            t_ok = time.monotonic()
            assert wait_until(lambda: any(s[1] for s in body.snapshot() if s[0] > t_ok), WAIT)
        finally:
            task.stop()


# ----------------------------------------------------------------------------------------
# responsiveness: a 1 MiB rule set, and rebuilding its controller
# ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mib_blob() -> bytes:
    """A 1 MiB rule set: 65,535 classifiers (the most a module holds) and a padding field."""
    rs = lcs_ruleset(0, 65_535)
    rs["padding"] = ""
    rs["padding"] = "x" * (MAX_BINARY_SIZE - len(pack_ruleset(rs)))
    blob = pack_ruleset(rs)
    assert len(blob) == MAX_BINARY_SIZE
    return blob


def _judge_timing(rig, canary: Canary, estops: list[tuple[float, float, str]], t0: float):
    """Every Estop within one period of its arrival, heartbeats at most 1.5 periods apart
    (each allowed the stall of the whole interpreter seen over the same interval)."""
    slow = []
    for sent, latency, phase in estops:
        allowed = ESTOP_BOUND + canary.stall(sent, sent + latency)
        if latency > allowed:
            slow.append((phase, round(latency, 3), round(allowed, 3)))
    assert not slow, f"Estop answered late (phase, s, allowed s): {slow}"
    hbs = [t for t, _s in rig.watch.of("Heartbeat", t0)]
    late = []
    for a, b in zip(hbs, hbs[1:], strict=False):
        allowed = HB_BOUND + canary.stall(a, b)
        if b - a > allowed:
            late.append((round(a - t0, 2), round(b - a, 3), round(allowed, 3)))
    assert not late, f"heartbeat gaps (at s, gap s, allowed s): {late}"
    gaps = [b - a for a, b in zip(hbs, hbs[1:], strict=False)]
    excused = sum(g > HB_BOUND for g in gaps) + sum(lat > ESTOP_BOUND for _s, lat, _p in estops)
    return max(gaps), excused


def _estop_cycle(rig, estops, phase: str) -> None:
    latency = estop_answered(rig)
    estops.append((rig.watch.of("Estop")[-1][0], latency, phase))
    time.sleep(0.03)
    clear_faults(rig)


def test_estop_and_heartbeats_while_checking_1mib_and_rebuilding(sim, mib_blob):
    gc.collect()
    canary = Canary()
    with node_rig(sim, mode="realtime") as rig:  # the node's defaults: deploy_timeout_s=5
        node = rig.node
        assert wait_until(lambda: not node.busy, WAIT), "the warm-up ends"
        canary.start()
        t0 = time.time()
        estops: list[tuple[float, float, str]] = []
        result: dict = {}

        def host():
            t = time.perf_counter()
            try:
                result["crc"] = deploy(mib_blob, rig.host)  # the default timeout
            except Exception as exc:  # noqa: BLE001 - judged below
                result["error"] = exc
            result["s"] = time.perf_counter() - t

        sender = threading.Thread(target=host, name="deploy-1mib")
        sender.start()
        try:
            while sender.is_alive():
                phase = node.deploy_phase
                if phase == "idle":
                    time.sleep(0.01)
                    continue
                _estop_cycle(rig, estops, phase)
                time.sleep(0.2 if phase == "receiving" else 0.05)
        finally:
            sender.join(deploy_timeout(MAX_BINARY_SIZE))
        assert "error" not in result, result
        assert result["crc"] == node.active_crc == zlib.crc32(mib_blob)
        _judge_timing(rig, canary, estops, t0)
        checking = sum(p == "checking" for _t, _l, p in estops)
        assert checking >= 3, f"Estops while the node checked the rule set: {checking}"
        # rebuilding its controller (OnboardControl with new seeds): Decide says busy
        busy = []
        seq = 0
        for seed in (1, 2):
            rig.mon.send(P.encode("OnboardControl", Enable=1, Learning=0, Seed=seed))
            assert wait_until(lambda: node.busy, WAIT)
            while node.busy:
                seq += 1
                t = time.time()
                rig.mon.send(P.encode("Decide", Seq=seq))
                _estop_cycle(rig, estops, "building")

                def answer(seq=seq, t=t):
                    return [s for _t, s in rig.watch.of("Decision", t) if s["Seq"] == seq]

                assert wait_until(answer, WAIT)
                if node.busy:  # answered before the new controller was in
                    busy.append(answer()[0]["Status"])
            assert node.onboard and not node.busy
        assert sum(p == "building" for _t, _l, p in estops) >= 4
        assert busy and set(busy) == {DECISIONS["busy"]}, busy
        rig.mon.send(P.encode("Decide", Seq=seq + 1))
        assert wait_until(lambda: node.stats["decisions"] == 1, WAIT), "then it decides"
        worst, excused = _judge_timing(rig, canary, estops, t0)
        canary.stop()
    worst_estop = max(latency for _t, latency, _p in estops)
    print(
        f"1 MiB deploy {result['s']:.1f} s; {len(estops)} Estops, worst {worst_estop * 1e3:.0f} "
        f"ms; worst heartbeat gap {worst * 1e3:.0f} ms; {excused} over the bound during a "
        "stall of the whole interpreter"
    )


def test_decide_answers_busy_until_the_rebuilt_controller_is_in():
    """The runtime alone, its rebuilds held: no decision from a half-built (or the old)
    controller; once swapped in, the decisions are those of the rule set with the new seed."""
    rs = sim2real.unpack_ruleset(pack_ruleset(lcs_ruleset(1, 100)))
    held: list = []
    rt = sim2real.onboard.OnboardRuntime(lambda job, done: held.append((job, done)))
    rt.install(rs, sim2real.onboard.build_controller(rs, 0), crc=1)
    rt.control(enable=True, learning=False, seed=9)
    assert rt.building and len(held) == 1
    assert rt.decide(1, {"light": 3}).status == DECISIONS["busy"]
    assert rt.decide(1, {"light": 3}).status == DECISIONS["busy"], "busy is not remembered"
    job, done = held.pop()
    done(job(), None)
    local = sim2real.onboard.build_controller(rs, 9)  # the onboard semantics, seed 9
    local.learning = False
    for seq, light in enumerate([3, 5, 12, 0, 7, 9, 1, 15], start=2):
        d = rt.decide(seq, {"light": light})
        assert d.status == DECISIONS["ok"] and d.motor == local.act({"light": light})
    # a rebuild overtaken by a newer one is dropped
    rt.control(enable=True, learning=False, seed=10)
    rt.control(enable=True, learning=False, seed=11)
    (job1, done1), (job2, done2) = held
    done2(job2(), None)
    assert not rt.building
    controller = rt.controller
    done1(job1(), None)
    assert rt.controller is controller


# ----------------------------------------------------------------------------------------
# the deploy protocol
# ----------------------------------------------------------------------------------------


def _result_for(rig, crc: int, since: float) -> dict:
    def got():
        return [s for _t, s in rig.watch.of("DeployResult", since) if s["Crc"] == crc]

    assert wait_until(got, WAIT), f"no DeployResult for CRC 0x{crc:08x}"
    return got()[0]


@pytest.mark.parametrize(
    "size,reason",
    [
        (0, "bad_size"),
        (MAX_BINARY_SIZE + 1, "too_large"),
        (0xFFFFFFFF, "too_large"),
        (2000, "too_large"),
    ],  # fmt: skip
)
def test_every_announcement_is_answered(sim, size, reason):
    """Sizes outside the DBC's range (1..1048576) or above the node's memory: refused."""
    with node_rig(sim, max_ruleset_bytes=1000) as rig:
        t = time.time()
        crc = 0x1234_0000 + size % 0xFFFF
        frame = can.Message(arbitration_id=IDS["DeployBegin"], is_extended_id=False,
                            data=struct.pack("<II", size, crc))  # fmt: skip
        rig.mon.send(frame)
        sig = _result_for(rig, crc, t)
        assert sig["Accepted"] == 0 and sig["Reason"] == REASONS[reason]
        assert sig["Detail"] == min(size, 0xFFFF)
        assert rig.node.stats["deploys_rejected"] == 1 and rig.node.stats["garbage"] == 0
        # and one the node takes is answered too: DeployReady, echoing size and CRC
        rig.mon.send(P.encode("DeployBegin", Size=500, Crc=77))
        assert wait_until(lambda: rig.watch.of("DeployReady", t), WAIT)
        assert rig.watch.of("DeployReady", t)[0][1] == {"Size": 500, "Crc": 77}
        assert rig.node.deploy_phase == "receiving"


def test_a_second_announcement_is_refused_and_the_first_transfer_goes_on(sim):
    blob_a = pack_ruleset(lcs_ruleset(4, 12_000))  # about 100 kB: a transfer of a second
    blob_b = pack_ruleset(lcs_ruleset(5, 50))
    with node_rig(sim) as rig:
        node = rig.node
        result: dict = {}

        def host_a():
            try:
                result["a"] = deploy(blob_a, rig.host)
            except Exception as exc:  # noqa: BLE001 - judged below
                result["a"] = exc

        sender = threading.Thread(target=host_a, name="host-a")
        sender.start()
        try:
            assert wait_until(lambda: node.deploy_phase == "receiving", WAIT, step=0.001)
            # a second host announces its own transfer meanwhile: refused at once
            t = time.perf_counter()
            with vbus(rig.channel) as other, pytest.raises(DeployError) as err:
                deploy(blob_b, other, timeout_s=WAIT)
            answered = time.perf_counter() - t
        finally:
            sender.join(WAIT * 3)
        assert err.value.reason == "busy" and "in progress" in str(err.value)
        assert answered < 2.0, f"the refusal took {answered:.2f} s"
        assert result["a"] == zlib.crc32(blob_a) == node.active_crc, result
        assert deploy(blob_b, rig.host) == node.active_crc, "and later it is taken"


def test_the_default_deploy_timeout_scales_with_the_size():
    assert deploy_timeout(3200) == pytest.approx(10.32)
    assert deploy_timeout(MAX_BINARY_SIZE) > 100  # a 1 MiB deploy took 11-19 s here


# ----------------------------------------------------------------------------------------
# the numba warm-up
# ----------------------------------------------------------------------------------------

_FIRST_DECIDE = """
import json, sys, time
import can, robot
from sim2real import CanRobot, RobotNode
with robot.make("light-circle", seed=0) as sim, \\
        can.Bus(interface="virtual", channel="w") as nb, \\
        can.Bus(interface="virtual", channel="w") as hb:
    with RobotNode(nb, sim, mode="lockstep") as node:
        r = CanRobot(hb, 1)
        r.deploy(sys.argv[1])
        r.set_onboard(True, learning=False, seed=0)
        deadline = time.monotonic() + 60
        while (node.busy or node.warm_up_s is None) and time.monotonic() < deadline:
            time.sleep(0.01)
        t = time.perf_counter()
        r.decide()
        first = time.perf_counter() - t
        t = time.perf_counter()
        r.decide()
        second = time.perf_counter() - t
        r.close()
print(json.dumps({"first": first, "second": second, "warm_up": node.warm_up_s}))
"""


def test_the_first_decide_does_not_pay_for_numba():
    """In a fresh process (numba not loaded yet): the node's start-up warm-up loads the
    kernels, so the first Decide costs what the second does, not ~0.3 s."""
    env = {k: v for k, v in os.environ.items() if k != "ANIMAT_NO_NUMBA"}
    proc = subprocess.Popen(
        [sys.executable, "-c", _FIRST_DECIDE, str(DATA / "light-circle.json")],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,  # its own group, killed whole below (only SIGKILL is sent)
    )  # fmt: skip
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err[-2000:]
    got = json.loads(out.strip().splitlines()[-1])
    assert got["warm_up"] is not None and got["warm_up"] > 0
    assert got["first"] < 0.1, got
