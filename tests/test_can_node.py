"""RobotNode, the firmware twin: a DBC-only peer, watchdog, e-stop, garbage, bus errors.

Real-time tests use the node's own 0.1 s period and wide margins so that a loaded machine
does not make them flaky; the bounds asserted are the issue's (watchdog_s plus one period).
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import can
import cantools
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robot
from sim2real import CanRobot, ImpairedBus, RobotNode
from sim2real.protocol import InvalidFrame, Protocol
from sim2real.testing import (
    FrameLog,
    RecordingRobot,
    no_open_buses,  # noqa: F401 - autouse fixture
    unique_channel,
    wait_until,
)

DBC_FILE = Path(__file__).resolve().parents[1] / "sim2real" / "robot.dbc"
WATCHDOG = 0.25
PERIOD = 0.1
#: Scheduling slack allowed on top of the issue's bounds (a loaded 2-core machine).
SLACK = 0.1


def vbus(channel):
    return can.Bus(interface="virtual", channel=channel)


@pytest.fixture
def sim():
    with robot.make("light-circle", seed=0) as r:
        r.set_position("robot", 0.0, 0.0)
        yield r


# ----------------------------------------------------------------------------------------
# a peer that knows only the DBC
# ----------------------------------------------------------------------------------------


def test_peer_with_only_the_dbc_drives_the_node(sim):
    """cantools + python-can and the DBC file: no project code on the peer's side."""
    db = cantools.database.load_file(str(DBC_FILE))
    hb = db.get_message_by_name("Heartbeat")
    cmd = db.get_message_by_name("MotorCmd")
    status = db.get_message_by_name("CycleStatus")
    sensor = db.get_message_by_name("SensorMsgs")
    ch = unique_channel("peer")
    with vbus(ch) as node_bus, vbus(ch) as peer:
        node = RobotNode(node_bus, sim, node_id=1, watchdog_s=WATCHDOG, mode="realtime")
        with node:
            # the node's heartbeat, decoded from the DBC alone
            first = None
            deadline = time.monotonic() + 2
            while first is None and time.monotonic() < deadline:
                m = peer.recv(0.2)
                if m is not None and m.arbitration_id == hb.frame_id:
                    first = hb.decode(m.data)
            assert first is not None and str(first["State"]) == "ready"
            x0, _ = sim.robot_position()
            statuses, sensors, states = [], [], set()
            t_end = time.monotonic() + 1.2
            seq = 0
            while time.monotonic() < t_end:
                seq = (seq + 1) & 0xFF
                peer.send(
                    can.Message(
                        arbitration_id=cmd.frame_id,
                        data=cmd.encode({"Motor": 0b0101, "Seq": seq, "Speed": 0}),
                        is_extended_id=False,
                    )
                )
                stop = time.monotonic() + 0.05
                while (left := stop - time.monotonic()) > 0:
                    m = peer.recv(left)
                    if m is None:
                        continue
                    if m.arbitration_id == status.frame_id:
                        statuses.append(status.decode(m.data))
                    elif m.arbitration_id == sensor.frame_id:
                        sensors.append(sensor.decode(m.data))
                    elif m.arbitration_id == hb.frame_id:
                        states.add(str(hb.decode(m.data)["State"]))
    x1, _ = sim.robot_position()
    assert x1 - x0 > 0.1, "the peer's 'move east' commands moved the simulated robot east"
    assert "running" in states
    assert any(s["Motor"] == 0b0101 for s in statuses)
    assert statuses[-1]["Cycle"] > statuses[0]["Cycle"]
    # the light is on the robot's east (circle, radius 1.2 m): the E bit of the light message
    assert sensors and all(s["Present"] & (1 << 3) for s in sensors)
    assert any(int(s["Light"]) & 0b0100 for s in sensors)


