"""animat hil: episodes through a virtual CAN bus, equal to animat run, logged, onboard runs."""

from __future__ import annotations

import json

import can
import pytest

from animat.cli import main
from animat.hil import run_hil
from animat.runner import run_episode
from sim2real.protocol import Protocol
from sim2real.testing import no_open_buses  # noqa: F401 - autouse fixture

VOLATILE = {"timing", "hil"}


def read(path):
    return path.read_bytes()


def stable(metrics):
    return {k: v for k, v in metrics.items() if k not in VOLATILE}


@pytest.mark.parametrize("controller", ["random", "oracle", "lcs"])
def test_lockstep_hil_equals_run(tmp_path, controller):
    a = run_episode("light-circle", cycles=250, seed=3, controller=controller,
                    out_dir=str(tmp_path / "run"), progress=False)  # fmt: skip
    b = run_hil("light-circle", cycles=250, seed=3, controller=controller,
                out_dir=str(tmp_path / "hil"), progress=False)  # fmt: skip
    assert read(tmp_path / "run" / "episode.csv") == read(tmp_path / "hil" / "episode.csv")
    assert stable(a.metrics) == stable(b.metrics)
    if controller == "lcs":
        assert read(tmp_path / "run" / "ruleset.json") == read(tmp_path / "hil" / "ruleset.json")
    bus = b.metrics["timing"]["bus"]
    assert bus["node"]["steps"] == 250 and bus["frames"] >= 250 * 5
    assert b.metrics["hil"]["mode"] == "lockstep"


