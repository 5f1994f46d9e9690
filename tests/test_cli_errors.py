"""Every user mistake of issue 11's point 6 (the loaders' part) and every mismatched rule set
ends with one line on stderr and exit code 2, never a traceback (the CLI in-process)."""

from __future__ import annotations

import json
import os
import shutil
import struct
import threading
import zlib
from pathlib import Path

import pytest

from animat.cli import main
from sim2real.packing import pack_ruleset

DATA = Path(__file__).resolve().parent / "data" / "rulesets_v1"


@pytest.fixture(autouse=True)
def _no_debug(monkeypatch):
    monkeypatch.delenv("ANIMAT_DEBUG", raising=False)


def one_line(capsys, *argv: str) -> str:
    """Run ``animat ARGV``: exit 2 and one line on stderr; returns that line."""
    code = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("animat: error: "), err
    assert "Traceback" not in err and "[Errno" not in err, err
    return lines[0]


def deep_json(path: Path) -> Path:
    path.write_text('{"format": "animat-ruleset", "x": ' + "[" * 50_000 + "]" * 50_000 + "}")
    return path


def deep_binary(path: Path) -> Path:
    """A real rule set's binary whose metadata nests 50,000 deep, size and CRC valid."""
    blob = pack_ruleset(json.loads((DATA / "light-circle.json").read_text()))
    meta_size = struct.unpack_from("<I", blob, 36)[0]
    meta = b'{"configs":[],"extra":{"x":' + b"[" * 50_000 + b"]" * 50_000 + b"}}"
    b = bytearray(blob[: len(blob) - meta_size] + meta)
    struct.pack_into("<I", b, 36, len(meta))
    struct.pack_into("<I", b, 8, len(b))
    struct.pack_into("<I", b, 12, 0)
    struct.pack_into("<I", b, 12, zlib.crc32(bytes(b)))
    path.write_bytes(bytes(b))
    return path


@pytest.mark.parametrize("make", [deep_json, deep_binary], ids=["json", "binary"])
def test_export_of_a_deeply_nested_rule_set(tmp_path, capsys, make):
    src = make(tmp_path / "deep.bin")
    line = one_line(capsys, "export", src, "-o", tmp_path / "out.bin")
    assert "deep" in line and str(src) in line or "metadata" in line
    assert not (tmp_path / "out.bin").exists()


@pytest.mark.parametrize("make", [deep_json, deep_binary], ids=["json", "binary"])
def test_hil_ruleset_of_a_deeply_nested_rule_set(tmp_path, capsys, make):
    src = make(tmp_path / "deep.bin")
    line = one_line(capsys, "hil", "light-circle", "--ruleset", src, "-q", "--out", tmp_path / "o")
    assert "deep" in line


@pytest.mark.parametrize("command", ["export", "hil"])
def test_a_folder_as_the_rule_set(tmp_path, capsys, command):
    argv = (
        ["export", tmp_path, "-o", tmp_path / "x.bin"]
        if command == "export"
        else ["hil", "light-circle", "--ruleset", tmp_path, "-q", "--out", tmp_path / "o"]
    )
    line = one_line(capsys, *argv)
    assert f"{tmp_path} is a folder; the rule set must be a file" in line


def test_export_into_a_file_as_if_it_were_a_folder(tmp_path, capsys):
    (tmp_path / "FILE").write_text("x")
    line = one_line(capsys, "export", DATA / "light-circle.json", "-o", tmp_path / "FILE/x.bin")
    assert f"{tmp_path / 'FILE'} is a file, not a folder" in line
    deeper = tmp_path / "FILE" / "a" / "x.bin"
    assert "is a file, not a folder" in one_line(
        capsys, "export", DATA / "light-circle.json", "-o", deeper
    )


def test_export_onto_an_existing_folder_leaves_nothing(tmp_path, capsys):
    target = tmp_path / "EXISTING_DIR.bin"
    target.mkdir()
    line = one_line(capsys, "export", DATA / "light-circle.json", "-o", target)
    assert "is a folder; -o takes the file to write" in line
    assert os.listdir(tmp_path) == ["EXISTING_DIR.bin"] and not os.listdir(target)


def _run_dir(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "light-circle",
                "--cycles",
                "6",
                "--controller",
                "random",
                "--no-record",
                "-q",
                "--out",
                str(run),
            ]
        )
        == 0
    )
    return run


