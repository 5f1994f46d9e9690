"""RobotNode, the firmware twin: a DBC-only peer, watchdog, e-stop, garbage, bus errors.

Real-time tests run on the node's own 0.1 s period on a machine that may be loaded (2 cores
shared with other test runs), so they wait for events (the node's state and counters) with
generous timeouts and judge by ordering and counts: a step the node began after it was seen
in e-stop, fault or after its watchdog trip applied "stay", whatever the timing. Where a
bound in time is the product's promise (the watchdog) it is asserted with a margin (SLACK)
that scheduling delays on a loaded machine do not reach, and a broken watchdog would.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import can
import cantools
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robot
from sim2real import CanRobot, ImpairedBus, RobotNode
from sim2real.protocol import STATES, InvalidFrame, Protocol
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
#: Scheduling delay allowed on top of a promised bound (the node's thread and the test's
#: share 2 loaded cores); far below what a missing safety stop would show.
SLACK = 0.5
#: How long to wait for an event that normally takes a fraction of a second.
WAIT = 5.0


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
            deadline = time.monotonic() + WAIT
            while first is None and time.monotonic() < deadline:
                m = peer.recv(0.2)
                if m is not None and m.arbitration_id == hb.frame_id:
                    first = hb.decode(m.data)
            assert first is not None and str(first["State"]) == "ready"
            x0, _ = sim.robot_position()
            statuses, sensors, states = [], [], set()
            seq = 0
            deadline = time.monotonic() + 4 * WAIT
            # "move east" every 50 ms until 10 periods applied it and a heartbeat said running
            while time.monotonic() < deadline and (
                sum(s["Motor"] == 0b0101 for s in statuses) < 10 or "running" not in states
            ):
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
    assert "running" in states
    assert sum(s["Motor"] == 0b0101 for s in statuses) >= 10
    assert x1 - x0 > 0.1, "10 periods of 'move east' (0.02 m each) moved the robot east"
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
            deadline = time.monotonic() + WAIT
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


def _steps_after(rec: RecordingRobot, t: float) -> list[tuple[float, int, float, float]]:
    return [s for s in rec.snapshot() if s[0] > t]


def test_watchdog_stops_within_watchdog_plus_one_period(sim):
    """Promised: without a valid motor command for watchdog_s the motors stop, at the latest
    in the period begun watchdog_s plus one control period after the last command."""
    rec = RecordingRobot(sim)
    p = Protocol(1)
    ch = unique_channel("wd")
    with vbus(ch) as node_bus, vbus(ch) as host:
        node = RobotNode(node_bus, rec, watchdog_s=WATCHDOG, mode="realtime")
        with node:
            seq = 0
            deadline = time.monotonic() + WAIT
            # "move north" every 50 ms until the robot made 3 moves
            while time.monotonic() < deadline and sum(s[1] == 0b0001 for s in rec.snapshot()) < 3:
                trips = node.stats["watchdog_trips"]  # before this (maybe the last) command
                host.send(_motor_frame(p, 0b0001, seq))
                seq = (seq + 1) & 0xFF
                time.sleep(0.05)
            t_last = time.monotonic()  # the last command is on the bus
            assert wait_until(lambda: node.stats["watchdog_trips"] == trips + 1, WAIT)
            t_trip = time.monotonic()
            assert wait_until(lambda: len(_steps_after(rec, t_trip)) >= 3, WAIT)
            state = node.state
    steps = rec.snapshot()
    assert state == "ready" and node.stats["watchdog_trips"] == trips + 1
    moving = [s for s in steps if s[1] == 0b0001]
    assert len(moving) >= 3, "the commands moved the robot"
    assert moving[-1][0] <= t_last + WATCHDOG + PERIOD + SLACK, "stopped within the bound"
    # every period the node began after its watchdog tripped applied "stay"
    after = [s for s in steps if s[0] > t_trip]
    assert len(after) >= 3 and all(s[1] == 0 for s in after)
    assert len({round(s[3], 6) for s in after[1:]}) == 1, "and the robot stands still"


def test_estop_stops_at_once_and_latches_until_clear_fault(sim):
    """Promised: Estop stops the motors at once -- no period the node begins after it read
    the frame moves, so at most the one period already under way when it was sent -- and
    latches (motor commands refused) until ClearFaults."""
    rec = RecordingRobot(sim)
    p = Protocol(1)
    ch = unique_channel("estop")
    with vbus(ch) as node_bus, vbus(ch) as host:
        node = RobotNode(node_bus, rec, watchdog_s=WATCHDOG, mode="realtime")
        log = FrameLog()
        with node, can.Notifier(host, [log], timeout=0.05) as _notifier:
            task = host.send_periodic(_motor_frame(p, 0b0001), 0.05)
            assert wait_until(lambda: sum(s[1] == 0b0001 for s in rec.snapshot()) >= 3, WAIT)
            t_estop = time.monotonic()
            host.send(p.encode("Estop"))
            assert wait_until(lambda: node.state == "estop", WAIT)
            t_seen = time.monotonic()
            refused = node.stats["refused"]
            # commands keep coming: they are refused, and the periods go on with "stay"
            assert wait_until(
                lambda: (
                    node.stats["refused"] >= refused + 5 and len(_steps_after(rec, t_seen)) >= 4
                ),
                WAIT,
            )
            state_latched = node.state
            t_clear = time.monotonic()
            host.send(p.encode("ClearFaults"))
            assert wait_until(lambda: node.state == "running", WAIT)
            assert wait_until(lambda: any(s[1] for s in _steps_after(rec, t_clear)), WAIT)
            task.stop()
            hb_id = p.frame_id("Heartbeat")
            hbs = [(t, p.decode(m)[1]) for t, m in log.of(hb_id)]
    steps = rec.snapshot()
    assert state_latched == "estop"
    moved = [s for s in steps if t_estop < s[0] < t_clear and s[1] != 0]
    assert len(moved) <= 1, "at most the period under way when the Estop was sent"
    stopped = [s for s in steps if t_seen < s[0] < t_clear]
    assert len(stopped) >= 4 and all(s[1] == 0 for s in stopped), "stopped, and stays so"
    assert len({round(s[3], 6) for s in stopped[1:]}) == 1
    # the heartbeats report the latched e-stop (the node also sends one at once)
    assert any(sig["State"] == STATES["estop"] for t, sig in hbs if t_estop < t < t_clear)
    # after ClearFaults the next commands move it again
    assert any(s[1] == 0b0001 for s in steps if s[0] > t_clear)


def test_estop_in_lockstep_advances_with_motors_stopped(sim):
    ch = unique_channel("estop-ls")
    with vbus(ch) as node_bus, vbus(ch) as host_bus:
        with RobotNode(node_bus, sim, mode="lockstep") as node:
            r = CanRobot(host_bus, 1)
            try:
                r.step(0b0101)
                r.estop()
                assert wait_until(lambda: node.state == "estop", WAIT)
                obs = r.step(0b0101)  # the world advances, the motors do not
                assert r.last_motor_applied == 0 and obs.cycle == 2
                x = sim.robot_position()[0]
                for _ in range(3):
                    r.step(0b0101)
                    assert r.last_motor_applied == 0
                assert sim.robot_position()[0] == pytest.approx(x, abs=1e-4)
                assert r.state == "estop"  # from the node's heartbeat
                r.clear_fault()
                assert wait_until(lambda: node.state != "estop", WAIT)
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
            assert wait_until(lambda: node.state == "ready", WAIT)
            cycle0 = sim.cycle
            xy0 = sim.robot_position()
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
                # a DeployBegin whose Size is out of the DBC's range is answered (refused),
                # not ignored: counted among the rejected deploys
                counted = node.stats["garbage"] + node.stats["other_node"]
                counted += node.stats["deploys_rejected"]
                for f in frames:
                    peer.send(f)
                sent[0] += len(frames)
                assert wait_until(lambda: node.stats["rx"] >= before + len(frames), WAIT)
                ignored = node.stats["garbage"] + node.stats["other_node"]
                assert ignored + node.stats["deploys_rejected"] == counted + len(frames)
                assert node.running and node.state == "ready"

            feed()
            # enough heartbeats to judge their rhythm: 2 s of them at least
            hb0 = node.stats["heartbeats"]
            assert wait_until(lambda: node.stats["heartbeats"] >= hb0 + 20, 4 * WAIT)
            assert node.state == "ready" and node.running
            assert node.stats["steps"] >= 1 and node.stats["refused"] == 0
            trace = node.trace()
            hbs = []
            for _t, m in log.of(hb_id):
                try:
                    hbs.append((m.timestamp, p.decode(m, sender="Robot")[1]))  # sent at
                except InvalidFrame:
                    pass  # the peer's garbage on the heartbeat id
    assert sent[0] > 50
    # the robot never moved: every period applied "stay"
    assert sim.cycle > cycle0 and trace
    assert all(motor == 0 for _t, _cycle, motor, _state in trace)
    assert sim.robot_position() == pytest.approx(xy0, abs=1e-6)
    # heartbeats: none lost (the counter +1 each time), state ready throughout
    counters = [s["Counter"] for _, s in hbs]
    assert len(hbs) >= 20
    assert all((b - a) % 256 == 1 for a, b in zip(counters, counters[1:], strict=False))
    assert all(s["State"] == STATES["ready"] for _, s in hbs)
    # and every 100 ms, judged by their number over the span rather than by single gaps,
    # which a loaded machine stretches: the node schedules them without drift (each one
    # 0.1 s after the one before was due, a late one followed by an early one), so only a
    # stall of a whole period loses one; at least 80 % of the schedule's (a 200 ms heartbeat
    # gives 50 %), and never more than it allows (one per 0.1 s, plus scheduling jitter)
    span = hbs[-1][0] - hbs[0][0]
    assert 0.8 * span / 0.1 <= len(hbs) - 1 <= 1.5 * span / 0.1 + 2


def test_frames_for_another_node_are_ignored(sim):
    other = Protocol(2)
    ch = unique_channel("other")
    with vbus(ch) as node_bus, vbus(ch) as peer:
        with RobotNode(node_bus, sim, mode="lockstep") as node:
            for seq in range(5):
                peer.send(other.encode("MotorCmd", Motor=1, Seq=seq, Speed=0))
            peer.send(other.encode("Estop"))
            assert wait_until(lambda: node.stats["other_node"] == 6, WAIT)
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
            assert wait_until(lambda: sum(s[1] == 0b0001 for s in rec.snapshot()) >= 2, WAIT)
            node_bus.set_failed(True)
            assert wait_until(lambda: node.state == "fault", WAIT)
            t_seen = time.monotonic()
            assert node.fault == "bus_error"
            assert wait_until(lambda: len(_steps_after(rec, t_seen)) >= 3, WAIT)
            t_ok = time.monotonic()  # before the bus works again: no recovery until then
            node_bus.set_failed(False)
            assert wait_until(lambda: node.state == "running", WAIT), node.state
            assert node.fault == "none" and node.running
            assert wait_until(lambda: any(s[1] for s in _steps_after(rec, t_ok)), WAIT)
            task.stop()
    steps = rec.snapshot()
    during = [s for s in steps if t_seen < s[0] < t_ok]
    assert len(during) >= 3 and all(s[1] == 0 for s in during), "motors stopped in the fault"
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
                assert wait_until(lambda: node.state == "ready", WAIT)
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
    assert sim.speed == sim.default_speed, "the node gives the robot back at its own speed"


def test_a_robot_without_set_speed_has_no_speed_control(sim):
    rec = RecordingRobot(sim)  # steps and observes, no set_speed
    p = Protocol(1)
    ch = unique_channel("nospeed")
    with vbus(ch) as node_bus, vbus(ch) as host, RobotNode(node_bus, rec, mode="lockstep") as node:
        host.send(p.encode("MotorCmd", Motor=0b0101, Seq=1, Speed=100))
        assert wait_until(lambda: node.stats["garbage"] == 1, WAIT)
        assert "no speed control" in node.last_garbage
        host.send(p.encode("MotorCmd", Motor=0b0101, Seq=2, Speed=0))  # its own speed: fine
        assert wait_until(lambda: node.stats["steps"] == 1, WAIT)
    assert [s[1] for s in rec.snapshot()] == [0b0101]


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
