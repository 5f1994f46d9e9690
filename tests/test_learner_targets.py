"""The learners' targets on the paper's worlds, full length (``pytest -m slow``).

Seeds 21-25 were not used for tuning (the presets were tuned on seeds 0-2). The side-by-side
figures with xcsf are `animat bench learners`'s (README, "Learners side by side").
"""

import statistics

import pytest

from animat.runner import run_episode

SEEDS = [21, 22, 23, 24, 25]
ACCURACY = ["lcs.kind=accuracy", "coordinator.kind=accuracy"]


def _runs(preset, sets, seeds=SEEDS):
    return [run_episode(preset, seed=s, overrides=sets, progress=False).metrics for s in seeds]


@pytest.mark.slow
def test_three_behaviours_two_phase_with_the_accuracy_learner():
    """The issue's target: 0.93, and xcsf's monolithic XCS (0.887 on the report's seeds).
    Measured with the phase-1 modules' beta 0.05: 0.980 on the tuning seeds 5-14, 0.978 on
    the report's seeds 1000-1004 (README, "Learners side by side"); 0.919 there with B&W's
    beta 0.2."""
    ms = _runs("three-switch-two-phase", ACCURACY)
    perf = [m["performance"] for m in ms]
    assert statistics.mean(perf) >= 0.93, perf
    assert min(perf) >= 0.90, perf
    assert all(m["ceiling"] == 1.0 for m in ms)  # the messages allow every move


@pytest.mark.slow
def test_two_lights_monolithic_accuracy_comes_close_to_its_ceiling():
    """Measured 0.951 of the ceiling on the report's seeds, 0.960 on the tuning seeds 0-4
    (p_explr 0.01)."""
    ms = _runs("two-lights-monolithic", ACCURACY, SEEDS[:3])
    ratio = [m["performance"] / m["ceiling"] for m in ms]
    assert statistics.mean(ratio) >= 0.94, ratio


@pytest.mark.slow
def test_the_light_presets_reach_their_ceiling_with_either_kind():
    for preset in ("light-circle", "light-fast", "light-random", "light-rectangle"):
        for kind in ("strength", "accuracy"):
            ms = _runs(preset, [f"lcs.kind={kind}"], SEEDS[:3])
            ratio = [m["performance"] / m["ceiling"] for m in ms]
            assert statistics.mean(ratio) >= 0.95, (preset, kind, ratio)


@pytest.mark.slow
def test_heat_light_complete_model_reaches_its_ceiling_with_the_papers_danger_rate():
    """The heat-light world's best architecture: the complete model with the heat pain paid
    to its centers (task.center_pain, heat pain 1.25): 0.961 of the ceiling on these seeds,
    every danger rate <= 0.037 (0.968 and 0.033 on the report's seeds 1000-1004)."""
    sets = ["arch.name=tinbergen", "task.center_pain=true", "task.heat_pain=1.25"]
    ms = _runs("heat-light", sets)
    ratio = [m["performance"] / m["ceiling"] for m in ms]
    assert statistics.mean(ratio) >= 0.95, ratio
    assert all(m["danger_rate"] <= 0.05 for m in ms), [m["danger_rate"] for m in ms]