def _edit_row(run: Path, column: str, value: str) -> None:
    path = run / "episode.csv"
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[3].split(",")
    cells[header.index(column)] = value
    lines[3] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    "column,value,word",
    [
        ("motor", "10001", "motor '10001' is not a 4-bit string"),
        ("msg_light", "1" * 20, "msg_light '11111111111111111111' is not a 4-bit string"),
        ("msg_light", "0b11", "is not a 4-bit string"),
        ("robot_x", "nan", "robot_x 'nan' is not a finite number"),
        ("light_y", "1e300", "light_y '1e300' is not a finite number"),
        ("cycle", "1" * 30, "is not a whole number"),
    ],
    ids=["motor-10001", "over-wide-message", "0b-prefix", "nan", "far", "huge-cycle"],
)
def test_replay_of_a_malformed_cell(tmp_path, capsys, column, value, word):
    run = _run_dir(tmp_path)
    capsys.readouterr()
    _edit_row(run, column, value)
    line = one_line(capsys, "replay", run, "-o", tmp_path / "r.rrd")
    assert "line 4 is malformed" in line and word in line
    assert not (tmp_path / "r.rrd").exists()


def test_replay_of_a_200_kB_csv_field(tmp_path, capsys):
    run = _run_dir(tmp_path)
    capsys.readouterr()
    _edit_row(run, "behaviour", '"' + "x" * 200_000 + '"')
    line = one_line(capsys, "replay", run)
    assert "line 4 is not a CSV row animat run writes (field larger than field limit" in line


def test_replay_of_a_metrics_file_nested_too_deep(tmp_path, capsys):
    run = _run_dir(tmp_path)
    capsys.readouterr()
    (run / "metrics.json").write_text("[" * 50_000 + "]" * 50_000)
    assert "is not a run's metrics file" in one_line(capsys, "replay", run)


def _in_a_thread(argv: list[str], timeout: float = 20.0) -> int:
    """``main(argv)`` in a thread: a call that blocks fails the test instead of hanging it."""
    box: list[int] = []
    t = threading.Thread(target=lambda: box.append(main(argv)), daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), f"animat {' '.join(argv)} blocked"
    return box[0]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
@pytest.mark.parametrize("command", ["export", "hil"])
def test_a_fifo_as_the_rule_set_is_refused_without_blocking(tmp_path, capsys, command):
    fifo = tmp_path / "rules.json"
    os.mkfifo(fifo)
    argv = (
        ["export", str(fifo), "-o", str(tmp_path / "x.bin")]
        if command == "export"
        else ["hil", "light-circle", "--ruleset", str(fifo), "-q", "--out", str(tmp_path / "o")]
    )
    assert _in_a_thread(argv) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [
        f"animat: error: {fifo} is not a regular file; the rule set must be a file"
    ]


@pytest.mark.parametrize("command", ["export", "hil"])
def test_a_missing_rule_set_names_the_file(tmp_path, capsys, command):
    missing = tmp_path / "nope.json"
    argv = (
        ["export", missing, "-o", tmp_path / "x.bin"]
        if command == "export"
        else ["hil", "light-circle", "--ruleset", missing, "-q", "--out", tmp_path / "o"]
    )
    assert one_line(capsys, *argv) == f"animat: error: no rule set file {missing} (no such file)"


def test_replay_of_a_missing_episode_names_the_file(tmp_path, capsys):
    run = _run_dir(tmp_path)
    capsys.readouterr()
    (run / "episode.csv").unlink()
    assert f"{run} has no episode.csv" in one_line(capsys, "replay", run)


@pytest.mark.parametrize(
    "fmt,out,hint",
    [
        ("c", "rules.json", "rules.h or pass --format json"),
        ("json", "rules.bin", "rules.json or pass --format bin"),
        ("bin", "rules.h", "rules.bin or pass --format c"),
    ],
)
def test_a_suffix_that_contradicts_the_format(tmp_path, capsys, fmt, out, hint):
    line = one_line(
        capsys, "export", DATA / "light-circle.json", "--format", fmt, "-o", tmp_path / out
    )
    assert hint in line and f"--format {fmt} writes" in line
    assert not (tmp_path / out).exists()
    # a name with no known suffix takes the format given
    assert (
        main(
            [
                "export",
                str(DATA / "light-circle.json"),
                "--format",
                fmt,
                "-o",
                str(tmp_path / "rules.out"),
            ]
        )
        == 0
    )
    capsys.readouterr()


