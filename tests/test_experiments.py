"""Presets, training policies and the reproduction pipeline (issue 4).

Short versions run in CI; the full-length acceptance checks are marked slow
(``pytest -m slow``)."""

import json

import numpy as np
import pytest

from animat.episode import Hook
from animat.presets import PRESETS
from animat.reproduce import (
    EXPERIMENTS,
    bootstrap,
    ci95,
    equivalent,
    higher,
    reproduce,
    with_companions,
)
from animat.runner import run_episode

CONTRACT = [
    "light-circle", "light-fast", "light-random", "light-rectangle", "heat-light",
    "two-lights-monolithic", "two-lights-vectorial", "two-lights-hierarchical",
    "three-monolithic", "three-switch", "three-switch-two-phase",
]  # fmt: skip


#: The complete model's presets (issue 13), beyond the paper's experiments.
COMPLETE_MODEL = ["three-tinbergen", "four-tinbergen", "novel-tinbergen", "moved-tinbergen"]


def test_every_contract_preset_exists():
    assert sorted(PRESETS) == sorted(CONTRACT + COMPLETE_MODEL)
    assert {PRESETS[n].config().arch.name for n in COMPLETE_MODEL} == {"tinbergen"}
    arch = {n: PRESETS[n].config().arch.name for n in CONTRACT}
    assert arch["two-lights-vectorial"] == "vectorial"
    assert arch["two-lights-hierarchical"] == arch["heat-light"] == "hierarchical"
    assert arch["three-switch"] == "switch" and arch["three-monolithic"] == "monolithic"


def test_monolithic_bit_widths():
    from animat.presets import module_specs

    assert module_specs(PRESETS["two-lights-monolithic"].config(), "monolithic")[0].bits == 20
    assert module_specs(PRESETS["three-monolithic"].config(), "monolithic")[0].bits == 12
    two = PRESETS["two-lights-vectorial"].config()
    assert [s.bits for s in module_specs(two, "vectorial")] == [10, 10]
    with pytest.raises(ValueError, match="arch.name must be one of"):
        module_specs(PRESETS["two-lights-vectorial"].config(), "v")


def test_light_circle_learns(tmp_path):
    res = run_episode("light-circle", seed=11, out_dir=str(tmp_path))
    m = res.metrics
    assert float(np.mean(res.correct[800:])) >= 0.85
    assert m["mean_distance_last_100"] < m["mean_distance_first_100"] / 3
    rs = json.loads((tmp_path / "ruleset.json").read_text())
    assert rs["format"] == "animat-ruleset" and rs["architecture"] == "monolithic"


@pytest.mark.parametrize("kind", ["strength", "accuracy"])
def test_freeze_at_stops_learning(kind):
    k = [f"lcs.kind={kind}"]
    full = run_episode(
        "light-rectangle", cycles=120, seed=3, overrides=["training.freeze_at=61", *k]
    )
    half = run_episode("light-rectangle", cycles=60, seed=3, overrides=k)
    a = full.ruleset["modules"]["lcs"]["classifiers"]
    b = half.ruleset["modules"]["lcs"]["classifiers"]
    assert a == b
    cont = run_episode("light-rectangle", cycles=120, seed=3, overrides=k)
    assert cont.ruleset["modules"]["lcs"]["classifiers"] != a


@pytest.mark.parametrize("kind", ["strength", "accuracy"])
def test_per_module_rewards_heat_light(tmp_path, kind):
    sets = [f"lcs.kind={kind}", f"coordinator.kind={kind}"]
    res = run_episode("heat-light", cycles=400, seed=2, out_dir=str(tmp_path), overrides=sets)
    m = res.metrics
    assert set(m["modules"]) == {"light", "danger"}
    # the danger rate is the share of evaluation-window cycles inside the danger radius
    rows = [r.split(",") for r in (tmp_path / "episode.csv").read_text().splitlines()]
    col = rows[0].index("dist_heat")
    a, b = m["eval_window"]
    inside = [float(r[col]) < 0.35 for r in rows[a : b + 1]]
    assert m["danger_rate"] == pytest.approx(sum(inside) / len(inside))


class Snapshot(Hook):
    """A hook keeping the modules' rules at the start of the full-world phase."""

    def on_start(self, info):
        self.ctrl = info.controller
        self.start = {n: lr.to_dict()["classifiers"] for n, lr in self.ctrl.learners.items()}

    def close(self):
        self.end = {n: lr.to_dict()["classifiers"] for n, lr in self.ctrl.learners.items()}


