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
    # a coordinator answering each cycle apart does at least as well as one per tuple
    assert r["fusion"] <= r["fusion_any_input"] <= 1.0
    with pytest.raises(ValueError, match="hierarchical"):
        fusion_ceiling("light-circle", cycles=20)


def test_the_fusion_makes_the_hierarchical_move_of_the_code_the_coordinator_chose():
    """Every cycle the coordinator is asked, the fusion's move for the code it answered is
    the controller's move (a wrong bit order or weighting fails)."""
    from animat.fusion import _fused
    from animat.runner import make_controller, resolve_config, run_episode
    from controllers.architectures import Hierarchical

    cfg = resolve_config("two-lights-hierarchical")
    ctrl = make_controller("lcs", cfg, np.random.default_rng([1, 1]))
    assert isinstance(ctrl, Hierarchical) and len(ctrl.specs) == 2
    coord, decide = ctrl.learners["coordinator"], ctrl.decide
    codes, checked, mixed = [], [], set()

    def step(messages, _step=coord.step):
        codes.append(_step(messages))
        return codes[-1]

    def checked_decide(messages):
        codes.clear()
        d = decide(messages)
        if codes:  # the coordinator answered: weights as the decision read them
            names = [s.name for s in ctrl.specs]
            props = tuple(p.motor if (p := d.proposals.get(n)) is not None else None for n in names)
            weights = tuple(ctrl.learners[n].weight() if p is not None else 0.0
                            for n, p in zip(names, props, strict=True))  # fmt: skip
            checked.append(_fused(ctrl, props, weights, codes[0]) == d.motor)
            mixed.add(len(set(d.excitation.values())) > 1)
        return d

    coord.step, ctrl.decide = step, checked_decide
    run_episode("two-lights-hierarchical", cycles=1500, seed=1, controller=ctrl, progress=False)
    assert len(checked) > 100 and all(checked)
    assert True in mixed  # the modules got different levels: the bit order mattered
