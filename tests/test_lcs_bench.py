"""The LCS benchmark runs and reports what it says (a smoke run; speed is not asserted)."""

from animat import bench_lcs
from controllers import _kernels


def test_bench_lcs_quick_reports_both_figures_per_backend():
    backends = ("numba",) if _kernels.numba_available() else ("numpy",)
    res = bench_lcs.bench_lcs(quick=True, backends=backends)
    r = res[backends[0]]
    assert len(r["mux_steps_per_s_runs"]) == res["settings"]["repeats"] == 3
    assert r["mux_steps_per_s"] > 0 and r["cycles_per_s"] > 0
    assert min(r["mux_steps_per_s_runs"]) <= r["mux_steps_per_s"] <= max(r["mux_steps_per_s_runs"])
    assert all(0.5 < a <= 1.0 for a in r["mux_accuracy_last2000"])  # it learned something
    assert 0.0 <= r["cover_rate"] < 1.0


def test_bench_main_prints_a_table(capsys, monkeypatch):
    calls = []

    def fake(quick=False, backends=None):
        calls.append(quick)
        return {
            "numpy": {
                "mux_steps_per_s": 1234.0,
                "mux_accuracy_last2000": [0.99],
                "cycles_per_s": 5678.0,
                "cover_rate": 0.01,
            },
            "settings": {"repeats": 3, "quick": quick},
        }

    monkeypatch.setattr(bench_lcs, "bench_lcs", fake)
    assert bench_lcs.main(quick=True) == 0  # the CLI's call: no command line parsed
    out = capsys.readouterr().out
    assert calls == [True]
    assert "1,234" in out and "5,678" in out and "(a) mux steps/s" in out
