"""Autonomous onboard execution: the node decides every control period on its own clock.

``AutonomousControl`` (realtime mode) has the onboard rule set decide every period from the
node's latest publication; the node announces each decision (``Decision``, its own ``Seq``),
applies it, steps and publishes. Everything runs on python-can's ``virtual`` interface in
this process. The machine is shared and noisy, so the tests judge by order and causality
(each applied motor message is the onboard controller's decision for the observation
published just before it) and by counts within generous bounds, never by tight timing.
"""

from __future__ import annotations

import contextlib
import json
import time

import can
import numpy as np
import pytest

import robot
from animat.cli import main
from controllers import LCSConfig, ModuleSpec, build
from sim2real import virtual_rig
from sim2real.autonomous import NodeDecides, StepCounter
from sim2real.onboard import build_controller
from sim2real.protocol import (
    AUTONOMOUS_REASONS,
    DECISIONS,
    MODALITIES,
    STATES,
    Protocol,
)
from sim2real.testing import (
    FrameLog,
    RecordingRobot,
    no_open_buses,  # noqa: F401 - autouse fixture
    wait_until,
)

P = Protocol(1)
IDS = {P.frame_id(n): n for n in P.names()}
PERIOD = 0.1
WAIT = 10.0
#: Scheduling delay allowed on top of a promised bound (2 loaded cores shared).
SLACK = 0.5


def ruleset(seed: int = 0) -> dict:
    """A fresh light-circle LCS rule set (random rules: it moves in many directions)."""
    light = ModuleSpec("lcs", (("light", 4),))
    return build("monolithic", [light], LCSConfig(), np.random.default_rng(seed)).to_dict()


class AutoRig:
    """A realtime node with a rule set deployed, a recording robot and a monitor bus."""

    def __init__(self, rig, rec, log):
        self.rig, self.rec, self.log = rig, rec, log
        self.node = rig.node
        self.host = rig.host_bus

    def send(self, name: str, **sig) -> float:
        t = time.monotonic()
        self.host.send(P.encode(name, **sig))
        return t

    def frames(self, since: float = 0.0) -> list[tuple[float, str, dict]]:
        """Every frame on the bus since ``since``: (arrival time, name, signals)."""
        out = []
        for t, m in list(self.log.frames):
            if t < since or m.arbitration_id not in IDS:
                continue
            name = IDS[m.arbitration_id]
            if name.startswith("IsoTp"):
                continue
            out.append((t, name, P.decode(m)[1]))
        return out

    def of(self, name: str, since: float = 0.0) -> list[tuple[float, dict]]:
        return [(t, s) for t, n, s in self.frames(since) if n == name]

    def result(self, since: float) -> tuple[float, dict]:
        """The first AutonomousResult since ``since``: (arrival time, signals)."""
        assert wait_until(lambda: self.of("AutonomousResult", since), WAIT)
        return self.of("AutonomousResult", since)[0]

    def switch(self, enable: bool) -> tuple[float, dict]:
        return self.result(self.send("AutonomousControl", Enable=int(enable)))

    def ready(self) -> None:
        """Wait until the onboard controller is built (no ``busy`` periods)."""
        assert wait_until(lambda: self.node.controller is not None and not self.node.busy, WAIT)
        if self.node.mode == "realtime":  # and a publication seen (what the first decides from)
            assert wait_until(lambda: self.of("SensorMsgs"), WAIT)


@contextlib.contextmanager
def auto_rig(learning: bool = False, seed: int = 7, mode: str = "realtime"):
    with robot.make("light-circle", seed=0) as sim:
        rec = RecordingRobot(sim)
        rig = virtual_rig(rec, mode=mode, ruleset=ruleset())
        monitor = can.Bus(interface="virtual", channel=rig.channel)
        log = FrameLog()
        notifier = can.Notifier(monitor, [log], timeout=0.05)
        try:
            rig.robot.set_onboard(True, learning, seed)
            yield AutoRig(rig, rec, log)
        finally:
            notifier.stop()
            monitor.shutdown()
            rig.close()