@pytest.mark.parametrize("kind", ["strength", "accuracy"])
def test_two_phase_trains_modules_first_then_only_the_switch(tmp_path, kind):
    snap = Snapshot()
    res = run_episode(
        "three-switch-two-phase", cycles=900, seed=4, out_dir=str(tmp_path),
        overrides=["training.phase1_cycles=600", f"lcs.kind={kind}", f"coordinator.kind={kind}"],
        hooks=[snap],
    )  # fmt: skip
    m = res.metrics
    assert set(m["phase1"]) == {"light", "food", "predator"}
    for name in ("light", "food", "predator"):
        rows = (tmp_path / f"phase1_{name}.csv").read_text().splitlines()[1:]
        assert len(rows) == 600
        correct = [r.split(",")[4] == "1" for r in rows[480:] if r.split(",")[6]]
        assert m["phase1"][name]["performance"] == pytest.approx(np.mean(correct))
        assert 0 < m["phase1"][name]["ceiling"] <= 1
        assert snap.start[name] == snap.end[name]  # frozen during phase 2
    assert snap.start["switch"] != snap.end["switch"]  # the switch learned
    rows = (tmp_path / "episode.csv").read_text().splitlines()
    assert rows[1].startswith("601,") and len(rows) == 301
    assert m["cycles"] == 900 and m["eval_window"] == [841, 900]


def test_phase_one_food_world_is_hungry_from_the_first_cycle(tmp_path):
    run_episode("three-switch-two-phase", cycles=60, seed=1, out_dir=str(tmp_path),
                overrides=["training.phase1_cycles=30"])  # fmt: skip
    first = (tmp_path / "phase1_food.csv").read_text().splitlines()[1].split(",")
    assert first[6] == "food"  # hunger_threshold 0: hungry at once, so food governs cycle 1


def test_ci95_and_bounded_intervals():
    mean, half = ci95([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.303 * 1.0 / 3**0.5, rel=1e-3)
    perf = [1.0, 1.0, 1.0, 0.9, 1.0]
    assert ci95(perf)[0] + ci95(perf)[1] > 1.0  # a t interval leaves [0, 1]
    mean, lo, hi = bootstrap(perf)
    assert mean == pytest.approx(0.98) and 0.9 <= lo <= mean <= hi <= 1.0
    assert bootstrap(perf) == bootstrap(perf)  # seeded


def test_verdicts_need_evidence_not_a_tie():
    assert higher(np.array([0.0, 0.0, 0.0, 0.0, 0.0])) == "no"  # a tie is not "higher"
    assert higher(np.array([0.10, 0.12, 0.09, 0.11, 0.10])) == "yes"
    assert higher(np.array([0.3, -0.2, 0.25, -0.1, 0.2])) == "inconclusive"  # too wide
    assert equivalent(np.array([0.0, 0.01, -0.01, 0.0, 0.005])) == "yes"
    assert equivalent(np.array([0.0, 0.0, 0.0, 0.0, -0.5])) == "inconclusive"  # wide: not "yes"
    assert equivalent(np.array([0.2, 0.21, 0.19, 0.2, 0.2])) == "no"


def test_release_claim_without_a_switch_to_cut():
    """The releasing mechanisms' claim: a cut of the switches from the model without them;
    when that model never switched (a short run at a small ``--scale``) there is no cut,
    and no verdict of yes (it used to divide by zero)."""
    from animat.reproduce import Runs, _release

    def runs(on, off):
        return Runs({"three-tinbergen": [{"switches_per_100": v, "performance": 1.0} for v in on],
                     "three-tinbergen-norelease": [{"switches_per_100": v, "performance": 1.0}
                                                   for v in off]})  # fmt: skip

    none = _release(runs([0.0, 0.0], [0.0, 0.0]))
    assert none.verdict == "no" and "no switch without them to cut" in none.ours
    halved = _release(runs([2.0, 2.0], [5.0, 5.0]))
    assert halved.verdict == "yes" and "cut 60 %" in halved.ours
    assert _release(runs([4.0, 4.0], [5.0, 5.0])).verdict == "no"


def test_only_adds_the_companions_a_claim_needs():
    keys, added = with_companions(["light-circle", "three-switch-two-phase"])
    assert {"light-random", "three-switch", "three-switch-two-phase-short"} <= set(keys)
    assert "circle-vs-random" in added["light-random"]
    with pytest.raises(ValueError, match="unknown experiment"):
        with_companions(["nope"])


def test_reproduce_pipeline_small(tmp_path):
    keys = ["light-circle", "light-random", "three-switch", "three-switch-two-phase"]
    res = reproduce(seeds=2, out_dir=str(tmp_path), jobs=1, scale=0.03, only=keys, log=None)
    report = (tmp_path / "report.md").read_text()
    assert "| circle-vs-random |" in report and "| two-phase-level |" in report
    data = json.loads((tmp_path / "results.json").read_text())
    a, b = data["runs"]["light-circle"][0]["eval_window"]
    assert (a, b) == (41, 50)  # 50 cycles at this scale
    assert f"over cycles {a}-{b}" in report  # the window of the scaled runs, not 800-1000
    # the claims' companions (complete-vs-two-phase compares three-tinbergen with two-phase)
    assert set(data["runs"]) == set(keys) | {"three-switch-two-phase-short", "three-monolithic",
                                             "three-tinbergen"}  # fmt: skip
    assert len(data["runs"]["light-circle"]) == 2
    assert all(r["ceiling"] is not None for rs in data["runs"].values() for r in rs)
    for fig in ("fig11.png", "fig13.png", "fig21.png", "fig22.png"):
        assert (tmp_path / fig).read_bytes()[:4] == b"\x89PNG"
    ids = {c["id"] for c in res["claims"]}
    assert ids >= {"light-circle", "circle-vs-random", "two-phase-level", "two-phase-speed"}
    with pytest.raises(ValueError, match="unknown experiment"):
        reproduce(seeds=1, out_dir=str(tmp_path), only=["nope"], log=None)


def test_a_scaled_experiment_keeps_its_own_zero():
    from animat.reproduce import _BY_KEY, scaled_sets

    sets, cycles, _ = scaled_sets(_BY_KEY["moved-tinbergen-nosplit"], 0.5)
    assert sorted(sets) == ["arch.novelty=0", "light.switch_cycle=10000"] and cycles == 15000
    sets, _, _ = scaled_sets(_BY_KEY["moved-tinbergen"], 0.5)
    assert sorted(sets) == ["arch.novelty=2500", "light.switch_cycle=10000"]


def test_experiments_cover_every_preset():
    assert {e.preset for e in EXPERIMENTS} == set(CONTRACT + COMPLETE_MODEL)


def test_reproduce_reports_the_complete_model(tmp_path):
    keys = ["three-tinbergen", "novel-tinbergen", "four-switch", "moved-tinbergen"]
    res = reproduce(seeds=1, out_dir=str(tmp_path), jobs=1, scale=0.03, only=keys, log=None)
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data["runs"]) >= {
        "three-tinbergen-norelease",
        "three-switch-two-phase",
        "four-tinbergen",
    }  # the claims' companions
    novel = data["runs"]["novel-tinbergen"][0]
    assert novel["novel"]["first_cycle"] == 601  # appear_at 20,000 scaled by 0.03, plus 1
    assert novel["cycles"] == 900 and "centers" in novel
    assert data["runs"]["three-tinbergen"][0]["switches_per_100"] >= 0
    moved = data["runs"]["moved-tinbergen"][0]["moved"]
    assert moved["first_cycle"] == 601 and moved["first_new"] >= 601  # switch_cycle scaled
    assert "moved-tinbergen-nosplit" in data["runs"]
    rows = {c["id"]: c for c in res["claims"]}
    for cid in ("complete-vs-two-phase", "complete-release", "complete-novel", "complete-four",
                "complete-moved"):  # fmt: skip
        assert rows[cid]["verdict"] in ("yes", "no", "inconclusive"), rows[cid]
    assert "switches per 100 cycles" in rows["complete-release"]["ours"]
    assert "the leaf split off it" in rows["complete-moved"]["ours"]
    for fig in ("complete_three.png", "complete_novel.png", "complete_moved.png"):
        assert (tmp_path / fig).read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------ full length (slow)

