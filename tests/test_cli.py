"""The command line: runs, files, judgements, determinism and clean errors (issue 2)."""

import csv
import json
import math
import os
import subprocess
import sys

import procs
import pytest

from animat.cli import main


def run_cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("bits,angle", [("0101", 90), ("1111", 315)])
def test_fixed_moves_in_its_direction(tmp_path, capsys, bits, angle):
    code, _, _ = run_cli(
        capsys,
        "run",
        "light-circle",
        "--controller",
        f"fixed:{bits}",
        "--cycles",
        "30",
        "--out",
        str(tmp_path),
    )
    assert code == 0
    rows = read_csv(tmp_path / "episode.csv")
    assert len(rows) == 30 and rows[0]["motor"] == bits
    dx = float(rows[-1]["robot_x"]) - float(rows[0]["robot_x"])
    dy = float(rows[-1]["robot_y"]) - float(rows[0]["robot_y"])
    assert math.hypot(dx, dy) > 0.4
    got = math.degrees(math.atan2(dx, dy)) % 360
    assert min(abs(got - angle), 360 - abs(got - angle)) < 45


def test_fixed_stay_does_not_move(tmp_path, capsys):
    code, _, _ = run_cli(
        capsys,
        "run",
        "light-circle",
        "--controller",
        "fixed:0100",
        "--cycles",
        "30",
        "--out",
        str(tmp_path),
    )
    rows = read_csv(tmp_path / "episode.csv")
    assert code == 0
    assert all(abs(float(r["robot_x"])) < 1e-3 and abs(float(r["robot_y"])) < 1e-3 for r in rows)


def test_oracle_and_random_on_light_circle(tmp_path, capsys):
    perf = {}
    for ctrl in ("oracle", "random"):
        out = tmp_path / ctrl
        code, stdout, _ = run_cli(
            capsys, "run", "light-circle", "--controller", ctrl, "--out", str(out), "--seed", "4"
        )
        assert code == 0 and "performance" in stdout
        metrics = json.loads((out / "metrics.json").read_text())
        perf[ctrl] = metrics["performance"]
        for key in (
            "preset",
            "seed",
            "cycles",
            "config",
            "performance",
            "behaviours",
            "model",
            "control_period_s",
            "physics_timestep_s",
            "timing",
        ):
            assert key in metrics
        assert metrics["cycles"] == 1000 and metrics["config"]["light"]["radius"] == 1.2
    assert perf["oracle"] >= 0.95
    assert perf["random"] < 0.5


def test_same_seed_same_bytes(tmp_path, capsys):
    outs = []
    for k in range(3):
        out = tmp_path / str(k)
        seed = "7" if k < 2 else "8"
        main(
            [
                "run",
                "light-random",
                "--controller",
                "random",
                "--cycles",
                "200",
                "--seed",
                seed,
                "--out",
                str(out),
                "--set",
                "sensors.noise_std=0.1",
            ]
        )
        outs.append((out / "episode.csv").read_bytes())
    capsys.readouterr()
    assert outs[0] == outs[1]
    assert outs[0] != outs[2]


def test_set_changes_the_world(tmp_path, capsys):
    code, _, _ = run_cli(
        capsys,
        "run",
        "light-circle",
        "--cycles",
        "5",
        "--out",
        str(tmp_path),
        "--set",
        "light.radius=0.8",
        "--set",
        "light.speed=0.1",
    )
    assert code == 0
    rows = read_csv(tmp_path / "episode.csv")
    assert math.hypot(float(rows[0]["light_x"]), float(rows[0]["light_y"])) == pytest.approx(
        0.8, abs=1e-4
    )


def test_sense_prints_messages(capsys):
    code, out, _ = run_cli(
        capsys, "sense", "light-circle", "--place", "robot=0,0", "--place", "light=-1,1"
    )
    assert code == 0
    report = json.loads(out)
    assert report["messages"]["light"] == "1001"
    assert report["positions"]["light"] == [-1.0, 1.0]
    assert len(report["raw"]["us"]) == 4


def test_experiments_lists_presets(capsys):
    code, out, _ = run_cli(capsys, "experiments")
    assert code == 0 and "light-circle" in out


def test_config_lists_keys(capsys):
    code, out, _ = run_cli(capsys, "config", "light-circle", "--set", "light.radius=0.9")
    assert code == 0 and "light.radius = 0.9" in out and "sensors.noise_std = 0.0" in out


BAD = [
    (["run", "nosuch"], "unknown preset 'nosuch'"),
    (["run", "light-circle", "--set", "light.radios=1"], "unknown config key 'light.radios'"),
    (["run", "light-circle", "--set", "light.radius=-1"], "light.radius must be > 0"),
    (["run", "light-circle", "--set", "robot.speed=-0.2"], "robot.speed must be > 0"),
    (["run", "light-circle", "--set", "light.speed=-1"], "light.speed must be >= 0"),
    (["run", "light-circle", "--set", "noequals"], "--set takes key=value"),
    (["run", "light-circle", "--cycles", "0"], "--cycles takes a whole number >= 1"),
    (["run", "light-circle", "--controller", "fixed:012"], "4 bits"),
    (["run", "light-circle", "--controller", "brain"], "unknown controller"),
    (["sense", "light-circle", "--place", "robot=1"], "--place takes NAME=X,Y"),
    (["sense", "light-circle", "--place", "robot:1,2"], "--place takes NAME=X,Y"),
    (["sense", "light-circle", "--place", "food=1,2"], "no entity 'food'"),
    (
        ["sense", "light-circle", "--set", "robot.model=/nonexistent/robot.xml"],
        "MJCF file not found",
    ),
]