def sensed(sig: dict) -> dict[str, int]:
    """The messages a SensorMsgs frame carries (its Present bits)."""
    present = int(sig["Present"])
    return {name: int(sig[s]) for i, (name, s, _b) in enumerate(MODALITIES) if present >> i & 1}


def periods(frames) -> list[dict]:
    """The node's autonomous periods in bus order: per Decision, the SensorMsgs published
    last before it and the CycleStatus that closes its period."""
    out, last_sensor, current = [], None, None
    for _t, name, sig in frames:
        if name == "SensorMsgs":
            last_sensor = sensed(sig)
        elif name == "Decision":
            current = {"seq": sig["Seq"], "motor": sig["Motor"], "status": sig["Status"],
                       "decided_from": last_sensor, "status_frame": None}  # fmt: skip
            out.append(current)
        elif name == "CycleStatus" and current is not None and current["status_frame"] is None:
            current["status_frame"] = sig
    return out


def applied_motor(r: AutoRig, cycle: int) -> int:
    """The motor message the robot was stepped with to reach ``cycle`` (the world's step
    ``cycle``: the node's steps are the only ones, from cycle 0)."""
    return r.rec.snapshot()[cycle - 1][1]


def test_the_node_decides_by_itself_every_period_from_its_latest_publication():
    with auto_rig() as r:
        r.ready()
        t0, res = r.switch(True)
        assert res["Autonomous"] == 1 and res["Reason"] == AUTONOMOUS_REASONS["ok"]
        assert res["Seq"] == 0
        assert wait_until(lambda: r.node.stats["autonomous_periods"] >= 15, WAIT)
        assert wait_until(lambda: r.node.state == "running", WAIT)
        t_off, res = r.switch(False)
        assert res["Autonomous"] == 0
        elapsed = t_off - t0
        time.sleep(3 * PERIOD)
        frames = r.frames(t0)
        rs = r.node.active_ruleset
        stats = dict(r.node.stats)
        ref = build_controller(rs, 7)
        ref.learning = False
        per = periods([f for f in r.frames() if f[0] <= t_off])  # (decided from one before t0)
        # the host commanded nothing: the node's decisions are its own
        host_sent = {n for _t, n, _s in frames if n in P.names("Host")}
        assert host_sent <= {"HostHeartbeat", "AutonomousControl"}, host_sent
        assert not [t for t, n, _s in frames if n == "Decision" and t > t_off], "stopped"
        # about one decision a control period (generous bounds: the machine is shared)
        assert 15 <= len(per) <= elapsed / PERIOD * 1.5 + 3, (len(per), elapsed)
        assert stats["autonomous_periods"] == len(per) == stats["decisions"]
        assert [p["status"] for p in per] == [DECISIONS["ok"]] * len(per)
        assert [p["seq"] for p in per] == list(range(1, len(per) + 1)), "the node's own Seq"
        # causality: each decision is the onboard controller's for the observation
        # published just before it, and the period it opens applied and echoed that motor
        for p in per:
            assert p["decided_from"] is not None
            assert p["motor"] == ref.decide(p["decided_from"]).motor, p
            st = p["status_frame"]
            assert st is not None and st["Seq"] == p["seq"] and st["Motor"] == p["motor"], p
            assert applied_motor(r, int(st["Cycle"])) == p["motor"], p
        cycles = [int(p["status_frame"]["Cycle"]) for p in per]
        assert cycles == list(range(cycles[0], cycles[0] + len(cycles))), "one step a period"
        assert any(p["motor"] for p in per), "the rule set moved the robot"
        assert stats["refused"] == 0 and stats["garbage"] == 0
        # heartbeats went on every 0.1 s meanwhile (SLACK: scheduling on a loaded machine)
        beats = [t for t, s in r.of("Heartbeat", t0) if t <= t_off]
        assert len(beats) >= 10 and all(s["Autonomous"] == 1 for _t, s in r.of("Heartbeat", t0)
                                         if _t < t_off)  # fmt: skip
        assert max(b - a for a, b in zip(beats, beats[1:], strict=False)) < 0.1 + SLACK


