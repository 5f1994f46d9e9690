"""The reality-gap issue's learning target on the differential-drive body, full length
(``pytest -m slow``).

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
