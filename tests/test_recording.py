"""Rerun recordings (issue 5): layout, values against episode.csv, determinism, interrupts,
replay and the ``run --record`` options. Recordings are read back with the SDK's reader
(``rerun.chunk.RrdReader``) and checked with ``rerun rrd verify`` / ``rerun rrd compare``."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import procs
import pytest

from animat.cli import main
from animat.recording import Recorder, recording_id, replay
from animat.runner import run_episode
from animat.viewer import viewer_binary
from controllers import Controller, Decision, FixedController
from robot.interface import Observation, RobotInterface

CYCLES = 240


def read_rrd(path):
    """{entity: {"static": {component: value}, "cycle": array, component: list}} (by cycle)."""
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(str(path)).stream():
        ent = out.setdefault(chunk.entity_path, {"static": {}, "rows": []})
        data = chunk.to_record_batch().to_pydict()
        data.pop("rerun.controls.RowId", None)
        if chunk.is_static:
            ent["static"].update({k: v[0] for k, v in data.items()})
            continue
        for i in range(chunk.num_rows):
            ent["rows"].append({k: v[i] for k, v in data.items()})
    for ent in out.values():
        rows = sorted(ent.pop("rows"), key=lambda r: r.get("cycle", 0))
        if rows:
            ent["cycle"] = np.array([r["cycle"] for r in rows])
            for key in rows[0]:
                if key not in ("cycle", "sim_time"):
                    ent[key] = [r.get(key) for r in rows]
            ent["sim_time"] = [r.get("sim_time") for r in rows]
    return out


def scalars(ent):
    return np.array([v[0] for v in ent["Scalars:scalars"]])


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def rerun_cli(*args):
    return procs.run([viewer_binary(), *args])


def run_cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One oracle episode on light-circle, recorded by `animat run` (the default)."""
    out = tmp_path_factory.mktemp("rec") / "run"
    code = main(
        ["run", "light-circle", "--controller", "oracle", "--cycles", str(CYCLES), "--out",
         str(out), "-q"]
    )  # fmt: skip
    assert code == 0
    return out, read_rrd(out / "episode.rrd"), read_csv(out / "episode.csv")


def test_run_records_by_default_and_says_so(tmp_path, capsys):
    code, out, _ = run_cli(
        capsys, "run", "light-circle", "--controller", "oracle", "--cycles", "20", "--out",
        str(tmp_path), "-q",
    )  # fmt: skip
    assert code == 0
    wrote = [ln for ln in out.splitlines() if ln.startswith("wrote ")]
    assert wrote and str(tmp_path / "episode.rrd") in wrote[0]
    assert (tmp_path / "episode.rrd").stat().st_size > 0
    assert not [p for p in os.listdir(tmp_path) if ".tmp" in p]


def test_no_record_and_record_path(tmp_path, capsys):
    code, out, _ = run_cli(
        capsys, "run", "light-circle", "--controller", "oracle", "--cycles", "10", "--out",
        str(tmp_path / "a"), "-q", "--no-record",
    )  # fmt: skip
    assert code == 0 and not (tmp_path / "a" / "episode.rrd").exists() and ".rrd" not in out
    target = tmp_path / "elsewhere" / "mine.rrd"
    code, out, _ = run_cli(
        capsys, "run", "light-circle", "--controller", "oracle", "--cycles", "10", "--out",
        str(tmp_path / "b"), "-q", "--record", str(target),
    )  # fmt: skip
    assert code == 0 and target.exists() and str(target) in out
    assert not (tmp_path / "b" / "episode.rrd").exists()


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--record", "x.txt"], ".rrd"),
        (["--record", "x.rrd", "--no-record"], "exclude"),
    ],
)
def test_bad_record_options(tmp_path, capsys, args, needle):
    code, _, err = run_cli(
        capsys, "run", "light-circle", "--cycles", "5", "--out", str(tmp_path), "-q", *args
    )
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_verify_passes(recorded):
    out, _, _ = recorded
    res = rerun_cli("rrd", "verify", str(out / "episode.rrd"))
    assert res.returncode == 0, res.stderr


