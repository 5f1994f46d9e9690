"""The complete model at full length (``pytest -m slow``): its level, and the targets it
meets.

Seeds 21-25 were used neither for tuning (seeds 0-4) nor for the README's table (seeds
1000-1004, `animat reproduce`). The target it does not meet (the releasing mechanisms'
cut of switches) is reported in the README with its numbers instead.
"""

import statistics

import pytest

from animat.runner import run_episode

SEEDS = [21, 22, 23, 24, 25]


def _runs(preset, seeds=SEEDS, sets=()):
    return [run_episode(preset, seed=s, overrides=list(sets), progress=False).metrics
            for s in seeds]  # fmt: skip


@pytest.mark.slow
def test_three_tinbergen_keeps_its_level():
    """1.000 on seeds 1000-1004 and 0.9998 on these, with the competition settled within the
    cycle (arch.settle 3; 0.985 and 0.964 with the previous cycle's inhibition); the two-phase
    switch reached 0.947 and 0.9999 there (README, "The complete model")."""
    perf = [m["performance"] for m in _runs("three-tinbergen")]
    assert statistics.mean(perf) >= 0.99 and min(perf) >= 0.98, perf


@pytest.mark.slow
def test_four_tinbergen_beats_the_switch_over_four_behaviours():
    """The issue's target on seeds the table did not use: 0.965 against 0.853 here, higher
    on every seed (0.977 against 0.918 on seeds 1000-1004)."""
    ours = [m["performance"] for m in _runs("four-tinbergen")]
    switch = [m["performance"] for m in _runs("four-tinbergen", sets=["arch.name=switch"])]
    diffs = [a - b for a, b in zip(ours, switch, strict=True)]
    assert statistics.mean(diffs) >= 0.05 and min(diffs) > 0, (ours, switch)


@pytest.mark.slow
def test_novel_tinbergen_grows_a_center_at_once_and_learns_the_new_behaviour():
    """A center within 100 cycles of the predator's first sensing on every seed; predator
    >= 0.8 and light and food losing <= 0.05, as means (0.938 and -0.001 on seeds
    1000-1004)."""
    new, lost = [], []
    for m in _runs("novel-tinbergen"):
        nv = m["novel"]
        made = {c["name"]: c["created_at"] for c in m["centers"]}["predator"]
        assert nv["first_sensed"] is not None and 0 <= made - nv["first_sensed"] <= 100, nv
        new.append(nv["after"]["predator"])
        lost.append(max(nv["before"][b] - nv["after"][b] for b in ("light", "food")))
    assert statistics.mean(new) >= 0.8, new
    assert statistics.mean(lost) <= 0.05, lost