class SlowOnce(RecordingRobot):
    """A robot whose next step, once ``slow`` is set, takes ``seconds`` (a held-up loop)."""

    def __init__(self, inner, seconds: float):
        super().__init__(inner)
        self.seconds = seconds
        self.slow = False

    def step(self, motor: int):
        if self.slow:
            self.slow = False
            time.sleep(self.seconds)
        return super().step(motor)


def test_a_held_up_period_counts_its_missed_periods_as_overruns():
    with robot.make("light-circle", seed=0) as sim:
        rec = SlowOnce(sim, 0.45)
        rig = virtual_rig(rec, mode="realtime", ruleset=ruleset())
        monitor = can.Bus(interface="virtual", channel=rig.channel)
        log = FrameLog()
        notifier = can.Notifier(monitor, [log], timeout=0.05)
        try:
            r = AutoRig(rig, rec, log)
            rig.robot.set_onboard(True, False, 7)
            r.ready()
            t0, _res = r.switch(True)
            assert wait_until(lambda: r.node.stats["autonomous_periods"] >= 3, WAIT)
            before = r.node.stats["overruns"]
            rec.slow = True
            assert wait_until(lambda: not rec.slow, WAIT)
            n = r.node.stats["autonomous_periods"]
            assert wait_until(lambda: r.node.stats["autonomous_periods"] >= n + 3, WAIT)
            t_off, _res = r.switch(False)
            missed = r.node.stats["overruns"] - before
            seqs = [s["Seq"] for t, s in r.of("Decision", t0) if t <= t_off]
        finally:
            notifier.stop()
            monitor.shutdown()
            rig.close()
    # a step of 0.45 s holds the loop over at least three of its 0.1 s periods: missed,
    # counted, and not decided afterwards (the Seq has no gap: one decision per period run)
    assert 3 <= missed <= 8, missed
    assert seqs == list(range(1, len(seqs) + 1))


def test_host_commands_are_refused_while_the_node_decides_and_lockstep_refuses_it():
    with auto_rig() as r:
        r.ready()
        r.switch(True)
        assert wait_until(lambda: r.node.stats["autonomous_periods"] >= 3, WAIT)
        refused = r.node.stats["refused"]
        t = r.send("MotorCmd", Motor=0b0101, Seq=200, Speed=0)
        r.send("Decide", Seq=201)
        assert wait_until(lambda: r.of("Decision", t) and r.node.stats["refused"] >= refused + 2)
        answers = [s for _t, s in r.of("Decision", t) if s["Seq"] == 201]
        assert answers and answers[0]["Status"] == DECISIONS["autonomous"]
        assert wait_until(lambda: r.node.stats["autonomous_periods"] >= 8, WAIT)
        r.switch(False)
        per = periods(r.frames(t))
        # MotorCmd was never applied: every period applied the node's own decision
        for p in per:
            if p["status_frame"] is not None and p["seq"] != 201:
                assert applied_motor(r, int(p["status_frame"]["Cycle"])) == p["motor"]
        hb = r.of("Heartbeat", t)
        assert hb and all(s["Autonomous"] == 1 for _t, s in hb if _t < t + 2 * PERIOD)
    with auto_rig(mode="lockstep") as r:
        r.ready()
        _t, res = r.switch(True)
        assert res["Autonomous"] == 0 and res["Reason"] == AUTONOMOUS_REASONS["lockstep"]
        assert r.node.stats["refused"] == 1 and not r.node.autonomous
        steps = len(r.rec.snapshot())
        time.sleep(5 * PERIOD)
        assert len(r.rec.snapshot()) == steps, "lockstep: no step without a command"
        assert not r.of("Decision", _t)