@pytest.mark.parametrize("argv,message", BAD)
def test_bad_input_is_one_clear_line(tmp_path, capsys, argv, message):
    code, out, err = run_cli(capsys, *argv, *(["--out", str(tmp_path)] if argv[0] == "run" else []))
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_malformed_mjcf(tmp_path, capsys):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='x'><geom type='box' size='1'</worldbody>")
    code, _, err = run_cli(capsys, "sense", "light-circle", "--set", f"robot.model={bad}")
    assert code == 2 and "malformed MJCF file" in err and err.count("\n") == 1
    incomplete = tmp_path / "incomplete.xml"
    incomplete.write_text(
        "<mujoco model='bot'><worldbody><body name='chassis'>"
        "<geom type='box' size='.1 .1 .1'/></body></worldbody></mujoco>"
    )
    code, _, err = run_cli(capsys, "sense", "light-circle", "--set", f"robot.model={incomplete}")
    assert code == 2 and "lacks the named elements joint slide_x" in err


def test_subprocess_error_has_no_traceback():
    proc = procs.run(
        [sys.executable, "-m", "animat", "run", "light-circle", "--set", "light.radius=-1"]
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "animat: error: light.radius must be > 0, got -1.0"


# -- output paths and run folders (issue 11) -------------------------------------------------


@pytest.fixture
def no_episode(monkeypatch):
    """Any episode that starts fails the test: the checks come before it."""
    import animat.runner

    def started(*args, **kwargs):
        raise AssertionError("the episode started before the output path was checked")

    monkeypatch.setattr(animat.runner, "SimRobot", started)


@pytest.fixture
def a_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    assert main(["run", "light-circle", "--cycles", "5", "--out", str(out), "--no-record"]) == 0
    return out


def one_line(err, needle):
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err, err


def test_run_out_must_be_a_folder_it_can_write(tmp_path, capsys, no_episode):
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    for out, needle in (
        (afile, f"{afile} is a file, not a folder"),
        (afile / "sub", f"{afile / 'sub'} cannot be made: {afile} is a file"),
        ("/proc/animat-run", "cannot write to /proc"),
    ):
        code, _, err = run_cli(capsys, "run", "light-circle", "--out", str(out))
        assert code == 2, err
        one_line(err, needle)
        assert "--out" in err
    assert afile.read_text() == "mine\n"


def test_record_and_replay_paths_are_checked_first(tmp_path, capsys, a_run, no_episode):
    folder = tmp_path / "dir.rrd"
    folder.mkdir()
    for path, needle in (("/proc/x.rrd", "cannot write to /proc"),
                         (str(folder), f"{folder} is a folder, not a file")):  # fmt: skip
        code, _, err = run_cli(
            capsys, "run", "light-circle", "--record", path, "--out", str(tmp_path / "r")
        )
        assert code == 2, err
        one_line(err, needle)
        code, _, err = run_cli(capsys, "replay", str(a_run), "-o", path)
        assert code == 2, err
        one_line(err, needle)
    assert not (tmp_path / "r").exists()
    assert sorted(os.listdir(a_run)) == ["episode.csv", "metrics.json", "ruleset.json"]


def test_a_run_replaces_every_file_of_the_earlier_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "light-circle", "--cycles", "20", "--out", str(out), "-q"]) == 0
    assert main(["replay", str(out)]) == 0
    (out / "notes.txt").write_text("mine\n")  # not a run's file: it stays
    (out / "episode.csv.tmp999999999").write_text("left by a killed run\n")
    (out / "metrics.json.tmp1").write_text("pid 1 is alive: its file\n")
    assert {"episode.rrd", "replay.rrd", "ruleset.json"} <= set(os.listdir(out))
    code = main(["run", "light-circle", "--cycles", "10", "--controller", "random", "--out",
                 str(out), "--no-record", "-q"])  # fmt: skip
    assert code == 0
    capsys.readouterr()
    assert sorted(os.listdir(out)) == [
        "episode.csv", "metrics.json", "metrics.json.tmp1", "notes.txt"
    ]  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller"] == "random" and m["cycles"] == 10
    assert len(read_csv(out / "episode.csv")) == 10


def test_a_run_refuses_a_folder_that_is_not_a_run_folder(tmp_path, capsys, no_episode):
    (tmp_path / "thesis.tex").write_text("mine\n")
    code, _, err = run_cli(capsys, "run", "light-circle", "--out", str(tmp_path))
    assert code == 2
    one_line(err, f"{tmp_path} is not empty (thesis.tex) and holds no run's files")
    assert os.listdir(tmp_path) == ["thesis.tex"]


def test_a_closed_stdout_is_no_traceback():
    """`animat config P | head -1`: when stdout's reader has gone the command ends with
    exit code 141 (128 + SIGPIPE) and no traceback."""
    r, w = os.pipe()
    os.close(r)
    try:
        with procs.owned([sys.executable, "-m", "animat", "config", "heat-light"], stdout=w,
                         stderr=subprocess.PIPE) as p:  # fmt: skip
            _, err = p.communicate(timeout=120)
    finally:
        os.close(w)
    assert p.returncode == 141, err
    assert b"Traceback" not in err and b"BrokenPipe" not in err
