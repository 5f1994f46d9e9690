"""The reality-gap issue's learning target on the differential-drive body, full length, and
the settings that make rules trained there hold frozen (``pytest -m slow``).

Seeds 21-25 were used neither for tuning (1000-1004) nor for the README's figures
(3000-3004; README, "Across the reality gap").
"""

import statistics

import pytest

from animat.runner import run_episode

SEEDS = [21, 22, 23, 24, 25]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["strength", "accuracy"])
def test_light_circle_learns_on_the_diff_body_within_3000_cycles(kind):
    """The target: >= 0.85 over the evaluation window of 3,000 cycles. Measured here:
    strength 0.975 (0.932-0.992 by seed), accuracy 0.928 (0.917-0.938)."""
    perf = [
        run_episode(
            "light-circle",
            cycles=3000,
            seed=s,
            progress=False,
            overrides=["robot.body=diff", f"lcs.kind={kind}"],
        ).metrics["performance"]
        for s in SEEDS
    ]
    assert statistics.mean(perf) >= 0.85, perf


def _frozen_on_diff(train_overrides, seed):
    trained = run_episode("light-circle", cycles=3000, seed=seed, progress=False,
                          overrides=["robot.body=diff", "sensors.flip_prob=0.02",
                                     "lcs.kind=accuracy", *train_overrides])  # fmt: skip
    frozen = run_episode("light-circle", seed=7, progress=False, overrides=["robot.body=diff"],
                         ruleset=trained.ruleset, frozen=True)  # fmt: skip
    return frozen.metrics["performance"]


@pytest.mark.slow
def test_diff_body_rules_trained_with_flips_hold_frozen_with_a_longer_memory_and_more_exploration():
    """README, "What makes diff-body rules hold frozen": trained on the diff body with 2 %
    flipped bits, the accuracy learner's rules keep working frozen with beta 0.05 and
    p_explr 0.2 (measured here 0.975-0.995 on every seed); with the preset's beta 0.2 and
    p_explr 0.05 two of these five seeds freeze into a robot that loses the light (0.21,
    0.03)."""
    remedy = [_frozen_on_diff(["lcs.beta=0.05", "lcs.p_explr=0.2"], s) for s in SEEDS]
    preset = [_frozen_on_diff([], s) for s in SEEDS]
    assert min(remedy) >= 0.9, remedy
    assert min(preset) < 0.5, preset  # the failure the remedy is for