def test_entity_layout(recorded):
    _, rrd, _ = recorded
    expected = (
        {
            "/world",
            "/world/arena/walls",
            "/world/robot",
            "/world/robot/trail",
            "/world/robot/motor",
            "/world/sources/light",
            "/world/rays/us",
            "/world/rays/us/hits",
            "/world/rays/ir",
            "/world/rays/ir/hits",
            "/motor",
            "/motor/bits",
            "/task/reward",
            "/task/correct",
            "/task/performance",
            "/task/behaviour",
            "/task/distance/light",
        }
        | {f"/messages/{m}" for m in ("us", "ir", "touch", "light")}
        | {f"/messages/{m}/bits" for m in ("us", "ir", "touch", "light")}
    )
    assert expected <= set(rrd)
    assert not any(p.startswith("/lcs") for p in rrd)  # the oracle has no telemetry
    walls = rrd["/world/arena/walls"]["static"]["LineStrips2D:strips"][0]
    assert max(abs(v) for pt in walls for v in pt) == pytest.approx(2.0)  # arena half size


def test_rows_on_the_cycle_timeline_match_the_csv(recorded):
    _, rrd, rows = recorded
    cycles = np.array([int(r["cycle"]) for r in rows])
    assert len(rows) == CYCLES
    for path in ("/world/robot", "/task/reward", "/task/correct", "/messages/light", "/motor",
                 "/world/rays/us", "/world/sources/light", "/task/performance"):  # fmt: skip
        assert np.array_equal(rrd[path]["cycle"], cycles), path
    sim = rrd["/task/reward"]["sim_time"]
    assert sim[0].total_seconds() == pytest.approx(0.1) and sim[-1].total_seconds() == (
        pytest.approx(0.1 * CYCLES)
    )


def test_logged_values_match_the_csv(recorded):
    _, rrd, rows = recorded
    col = {k: [r[k] for r in rows] for k in rows[0]}
    centres = np.array([c[0] for c in rrd["/world/robot"]["Boxes2D:centers"]])
    assert np.allclose(centres[:, 0], np.array(col["robot_x"], float), atol=6e-5)
    assert np.allclose(centres[:, 1], np.array(col["robot_y"], float), atol=6e-5)
    light = np.array([p[0] for p in rrd["/world/sources/light"]["Points2D:positions"]])
    assert np.allclose(light[:, 0], np.array(col["light_x"], float), atol=6e-5)
    assert np.allclose(scalars(rrd["/task/distance/light"]), np.array(col["dist_light"], float),
                       atol=6e-5)  # fmt: skip
    assert np.array_equal(scalars(rrd["/task/reward"]), np.array(col["reward"], float))
    assert np.array_equal(scalars(rrd["/task/correct"]), np.array(col["correct"], float))
    assert np.array_equal(scalars(rrd["/motor"]), [int(b, 2) for b in col["motor"]])
    for m in ("light", "us"):
        assert np.array_equal(scalars(rrd[f"/messages/{m}"]), [int(b, 2) for b in col[f"msg_{m}"]])
    # Bit strings are logged when they change: the latest one at each cycle is the csv's.
    bits = rrd["/messages/light/bits"]
    latest = {c: t[0] for c, t in zip(bits["cycle"], bits["TextLog:text"], strict=True)}
    current = None
    for r in rows:
        current = latest.get(int(r["cycle"]), current)
        assert current == r["msg_light"]
    # Running performance: correct moves among the last 100 cycles (all governed here).
    correct = np.array(col["correct"], float)
    perf = scalars(rrd["/task/performance"])
    assert perf[-1] == pytest.approx(correct[-100:].mean())
    assert perf[49] == pytest.approx(correct[:50].mean())


def test_rays_and_hits(recorded):
    _, rrd, _ = recorded
    us = rrd["/world/rays/us"]
    strips = us["LineStrips2D:strips"][0]
    assert len(strips) == 4  # one ray per side N E S W
    centre = rrd["/world/robot"]["Boxes2D:centers"][0][0]
    (x0, y0), (x1, y1) = strips[0]
    assert x0 == pytest.approx(centre[0], abs=1e-6) and y1 > y0  # the north ray points north
    # A hit where the ray is shorter than the ultrasonic range (3 m): near the centre of the
    # 4 m arena every ray hits a wall; the hits are the rays' ends.
    hits = rrd["/world/rays/us/hits"]["Points2D:positions"]
    assert len(hits[0]) == 4
    for rays, pts in zip(us["LineStrips2D:strips"], hits, strict=True):
        ends = [b for a, b in rays if np.hypot(b[0] - a[0], b[1] - a[1]) < 3.0 - 1e-4]
        assert np.allclose(np.array(ends).reshape(-1, 2), np.array(pts).reshape(-1, 2))
    assert any(len(p) < 4 for p in hits)  # the robot gets far enough from a wall
    # The 0.3 m infrared rays hit nothing near the centre.
    assert len(rrd["/world/rays/ir/hits"]["Points2D:positions"][0]) == 0


