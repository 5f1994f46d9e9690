"""Domain randomisation (``--set randomize.KEY=LO:HI``) and ``animat transfer``."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

from animat.cli import main
from animat.runner import resolve_config, run_episode
from animat.transfer import grid_points, load_grid, transfer


@pytest.fixture(autouse=True)
def _no_debug(monkeypatch):
    monkeypatch.delenv("ANIMAT_DEBUG", raising=False)


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


RANGES = ["randomize.light.speed=0.05:0.15", "randomize.sensors.latency=0:2",
          "randomize.sensors.noise_std=0:0.2"]  # fmt: skip


def test_randomize_draws_from_the_runs_seed(tmp_path):
    """Each range is drawn once per episode from the run's seed, within its range (a
    whole-number key whole), recorded in metrics.json, and applied: the run is the one
    with those values set; the same seed draws the same values, another seed others."""
    a = run_episode("light-circle", cycles=200, seed=4, overrides=RANGES, progress=False,
                    out_dir=str(tmp_path / "a"))  # fmt: skip
    drawn = a.metrics["randomized"]
    assert set(drawn) == {"light.speed", "sensors.latency", "sensors.noise_std"}
    assert all(len(v) == 1 for v in drawn.values())
    assert 0.05 <= drawn["light.speed"][0] <= 0.15 and 0 <= drawn["sensors.noise_std"][0] <= 0.2
    assert isinstance(drawn["sensors.latency"][0], int) and 0 <= drawn["sensors.latency"][0] <= 2
    assert a.metrics["config"]["light"]["speed"] == drawn["light.speed"][0]
    # the run is the one with the drawn values set
    sets = [f"{k}={v[0]!r}" for k, v in drawn.items()]
    run_episode("light-circle", cycles=200, seed=4, overrides=sets, progress=False,
                    out_dir=str(tmp_path / "b"))  # fmt: skip
    assert (tmp_path / "a" / "episode.csv").read_bytes() == (
        tmp_path / "b" / "episode.csv"
    ).read_bytes()
    again = run_episode("light-circle", cycles=50, seed=4, overrides=RANGES, progress=False)
    other = run_episode("light-circle", cycles=50, seed=5, overrides=RANGES, progress=False)
    assert again.metrics["randomized"] == drawn and other.metrics["randomized"] != drawn
    # the world's and the controller's draws do not move: a range of one value is no range
    c = run_episode(
        "light-circle",
        cycles=200,
        seed=4,
        progress=False,
        overrides=["randomize.light.speed=0.1:0.1"],
        out_dir=str(tmp_path / "c"),
    )
    plain = run_episode("light-circle", cycles=200, seed=4, progress=False,
                        out_dir=str(tmp_path / "d"))  # fmt: skip
    assert c.metrics["randomized"] == {"light.speed": [0.1]}
    assert (tmp_path / "c" / "episode.csv").read_bytes() == (
        tmp_path / "d" / "episode.csv"
    ).read_bytes()
    assert "randomized" not in plain.metrics


def test_randomize_draws_are_uniform():
    from animat.presets import randomized

    cfg = resolve_config("light-circle", ["randomize.light.speed=0.05:0.15",
                                          "randomize.sensors.latency=0:2"])  # fmt: skip
    rng = np.random.default_rng(0)
    draws = [randomized(cfg, rng)[1] for _ in range(3000)]
    speeds = np.array([d["light.speed"] for d in draws])
    assert speeds.min() >= 0.05 and speeds.max() <= 0.15 and abs(speeds.mean() - 0.1) < 0.003
    lat = np.bincount([d["sensors.latency"] for d in draws], minlength=3) / 3000
    assert np.allclose(lat, 1 / 3, atol=0.03)


def test_a_randomised_runs_metrics_replay_it(tmp_path, capsys):
    """metrics.json of a randomised run, fed back as --config, draws the same and gives the
    same episode."""
    a = tmp_path / "a"
    run_episode("light-circle", cycles=150, seed=2, overrides=RANGES, out_dir=str(a),
                progress=False)  # fmt: skip
    code, _, err = _run(
        capsys,
        "run",
        "light-circle",
        "--seed",
        2,
        "--cycles",
        150,
        "--config",
        a / "metrics.json",
        "--no-record",
        "-q",
        "--out",
        tmp_path / "b",
    )
    assert code == 0, err
    assert (tmp_path / "b" / "episode.csv").read_bytes() == (a / "episode.csv").read_bytes()
    m = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert m["randomized"] == json.loads((a / "metrics.json").read_text())["randomized"]


@pytest.mark.parametrize(
    "sets, says",
    [
        (["randomize.light.speed=0.1"], "takes LO:HI"),
        (["randomize.light.speed=a:b"], "takes LO:HI"),
        (["randomize.nope=1:2"], "'nope' is not a config key"),
        (["randomize.light.path=1:2"], "not a number"),
        (["randomize.sensors.latency=0.5:2"], "whole numbers"),
        (["randomize.light.speed=0.3:0.1"], "LO must not exceed HI"),
        (["randomize.light.speed=-1:0.1"], "randomize.light.speed=-1:0.1: light.speed"),
        (["randomize.ranges=x"], "key by key"),
        (["randomize.every=-1"], "randomize.every"),
        (["randomize.every=10", "randomize.lcs.beta=0.1:0.2"], "keys the running world takes"),
    ],
)
def test_randomize_mistakes_are_one_line(tmp_path, capsys, sets, says):
    argv = [a for s in sets for a in ("--set", s)]
    code, _, err = _run(capsys, "run", "light-circle", *argv, "--cycles", 30, "--no-record",
                        "-q", "--out", tmp_path / "o")  # fmt: skip
    assert code == 2 and len(err.splitlines()) == 1 and says in err, err


# --- animat transfer --------------------------------------------------------------------


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lc")
    run_episode("light-circle", seed=3, out_dir=str(out), progress=False)
    return out / "ruleset.json"


GRID = {"axes": {"sensors.flip_prob": [0.05, 0.2], "sensors.latency": [1]},
        "combinations": [{"sensors.flip_prob": 0.05, "sensors.latency": 1}],
        "bodies": ["holonomic"]}  # fmt: skip


def test_grid_points_cover_axes_combinations_and_bodies():
    g = load_grid({**GRID, "bodies": ["holonomic", "diff"]})
    pts = grid_points(g)
    assert len(pts) == 2 * (1 + 3 + 1)
    assert pts[0] == {"body": "holonomic", "axis": "nominal", "level": None, "settings": {}}
    assert pts[5]["axis"] == "body" and pts[5]["settings"] == {"robot.body": "diff"}
    assert pts[6]["settings"] == {"robot.body": "diff", "sensors.flip_prob": 0.05}
    d = load_grid("default")
    assert set(d["bodies"]) == {"holonomic", "diff"} and d["axes"] and d["combinations"]


def test_transfer_evaluates_the_frozen_rule_set_on_every_point(trained, tmp_path):
    res = transfer(trained, "light-circle", GRID, seeds=2, out_dir=str(tmp_path), cycles=300,
                   jobs=1, log=None)  # fmt: skip
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["summary"] == json.loads(json.dumps(res["summary"]))
    pts = res["points"]
    assert [p["axis"] for p in pts] == ["nominal", "sensors.flip_prob", "sensors.flip_prob",
                                        "sensors.latency", "combination"]  # fmt: skip
    # each point is `run --ruleset R --frozen` with its settings
    rs = json.loads(trained.read_text())
    for p in (pts[0], pts[2]):
        sets = [f"{k}={v}" for k, v in p["settings"].items()]
        ceilings = []
        for i, seed in enumerate((0, 1)):
            r = run_episode("light-circle", cycles=300, seed=seed, overrides=sets, ruleset=rs,
                            frozen=True, progress=False)  # fmt: skip
            assert p["performance"][i] == r.metrics["performance"]
            ceilings.append(r.metrics["ceiling"])
        # the point's ceiling: what its runs' messages allow, and how much of it was reached
        assert p["ceiling"] == pytest.approx(sum(ceilings) / 2)
        assert p["of_ceiling"] == pytest.approx(p["mean"] / p["ceiling"])
    # flipped bits cost the rules more than they cost the ceiling on the same trajectory
    assert pts[2]["of_ceiling"] < pts[0]["of_ceiling"]
    far = min(pts, key=lambda p: p["of_ceiling"])
    assert res["summary"]["farthest_from_ceiling"]["of_ceiling"] == far["of_ceiling"]
    assert pts[0]["mean"] >= 0.85  # the trained rule set in its own world
    assert pts[2]["mean"] < pts[0]["mean"]  # one bit in five flipped hurts
    for p in pts:
        assert p["ratio"] == pytest.approx(p["mean"] / pts[0]["mean"])
    worst = min(pts[1:], key=lambda p: p["mean"])
    assert res["summary"]["worst"]["mean"] == worst["mean"]
    report = (tmp_path / "report.md").read_text()
    assert report.count("\n| holonomic |") == 5 and "robustness: nominal" in report
    assert "| ceiling | of ceiling |" in report and "farthest from the ceiling: " in report
    assert (tmp_path / "transfer.png").read_bytes()[:4] == b"\x89PNG"
    assert res["meta"]["nominal_values"] == {"sensors.flip_prob": 0.0, "sensors.latency": 0}
    from animat.transfer import nominal_values

    g = {"axes": {"motors.friction": [0.5], "robot.speed": [0.1]}}
    assert nominal_values(resolve_config("light-circle"), g) == {
        "motors.friction": 1.0,
        "robot.speed": 0.2,
    }


def test_transfer_cli_and_mistakes(trained, tmp_path, capsys):
    grid = tmp_path / "g.json"
    grid.write_text(json.dumps(GRID))
    code, out, err = _run(capsys, "transfer", trained, "--preset", "light-circle", "--grid",
                          grid, "--seeds", 1, "--cycles", 100, "--jobs", 1, "--heartbeat", 0,
                          "--out", tmp_path / "t")  # fmt: skip
    assert code == 0, err
    assert out.startswith("robustness: nominal ") and "transfer.png" in out
    code, out, _ = _run(capsys, "transfer", "--show-grid")
    assert code == 0 and json.loads(out)["bodies"] == ["holonomic", "diff"]
    hl = tmp_path / "hl"
    run_episode("heat-light", cycles=50, out_dir=str(hl), progress=False)
    bad_grid = tmp_path / "bad.json"
    bad_grid.write_text('{"axes": {"sensors.flip_prob": []}}')
    nokey = tmp_path / "nokey.json"
    nokey.write_text('{"axes": {"sensors.flipp": [0.1]}}')
    for argv, says in [
        ([hl / "ruleset.json", "--preset", "light-circle"], "which light-circle's robot does"),
        ([trained, "--preset", "light-circle", "--grid", bad_grid], "non-empty lists"),
        ([trained, "--preset", "light-circle", "--grid", nokey], "unknown config key"),
        ([trained, "--preset", "light-circle", "--grid", "x.yaml"], "default or a .json"),
        ([trained], "--preset PRESET"),
        ([tmp_path / "none.json", "--preset", "light-circle"], "no rule set file"),
    ]:
        code, _, err = _run(capsys, "transfer", *argv, "--out", tmp_path / "o")
        assert code == 2 and len(err.splitlines()) == 1 and says in err, (argv, err)
    assert not (tmp_path / "o").exists()


def test_against_compares_two_rule_sets_point_by_point(trained, tmp_path, capsys):
    """`--against`: per point the other rule set's mean, the points where this one is at
    least as good (of those both judged), the mean difference; refused for another grid,
    preset, seeds or cycles, or a file that is no transfer's results, before anything runs."""
    kw = dict(seeds=2, cycles=300, jobs=1, log=None)
    a = transfer(trained, "light-circle", GRID, out_dir=str(tmp_path / "a"), **kw)
    # the same rule set against itself: a tie everywhere
    same = transfer(trained, "light-circle", GRID, out_dir=str(tmp_path / "s"),
                    against=tmp_path / "a", **kw)  # fmt: skip
    assert same["against"]["at_least"] == same["against"]["points"] == 5
    assert same["against"]["mean_difference"] == 0 and same["against"]["lower"] == []
    # a rule set that learned for 60 cycles only, against the trained one
    young = tmp_path / "young"
    run_episode("light-circle", cycles=60, seed=3, out_dir=str(young), progress=False)
    b = transfer(young / "ruleset.json", "light-circle", GRID, out_dir=str(tmp_path / "b"),
                 against=tmp_path / "a" / "results.json", **kw)  # fmt: skip
    theirs = [p["mean"] for p in a["points"]]
    ours = [p["mean"] for p in b["points"]]
    assert [p["against"] for p in b["points"]] == theirs
    lower = [k for k in range(5) if ours[k] < theirs[k]]
    assert lower, (ours, theirs)  # 60 cycles teach less than a whole run
    vs = b["against"]
    assert vs["points"] == 5 and vs["at_least"] == 5 - len(lower)
    assert [x["mean"] for x in vs["lower"]] == [ours[k] for k in lower]
    assert vs["mean_difference"] == pytest.approx(sum(ours) / 5 - sum(theirs) / 5)
    assert vs["ruleset"] == str(trained)
    on_disk = json.loads((tmp_path / "b" / "results.json").read_text())
    assert on_disk["against"]["at_least"] == vs["at_least"]
    report = (tmp_path / "b" / "report.md").read_text()
    assert f"at least as good at {vs['at_least']} of 5 points" in report
    assert "| against |" in report
    # the CLI prints the line
    grid = tmp_path / "g.json"
    grid.write_text(json.dumps(GRID))
    base = ["transfer", young / "ruleset.json", "--preset", "light-circle", "--grid", grid,
            "--jobs", 1, "--heartbeat", 0]  # fmt: skip
    code, out, err = _run(capsys, *base, "--seeds", 2, "--cycles", 300, "--against",
                          tmp_path / "a", "--out", tmp_path / "c")  # fmt: skip
    assert code == 0, err
    assert f"at least as good at {vs['at_least']} of 5 points" in out.splitlines()[1]
    # mistakes: one line on stderr, nothing run or written
    other_grid = tmp_path / "g2.json"
    other_grid.write_text(json.dumps({**GRID, "axes": {"sensors.flip_prob": [0.05]}}))
    junk = tmp_path / "junk.json"
    junk.write_text('{"runs": []}')
    for argv, says in [
        (["--seeds", 1, "--cycles", 300], "not seeds [0]"),
        (["--seeds", 2, "--cycles", 200], "and 200"),
        (["--seeds", 2, "--cycles", 300, "--grid", other_grid], "another grid"),
        (["--seeds", 2, "--cycles", 300, "--against", junk], "not the results.json"),
        (["--seeds", 2, "--cycles", 300, "--against", tmp_path / "nope"], "no such file"),
    ]:
        extra = [] if "--against" in argv else ["--against", tmp_path / "a"]
        code, _, err = _run(capsys, *base, *argv, *extra, "--out", tmp_path / "o")
        assert code == 2 and len(err.splitlines()) == 1 and says in err, (argv, err)
    good = (tmp_path / "a" / "results.json").read_text()

    def spoilt(name, change):
        d = json.loads(good)
        change(d)
        (tmp_path / name).write_text(json.dumps(d))
        return tmp_path / name

    def mean(v):
        return lambda d: d["points"][1].__setitem__("mean", v)

    for against, says in [
        (spoilt("hl.json", lambda d: d["meta"].__setitem__("preset", "heat-light")),
         "made on 'heat-light', not 'light-circle'"),
        (spoilt("stopped.json", lambda d: d["meta"].update(interrupted="KeyboardInterrupt",
                                                           runs_done="3 of 10")),
         "stopped early (3 of 10 runs done)"),
        (spoilt("set.json", lambda d: d["meta"].__setitem__("overrides", ["task.reward=2"])),
         "made with --set ['task.reward=2'], not []"),
        (spoilt("text.json", mean("0.9")), "a point's mean is not a number"),
        (spoilt("nan.json", mean(float("nan"))), "a point's mean is not a number"),
        (spoilt("bool.json", mean(True)), "a point's mean is not a number"),
        (spoilt("nomean.json", lambda d: d["points"][1].pop("mean")), "not the results.json"),
        (spoilt("nodict.json", lambda d: d["points"].__setitem__(1, 7)), "not the results.json"),
        (tmp_path / "a", "that is the --out folder"),
    ]:  # fmt: skip
        out = tmp_path / "a" if "out folder" in says else tmp_path / "o"
        with pytest.raises(ValueError, match=re.escape(says)):
            transfer(trained, "light-circle", GRID, out_dir=str(out), against=against, **kw)
    assert not (tmp_path / "o").exists()
    assert (tmp_path / "a" / "results.json").read_text() == good  # never overwritten
    # a grid that names a level twice is compared with its own results
    twice = {**GRID, "axes": {"sensors.flip_prob": [0.05, 0.05]}, "combinations": []}
    kw1 = dict(kw, seeds=1, cycles=100)
    transfer(trained, "light-circle", twice, out_dir=str(tmp_path / "t1"), **kw1)
    t2 = transfer(trained, "light-circle", twice, out_dir=str(tmp_path / "t2"),
                  against=tmp_path / "t1", **kw1)  # fmt: skip
    assert t2["against"]["points"] == 3 and t2["against"]["at_least"] == 3