def test_cli_hil_equals_cli_run(tmp_path, capsys):
    run_dir, hil_dir = tmp_path / "run", tmp_path / "hil"
    assert main(["run", "light-circle", "--seed", "2", "--cycles", "200", "--out", str(run_dir),
                 "-q", "--no-record"]) == 0  # fmt: skip
    assert main(["hil", "light-circle", "--seed", "2", "--cycles", "200", "--out", str(hil_dir),
                 "-q"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "over CAN (lockstep" in out and "bus.blf" in out
    assert read(run_dir / "episode.csv") == read(hil_dir / "episode.csv")
    m = json.loads((hil_dir / "metrics.json").read_text())
    assert m["timing"]["bus"]["frames"] > 0 and m["hil"]["log"].endswith("bus.blf")


def test_latency_and_drops_complete_and_keep_the_lockstep_trajectory(tmp_path):
    ref = run_episode("light-circle", cycles=120, seed=1, controller="random",
                      out_dir=str(tmp_path / "run"), progress=False)  # fmt: skip
    res = run_hil("light-circle", cycles=120, seed=1, controller="random", latency_ms=2.0,
                  drop=0.05, out_dir=str(tmp_path / "hil"), progress=False)  # fmt: skip
    bus = res.metrics["timing"]["bus"]
    assert res.metrics["cycles"] == 120 and res.metrics["performance"] is not None
    assert bus["host_dropped"] + bus["node_dropped"] > 0 and bus["retries"] > 0
    # lost frames are retransmitted; lockstep never steps twice for one command
    assert bus["node"]["steps"] == 120
    assert read(tmp_path / "run" / "episode.csv") == read(tmp_path / "hil" / "episode.csv")
    assert res.metrics["performance"] == ref.metrics["performance"]


def test_drops_are_seeded_per_id_whatever_else_is_sent():
    """One generator per arbitration id: a frame's fate depends on the seed and how many
    frames of its id went before, not on the other traffic (heartbeats, retries)."""
    from sim2real import ImpairedBus
    from sim2real.testing import unique_channel

    def fates(seed, noise):
        ch = unique_channel("drops")
        with can.Bus(interface="virtual", channel=ch) as rx:
            with ImpairedBus(can.Bus(interface="virtual", channel=ch), drop=0.3, seed=seed) as tx:
                for i in range(200):
                    tx.send(can.Message(arbitration_id=0x25, data=[i % 256], is_extended_id=False))
                    for _ in range(noise * (i % 3)):
                        tx.send(can.Message(arbitration_id=0x23, data=[0], is_extended_id=False))
            got = []
            while (m := rx.recv(0)) is not None:
                if m.arbitration_id == 0x25:
                    got.append(m.data[0])
        return got

    a, b, c = fates(7, 0), fates(7, 2), fates(8, 0)
    assert a == b, "the same MotorCmd frames survive, whatever else is on the bus"
    assert 100 < len(a) < 180 and a != c


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_every_frame_is_logged(tmp_path, suffix):
    log = tmp_path / f"bus{suffix}"
    res = run_hil("light-circle", cycles=40, seed=0, controller="oracle", log=str(log),
                  progress=False)  # fmt: skip
    frames = list(can.LogReader(str(log)))
    bus = res.metrics["timing"]["bus"]
    assert len(frames) == bus["frames"]
    p = Protocol(1)
    ids = {f.arbitration_id for f in frames}
    for name in ("Heartbeat", "HostHeartbeat", "MotorCmd", "SensorMsgs", "CycleStatus", "RawUs"):
        assert p.frame_id(name) in ids
    cmds = [f for f in frames if f.arbitration_id == p.frame_id("MotorCmd")]
    assert len(cmds) == 40 + bus["retries"]


def test_realtime_hil_completes(tmp_path):
    res = run_hil("light-circle", cycles=12, seed=0, controller="oracle", mode="realtime",
                  progress=False)  # fmt: skip
    assert res.metrics["cycles"] == 12 and res.metrics["hil"]["mode"] == "realtime"
    assert res.metrics["timing"]["loop_s"] >= 12 * 0.1 * 0.8  # the node's wall clock


def test_onboard_trained_rule_set_performs(tmp_path, capsys):
    """Train with `animat run light-circle` (1,000 cycles), deploy over CAN, run it onboard with
    learning frozen: performance >= 0.8 on light-circle."""
    run_dir, hil_dir = tmp_path / "train", tmp_path / "onboard"
    assert main(["run", "light-circle", "--controller", "lcs", "--cycles", "1000",
                 "--out", str(run_dir), "-q", "--no-record"]) == 0  # fmt: skip
    ruleset = run_dir / "ruleset.json"
    assert ruleset.exists()
    assert main(["hil", "light-circle", "--ruleset", str(ruleset), "--seed", "1",
                 "--out", str(hil_dir), "-q"]) == 0  # fmt: skip
    m = json.loads((hil_dir / "metrics.json").read_text())
    assert m["controller"] == "onboard" and m["hil"]["onboard"] and m["hil"]["learning"] is False
    assert m["timing"]["bus"]["node"]["decisions"] == 1000, "every move decided on the node"
    assert m["timing"]["bus"]["node"]["rewards"] == 0, "learning frozen: no rewards sent"
    assert m["performance"] >= 0.8, m["performance"]
    out = capsys.readouterr().out
    assert "onboard (python), learning off" in out


def test_onboard_learning_on_receives_the_rewards(tmp_path):
    rs = tmp_path / "rs.json"
    a = run_episode("light-circle", cycles=100, seed=0, controller="lcs", progress=False)
    rs.write_text(json.dumps(a.ruleset))
    res = run_hil("light-circle", cycles=50, seed=0, ruleset=str(rs), learning=True,
                  progress=False)  # fmt: skip
    node = res.metrics["timing"]["bus"]["node"]
    assert node["decisions"] == 50 and node["rewards"] == 50


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--ruleset", "r.json", "--controller", "random"], "leave out --controller"),
        (["--drop", "1.5"], "--drop"),
        (["--latency-ms", "-1"], "--latency-ms"),
        (["--log", "bus.txt"], ".blf or .asc"),
        (["--ruleset", "missing.json"], "no rule set file missing.json (no such file)"),
        (["--ruleset", "bad.bin"], "CRC-32 mismatch"),
    ],
)
def test_cli_hil_mistakes_exit_2_with_one_line(tmp_path, monkeypatch, capsys, args, msg):
    import numpy as np

    from controllers import LCSConfig, ModuleSpec, build
    from sim2real import pack_ruleset

    monkeypatch.chdir(tmp_path)
    light = ModuleSpec("lcs", (("light", 4),))
    rs = build("monolithic", [light], LCSConfig(), np.random.default_rng(0)).to_dict()
    (tmp_path / "r.json").write_text(json.dumps(rs))
    blob = bytearray(pack_ruleset(rs))
    blob[200] ^= 0xFF
    (tmp_path / "bad.bin").write_bytes(bytes(blob))
    code = main(["hil", "light-circle", "--cycles", "5", "-q", *args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and msg in err and len(err.splitlines()) == 1, err


def test_log_works_whatever_the_channel_name(tmp_path):
    """BLF stores channel numbers: a virtual channel named '...-123456789' must not break it."""
    import robot
    from sim2real import virtual_rig

    with robot.make("light-circle", seed=0) as sim:
        rig = virtual_rig(sim, log=str(tmp_path / "b.blf"), channel="hil-123456789")
        for _ in range(10):
            rig.robot.step(5)
        rig.close()
    frames = list(can.LogReader(str(tmp_path / "b.blf")))
    assert len(frames) == rig.counter.frames > 50 and {f.channel for f in frames} == {1}


def test_bench_reports_run_and_hil_rates(capsys):
    from animat.hil import bench_hil, print_bench

    b = bench_hil("light-circle", cycles=30, repeats=1)
    assert b["run_cycles_per_s"] > 0 and b["hil_cycles_per_s"] > 0 and b["hil_frames_per_s"] > 0
    assert 5 <= b["frames_per_cycle"] < 8 and b["deploy_bytes"] > 3000
    print_bench(b)
    out = capsys.readouterr().out
    assert "cycles/s" in out and "frames/s" in out and "ISO-TP" in out


@pytest.mark.parametrize("preset", ["three-switch", "two-lights-hierarchical", "three-tinbergen"])
def test_hil_carries_every_modality(tmp_path, preset):
    """Rob2 (food, predator, hunger), the two-lights 6-bit distance codes and the complete
    model's hunger message (CycleStatus) over CAN."""
    run_episode(preset, cycles=80, seed=1, out_dir=str(tmp_path / "run"), progress=False)
    run_hil(preset, cycles=80, seed=1, out_dir=str(tmp_path / "hil"), progress=False)
    assert read(tmp_path / "run" / "episode.csv") == read(tmp_path / "hil" / "episode.csv")


def test_an_architecture_rule_set_runs_onboard(tmp_path):
    """A hierarchical rule set (envelope with a layout) is rebuilt by the node and decides."""
    a = run_episode("heat-light", cycles=150, seed=0, progress=False)
    rs = tmp_path / "rs.json"
    rs.write_text(json.dumps(a.ruleset))
    assert a.ruleset["architecture"] == "hierarchical"
    res = run_hil("heat-light", cycles=60, seed=0, ruleset=str(rs), progress=False)
    assert res.metrics["controller"] == "onboard"
    assert res.metrics["timing"]["bus"]["node"]["decisions"] == 60


def test_onboard_accuracy_rule_set_performs_as_the_local_frozen_run(tmp_path, capsys):
    """Train light-circle with XCS (`--set lcs.kind=accuracy`), deploy over CAN and run it
    onboard frozen: the same episode as the rule set run frozen here, on the same seed."""
    import zlib

    from sim2real import load_ruleset, pack_ruleset
    from sim2real.onboard import build_controller

    run_dir, hil_dir, local_dir = tmp_path / "train", tmp_path / "onboard", tmp_path / "local"
    assert main(["run", "light-circle", "--set", "lcs.kind=accuracy", "--cycles", "1000",
                 "--out", str(run_dir), "-q", "--no-record"]) == 0  # fmt: skip
    ruleset = run_dir / "ruleset.json"
    rs = json.loads(ruleset.read_text())
    assert rs["modules"]["lcs"]["kind"] == "accuracy" and rs["modules"]["lcs"]["classifiers"]
    assert main(["hil", "light-circle", "--ruleset", str(ruleset), "--seed", "1",
                 "--cycles", "600", "--out", str(hil_dir), "-q"]) == 0  # fmt: skip
    assert "onboard (python), learning off" in capsys.readouterr().out
    m = json.loads((hil_dir / "metrics.json").read_text())
    assert m["controller"] == "onboard" and m["hil"]["learning"] is False
    node = m["timing"]["bus"]["node"]
    assert node["decisions"] == 600 and node["rewards"] == 0, "the node decides every move"
    assert m["hil"]["deployed_crc"] == f"0x{zlib.crc32(pack_ruleset(rs)):08x}"

    def frozen(source):  # as the node builds it: the onboard semantics, seeded the same way
        ctrl = build_controller(source, 1)
        ctrl.learning = False
        return ctrl

    deployed = run_episode("light-circle", cycles=600, seed=1, controller=frozen(
        load_ruleset(pack_ruleset(rs))), out_dir=str(local_dir), progress=False)  # fmt: skip
    assert read(local_dir / "episode.csv") == read(hil_dir / "episode.csv")
    original = run_episode("light-circle", cycles=600, seed=1, controller=frozen(rs),
                           progress=False)  # fmt: skip
    assert m["performance"] == deployed.metrics["performance"] == original.metrics["performance"]
    assert (original.correct == deployed.correct).all(), "fixed point changed no decision"
    motors = [line.split(",")[3] for line in (hil_dir / "episode.csv").read_text().splitlines()]
    assert len(set(motors[1:])) > 1, "the episode saw more than one move"


@pytest.mark.parametrize(
    "preset,sets",
    [
        ("light-circle", ["lcs.kind=accuracy"]),
        ("heat-light", ["lcs.kind=strength", "coordinator.kind=accuracy"]),
        ("heat-light", ["lcs.kind=accuracy", "coordinator.kind=strength"]),
    ],
)
def test_onboard_accuracy_rule_sets_learning_on_receive_the_rewards(tmp_path, preset, sets):
    a = run_episode(preset, cycles=150, seed=0, overrides=sets, progress=False)
    assert "accuracy" in {m["kind"] for m in a.ruleset["modules"].values()}
    rs = tmp_path / "rs.json"
    rs.write_text(json.dumps(a.ruleset))
    res = run_hil(preset, cycles=50, seed=0, ruleset=str(rs), learning=True, progress=False)
    node = res.metrics["timing"]["bus"]["node"]
    assert res.metrics["hil"]["learning"] is True
    assert node["decisions"] == 50 and node["rewards"] == 50


def test_a_hunger_message_too_wide_for_can_is_refused_in_one_line(tmp_path, capsys):
    argv = ["hil", "three-tinbergen", "--cycles", "5", "--out", str(tmp_path / "o"), "-q",
            "--set", "sensors.hunger_bits=4"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "hunger" in err[0] and "1 to 3" in err[0], err
