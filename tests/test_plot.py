"""``animat plot``: one run's files drawn as stacked panels (animat.plot)."""

import csv
import json
import math
import shutil

import numpy as np
import pytest

from animat.cli import main
from animat.plot import (
    MAX_POINTS,
    _block_mode,
    _runs,
    block_means,
    build_figure,
    load_run,
    plot_run,
    window,
)
from animat.runner import run_episode

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three small runs: one behaviour, several behaviours, two-phase training."""
    root = tmp_path_factory.mktemp("plot-runs")
    out = {}
    for key, preset, cycles, overrides in (
        ("light", "light-circle", 200, []),
        ("three", "three-switch", 300, []),
        ("two-phase", "three-switch-two-phase", 200, ["training.phase1_cycles=100"]),
    ):
        out[key] = root / key
        run_episode(
            preset, cycles=cycles, seed=1, overrides=overrides, out_dir=str(out[key]),
            progress=False,
        )  # fmt: skip
    return out


def csv_columns(path):
    """``episode.csv``'s cycle, correct and behaviour columns, read independently."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    cycle = np.array([int(r["cycle"]) for r in rows])
    correct = np.array([int(r["correct"]) for r in rows], dtype=float)
    return cycle, correct, np.array([r["behaviour"] for r in rows], dtype=object)


def panel(fig, gid):
    (ax,) = [a for a in fig.axes if a.get_gid() == gid]
    return ax


def artist(ax, gid):
    found = [a for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, (gid, [a.get_gid() for a in ax.get_children() if a.get_gid()])
    return found[0]


def is_png(path):
    import matplotlib.image

    assert path.read_bytes()[:8] == PNG_MAGIC
    img = matplotlib.image.imread(str(path))
    assert img.ndim == 3 and img.shape[0] > 400 and img.shape[1] > 800
    return img


def test_block_means_and_spans():
    assert block_means(np.array([1, 0, 1, 1, 0]), 2).tolist() == [0.5, 1.0, 0.0]
    sel = np.array([True, False, False, False, True])
    got = block_means(np.array([1, 0, 1, 1, 0]), 2, sel)
    assert got[0] == 1.0 and math.isnan(got[1]) and got[2] == 0.0
    assert math.isnan(block_means(np.ones(4), 4, np.array([1, 0, 0, 1], bool), least=3)[0])
    assert window(200) == 10 and window(6000) == 120 and window(60000) == 1200
    mask = np.array([True, True, False, True])
    assert _runs(mask, np.arange(1, 5), np.arange(1, 5)) == [(0.5, 2.0), (3.5, 1.0)]
    beh = np.array(["a", "a", "b", "b", "b", "a", "a"], dtype=object)
    assert _block_mode(beh, 3).tolist() == ["a", "b", "a"]


def test_one_behaviour_run(runs, capsys):
    run_dir = runs["light"]
    path = plot_run(run_dir)
    assert path == str(run_dir / "plot.png")
    is_png(run_dir / "plot.png")
    assert not [p.name for p in run_dir.iterdir() if ".tmp" in p.name]

    run = load_run(run_dir)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    fig = build_figure(run)
    assert [a.get_gid() for a in fig.axes] == ["performance", "distance", "governing"]
    assert "light-circle" in fig.get_suptitle() and "seed 1" in fig.get_suptitle()
    assert f"performance {metrics['performance']:.3f}" in fig.get_suptitle()

    cycle, correct, _ = csv_columns(run_dir / "episode.csv")
    w = window(len(cycle))
    assert w == 10
    ax = panel(fig, "performance")
    assert f"{w} cycles" in ax.get_title()
    line = artist(ax, "performance")
    want = [correct[i : i + w].mean() for i in range(0, len(correct), w)]
    np.testing.assert_allclose(line.get_ydata(), want)
    np.testing.assert_allclose(
        line.get_xdata(), [cycle[i : i + w].mean() for i in range(0, 200, w)]
    )
    # the final performance and ceiling as horizontal lines, the evaluation window shaded
    levels = {ln.get_label().split()[0]: ln.get_ydata()[0] for ln in ax.get_lines()[1:]}
    assert levels == {"performance": metrics["performance"], "ceiling": metrics["ceiling"]}
    (span,) = [p for p in ax.patches if "evaluation window" in p.get_label()]
    x0, x1 = span.get_x(), span.get_x() + span.get_width()
    assert (x0, x1) == (metrics["eval_window"][0] - 0.5, metrics["eval_window"][1] + 0.5)

    # distances: the light's, from the positions columns, and the governing target's
    with open(run_dir / "episode.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    d = [math.hypot(float(r["light_x"]) - float(r["robot_x"]),
                    float(r["light_y"]) - float(r["robot_y"])) for r in rows]  # fmt: skip
    dist = panel(fig, "distance")
    np.testing.assert_allclose(artist(dist, "distance:light").get_ydata(), d)
    target = artist(dist, "distance:target").get_offsets()[:, 1]
    np.testing.assert_allclose(target, d)  # the light governs every cycle

    gov = panel(fig, "governing")
    assert [t.get_text() for t in gov.get_yticklabels()] == ["light"]
    bars = artist(gov, "governing:light")
    assert sum(p.get_extents().width > 0 for p in bars.get_paths()) == 1  # one span: all