def test_randomize_every_draws_again_and_the_world_takes_it(tmp_path):
    """`randomize.every=N` draws again every N cycles and the running world takes the new
    value: moving east, the robot covers speed x period a cycle, segment by segment."""
    from animat.episode_csv import read_episode

    res = run_episode("light-circle", cycles=80, seed=1, controller="fixed:0101", progress=False,
                      overrides=["randomize.robot.speed=0.1:0.3", "randomize.every=20"],
                      out_dir=str(tmp_path))  # fmt: skip
    speeds = res.metrics["randomized"]["robot.speed"]
    assert len(speeds) == 4 and len(set(speeds)) == 4
    xs = [r.robot[0] for r in read_episode(tmp_path / "episode.csv").rows]
    for k, v in enumerate(speeds):
        seg = np.diff(xs[20 * k + 1 : 20 * k + 20])  # the segment's cycles after its first
        assert np.allclose(seg, v * 0.1, rtol=0.02), (k, v, seg)


def test_diff_only_axes_run_on_the_diff_body_only():
    g = load_grid({"axes": {"motors.friction": [0.5], "sensors.latency": [1]},
                   "bodies": ["holonomic", "diff"]})  # fmt: skip
    pts = [(p["body"], p["axis"]) for p in grid_points(g)]
    assert ("holonomic", "motors.friction") not in pts and ("diff", "motors.friction") in pts
    assert ("holonomic", "sensors.latency") in pts