def test_recording_id_is_deterministic(recorded):
    from rerun.chunk import RrdReader

    out, _, _ = recorded
    meta = json.loads((out / "metrics.json").read_text())
    rec = RrdReader(str(out / "episode.rrd")).recordings()[0]
    assert rec.application_id == "animat"
    assert rec.recording_id == recording_id("light-circle", 0, "oracle", CYCLES, meta["config"])


def test_same_seed_recordings_compare_equal_other_seed_differs(tmp_path, capsys):
    paths = []
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        code, _, _ = run_cli(
            capsys, "run", "light-circle", "--controller", "random", "--cycles", "60",
            "--seed", str(seed), "--out", str(tmp_path / name), "-q",
        )  # fmt: skip
        assert code == 0
        paths.append(str(tmp_path / name / "episode.rrd"))
    same = rerun_cli("rrd", "compare", "--unordered", paths[0], paths[1])
    assert same.returncode == 0, same.stdout[-2000:] + same.stderr[-2000:]
    other = rerun_cli("rrd", "compare", "--unordered", paths[0], paths[2])
    assert other.returncode != 0


class StopAt(Controller):
    """Moves east; raises ``exc`` when asked for the motor message of cycle ``k``."""

    name = "stop-at"

    def __init__(self, k, exc):
        self.k, self.exc, self.calls = k, exc, 0
        self.inner = FixedController("0101")

    def decide(self, messages):
        self.calls += 1
        if self.calls == self.k:
            raise self.exc
        return self.inner.decide(messages)


@pytest.mark.parametrize("chunk", [50, 1000])
def test_ctrl_c_leaves_a_valid_recording_consistent_with_the_csv(tmp_path, chunk):
    rec = Recorder(tmp_path / "episode.rrd", name="light-circle", chunk=chunk)
    with pytest.raises(KeyboardInterrupt):
        run_episode(
            "light-circle", cycles=500, controller=StopAt(123, KeyboardInterrupt()),
            out_dir=str(tmp_path), progress=False, hooks=[rec],
        )  # fmt: skip
    res = rerun_cli("rrd", "verify", str(tmp_path / "episode.rrd"))
    assert res.returncode == 0, res.stderr
    rows = read_csv(tmp_path / "episode.csv")
    rrd = read_rrd(tmp_path / "episode.rrd")
    assert len(rows) == 122
    assert np.array_equal(rrd["/world/robot"]["cycle"], np.arange(1, 123))
    assert np.array_equal(rrd["/task/reward"]["cycle"], np.arange(1, 123))
    assert json.loads((tmp_path / "metrics.json").read_text())["interrupted"] == "KeyboardInterrupt"
    assert not [p for p in os.listdir(tmp_path) if ".tmp" in p]


def test_an_exception_leaves_a_valid_recording(tmp_path):
    rec = Recorder(tmp_path / "episode.rrd", name="light-circle", chunk=40)
    with pytest.raises(RuntimeError):
        run_episode(
            "light-circle", cycles=300, controller=StopAt(101, RuntimeError("boom")),
            progress=False, hooks=[rec],
        )  # fmt: skip
    assert rerun_cli("rrd", "verify", str(tmp_path / "episode.rrd")).returncode == 0
    assert np.array_equal(read_rrd(tmp_path / "episode.rrd")["/motor"]["cycle"], np.arange(1, 101))


