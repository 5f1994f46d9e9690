"""Resumable runs and config files: ``animat run PRESET --ruleset FILE [--frozen]`` and
``--config FILE`` (TOML or JSON; a run's metrics.json)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from animat.cli import main
from animat.runner import run_episode
from controllers import architectures


@pytest.fixture(autouse=True)
def _no_debug(monkeypatch):
    monkeypatch.delenv("ANIMAT_DEBUG", raising=False)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """light-circle trained 1,000 cycles (seed 3): its folder."""
    out = tmp_path_factory.mktemp("trained")
    run_episode("light-circle", seed=3, out_dir=str(out), progress=False)
    return out


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _correct(folder: Path) -> np.ndarray:
    from animat.episode_csv import read_episode

    return np.array([r.correct for r in read_episode(folder / "episode.csv").rows], bool)


def test_frozen_ruleset_gives_that_rule_sets_performance(trained, tmp_path, capsys):
    """The target: `run --ruleset R --frozen` on the preset that made R gives R's frozen
    performance, cycle by cycle what the Python API gives for R with learning off, and
    far above the same architecture untrained; the rule set itself is unchanged."""
    rs_path = trained / "ruleset.json"
    rs = json.loads(rs_path.read_text())
    out = tmp_path / "frozen"
    code, stdout, err = _run(
        capsys, "run", "light-circle", "--seed", 7, "--ruleset", rs_path, "--frozen",
        "--no-record", "-q", "--out", out,
    )  # fmt: skip
    assert code == 0, err
    assert f"frozen from {rs_path}" in stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["started_from"]["frozen"] is True and m["started_from"]["path"] == str(rs_path)
    import hashlib

    assert m["started_from"]["sha256"] == hashlib.sha256(rs_path.read_bytes()).hexdigest()

    # the same rule set frozen, through the API, with the run's generator
    ctrl = architectures.from_dict(rs, np.random.default_rng([7, 1]))
    ctrl.learning = False
    api = run_episode("light-circle", seed=7, controller=ctrl, progress=False)
    assert m["performance"] == api.metrics["performance"]
    assert np.array_equal(_correct(out), api.correct)
    assert m["performance"] >= 0.85

    # frozen: the rules did not change (only the cycle count, the last action set and the
    # learning flag did)
    after = json.loads((out / "ruleset.json").read_text())
    moving = ("learning", "action_set", "cycle")

    def rules(d):
        return {n: {k: v for k, v in m["state"].items() if k not in moving}
                for n, m in d["modules"].items()}  # fmt: skip

    state, state0 = after["modules"]["lcs"]["state"], rs["modules"]["lcs"]["state"]
    assert rules(after) == rules(rs) and state["learning"] is False
    assert state["cycle"] == state0["cycle"] + 1000
    # untrained and frozen, the same architecture is far worse
    blank = run_episode("light-circle", seed=7, cycles=1, progress=False).ruleset
    fresh = architectures.from_dict(blank, np.random.default_rng([7, 1]))
    fresh.learning = False
    base = run_episode("light-circle", seed=7, controller=fresh, progress=False)
    assert base.metrics["performance"] < m["performance"] - 0.3


def test_resumed_training_starts_where_it_left_off(trained, tmp_path, capsys):
    """Without --frozen the rule set goes on learning: from the first cycles it performs as
    trained (a fresh run does not), and its rules change."""
    out = tmp_path / "resumed"
    code, stdout, err = _run(
        capsys, "run", "light-circle", "--seed", 8, "--ruleset", trained / "ruleset.json",
        "--no-record", "-q", "--out", out, "--cycles", 300,
    )  # fmt: skip
    assert code == 0, err
    assert "training on from" in stdout
    fresh = run_episode("light-circle", seed=8, cycles=300, progress=False)
    early = _correct(out)[:20].mean()
    assert early >= 0.6 and early > fresh.correct[:20].mean() + 0.4, fresh.correct[:20]
    before = json.loads((trained / "ruleset.json").read_text())
    after = json.loads((out / "ruleset.json").read_text())
    assert after != before  # it learned


def test_ruleset_that_does_not_fit_is_refused(trained, tmp_path, capsys):
    rs = trained / "ruleset.json"
    code, _, err = _run(capsys, "run", "heat-light", "--ruleset", rs, "--out", tmp_path / "a")
    assert code == 2 and len(err.splitlines()) == 1
    assert "does not fit heat-light" in err and "heat (4 bits)" in err
    # --force waives only another world with the same inputs, never other inputs
    code, _, err = _run(
        capsys, "run", "heat-light", "--ruleset", rs, "--force", "--out", tmp_path / "b"
    )
    assert code == 2 and "not even --force" in err
    code, _, err = _run(capsys, "run", "light-fast", "--ruleset", rs, "--out", tmp_path / "c")
    assert code == 2 and "made for the world 'light-circle'" in err and "--force" in err
    code, _, err = _run(
        capsys, "run", "light-fast", "--ruleset", rs, "--force", "--frozen", "--cycles", 20,
        "--no-record", "-q", "--out", tmp_path / "d",
    )  # fmt: skip
    assert code == 0, err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--frozen"], "--frozen evaluates a rule set"),
        (["--force"], "--force is for --ruleset"),
        (["--ruleset", "{rs}", "--controller", "random"], "leave out --controller"),
        (["--ruleset", "{missing}"], "no rule set file"),
        (["--ruleset", "{folder}"], "is a folder"),
        (["--ruleset", "{bad}"], "rule set"),
    ],
)
def test_ruleset_mistakes_are_one_line(trained, tmp_path, capsys, argv, says):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "animat-ruleset"')
    subs = {"rs": trained / "ruleset.json", "missing": tmp_path / "nope.json",
            "folder": tmp_path, "bad": bad}  # fmt: skip
    argv = [a.format(**subs) for a in argv]
    code, _, err = _run(capsys, "run", "light-circle", *argv, "--out", tmp_path / "o")
    assert code == 2 and len(err.splitlines()) == 1 and says in err, err
    assert "Traceback" not in err


def test_two_phase_preset_asks_to_skip_phase_one(trained, tmp_path, capsys):
    code, _, err = _run(
        capsys, "run", "three-switch-two-phase", "--ruleset", trained / "ruleset.json",
        "--out", tmp_path / "x",
    )  # fmt: skip
    assert code == 2 and "training.phase1_cycles=0" in err


@pytest.mark.parametrize("fmt", ["toml", "json"])
def test_config_file_round_trip(tmp_path, capsys, fmt):
    """`animat config P --format F` writes a file that `--config` reads back to the same
    config; a run with it is the run without it, byte for byte; --set still wins."""
    code, text, err = _run(capsys, "config", "heat-light", "--format", fmt,
                           "--set", "lcs.kind=accuracy")  # fmt: skip
    assert code == 0, err
    path = tmp_path / f"c.{fmt}"
    path.write_text(text)
    code, keys_file, _ = _run(capsys, "config", "heat-light", "--config", path)
    code2, keys_set, _ = _run(capsys, "config", "heat-light", "--set", "lcs.kind=accuracy")
    assert code == code2 == 0 and keys_file == keys_set
    assert 'lcs.kind = "accuracy"' in keys_file
    code, keys_both, _ = _run(capsys, "config", "heat-light", "--config", path,
                              "--set", "lcs.population_size=123")  # fmt: skip
    assert "lcs.population_size = 123" in keys_both and 'lcs.kind = "accuracy"' in keys_both


def test_metrics_json_is_a_config_file(tmp_path, capsys):
    """A run's metrics.json (or its `config` alone) replays the run exactly, also from
    another preset's defaults, and a partial TOML file changes only its keys."""
    a = tmp_path / "a"
    run_episode("heat-light", seed=2, cycles=150, out_dir=str(a), progress=False,
                overrides=["light.radius=0.9", "lcs.population_size=150"])  # fmt: skip
    metrics = json.loads((a / "metrics.json").read_text())
    only = tmp_path / "config.json"
    only.write_text(json.dumps(metrics["config"]))
    for i, cfg_file in enumerate([a / "metrics.json", only]):
        out = tmp_path / f"b{i}"
        code, _, err = _run(capsys, "run", "heat-light", "--seed", 2, "--cycles", 150,
                            "--config", cfg_file, "--no-record", "-q", "--out", out)  # fmt: skip
        assert code == 0, err
        assert (out / "episode.csv").read_bytes() == (a / "episode.csv").read_bytes()
    partial = tmp_path / "p.toml"
    partial.write_text("[light]\nradius = 0.9\n\n[lcs]\npopulation_size = 150\n")
    out = tmp_path / "c"
    code, _, err = _run(capsys, "run", "heat-light", "--seed", 2, "--cycles", 150,
                        "--config", partial, "--no-record", "-q", "--out", out)  # fmt: skip
    assert code == 0, err
    assert (out / "episode.csv").read_bytes() == (a / "episode.csv").read_bytes()