def test_transfer_refuses_what_it_would_mislabel(trained, tmp_path):
    kw = dict(seeds=1, out_dir=str(tmp_path / "o"), cycles=50, jobs=1, log=None)
    with pytest.raises(ValueError, match="leave robot.body out"):
        transfer(trained, "light-circle", GRID, overrides=["robot.body=diff"], **kw)
    with pytest.raises(ValueError, match="both randomised .* and a grid axis"):
        transfer(trained, "light-circle", GRID, overrides=["randomize.sensors.latency=0:2"], **kw)
    with pytest.raises(ValueError, match="grid point .*lcs.*would be ignored"):
        transfer(trained, "light-circle", {"axes": {"lcs.population_size": [50]}}, **kw)
    with pytest.raises(ValueError, match="grid point .*randomize.every draws again"):
        transfer(
            trained,
            "light-circle",
            {"axes": {"sensors.latency": [1]}},
            overrides=["randomize.every=10", "randomize.light.speed=0.05:0.1"],
            **kw,
        )
    with pytest.raises(ValueError, match="--cycles takes"):
        transfer(trained, "light-circle", GRID, **{**kw, "cycles": 0})
    assert not (tmp_path / "o").exists()


def test_transfer_points_without_judged_cycles(trained, tmp_path, monkeypatch):
    """A point none of whose runs judged a cycle has no mean (null), no ratio, and counts in
    neither the worst point nor the grid's mean; results.json stays valid JSON."""
    import animat.transfer as tr

    real = tr.transfer_one

    def fake(preset, ruleset, sets, seed, cycles):
        out = real(preset, ruleset, sets, seed, cycles)
        return {**out, "performance": None} if "sensors.latency=1" in sets else out

    monkeypatch.setattr(tr, "transfer_one", fake)
    res = transfer(trained, "light-circle", GRID, seeds=2, out_dir=str(tmp_path), cycles=100,
                   jobs=1, log=None)  # fmt: skip
    lat = next(p for p in res["points"] if p["axis"] == "sensors.latency")
    assert lat["mean"] is None and lat["ratio"] is None and lat["seeds_judged"] == 0
    assert res["summary"]["points_without_judged_cycles"] == 2  # the axis and the combination
    assert "sensors.latency" not in res["summary"]["worst"]["point"]
    json.loads((tmp_path / "results.json").read_text())  # no NaN
    assert "| n/a |" in (tmp_path / "report.md").read_text()