def test_peer_lockstep_one_period_per_new_seq(sim):
    db = cantools.database.load_file(str(DBC_FILE))
    cmd = db.get_message_by_name("MotorCmd")
    status = db.get_message_by_name("CycleStatus")
    ch = unique_channel("peer-ls")
    with vbus(ch) as node_bus, vbus(ch) as peer, RobotNode(node_bus, sim, mode="lockstep"):

        def send(seq):
            data = cmd.encode({"Motor": 0b0001, "Seq": seq, "Speed": 0})
            peer.send(can.Message(arbitration_id=cmd.frame_id, is_extended_id=False, data=data))
            deadline = time.monotonic() + 2
            while time.monotonic() < deadline:
                m = peer.recv(0.5)
                if m is not None and m.arbitration_id == status.frame_id:
                    s = status.decode(m.data)
                    if s["Seq"] == seq:
                        return s
            raise AssertionError("no CycleStatus")

        cycles = [send(s)["Cycle"] for s in (1, 2, 3)]
        again = send(3)["Cycle"]  # a retransmission: republished, no step
    assert cycles == [1, 2, 3] and again == 3


# ----------------------------------------------------------------------------------------
# watchdog and e-stop (real time)
# ----------------------------------------------------------------------------------------


def _motor_frame(p, motor, seq=1):
    return p.encode("MotorCmd", Motor=motor, Seq=seq, Speed=0)


def test_watchdog_stops_within_watchdog_plus_one_period(sim):
    rec = RecordingRobot(sim)
    p = Protocol(1)
    ch = unique_channel("wd")
    with vbus(ch) as node_bus, vbus(ch) as host:
        node = RobotNode(node_bus, rec, watchdog_s=WATCHDOG, mode="realtime")
        with node:
            for i in range(12):  # 0.6 s of "move north"
                host.send(_motor_frame(p, 0b0001, i))
                time.sleep(0.05)
            t_last = time.monotonic()
            assert node.state == "running"
            time.sleep(WATCHDOG + PERIOD + 0.8)
            state = node.state
            trips = node.stats["watchdog_trips"]
    steps = rec.snapshot()
    assert state == "ready" and trips == 1
    moving = [s for s in steps if s[0] < t_last and s[1] == 0b0001]
    assert len(moving) >= 3, "the commands moved the robot"
    bound = t_last + WATCHDOG + PERIOD + SLACK
    after = [s for s in steps if s[0] > bound]
    assert len(after) >= 2
    assert all(s[1] & 1 == 0 for s in after), "motors stopped after watchdog_s + one period"
    xs = {round(s[3], 6) for s in after}
    assert len(xs) == 1, "and the robot stands still"


def test_estop_stops_at_once_and_latches_until_clear_fault(sim):
    rec = RecordingRobot(sim)
    p = Protocol(1)
    ch = unique_channel("estop")
    with vbus(ch) as node_bus, vbus(ch) as host:
        node = RobotNode(node_bus, rec, watchdog_s=WATCHDOG, mode="realtime")
        log = FrameLog()
        with node, can.Notifier(host, [log], timeout=0.05) as _notifier:
            task = host.send_periodic(_motor_frame(p, 0b0001), 0.05)
            assert wait_until(lambda: node.state == "running", 2)
            time.sleep(0.3)
            host.send(p.encode("Estop"))
            t_estop = time.monotonic()
            time.sleep(0.6)  # commands keep coming: they are refused
            state_latched = node.state
            refused = node.stats["refused"]
            host.send(p.encode("ClearFaults"))
            t_clear = time.monotonic()
            time.sleep(0.5)
            state_after = node.state
            task.stop()
            hb_id = p.frame_id("Heartbeat")
            hbs = [(t, p.decode(m)[1]) for t, m in log.of(hb_id)]
    steps = rec.snapshot()
    assert state_latched == "estop" and refused >= 5
    stopped = [s for s in steps if t_estop + 0.02 < s[0] < t_clear]
    assert len(stopped) >= 3 and all(s[1] == 0 for s in stopped), "stopped at once, stays so"
    assert len({round(s[3], 6) for s in stopped}) == 1
    # the heartbeats report the latched e-stop (the node also sends one at once)
    assert any(sig["State"] == 4 for t, sig in hbs if t_estop < t < t_clear)
    # after ClearFaults the next commands move it again
    assert state_after == "running"
    assert any(s[1] == 0b0001 for s in steps if s[0] > t_clear)