def test_several_behaviours_run(runs, capsys):
    run_dir = runs["three"]
    out = run_dir.parent / "three.png"
    assert main(["plot", str(run_dir), "-o", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    is_png(out)

    fig = build_figure(load_run(run_dir))
    gids = [a.get_gid() for a in fig.axes]
    assert gids == ["performance", "behaviours", "distance", "governing"]
    metrics = json.loads((run_dir / "metrics.json").read_text())
    cycle, correct, behaviour = csv_columns(run_dir / "episode.csv")
    w = window(len(cycle))
    ax = panel(fig, "behaviours")
    least = max(1, w // 20)
    for b in set(behaviour):
        sel = behaviour == b
        want = []
        for i in range(0, len(cycle), w):
            s = sel[i : i + w]
            want.append(correct[i : i + w][s].mean() if s.sum() >= least else np.nan)
        np.testing.assert_allclose(artist(ax, f"behaviour:{b}").get_ydata(), want)
    gov = panel(fig, "governing")
    assert [t.get_text() for t in gov.get_yticklabels()] == list(metrics["behaviours"])
    for b in metrics["behaviours"]:
        bars = artist(gov, f"governing:{b}")
        covered = sum(p.get_extents().width for p in bars.get_paths())
        assert covered == pytest.approx(np.sum(behaviour == b), abs=1e-6)
    # the distance dots: each cycle's governing behaviour's own source
    with open(run_dir / "episode.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    want = [float(r[f"dist_{r['behaviour']}"]) for r in rows]
    got = artist(panel(fig, "distance"), "distance:target").get_offsets()[:, 1]
    np.testing.assert_allclose(got, want, atol=1e-3)


def test_two_phase_run_has_a_phase1_panel(runs, capsys):
    run_dir = runs["two-phase"]
    out = run_dir.parent / "two.png"
    assert main(["plot", str(run_dir), "--out", str(out)]) == 0
    is_png(out)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    fig = build_figure(load_run(run_dir))
    assert [a.get_gid() for a in fig.axes] == [
        "performance", "behaviours", "phase1", "distance", "governing",
    ]  # fmt: skip
    p1 = panel(fig, "phase1")
    for name in metrics["phase1"]:
        cycle, correct, behaviour = csv_columns(run_dir / f"phase1_{name}.csv")
        line = artist(p1, f"phase1:{name}")
        w = window(len(cycle))
        gov = behaviour != ""
        want = [
            correct[i : i + w][gov[i : i + w]].mean() if gov[i : i + w].any() else np.nan
            for i in range(0, len(cycle), w)
        ]
        np.testing.assert_allclose(line.get_ydata(), want)
    # the x axis spans phase 1 and phase 2; phase 2's curves start after phase 1
    assert p1.get_xlim() == (0.5, 200.5)
    perf = artist(panel(fig, "performance"), "performance")
    assert min(perf.get_xdata()) > 100
    assert any("phase 2 from cycle 101" in ln.get_label() for ln in fig.axes[0].get_lines())


def test_a_long_run_is_block_averaged(runs, tmp_path):
    """A run longer than MAX_POINTS cycles: each drawn point is a block, and the governing
    strip still covers every cycle exactly once."""
    src = runs["three"]
    lines = (src / "episode.csv").read_text().splitlines()
    header, body = lines[0], lines[1:]
    reps = 2 * MAX_POINTS // len(body) + 1
    out = [header]
    for k in range(reps):
        for line in body:
            cyc, rest = line.split(",", 1)
            out.append(f"{int(cyc) + k * len(body)},{rest}")
    (tmp_path / "episode.csv").write_text("\n".join(out) + "\n")
    shutil.copy(src / "metrics.json", tmp_path / "metrics.json")
    n = len(out) - 1
    fig = build_figure(load_run(tmp_path))
    k = math.ceil(n / MAX_POINTS)
    assert k > 1
    assert len(artist(panel(fig, "distance"), "distance:light").get_ydata()) == math.ceil(n / k)
    gov = panel(fig, "governing")
    total = sum(
        p.get_extents().width
        for b in ("predator", "food", "light")
        for p in artist(gov, f"governing:{b}").get_paths()
    )
    assert total == pytest.approx(n, abs=1e-6)
    path = plot_run(tmp_path, tmp_path / "long.png")
    is_png(tmp_path / "long.png")
    assert path == str(tmp_path / "long.png")


def error_line(capsys):
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("animat: error: ") and len(err.splitlines()) == 1, err
    assert "Traceback" not in captured.err and not captured.out
    return err


def test_mistakes_exit_2_with_one_line(runs, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("ANIMAT_DEBUG", raising=False)
    good = runs["light"]
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
    assert "no such folder" in error_line(capsys)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["plot", str(empty)]) == 2
    assert "no episode.csv" in error_line(capsys)
    half = tmp_path / "half"
    half.mkdir()
    shutil.copy(good / "episode.csv", half / "episode.csv")
    assert main(["plot", str(half)]) == 2
    assert "no metrics.json" in error_line(capsys)
    assert main(["plot", str(good / "metrics.json")]) == 2
    assert "not a folder" in error_line(capsys)

    damaged = tmp_path / "damaged"
    shutil.copytree(good, damaged, ignore=shutil.ignore_patterns("plot.png"))
    lines = (damaged / "episode.csv").read_text().splitlines()
    lines[5] = lines[5].replace(",", ",x", 1)
    (damaged / "episode.csv").write_text("\n".join(lines) + "\n")
    assert main(["plot", str(damaged)]) == 2
    assert "line 6 is malformed" in error_line(capsys)
    (damaged / "episode.csv").write_text(lines[0] + "\n")
    assert main(["plot", str(damaged)]) == 2
    assert "no cycles" in error_line(capsys)
    shutil.copy(good / "episode.csv", damaged / "episode.csv")
    (damaged / "metrics.json").write_text("{not json")
    assert main(["plot", str(damaged)]) == 2
    assert "is not JSON" in error_line(capsys)
    (damaged / "metrics.json").write_text("[1, 2]")
    assert main(["plot", str(damaged)]) == 2
    assert "not a JSON object" in error_line(capsys)
    assert not (damaged / "plot.png").exists()

    for out, says in (
        (tmp_path / "plot.jpg", "does not end in .png"),
        (tmp_path / "missing" / "plot.png", "no folder"),
        (tmp_path, "is a folder"),
        (good / "metrics.json" / "x.png", "not a folder"),
    ):
        assert main(["plot", str(good), "-o", str(out)]) == 2
        assert says in error_line(capsys)
    assert not (tmp_path / "plot.jpg").exists() and not (tmp_path / "missing").exists()