def test_randomize_every_gives_the_task_the_new_step():
    """A redrawn `robot.speed` is the task's full move too (turning cycles, predictions)."""
    from animat.episode import Hook

    class Grab(Hook):
        def on_start(self, info):
            self.task = info.task

    grab = Grab()
    sets = ["randomize.robot.speed=0.1:0.3", "randomize.every=20"]
    res = run_episode("light-circle", cycles=50, seed=2, progress=False, hooks=[grab],
                      overrides=sets)  # fmt: skip
    speeds = res.metrics["randomized"]["robot.speed"]
    assert len(speeds) == 3 and grab.task.step == pytest.approx(speeds[-1] * 0.1)


def test_randomize_every_keeps_a_freeze_due_at_a_redraw(tmp_path):
    res = run_episode("light-circle", cycles=60, seed=1, progress=False,
                      overrides=["randomize.robot.speed=0.15:0.25", "randomize.every=10",
                                 "training.freeze_at=21"])  # fmt: skip
    assert len(res.metrics["randomized"]["robot.speed"]) == 6
    rs = res.ruleset
    assert rs["modules"]["lcs"]["state"]["learning"] is False  # frozen at 21 as asked


def test_randomize_every_refuses_a_key_the_world_cannot_take_before_running(tmp_path):
    with pytest.raises(ValueError, match="light.speed is set when the run starts"):
        run_episode(
            "light-circle",
            cycles=30,
            out_dir=str(tmp_path / "o"),
            progress=False,
            overrides=["randomize.light.speed=0.05:0.15", "randomize.every=5"],
        )
    assert not (tmp_path / "o").exists()