def test_estop_during_autonomous_stops_the_motors_at_once_and_ends_it():
    with auto_rig() as r:
        r.ready()
        r.switch(True)
        assert wait_until(lambda: r.node.stats["autonomous_periods"] >= 5, WAIT)
        moving = any(m for _t, m, _x, _y in r.rec.snapshot())
        t_stop = r.send("Estop")
        assert wait_until(lambda: r.node.state == "estop", WAIT)
        seen = time.monotonic()
        assert not r.node.autonomous
        assert wait_until(lambda: any(s["State"] == STATES["estop"]
                                      for _t, s in r.of("Heartbeat", t_stop)), WAIT)  # fmt: skip
        hb = [s for _t, s in r.of("Heartbeat", t_stop) if s["State"] == STATES["estop"]]
        assert hb[0]["Autonomous"] == 0, "the heartbeat tells the host at once"
        n = len(r.rec.snapshot())
        assert wait_until(lambda: len(r.rec.snapshot()) >= n + 4, WAIT)  # time goes on
        after = [m for t, m, _x, _y in r.rec.snapshot() if t > seen]
        assert after and not any(after), "motors stopped from the e-stop on"
        decided = [t for t, _s in r.of("Decision", t_stop)]
        assert not [t for t in decided if t > seen], "no decision in e-stop"
        # refused while latched; after ClearFaults it does not resume by itself
        _t, res = r.switch(True)
        assert res["Autonomous"] == 0 and res["Reason"] == AUTONOMOUS_REASONS["stopped"]
        t_clear = r.send("ClearFaults")
        assert wait_until(lambda: r.node.state == "ready", WAIT)
        time.sleep(4 * PERIOD)
        assert not r.of("Decision", t_clear) and not r.node.autonomous
        assert not any(m for t, m, _x, _y in r.rec.snapshot() if t > t_clear)
        # switched on again: it decides again, its Seq from 1
        t_on, res = r.switch(True)
        assert res["Autonomous"] == 1
        assert wait_until(lambda: len(r.of("Decision", t_on)) >= 2, WAIT)
        assert [s["Seq"] for _t, s in r.of("Decision", t_on)][:2] == [1, 2]
        r.switch(False)
    assert moving, "the rule set moved the robot before the e-stop"


