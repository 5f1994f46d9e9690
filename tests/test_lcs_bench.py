"""The LCS benchmark runs and reports what it says (a smoke run; speed is not asserted)."""

import json

import pytest

from animat import bench_lcs
from controllers import _kernels
from controllers.xcs_config import XCSConfig

BACKENDS = ("numba",) if _kernels.numba_available() else ("numpy",)


def _xcsf_importable() -> bool:
    return bench_lcs._import_xcsf()[0] is not None


def test_bench_lcs_quick_reports_all_figures_per_backend():
    res = bench_lcs.bench_lcs(quick=True, backends=BACKENDS)
    r = res[BACKENDS[0]]
    assert len(r["mux_steps_per_s_runs"]) == res["settings"]["repeats"] == 3
    assert r["mux_steps_per_s"] > 0 and r["cycles_per_s"] > 0
    assert min(r["mux_steps_per_s_runs"]) <= r["mux_steps_per_s"] <= max(r["mux_steps_per_s_runs"])
    assert all(0.5 < a <= 1.0 for a in r["mux_accuracy_last2000"])  # it learned something
    assert 0.0 <= r["cover_rate"] < 1.0
    xcs = res["xcs"]
    assert xcs["repeats"] == 3 and xcs["quick"]
    assert list(xcs["problems"]) == ["mux6", "mux11"]
    expected = list(BACKENDS) + (["xcsf"] if _xcsf_importable() else [])
    for problem, n in (("mux6", 400), ("mux11", 800)):
        p = xcs["problems"][problem]
        assert p["population_size"] == n and list(p["systems"]) == expected
        for s in p["systems"].values():
            runs = s["steps_per_s_runs"]
            assert len(runs) == 3 and min(runs) <= s["steps_per_s"] <= max(runs)
            assert s["learning_steps"] > 0 and len(s["accuracy"]) == 3
            assert all(0.6 < a <= 1.0 for a in s["accuracy"]), (problem, s)  # it learned
    assert (xcs["xcsf"] is None) == (not _xcsf_importable())
    json.dumps(res)  # the --json output


def test_bench_xcs_says_when_xcsf_is_missing(monkeypatch, capsys):
    monkeypatch.setattr(bench_lcs, "_import_xcsf", lambda: (None, "xcsf is not importable (x)"))
    monkeypatch.setattr(bench_lcs, "MUX_PROBLEMS", {"mux6": (2, 400, 1_000)})
    res = bench_lcs.bench_xcs(quick=True, backends=BACKENDS)
    assert res["xcsf"] is None and "not importable" in res["xcsf_note"]
    assert list(res["problems"]["mux6"]["systems"]) == list(BACKENDS)
    bench_lcs.print_xcs(res)
    out = capsys.readouterr().out
    assert "xcsf is not importable" in out and "column is skipped" in out


def test_xcsf_is_configured_as_the_same_plain_xcs():
    cfg = bench_lcs.XCS_MUX11
    assert (cfg.condition_bits, cfg.action_bits, cfg.population_size) == (11, 1, 800)
    p = bench_lcs.xcsf_params(cfg, seed=3)
    assert (p["x_dim"], p["n_actions"], p["pop_size"], p["random_state"]) == (11, 2, 800, 3)
    assert p["omp_num_threads"] == 1 and p["e0"] == pytest.approx(10.0)
    assert (p["beta"], p["alpha"], p["nu"], p["delta"]) == (0.2, 0.1, 5.0, 0.1)
    assert (p["theta_del"], p["theta_sub"], p["p_explore"]) == (20, 20, cfg.p_explr)
    assert p["set_subsumption"] and p["ea"]["subsumption"] and not p["pop_init"]
    assert p["ea"]["theta_ea"] == 25 and p["ea"]["p_crossover"] == 0.8
    assert p["ea"]["select_type"] == "tournament" and p["ea"]["select_size"] == 0.4
    assert p["condition"] == {"type": "ternary", "args": {"bits": 1, "p_dontcare": 0.33}}
    assert p["prediction"] == {"type": "constant"} and p["action"] == {"type": "integer"}
    assert cfg == XCSConfig(condition_bits=11, action_bits=1, population_size=800)


def test_multiplexer():
    mux6, mux11 = bench_lcs.multiplexer(2), bench_lcs.multiplexer(3)
    assert [mux6(x) for x in range(64)] == [bench_lcs.multiplexer6(x) for x in range(64)]
    assert mux11(0b000_10000000) == 1 and mux11(0b111_00000001) == 1
    assert mux11(0b111_11111110) == 0 and mux11(0b011_11101111) == 0


def _fake(quick=False, backends=None, xcs=True):
    out = {
        "numpy": {
            "mux_steps_per_s": 1234.0,
            "mux_accuracy_last2000": [0.99],
            "cycles_per_s": 5678.0,
            "cover_rate": 0.01,
        },
        "settings": {"repeats": 3, "quick": quick},
    }
    if xcs:
        system = {"steps_per_s": 98765.0, "steps_per_s_runs": [98765.0], "accuracy": [1.0],
                  "learning_steps": 20000}  # fmt: skip
        out["xcs"] = {
            "problems": {
                "mux6": {"population_size": 400, "systems": {"numba": system, "xcsf": system}}
            },
            "xcsf": "1.5.0",
            "xcsf_note": "",
            "repeats": 3,
            "quick": quick,
        }
    return out


def test_bench_main_prints_the_tables(capsys, monkeypatch):
    calls = []

    def fake(quick=False, backends=None, xcs=True):
        calls.append(quick)
        return _fake(quick, backends, xcs)

    monkeypatch.setattr(bench_lcs, "bench_lcs", fake)
    assert bench_lcs.main(quick=True) == 0  # the CLI's call: no command line parsed
    out = capsys.readouterr().out
    assert calls == [True]
    assert "1,234" in out and "5,678" in out and "(a) mux steps/s" in out
    assert "98,765" in out and "xcsf 1.5.0" in out and "mux6" in out


def test_bench_main_writes_json(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench_lcs, "bench_lcs", _fake)
    path = tmp_path / "bench.json"
    assert bench_lcs.main(["--quick", "--json", str(path)]) == 0
    assert json.loads(path.read_text()) == _fake(True)
    assert bench_lcs.main(["--quick", "--no-xcs"]) == 0
    assert "XCS vs xcsf" not in capsys.readouterr().out.split("wrote")[-1]


def test_animat_bench_lcs_writes_its_json(tmp_path, monkeypatch, capsys):
    """``animat bench lcs --json FILE`` hands the file on (it used to be dropped)."""
    from animat.cli import main

    monkeypatch.setattr(bench_lcs, "bench_lcs", _fake)
    path = tmp_path / "lcs.json"
    assert main(["bench", "lcs", "--quick", "--json", str(path)]) == 0
    assert json.loads(path.read_text()) == _fake(True)