def test_estop_in_lockstep_advances_with_motors_stopped(sim):
    ch = unique_channel("estop-ls")
    with vbus(ch) as node_bus, vbus(ch) as host_bus:
        with RobotNode(node_bus, sim, mode="lockstep") as node:
            r = CanRobot(host_bus, 1)
            try:
                r.step(0b0101)
                r.estop()
                assert wait_until(lambda: node.state == "estop", 2)
                obs = r.step(0b0101)  # the world advances, the motors do not
                assert r.last_motor_applied == 0 and obs.cycle == 2
                x = sim.robot_position()[0]
                for _ in range(3):
                    r.step(0b0101)
                    assert r.last_motor_applied == 0
                assert sim.robot_position()[0] == pytest.approx(x, abs=1e-4)
                assert r.state == "estop"  # from the node's heartbeat
                r.clear_fault()
                assert wait_until(lambda: node.state != "estop", 2)
                r.step(0b0101)
                assert r.last_motor_applied == 0b0101
                assert sim.robot_position()[0] > x + 0.01
            finally:
                r.close()


# ----------------------------------------------------------------------------------------
# garbage in
# ----------------------------------------------------------------------------------------

_DB = cantools.database.load_file(str(DBC_FILE))
_HOST_IDS = {m.frame_id: m for m in _DB.messages if m.senders == ["Host"]}
_ISOTP = _DB.get_message_by_name("IsoTpToRobot").frame_id
_HB = {m.frame_id: m for m in _DB.messages if m.name == "Heartbeat"}


def _valid_by_dbc(msg: can.Message, ids=None) -> bool:
    """A command the node must act on, judged from the DBC alone."""
    if msg.is_extended_id or msg.is_remote_frame or msg.arbitration_id == _ISOTP:
        return False  # ISO-TP segments without a DeployBegin are garbage to the node
    m = (_HOST_IDS if ids is None else ids).get(msg.arbitration_id)
    if m is None or len(msg.data) != m.length:
        return False
    values = m.decode(bytes(msg.data), decode_choices=False)
    return all(s.minimum <= values[s.name] <= s.maximum for s in m.signals)


_frames = st.builds(
    lambda arb, ext, data, remote: can.Message(
        arbitration_id=arb if ext else arb & 0x7FF,
        is_extended_id=ext,
        data=b"" if remote else data,
        is_remote_frame=remote,
        dlc=len(data),
    ),
    arb=st.one_of(
        st.sampled_from(sorted(_HOST_IDS) + [m.frame_id for m in _DB.messages]),
        st.integers(0x20, 0x3F),  # node 1's block
        st.integers(0, 0x7FF),  # any node
        st.integers(0, 0x1FFFFFFF),
    ),
    ext=st.booleans(),
    data=st.binary(min_size=0, max_size=8),
    remote=st.booleans(),
)