def test_learning_rewards_by_seq_reach_the_learners():
    """The host observes each period (NodeDecides) and pays it by its Seq; the node's learner
    takes every payoff for its latest decision, and learns as the same learner fed the same
    messages and payoffs here does; a payoff for an older Seq is late and not taken."""
    n = 25
    with robot.make("light-circle", seed=0) as sim:
        counter = StepCounter(sim)
        rig = virtual_rig(counter, mode="realtime", ruleset=ruleset(3))
        monitor = can.Bus(interface="virtual", channel=rig.channel)
        log = FrameLog()
        notifier = can.Notifier(monitor, [log], timeout=0.05)
        ctrl = NodeDecides(learning=True, seed=11, modules=["lcs"], counter=counter)
        body = None
        try:
            r = AutoRig(rig, None, log)
            ctrl.attach(rig.robot)
            body = ctrl.body()
            assert wait_until(lambda: r.of("SensorMsgs"), WAIT)  # the monitor sees what
            obs = body.observe()  # the first decision is made from
            payoffs = {}
            for _ in range(n):
                d = ctrl.decide(obs.messages)
                obs = body.step(d.motor)
                payoffs[ctrl.seq] = 1.0 if d.motor & 1 else -0.5
                ctrl.judged()
                ctrl.reward(payoffs[ctrl.seq])
            # still deciding by itself: a payoff for an older Seq is late, never given
            rig.host_bus.send(P.encode("Reward", Seq=(ctrl.seq - 5) & 0xFF, Module=255,
                                       Count=1, Payoff=1.0))  # fmt: skip
            node = rig.node
            assert wait_until(lambda: node.stats["rewards"] + node.stats["late_rewards"]
                              >= n + 1, WAIT)  # fmt: skip
            ctrl.stop()
            time.sleep(2 * PERIOD)
            stats = dict(node.stats)
            learned = node.controller.to_dict()
            rs = node.active_ruleset
            frames = r.frames()
        finally:
            notifier.stop()
            monitor.shutdown()
            if body is not None:
                body.close()
            else:
                rig.close()
    assert ctrl.counts["observed"] == n and ctrl.counts["unobserved"] == 0
    assert ctrl.counts["rewards_sent"] == n
    assert stats["rewards"] + stats["late_rewards"] == n + 1, stats
    assert stats["late_rewards"] >= 1 and stats["rewards"] >= n * 0.8, stats
    assert learned["modules"] != rs["modules"], "the learner changed"
    if stats["late_rewards"] == 1:  # every payoff of the loop came in time: the same learner
        ref = build_controller(rs, 11)
        ref.learning = True
        per = periods(frames)
        assert len(per) >= n and [p["seq"] for p in per] == list(range(1, len(per) + 1))
        for p in per:
            assert ref.decide(p["decided_from"]).motor == p["motor"], p
            if p["seq"] in payoffs and p["seq"] <= n:
                ref.reward(payoffs[p["seq"]])
        assert json.dumps(ref.to_dict(), sort_keys=True) == json.dumps(learned, sort_keys=True)


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--autonomous"], "give --ruleset"),
        (["--ruleset", "r.json", "--autonomous", "--mode", "lockstep"], "--mode realtime"),
        (["--ruleset", "r.json", "--autonomous", "--drop", "0.1"], "leave out --drop"),
        (["--autonomous", "--bench"], "leave out --autonomous"),
    ],
)
def test_cli_autonomous_mistakes_exit_2_with_one_line(tmp_path, monkeypatch, capsys, args, msg):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.json").write_text(json.dumps(ruleset()))
    code = main(["hil", "light-circle", "--cycles", "5", "-q", *args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and msg in err and len(err.splitlines()) == 1, err


def test_cli_hil_autonomous_learning_writes_the_runs_files(tmp_path, capsys):
    rs = tmp_path / "r.json"
    rs.write_text(json.dumps(ruleset()))
    out = tmp_path / "auto"
    assert main(["hil", "light-circle", "--ruleset", str(rs), "--autonomous", "--learning",
                 "--cycles", "20", "--seed", "4", "--out", str(out), "-q"]) == 0  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    hil, a = m["hil"], m["autonomous"]
    assert hil["clock"] == "node" and hil["autonomous"] and hil["mode"] == "realtime"
    assert hil["onboard"] and hil["learning"] is True and m["controller"] == "onboard"
    assert m["cycles"] == 20 and a["observed"] == 20 and a["unobserved"] == 0
    assert 20 <= a["periods"] <= 20 + a["busy_at_start"] + 3, a
    assert a["decisions"] == a["periods"] - a["busy_at_start"], a
    assert a["rewards_sent"] == 20 and a["rewards_taken"] + a["late_rewards"] == 20, a
    assert a["rewards_taken"] >= 15, a
    assert a["period_s"] == PERIOD and 0.05 < a["period_median_s"] < 0.2, a
    assert m["timing"]["bus"]["host_sent"] > 0 and m["timing"]["bus"]["node"]["refused"] == 0
    rows = (out / "episode.csv").read_text().splitlines()
    assert len(rows) == 21
    assert (out / "bus.blf").exists()
    text = capsys.readouterr().out
    assert "the node's clock: " in text and "20 observed by the host" in text
    # the bus log: the host sent no MotorCmd and no Decide
    with can.LogReader(str(out / "bus.blf")) as reader:
        names = {IDS.get(msg.arbitration_id) for msg in reader}
    assert "Decision" in names and "AutonomousControl" in names
    assert "MotorCmd" not in names and "Decide" not in names