def test_export_refuses_a_rule_set_whose_layout_does_not_build(tmp_path, capsys):
    """``ruleset_from_dict`` builds the layout: the issue's valid-CRC triggers are refused."""
    for edit in (
        lambda d: d["layout"]["modules"][0].update(inputs=[["light", float("inf")]]),
        lambda d: d["layout"]["params"].update(excitation_levels=5),
        lambda d: d["layout"]["params"].update(excitation_levels=[]),
    ):
        d = json.loads((DATA / "heat-light.json").read_text())
        edit(d)
        src = tmp_path / "bad.json"
        src.write_text(json.dumps(d))
        line = one_line(capsys, "export", src, "-o", tmp_path / "bad.bin")
        assert line.startswith(f"animat: error: {src}: layout")
        assert not (tmp_path / "bad.bin").exists()


# ---------------------------------------------------------------------------------------
# mismatched rule sets
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def light_rules(tmp_path_factory) -> Path:
    """A rule set trained by ``animat run light-circle`` (it records what it was made for)."""
    out = tmp_path_factory.mktemp("light")
    assert (
        main(["run", "light-circle", "--cycles", "30", "--no-record", "-q", "--out", str(out)]) == 0
    )
    return out / "ruleset.json"


def test_a_run_records_what_its_rule_set_was_made_for(light_rules):
    rs = json.loads(light_rules.read_text())
    assert rs["made_for"] == {
        "preset": "light-circle",
        "world": "light-circle",
        "inputs": [["light", 4]],
    }


@pytest.mark.parametrize(
    "preset,words",
    [
        ("heat-light", "light-circle's rule set"),
        ("two-lights-vectorial", ""),
        ("three-switch", ""),
        (
            "light-fast",
            "made for the world 'light-circle' (preset 'light-circle'), light-fast runs "
            "in 'light-fast'",
        ),
    ],
)
def test_hil_refuses_a_rule_set_made_for_another_preset(
    tmp_path, capsys, light_rules, preset, words
):
    line = one_line(capsys, "hil", preset, "--ruleset", light_rules, "-q", "--out", tmp_path)
    assert f"{light_rules} does not fit {preset}" in line and "pass --force" in line
    if preset != "light-fast":
        assert "its monolithic modules read lcs: light (4 bits), but" in line
    else:
        assert words in line
    assert not (tmp_path / "metrics.json").exists()