SEEDS = [21, 22, 23, 24, 25]


@pytest.mark.slow
def test_full_light_circle_over_seeds():
    for s in SEEDS:
        res = run_episode("light-circle", seed=s)
        assert float(np.mean(res.correct[800:])) >= 0.85, s
        m = res.metrics
        assert m["mean_distance_last_100"] < m["mean_distance_first_100"] / 3, s


@pytest.mark.slow
def test_full_heat_light_over_seeds():
    for s in SEEDS:
        m = run_episode("heat-light", seed=s).metrics
        assert m["danger_rate"] <= 0.05, (s, m["danger_rate"])
        assert m["behaviours"]["light"] >= 0.7, (s, m["behaviours"])


@pytest.mark.slow
@pytest.mark.parametrize("preset", CONTRACT)
def test_full_length_preset_learns(preset):
    res = run_episode(preset, seed=SEEDS[0])
    assert res.metrics["cycles"] == PRESETS[preset].cycles
    n = PRESETS[preset].cycles - PRESETS[preset].config().training.phase1_cycles
    # chance has no modules to train: it runs the cycles that are judged, without phase 1
    chance = run_episode(preset, seed=SEEDS[0], controller="random", cycles=min(n, 5000),
                         overrides=["training.phase1_cycles=0"])  # fmt: skip
    assert res.metrics["performance"] > chance.metrics["performance"] + 0.1


@pytest.mark.slow
def test_full_reproduction_claims(tmp_path):
    res = reproduce(seeds=5, out_dir=str(tmp_path), jobs=2, log=None)
    verdict = {c["id"]: c["reproduces"] for c in res["claims"]}
    for cid in ("light-circle", "light-fast", "heat-light", "two-lights-monolithic-sum",
                "two-lights-early-sum", "three-monolithic-order", "two-phase-level"):  # fmt: skip
        assert verdict[cid], (cid, [c for c in res["claims"] if c["id"] == cid])


def test_the_ceiling_without_distance_codes_is_never_above_the_ceiling():
    m = run_episode("two-lights-vectorial", cycles=500, seed=1, controller="oracle").metrics
    assert 0 < m["ceiling_without_distance"] <= m["ceiling"] <= 1
    assert "ceiling_without_distance" not in run_episode("light-circle", cycles=50).metrics
