"""With every new option at its default (body, actuator and sensor realism, randomisation),
``episode.csv`` is byte-identical to what it was before they existed, for every preset.

The hashes in ``tests/data/episode_hashes.json`` were written by the code as it stood
before the reality-gap options (the differential-drive body, actuator and sensor realism,
domain randomisation) came in; a change that moves any default breaks this test."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from animat.runner import run_episode

HASHES = json.loads((Path(__file__).parent / "data" / "episode_hashes.json").read_text())


@pytest.mark.parametrize("key", sorted(HASHES))
def test_episode_csv_is_unchanged(key, tmp_path):
    spec = HASHES[key]
    preset = key.split("/")[0]
    run_episode(preset, cycles=spec["cycles"], seed=5, overrides=spec["overrides"],
                controller=spec["controller"], out_dir=str(tmp_path), progress=False)  # fmt: skip
    digest = hashlib.sha256((tmp_path / "episode.csv").read_bytes()).hexdigest()
    assert digest == spec["sha256"], f"{key}: episode.csv changed"


DIFF_HASHES = json.loads((Path(__file__).parent / "data" / "diff_episode_hashes.json").read_text())


@pytest.mark.parametrize("key", sorted(DIFF_HASHES))
def test_diff_body_episode_is_unchanged(key, tmp_path):
    """The differential-drive body's episodes (nominal, with lag, acceleration limit and a
    gain error, with a sensor delay; Rob1 and Rob2) are those of the code that measured the
    README's diff-body figures (``tests/data/diff_episode_hashes.json``, made again when a
    cycle spent braking to turn came to be judged by its command): the motor layer's
    once-a-cycle aim and the disabled constraint islands changed the time, not a bit."""
    spec = DIFF_HASHES[key]
    run_episode(key.split("/")[0], cycles=spec["cycles"], seed=5, overrides=spec["overrides"],
                controller=spec["controller"], out_dir=str(tmp_path), progress=False)  # fmt: skip
    digest = hashlib.sha256((tmp_path / "episode.csv").read_bytes()).hexdigest()
    assert digest == spec["sha256"], f"{key}: episode.csv changed"