@pytest.mark.parametrize(
    "name, text, says",
    [
        ("c.yaml", "x: 1", ".toml or .json"),
        ("c.toml", "[light\nradius = 1", "not valid TOML"),
        ("c.json", "[1, 2]", "table of config sections"),
        ("c.toml", "[light]\nradius = 'far'\n", "light.radius takes a number"),
        ("c.toml", "[light]\nradiuss = 1.0\n", "unknown config key 'light.radiuss'"),
        ("c.json", '{"lcs": {"population_size": {"a": 1}}}', "unknown config key"),
        ("c.json", '{"light": {"radius": [1, {"a": 2}]}}', "list of numbers"),
    ],
)
def test_config_file_mistakes_are_one_line(tmp_path, capsys, name, text, says):
    path = tmp_path / name
    path.write_text(text)
    code, _, err = _run(capsys, "run", "light-circle", "--config", path, "--out", tmp_path / "o")
    assert code == 2 and len(err.splitlines()) == 1 and says in err, err
    code, _, err = _run(capsys, "config", "light-circle", "--config", tmp_path / "none.toml")
    assert code == 2 and "no config file" in err


@pytest.mark.parametrize("fmt", ["toml", "json"])
def test_every_presets_config_file_reads_back_the_same(tmp_path, fmt):
    """For every preset and both learner kinds the written file reads back to the same
    config, value for value and type for type."""
    from animat.configfile import config_file_assignments, to_toml
    from animat.presets import PRESETS
    from animat.runner import resolve_config
    from robot.config import to_dict

    for name in PRESETS:
        for kind in ("strength", "accuracy"):
            sets = [f"lcs.kind={kind}", f"coordinator.kind={kind}"]
            tree = to_dict(resolve_config(name, sets))
            path = tmp_path / f"{name}-{kind}.{fmt}"
            path.write_text(to_toml(tree, name) if fmt == "toml" else json.dumps(tree))
            back = to_dict(resolve_config(name, config_file_assignments(path)))
            assert json.dumps(back) == json.dumps(tree), (name, kind)
