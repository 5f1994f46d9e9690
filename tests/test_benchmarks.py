"""The benchmarks run and report what they measured (short runs; speed is never asserted)."""

import json

import numpy as np
import pytest

from animat import bench_learners as BL
from animat.bench_record import bench_record
from animat.cli import main


def test_bench_record_reports_the_pairs_it_ran():
    r = bench_record("light-circle", cycles=60, repeats=2, controller="oracle")
    assert r["repeats"] == 2 and r["cycles"] == 60
    assert r["plain_s"] > 0 and r["recorded_s"] > 0 and r["bytes"] > 0
    assert r["bytes_per_cycle"] == pytest.approx(r["bytes"] / 60)


def test_bench_learners_runs_both_kinds_on_the_same_seeds(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(BL, "xcsf_available", lambda: False)  # the column without xcsf
    out = tmp_path / "b.json"
    code = main(["bench", "learners", "--seeds", "2", "--first-seed", "7", "--scale", "0.05",
                 "--worlds", "light-circle", "--jobs", "1", "--json", str(out)])  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "xcsf not installed" in text and "| light-circle | monolithic, accuracy |" in text
    res = json.loads(out.read_text())
    assert {r["system"] for r in res["runs"]} == {"monolithic, strength", "monolithic, accuracy"}
    assert sorted({r["seed"] for r in res["runs"]}) == [7, 8]
    for row in res["systems"]:
        perfs = [r["performance"] for r in res["runs"] if r["system"] == row["system"]]
        assert row["performance"][0] == pytest.approx(np.mean(perfs))
    with pytest.raises(ValueError, match="unknown world"):
        BL.bench_learners(1, 1, ["mars"], log=None)


def test_reach_is_the_first_block_at_90_percent_of_the_final_level():
    assert BL._reach([0.2, 0.5, 0.91, 0.95, 1.0], 1.0, 100, 0) == 300
    assert BL._reach([0.2, 0.5, 0.91], 1.0, 100, 30000) == 30300
    assert np.isnan(BL._reach([0.1, 0.2], 1.0, 100, 0))


@pytest.mark.skipif(not BL.xcsf_available(), reason="xcsf (the bench extra) is not installed")
def test_the_xcsf_controller_learns_and_freezes():
    from animat.runner import run_episode

    ctrl = BL.XcsfController((("light", 4),), seed=1, population=400)
    m = run_episode("light-circle", cycles=600, seed=1, controller=ctrl, progress=False).metrics
    assert m["controller"] == "xcsf" and m["performance"] > 0.5
    ctrl.learning = False
    assert ctrl.act({"light": 0b1000}) in range(16)


def test_the_fusion_ceiling_bounds_the_coordinator_it_replaces():
    from animat.fusion import fusion_ceiling

    r = fusion_ceiling("two-lights-hierarchical", seed=1, cycles=2000)
    assert r["proposal_tuples"] > 1
    # the coordinator's own answers are among those tried
    assert r["performance"] - 0.05 <= r["fusion"] <= 1.0
    with pytest.raises(ValueError, match="hierarchical"):
        fusion_ceiling("light-circle", cycles=20)