def test_ranges_that_constrain_each_other_are_checked_at_their_corners():
    with pytest.raises(ValueError, match="ranges conflict.*us_threshold must be <= 0.6"):
        resolve_config("light-circle", ["randomize.sensors.us_threshold=0.5:2.9",
                                        "randomize.sensors.us_range=0.6:3.0"])  # fmt: skip
    resolve_config("light-circle", ["randomize.sensors.us_threshold=0.1:0.5",
                                    "randomize.sensors.us_range=0.6:3.0"])  # fmt: skip


def test_reconfigure_keeps_the_messages_on_their_way():
    """A live change of a sensor key other than the latency keeps the delayed messages."""
    from robot.sim import SimRobot

    cfg = resolve_config("light-circle", ["sensors.latency=3"])
    other = resolve_config("light-circle", ["sensors.latency=3", "sensors.touch_threshold=0.02"])
    with SimRobot(cfg, seed=0) as a, SimRobot(cfg, seed=0) as b:
        seen = []
        for r in (a, b):  # the light held just east of the robot, which drives past it
            r.set_position("light", 0.05, 0.0)
        for t in range(8):
            if t == 2:
                b.reconfigure(other)
            ma, mb = a.step(5).messages, b.step(5).messages
            assert ma == mb, t
            seen.append(ma["light"])
        assert len(set(seen)) > 1  # the messages changed while they were on their way
    with SimRobot(cfg, seed=0) as r, pytest.raises(TypeError, match="RunConfig"):
        r.reconfigure(
            cfg.__class__.__mro__[1](
                **{f: getattr(cfg, f) for f in cfg.__class__.__mro__[1].__dataclass_fields__}
            )
        )


def test_an_interrupted_transfer_keeps_the_finished_runs(trained, tmp_path):
    class StopAt(io.StringIO):
        def write(self, text):
            if text.startswith("[3/"):
                raise KeyboardInterrupt
            return super().write(text)

    with pytest.raises(KeyboardInterrupt):
        transfer(trained, "light-circle", GRID, seeds=2, out_dir=str(tmp_path), cycles=60,
                 jobs=1, log=StopAt())  # fmt: skip
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["meta"]["interrupted"] == "KeyboardInterrupt"
    assert res["meta"]["runs_done"] == "3 of 10"
    assert [p["seeds_run"] for p in res["points"]] == [2, 1, 0, 0, 0]
    assert "Stopped early" in (tmp_path / "report.md").read_text()
