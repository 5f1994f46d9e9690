"""Presets, training policies and the reproduction pipeline (issue 4).

Short versions run in CI; the full-length acceptance checks are marked slow
(``pytest -m slow``)."""

import json

import numpy as np
import pytest

from animat.presets import PRESETS
from animat.reproduce import EXPERIMENTS, ci95, reproduce
from animat.runner import run_episode

CONTRACT = [
    "light-circle", "light-fast", "light-random", "light-rectangle", "heat-light",
    "two-lights-monolithic", "two-lights-vectorial", "two-lights-hierarchical",
    "three-monolithic", "three-switch", "three-switch-two-phase",
]  # fmt: skip


def test_every_contract_preset_exists():
    assert sorted(PRESETS) == sorted(CONTRACT)
    arch = {n: PRESETS[n].config().arch.name for n in CONTRACT}
    assert arch["two-lights-vectorial"] == "vectorial"
    assert arch["two-lights-hierarchical"] == arch["heat-light"] == "hierarchical"
    assert arch["three-switch"] == "switch" and arch["three-monolithic"] == "monolithic"


def test_monolithic_bit_widths():
    from animat.presets import module_specs

    assert module_specs(PRESETS["two-lights-monolithic"].config(), "monolithic")[0].bits == 20
    assert module_specs(PRESETS["three-monolithic"].config(), "monolithic")[0].bits == 12
    assert [s.bits for s in module_specs(PRESETS["two-lights-vectorial"].config(), "v")] == [10, 10]


def test_light_circle_learns(tmp_path):
    res = run_episode("light-circle", seed=11, out_dir=str(tmp_path))
    m = res.metrics
    assert float(np.mean(res.correct[800:])) >= 0.85
    assert m["mean_distance_last_100"] < m["mean_distance_first_100"] / 3
    rs = json.loads((tmp_path / "ruleset.json").read_text())
    assert rs["format"] == "animat-ruleset" and rs["architecture"] == "monolithic"


def test_freeze_at_stops_learning():
    full = run_episode("light-rectangle", cycles=120, seed=3, overrides=["training.freeze_at=61"])
    half = run_episode("light-rectangle", cycles=60, seed=3)
    a = full.ruleset["modules"]["lcs"]["classifiers"]
    b = half.ruleset["modules"]["lcs"]["classifiers"]
    assert a == b
    cont = run_episode("light-rectangle", cycles=120, seed=3)
    assert cont.ruleset["modules"]["lcs"]["classifiers"] != a


def test_per_module_rewards_heat_light():
    res = run_episode("heat-light", cycles=400, seed=2)
    assert set(res.metrics["modules"]) == {"light", "danger"}
    assert "danger_rate" in res.metrics and 0 <= res.metrics["danger_rate"] <= 1


class Snapshot:
    """A hook keeping the modules' rules at the start of the full-world phase."""

    def on_start(self, robot, ctrl, task, cfg):
        self.ctrl = ctrl
        self.start = {n: ctrl.lcs[n].to_dict()["classifiers"] for n in ctrl.lcs}

    def on_cycle(self, *args):
        pass

    def close(self):
        self.end = {n: self.ctrl.lcs[n].to_dict()["classifiers"] for n in self.ctrl.lcs}


def test_two_phase_trains_modules_first_then_only_the_switch(tmp_path):
    snap = Snapshot()
    res = run_episode(
        "three-switch-two-phase", cycles=900, seed=4, out_dir=str(tmp_path),
        overrides=["training.phase1_cycles=600"], hooks=[snap],
    )  # fmt: skip
    m = res.metrics
    assert set(m["phase1"]) == {"light", "food", "predator"}
    assert all(v["performance"] is None or 0 <= v["performance"] <= 1 for v in m["phase1"].values())
    assert m["phase1"]["light"]["performance"] is not None
    for name in ("light", "food", "predator"):
        assert (tmp_path / f"phase1_{name}.csv").exists()
        assert snap.start[name] == snap.end[name]  # frozen during phase 2
    assert snap.start["switch"] != snap.end["switch"]  # the switch learned
    rows = (tmp_path / "episode.csv").read_text().splitlines()
    assert rows[1].startswith("601,") and len(rows) == 301
    assert m["cycles"] == 900 and m["eval_window"] == [841, 900]


def test_ci95():
    mean, half = ci95([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.303 * 1.0 / 3**0.5, rel=1e-3)


def test_reproduce_pipeline_small(tmp_path):
    keys = ["light-circle", "light-random", "three-switch", "three-switch-two-phase"]
    res = reproduce(seeds=2, out_dir=str(tmp_path), jobs=1, scale=0.03, only=keys, log=None)
    report = (tmp_path / "report.md").read_text()
    assert "| circle-vs-random |" in report and "| two-phase-level |" in report
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data["runs"]) == set(keys) and len(data["runs"]["light-circle"]) == 2
    for fig in ("fig11.png", "fig13.png", "fig21.png", "fig22.png"):
        assert (tmp_path / fig).read_bytes()[:4] == b"\x89PNG"
    ids = {c["id"] for c in res["claims"]}
    assert ids >= {"light-circle", "circle-vs-random", "two-phase-level", "two-phase-speed"}
    with pytest.raises(ValueError, match="unknown experiment"):
        reproduce(seeds=1, out_dir=str(tmp_path), only=["nope"], log=None)


def test_experiments_cover_every_preset():
    assert {e.preset for e in EXPERIMENTS} == set(CONTRACT)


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
def test_full_length_preset_runs(preset):
    res = run_episode(preset, seed=SEEDS[0])
    assert res.metrics["cycles"] == PRESETS[preset].cycles
    assert res.metrics["performance"] is not None


@pytest.mark.slow
def test_full_reproduction_claims(tmp_path):
    res = reproduce(seeds=5, out_dir=str(tmp_path), jobs=2, log=None)
    verdict = {c["id"]: c["reproduces"] for c in res["claims"]}
    for cid in ("light-circle", "heat-light", "two-lights-monolithic", "circle-vs-random"):
        assert verdict[cid], (cid, [c for c in res["claims"] if c["id"] == cid])