def test_force_deploys_a_rule_set_made_for_another_preset(tmp_path, capsys, light_rules):
    code = main(
        [
            "hil",
            "heat-light",
            "--ruleset",
            str(light_rules),
            "--force",
            "--cycles",
            "20",
            "-q",
            "--out",
            str(tmp_path),
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["controller"] == "onboard" and metrics["cycles"] == 20


def test_a_rule_set_reading_what_the_robot_does_not_send_never_runs(tmp_path, capsys):
    """heat-light's rules on light-circle: refused even with --force (the robot has no heat
    sensor); an old rule set without ``made_for`` is checked by its layout alone."""
    rules = DATA / "heat-light.json"
    assert "made_for" not in json.loads(rules.read_text())
    for extra in ([], ["--force"]):
        line = one_line(
            capsys, "hil", "light-circle", "--ruleset", rules, *extra, "-q", "--out", tmp_path
        )
        assert "reads heat (4 bits), which light-circle's robot does not send" in line
        assert "not even with --force" in line


def test_an_old_rule_set_runs_where_its_layout_fits(tmp_path, capsys):
    """No ``made_for`` (written before it existed): it still loads and deploys."""
    code = main(
        [
            "hil",
            "light-circle",
            "--ruleset",
            str(DATA / "light-circle.json"),
            "--cycles",
            "10",
            "-q",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0, capsys.readouterr().err
    capsys.readouterr()


def test_force_without_a_ruleset_is_a_mistake(tmp_path, capsys):
    assert "--force is for --ruleset" in one_line(
        capsys, "hil", "light-circle", "--force", "--out", tmp_path
    )


def test_the_binary_export_keeps_what_the_rule_set_was_made_for(tmp_path, capsys, light_rules):
    """``made_for`` travels in the binary: hil refuses the exported binary too."""
    blob = tmp_path / "rules.bin"
    assert main(["export", str(light_rules), "-o", str(blob)]) == 0
    capsys.readouterr()
    line = one_line(capsys, "hil", "light-fast", "--ruleset", blob, "-q", "--out", tmp_path / "o")
    assert "made for the world 'light-circle'" in line
    shutil.rmtree(tmp_path / "o", ignore_errors=True)


@pytest.mark.parametrize(
    "argv, says",
    [
        (
            ["run", "light-circle", "--bogus", "1"],
            "animat run: error: unrecognized arguments: --bogus 1",
        ),
        (
            ["run", "light-circle", "--cycles", "x"],
            "animat run: error: argument --cycles: invalid int",
        ),
        (
            ["sweep", "light-circle"],
            "animat sweep: error: the following arguments are required: --grid",
        ),
        (["bench", "nope"], "animat bench: error: argument what: invalid choice: 'nope'"),
        (["nope"], "animat: error: argument COMMAND: invalid choice: 'nope'"),
        ([], "animat: error: the following arguments are required: COMMAND"),
    ],
)
def test_argument_mistakes_are_one_line_naming_the_command_and_its_help(capsys, argv, says):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    _, err = capsys.readouterr()
    assert exc.value.code == 2
    assert len(err.splitlines()) == 1 and err.startswith(says), err
    command = says.split(":")[0]
    assert err.rstrip().endswith(f"(see {command} --help)"), err


def test_the_benchmark_scripts_argument_mistakes_are_one_line_too(capsys):
    from animat import bench_refine

    with pytest.raises(SystemExit) as exc:
        bench_refine.main(["--kind", "xcs"])
    _, err = capsys.readouterr()
    assert exc.value.code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("python -m animat.bench_refine: error: argument --kind: invalid choice")


@pytest.mark.parametrize(
    "module, argv, says",
    [
        ("fusion", ["nope"], "unknown preset 'nope'"),
        ("fusion", ["light-circle", "--cycles", "20"], "needs a hierarchical preset"),
        ("fusion", ["two-lights-hierarchical", "--set", "lcs.bogus=1"], "unknown config key"),
        ("bench_bodies", ["--preset", "nope", "--repeats", "1"], "unknown preset 'nope'"),
        ("bench_record", ["--controller", "bogus", "--repeats", "1"], "unknown controller"),
        ("bench_learners", ["--worlds", "nope"], "unknown world(s) ['nope']"),
    ],
)
def test_the_scripts_mistakes_found_while_running_are_one_line(capsys, module, argv, says):
    """What a script finds wrong once it runs (not its parser): one line and 2, no
    traceback, the script named as its parser names it."""
    import importlib

    code = importlib.import_module(f"animat.{module}").main(argv)
    _, err = capsys.readouterr()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert says in err and ": error: " in err, err


@pytest.mark.parametrize(
    "module",
    ["bench_lcs", "bench_learners", "bench_firmware", "bench_executors", "bench_refine"],
)
def test_a_json_file_that_cannot_be_written_is_refused_before_the_runs(
    tmp_path, capsys, monkeypatch, module
):
    """--json into a file as if it were a folder: refused at once (the runs never start),
    not after minutes of benchmark."""
    import importlib

    mod = importlib.import_module(f"animat.{module}")
    for name in ("bench", "bench_lcs", "bench_learners", "refine_loop", "speed"):
        if hasattr(mod, name):  # any run would fail the test
            monkeypatch.setattr(mod, name, lambda *a, **k: pytest.fail("the runs started"))
    (tmp_path / "file").write_text("")
    bad = str(tmp_path / "file" / "out.json")
    try:
        code = mod.main(["--json", bad])
    except SystemExit as exc:
        code = exc.code
    _, err = capsys.readouterr()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "is a file, not a folder" in err, err


def test_animat_bench_sim_writes_its_json(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["bench", "sim", "--cycles", "30", "--repeats", "1", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["cycles"] == 30 and res["repeats"] == 1 and res["cycles_per_s"] > 0
    assert capsys.readouterr().out.rstrip().endswith(f"wrote {out}")
    line = one_line(capsys, "bench", "sim", "--json", tmp_path / "sim.json" / "x.json")
    assert "give --json a file" in line