def test_garbage_leaves_the_node_running_with_regular_heartbeats(sim):
    p = Protocol(1)
    ch = unique_channel("garbage")
    hb_id = p.frame_id("Heartbeat")
    with vbus(ch) as node_bus, vbus(ch) as peer, vbus(ch) as monitor:
        log = FrameLog()
        node = RobotNode(node_bus, sim, watchdog_s=WATCHDOG, mode="realtime")
        with node, can.Notifier(monitor, [log], timeout=0.05) as _n:
            assert wait_until(lambda: node.state == "ready", 2)
            cycle0 = sim.cycle
            sent = [0]

            @settings(max_examples=120, deadline=None,
                      suppress_health_check=[HealthCheck.function_scoped_fixture,
                                             HealthCheck.filter_too_much])  # fmt: skip
            @given(st.lists(_frames, min_size=1, max_size=8))
            def feed(frames):
                # garbage only; and no well-formed heartbeat look-alikes, which would blur
                # the measurement of the node's own heartbeat (they are ignored all the same)
                frames = [f for f in frames if not _valid_by_dbc(f) and not _valid_by_dbc(f, _HB)]
                if not frames:
                    return
                before = node.stats["rx"]
                counted = node.stats["garbage"] + node.stats["other_node"]
                for f in frames:
                    peer.send(f)
                sent[0] += len(frames)
                assert wait_until(lambda: node.stats["rx"] >= before + len(frames), 3)
                assert node.stats["garbage"] + node.stats["other_node"] == counted + len(frames)
                assert node.running and node.state == "ready"

            t0 = time.monotonic()
            feed()
            elapsed = time.monotonic() - t0
            if elapsed < 1.0:
                time.sleep(1.0 - elapsed)  # enough heartbeats to judge their rhythm
            assert node.state == "ready" and node.running
            assert node.stats["steps"] >= 1 and node.stats["refused"] == 0
            hbs = []
            for t, m in log.of(hb_id):
                try:
                    hbs.append((t, p.decode(m, sender="Robot")[1]))
                except InvalidFrame:
                    pass  # the peer's garbage on the heartbeat id
    assert sent[0] > 50
    # the robot never moved: every period applied "stay"
    assert sim.cycle > cycle0
    # heartbeat: every 100 ms, counter +1 each time, state ready throughout
    assert len(hbs) >= 8
    gaps = [b[0] - a[0] for a, b in zip(hbs, hbs[1:], strict=False)]
    assert max(gaps) < 0.35 and 0.07 < statistics.median(gaps) < 0.14
    counters = [s["Counter"] for _, s in hbs]
    assert all((b - a) % 256 == 1 for a, b in zip(counters, counters[1:], strict=False))
    assert all(s["State"] == 1 for _, s in hbs)


def test_frames_for_another_node_are_ignored(sim):
    other = Protocol(2)
    ch = unique_channel("other")
    with vbus(ch) as node_bus, vbus(ch) as peer:
        with RobotNode(node_bus, sim, mode="lockstep") as node:
            for seq in range(5):
                peer.send(other.encode("MotorCmd", Motor=1, Seq=seq, Speed=0))
            peer.send(other.encode("Estop"))
            assert wait_until(lambda: node.stats["other_node"] == 6, 2)
            assert node.state == "ready" and node.stats["steps"] == 0


# ----------------------------------------------------------------------------------------
# bus errors and robot errors
# ----------------------------------------------------------------------------------------


def test_bus_error_faults_with_motors_stopped_and_recovers(sim):
    rec = RecordingRobot(sim)
    p = Protocol(1)
    ch = unique_channel("buserr")
    raw_node = vbus(ch)
    with ImpairedBus(raw_node) as node_bus, vbus(ch) as host:
        node = RobotNode(node_bus, rec, watchdog_s=WATCHDOG, mode="realtime")
        with node:
            task = host.send_periodic(_motor_frame(p, 0b0001), 0.05)
            assert wait_until(lambda: node.state == "running", 2)
            time.sleep(0.25)
            node_bus.set_failed(True)
            t_fail = time.monotonic()
            assert wait_until(lambda: node.state == "fault", 1)
            assert node.fault == "bus_error"
            time.sleep(0.5)
            node_bus.set_failed(False)
            t_ok = time.monotonic()
            assert wait_until(lambda: node.state == "running", 2), node.state
            assert node.fault == "none" and node.running
            time.sleep(0.3)
            task.stop()
    steps = rec.snapshot()
    during = [s for s in steps if t_fail + PERIOD + SLACK < s[0] < t_ok]
    assert during and all(s[1] == 0 for s in during), "motors stopped during the bus error"
    assert any(s[1] == 0b0001 for s in steps if s[0] > t_ok), "and it drives again after"
    assert node.stats["bus_errors"] >= 1