def test_sigint_to_animat_run(tmp_path):
    """A real Ctrl-C (SIGINT) to `animat run`: exit 130, a valid .rrd, the csv agrees."""
    out = tmp_path / "run"
    # Its own process group, SIGINT at its default (the suite may run as a background job,
    # with SIGINT ignored), the group killed at the end.
    with procs.owned(
        [sys.executable, "-m", "animat", "run", "light-circle", "--controller", "oracle",
         "--cycles", "200000", "--out", str(out), "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    ) as proc:  # fmt: skip
        deadline = time.monotonic() + 120
        tmp = None
        while time.monotonic() < deadline and tmp is None:
            time.sleep(0.05)
            if out.exists():
                tmp = next((p for p in os.listdir(out) if p.startswith("episode.rrd.tmp")), None)
        assert tmp is not None, "the run never started recording"
        # Past the first chunk of 1,000 cycles: the static scene (the blueprint) is ~150 kB
        # and a chunk ~500 kB, so a file beyond 350 kB holds the first chunk.
        while time.monotonic() < deadline and (out / tmp).stat().st_size < 350_000:
            time.sleep(0.05)
        assert (out / tmp).stat().st_size >= 350_000, "the first chunk never arrived"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert rerun_cli("rrd", "verify", str(out / "episode.rrd")).returncode == 0
    rows = read_csv(out / "episode.csv")
    n = len(read_rrd(out / "episode.rrd")["/world/robot"]["cycle"])
    assert n >= 1000
    # A signal stops the loop between two cycles: every file holds the same cycles.
    assert n == len(rows) == json.loads((out / "metrics.json").read_text())["cycles"]
    assert not [p for p in os.listdir(out) if ".tmp" in p]


class FakeLCS(Controller):
    """A controller with ``telemetry()``, like the LCS architectures report it."""

    name = "fake-lcs"
    reports_telemetry = True

    def __init__(self):
        self.t = 0

    def decide(self, messages):
        self.t += 1
        return Decision(0b0101)

    def rule_tables(self):
        rows = [
            {"rule": "1***;* -> 0101", "strength": 10.0 + self.t, "experience": 3},
            {"rule": "01**;* -> 0011", "strength": 40.5, "experience": 0},
        ]
        return {"light": rows}

    def telemetry(self):
        t = self.t
        return {
            "light": {
                "matched": t % 7,
                "winner": "1***;* -> 0101" if t % 3 else "01**;* -> 0011",
                "top_rules": sorted(
                    [("1***;* -> 0101", 10.0 + t), ("01**;* -> 0011", 40.5)], key=lambda p: -p[1]
                ),
                "ga_events": t // 10,
                "excitation": 0.5 + 0.01 * t,
                "in_control": t % 2 == 0,
            },
            "switch": {"matched": 3, "winner": "", "top_rules": [], "ga_events": 0},
        }


def test_lcs_telemetry_is_recorded(tmp_path):
    rec = Recorder(tmp_path / "lcs.rrd", name="light-circle", chunk=25, snapshot_every=20)
    run_episode("light-circle", cycles=60, controller=FakeLCS(), progress=False, hooks=[rec])
    rrd = read_rrd(tmp_path / "lcs.rrd")
    t = np.arange(1, 61)
    light = "/lcs/light"
    assert np.array_equal(scalars(rrd[f"{light}/matched"]), t % 7)
    assert np.array_equal(scalars(rrd[f"{light}/ga_events"]), t // 10)
    assert np.allclose(scalars(rrd[f"{light}/excitation"]), 0.5 + 0.01 * t)
    assert np.array_equal(scalars(rrd[f"{light}/in_control"]), (t % 2 == 0).astype(float))
    top = rrd[f"{light}/top_values"]["Scalars:scalars"]
    assert top[0] == [40.5, 11.0] and top[-1] == [70.0, 40.5]
    doc = rrd[f"{light}/top_rules"]  # the ranking, logged when it changes (cycle 31)
    assert list(doc["cycle"]) == [1, 31]
    assert doc["TextDocument:text"][0][0] == "1. 01**;* -> 0011\n2. 1***;* -> 0101"
    assert doc["TextDocument:text"][1][0].startswith("1. 1***;* -> 0101")
    winners = rrd[f"{light}/winner"]
    # Logged when the winner changes: cycles 1 (0101), 3 (0011), 4 (0101), 6, 7, ...
    assert list(winners["cycle"][:4]) == [1, 3, 4, 6]
    assert winners["TextLog:text"][1] == ["01**;* -> 0011"]
    assert len(rrd["/lcs/switch/matched"]["cycle"]) == 60
    snap = rrd[f"{light}/rules"]  # a snapshot every 20 cycles, of the rules that have acted
    assert list(snap["cycle"]) == [20, 40, 60]
    text = snap["TextDocument:text"][1][0]
    assert "cycle 40: 1 of 2 rules have acted" in text and "| `1***;* -> 0101` | 50 | 3 |" in text
    assert "01**" not in text
    assert rerun_cli("rrd", "verify", str(tmp_path / "lcs.rrd")).returncode == 0


class TwoActedLCS(FakeLCS):
    """FakeLCS with a second rule that has acted, listed last, at a constant strength 35:
    weaker than ``1***`` (10 + cycle) from cycle 26 on, stronger before."""

    def rule_tables(self):
        rows = super().rule_tables()["light"]
        return {"light": [*rows, {"rule": "0***;* -> 1000", "strength": 35.0, "experience": 2}]}


def test_rule_snapshots_list_the_acted_rules_strongest_first(tmp_path):
    rec = Recorder(tmp_path / "two.rrd", name="light-circle", chunk=25, snapshot_every=20)
    run_episode("light-circle", cycles=40, controller=TwoActedLCS(), progress=False, hooks=[rec])
    snap = read_rrd(tmp_path / "two.rrd")["/lcs/light/rules"]
    assert list(snap["cycle"]) == [20, 40]
    rows = [[ln for ln in doc[0].splitlines() if ln.startswith("| `")] for doc in
            snap["TextDocument:text"]]  # fmt: skip
    assert "cycle 20: 2 of 3 rules have acted" in snap["TextDocument:text"][0][0]
    assert rows[0] == ["| `0***;* -> 1000` | 35 | 2 |", "| `1***;* -> 0101` | 30 | 3 |"]
    assert rows[1] == ["| `1***;* -> 0101` | 50 | 3 |", "| `0***;* -> 1000` | 35 | 2 |"]


def test_heat_world_records_the_danger_radius(tmp_path):
    rec = Recorder(tmp_path / "heat.rrd", name="heat-light")
    run_episode("heat-light", cycles=15, controller="oracle", progress=False, hooks=[rec])
    rrd = read_rrd(tmp_path / "heat.rrd")
    danger = rrd["/world/sources/heat/danger"]
    assert np.allclose(danger["static"]["Ellipses2D:half_sizes"], [[0.35, 0.35]])
    assert len(danger["cycle"]) == 15
    assert {"/world/sources/heat", "/world/sources/light", "/messages/heat"} <= set(rrd)


def test_replay_recreates_the_recording(tmp_path, capsys):
    run_dir = tmp_path / "run"
    code, _, _ = run_cli(
        capsys, "run", "light-circle", "--controller", "random", "--cycles", "80", "--out",
        str(run_dir), "-q", "--no-record",
    )  # fmt: skip
    assert code == 0 and not (run_dir / "episode.rrd").exists()
    code, out, _ = run_cli(capsys, "replay", str(run_dir))
    assert code == 0 and str(run_dir / "replay.rrd") in out
    assert rerun_cli("rrd", "verify", str(run_dir / "replay.rrd")).returncode == 0
    rrd = read_rrd(run_dir / "replay.rrd")
    rows = read_csv(run_dir / "episode.csv")
    assert np.array_equal(rrd["/world/robot"]["cycle"], [int(r["cycle"]) for r in rows])
    assert np.array_equal(scalars(rrd["/motor"]), [int(r["motor"], 2) for r in rows])
    assert np.array_equal(scalars(rrd["/task/correct"]), [float(r["correct"]) for r in rows])
    centres = np.array([c[0] for c in rrd["/world/robot"]["Boxes2D:centers"]])
    assert np.allclose(centres[:, 0], [float(r["robot_x"]) for r in rows], atol=1e-6)
    assert len(rrd["/world/rays/us"]["cycle"]) == 80
    target = tmp_path / "other.rrd"
    assert run_cli(capsys, "replay", str(run_dir), "-o", str(target))[0] == 0
    assert target.exists()


def test_replay_matches_the_live_recording(tmp_path, capsys):
    run_dir = tmp_path / "run"
    run_cli(capsys, "run", "light-circle", "--controller", "oracle", "--cycles", "50", "--out",
            str(run_dir), "-q")  # fmt: skip
    path, n = replay(run_dir)
    live, again = read_rrd(run_dir / "episode.rrd"), read_rrd(path)
    assert n == 50
    for ent in ("/motor", "/task/reward", "/messages/light", "/task/performance"):
        assert np.array_equal(scalars(live[ent]), scalars(again[ent])), ent
    rays_live = np.array(live["/world/rays/us"]["LineStrips2D:strips"])
    rays_again = np.array(again["/world/rays/us"]["LineStrips2D:strips"])
    assert np.allclose(rays_live, rays_again, atol=2e-4)  # positions are the csv's 4 decimals


@pytest.mark.parametrize(
    "make,needle",
    [
        (lambda d: d / "missing", "no run folder"),
        (lambda d: d, "has no metrics.json"),
    ],
)
def test_replay_bad_run_dir(tmp_path, capsys, make, needle):
    code, _, err = run_cli(capsys, "replay", str(make(tmp_path)))
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_replay_malformed_files(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text("{not json")
    (tmp_path / "episode.csv").write_text("cycle\n1\n")
    code, _, err = run_cli(capsys, "replay", str(tmp_path))
    assert code == 2 and "metrics" in err
    run_dir = tmp_path / "run"
    run_cli(capsys, "run", "light-circle", "--controller", "oracle", "--cycles", "5", "--out",
            str(run_dir), "-q", "--no-record")  # fmt: skip
    text = (run_dir / "episode.csv").read_text().splitlines()
    text[3] = "3,abc,def"
    (run_dir / "episode.csv").write_text("\n".join(text) + "\n")
    code, _, err = run_cli(capsys, "replay", str(run_dir))
    assert code == 2 and "line 4" in err
    assert not (run_dir / "replay.rrd").exists()


def test_recorder_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match=".rrd"):
        Recorder(tmp_path / "x.csv")
    with pytest.raises(ValueError, match="chunk"):
        Recorder(tmp_path / "x.rrd", chunk=0)
    for bad in (-1, 2.5, True):  # the message names the value passed
        with pytest.raises(ValueError, match=rf"snapshot_every must be .* >= 0, got {bad!r}$"):
            Recorder(tmp_path / "x.rrd", snapshot_every=bad)
    Recorder(tmp_path / "x.rrd", snapshot_every=0).close()  # 0: never
    rec = Recorder(tmp_path / "x.rrd")
    rec.close()  # never started: nothing to write
    rec.close()
    assert not (tmp_path / "x.rrd").exists()


class BareBody(RobotInterface):
    """A body (like a CAN robot before its first sensor frames) whose observations carry
    no raw readings for the first cycles."""

    def __init__(self, sim):
        self.sim = sim

    def reset(self, seed=None):
        return self._strip(self.sim.reset(seed))

    def observe(self):
        return self._strip(self.sim.observe())

    def step(self, motor):
        return self._strip(self.sim.step(motor))

    def _strip(self, obs):
        raw = {} if obs.cycle < 5 else obs.raw
        return Observation(obs.cycle, obs.messages, obs.widths, raw, obs.internal)

    def _close(self):
        pass


def test_a_body_without_raw_readings_is_recorded(tmp_path):
    rec = Recorder(tmp_path / "body.rrd", name="light-circle")
    run_episode(
        "light-circle", cycles=12, controller="oracle", progress=False, hooks=[rec],
        interface=BareBody,
    )  # fmt: skip
    rrd = read_rrd(tmp_path / "body.rrd")
    hits = rrd["/world/rays/us/hits"]["Points2D:positions"]
    assert [len(h) for h in hits[:4]] == [0, 0, 0, 0]  # no readings yet: drawn as no echo
    assert len(hits[-1]) == 4


@pytest.mark.parametrize("kind", ["strength", "accuracy"])
def test_a_real_learners_telemetry_and_rule_snapshots_are_recorded(tmp_path, kind):
    rec = Recorder(tmp_path / "k.rrd", name="light-circle", chunk=40, snapshot_every=50)
    run_episode("light-circle", cycles=100, overrides=[f"lcs.kind={kind}"], progress=False,
                hooks=[rec])  # fmt: skip
    rrd = read_rrd(tmp_path / "k.rrd")
    assert len(scalars(rrd["/lcs/lcs/matched"])) == 100
    assert list(rrd["/lcs/lcs/rules"]["cycle"]) == [50, 100]
    table = rrd["/lcs/lcs/rules"]["TextDocument:text"][-1][0]
    assert "rules have acted" in table
    ours, other = ("strength", "prediction") if kind == "strength" else ("prediction", "strength")
    assert f"| {ours} |" in table and f"| {other} |" not in table
    if kind == "accuracy":
        assert {"/lcs/lcs/macro", "/lcs/lcs/micro", "/lcs/lcs/explore"} <= set(rrd)
    ranks = rrd["/lcs/lcs/top_values"]["Scalars:scalars"]
    assert len(ranks) == 100 and len(ranks[-1]) >= 1