def test_robot_error_latches_until_clear_fault(sim):
    rec = RecordingRobot(sim)
    ch = unique_channel("roboterr")
    with vbus(ch) as node_bus, vbus(ch) as host_bus:
        with RobotNode(node_bus, rec, mode="lockstep") as node:
            r = CanRobot(host_bus, 1)
            try:
                r.step(1)
                rec.fail.set()
                r.step(1)
                assert node.state == "fault" and node.fault == "robot_error"
                rec.fail.clear()
                r.step(1)  # still latched: refused, motors stopped
                assert r.last_motor_applied == 0 and node.stats["refused"] >= 1
                r.clear_fault()
                assert wait_until(lambda: node.state == "ready", 2)
                r.step(1)
                assert r.last_motor_applied == 1
            finally:
                r.close()


# ----------------------------------------------------------------------------------------
# CanRobot against the node
# ----------------------------------------------------------------------------------------


def test_can_robot_matches_sim_robot_step_by_step():
    """Same world, same motors: the CanRobot's observations are the SimRobot's."""
    motors = [5, 5, 1, 1, 0, 9, 13, 15, 3, 7] * 3
    with robot.make("heat-light", seed=4) as ref:
        expect = [ref.observe()] + [ref.step(m) for m in motors]
    ch = unique_channel("twin")
    with robot.make("heat-light", seed=4) as sim, vbus(ch) as node_bus, vbus(ch) as host_bus:
        with RobotNode(node_bus, sim, mode="lockstep"):
            r = CanRobot(host_bus, 1)
            try:
                got = [r.observe()] + [r.step(m) for m in motors]
                again = r.reset(4)
            finally:
                r.close()
    for a, b in zip(expect, got, strict=True):
        assert a.cycle == b.cycle
        assert a.messages == b.messages and list(a.messages) == list(b.messages)
        assert a.widths == b.widths
        for side_a, side_b in zip(a.raw["us"], b.raw["us"], strict=True):
            assert side_b == pytest.approx(min(side_a, 65.535), abs=6e-4)
        for side_a, side_b in zip(a.raw["ir"], b.raw["ir"], strict=True):
            assert side_b == pytest.approx(side_a, abs=6e-5)
    assert again.cycle == 0 and again.messages == expect[0].messages


def test_can_robot_times_out_without_a_node():
    ch = unique_channel("nonode")
    with vbus(ch) as host_bus, pytest.raises(TimeoutError, match="no heartbeat"):
        CanRobot(host_bus, 1, connect_timeout_s=0.2)


def test_speed_field_sets_the_robot_speed(sim):
    ch = unique_channel("speed")
    with vbus(ch) as node_bus, vbus(ch) as host_bus, RobotNode(node_bus, sim, mode="lockstep"):
        r = CanRobot(host_bus, 1)
        try:
            x0 = sim.robot_position()[0]
            for _ in range(10):
                r.step(0b0101, speed_mm_s=100)  # half the default 0.2 m/s
            x1 = sim.robot_position()[0]
            for _ in range(10):
                r.step(0b0101)
            x2 = sim.robot_position()[0]
        finally:
            r.close()
    assert math.isclose(x1 - x0, 0.1, abs_tol=0.02)
    assert math.isclose(x2 - x1, 0.2, abs_tol=0.02)


def test_node_argument_errors(sim):
    ch = unique_channel("args")
    with vbus(ch) as b:
        with pytest.raises(ValueError, match="mode"):
            RobotNode(b, sim, mode="fast")
        with pytest.raises(ValueError, match="watchdog_s"):
            RobotNode(b, sim, watchdog_s=0)
        with pytest.raises(TypeError, match="RobotInterface"):
            RobotNode(b, object())
        node = RobotNode(b, sim, mode="lockstep").start()
        with pytest.raises(RuntimeError, match="already started"):
            node.start()
        node.stop()
        node.stop()  # safe twice
