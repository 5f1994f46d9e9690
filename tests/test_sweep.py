"""``animat sweep`` and the executors (:mod:`animat.executors`): grids, identical runs on
every executor, results, table and plot, progress, interrupts, mistakes."""

from __future__ import annotations

import hashlib
import importlib.util
import io
import json
import os
import sys
import time

import pytest

from animat import executors
from animat.cli import main
from animat.runner import run_episode
from animat.sweep import grid_points, parse_grid, sweep

GRID = "lcs.population_size=200,300"
HAS_RAY = importlib.util.find_spec("ray") is not None


@pytest.fixture(autouse=True)
def _no_debug(monkeypatch):
    monkeypatch.delenv("ANIMAT_DEBUG", raising=False)


def hashes(res) -> list[tuple[dict, int, str]]:
    return [(r["settings"], r["seed"], r["episode_sha256"]) for r in res["runs"]]


def test_parse_grid():
    assert parse_grid("a.b=1,2; c.d=x") == [("a.b", ["1", "2"]), ("c.d", ["x"])]
    assert parse_grid("arch.excitation_levels=[0,0.3,0.6,1],[0,0.5,0.8,1]") == [
        ("arch.excitation_levels", ["0,0.3,0.6,1", "0,0.5,0.8,1"])
    ]
    for bad, says in [
        ("", "KEY=V1,V2"),
        ("a.b", "is not KEY=V1,V2"),
        ("a.b=1,,2", "empty value"),
        ("a.b=1;a.b=2", "twice"),
        ("a.b=[1,2", "unbalanced '['"),
        ("a.b=1]", "unbalanced ']'"),
    ]:
        with pytest.raises(ValueError, match=says.replace("[", r"\[")):
            parse_grid(bad)


def test_grid_values_in_brackets_and_mistakes():
    assert parse_grid("arena.obstacles=[0.5,0.5,0.1,0.1;1,1,0.1,0.1],[]") == [
        ("arena.obstacles", ["0.5,0.5,0.1,0.1;1,1,0.1,0.1", ""])
    ]
    with pytest.raises(ValueError, match="value '200' twice"):
        parse_grid("lcs.population_size=200,200")
    with pytest.raises(ValueError, match=r"--cycles \(100\) must exceed training.phase1_cycles"):
        grid_points("three-switch-two-phase", "lcs.population_size=200", cycles=100)


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("name", ["local", "ray"])
def test_a_failing_task_stops_the_others_at_once(name, tmp_path):
    """A task's error is raised as itself (not a wrapper) and the runs still going are
    stopped, not waited for."""
    if name == "ray" and not HAS_RAY:
        pytest.skip("Ray is not installed (pip install -e '.[ray]')")
    import exec_tasks

    if name == "ray":  # Ray's workers do not see tests/: send the functions themselves
        import ray.cloudpickle

        ray.cloudpickle.register_pickle_by_value(exec_tasks)
    pidfile = tmp_path / "pid"
    tasks = [executors.Task(exec_tasks.sleep_task, (str(pidfile), 120), "sleeper"),
             executors.Task(exec_tasks.fail_task, ("boom",), "failer")]  # fmt: skip
    t0 = time.monotonic()
    with executors.make_executor(name, jobs=2, heartbeat_s=0) as ex:
        with pytest.raises(ValueError, match="^boom$"):
            list(ex.map(tasks))
    assert time.monotonic() - t0 < 60  # not the sleeper's 120 s
    pid = int(pidfile.read_text())
    for _ in range(50):
        if _gone(pid):
            break
        time.sleep(0.1)
    assert _gone(pid), "the sleeping worker still runs"


@pytest.mark.skipif(not HAS_RAY, reason="Ray is not installed (pip install -e '.[ray]')")
def test_ray_heartbeat_reports_what_a_running_task_has_done():
    """On Ray the heartbeat reads each busy actor's latest report (its second thread answers
    while the task runs): the cycles done grow, and a finished task is no longer running."""
    import exec_tasks
    import ray.cloudpickle

    ray.cloudpickle.register_pickle_by_value(exec_tasks)
    beats: list[dict] = []
    tasks = [executors.Task(exec_tasks.report_task, (3.0,), "reporter")]
    with executors.make_executor("ray", jobs=1, heartbeat_s=1e-9,
                                 on_heartbeat=lambda r, f, e: beats.append(r)) as ex:  # fmt: skip
        results = list(ex.map(tasks))
    assert results[0][0] == 0 and results[0][1] > 10
    reports = [r[0] for r in beats if 0 in r]  # (label, done, total); (label, 0, 0) at start
    assert reports and all(label == "reporter" for label, _, _ in reports)
    seen = [done for _, done, total in reports if total == 1000]
    assert len(seen) >= 2 and seen == sorted(seen) and seen[-1] > seen[0] > 0, beats
    assert ex.running == {}  # once finished, nothing runs


@pytest.mark.skipif(not HAS_RAY, reason="Ray is not installed (pip install -e '.[ray]')")
def test_a_local_ray_starts_lean_and_ray_is_left_as_it_was():
    """A local Ray that the executor starts has no autoscaler monitor (nothing to scale on
    one machine; it cost a second at every shutdown) and no API server (the executor calls
    none of its APIs), and still runs tasks; the start-up trims are undone once
    ``ray.init`` has returned: Ray's own classes and functions are back."""
    import exec_tasks
    import ray
    import ray.cloudpickle
    from ray._private import parameter, ray_constants
    from ray._private.node import Node

    ray.cloudpickle.register_pickle_by_value(exec_tasks)
    ours = (parameter.RayParams, Node.start_api_server)
    ex = executors.make_executor("ray", jobs=1, heartbeat_s=0)
    try:
        ex.describe()  # starts the local Ray
        assert (parameter.RayParams, Node.start_api_server) == ours
        processes = ray._private.worker._global_node.all_processes
        assert ray_constants.PROCESS_TYPE_RAYLET in processes
        assert ray_constants.PROCESS_TYPE_MONITOR not in processes
        assert ray_constants.PROCESS_TYPE_DASHBOARD not in processes
        tasks = [executors.Task(exec_tasks.report_task, (0.1,), "reporter")]
        assert [i for i, _ in ex.map(tasks)] == [0]
    finally:
        ex.close()
        executors.wait_for_ray_shutdown(60)
    assert not ray.is_initialized()
    with executors._lean_local_start(ray, enabled=False):  # a cluster's join: untouched
        assert (parameter.RayParams, Node.start_api_server) == ours


def test_grid_points_are_the_product_and_are_checked():
    pts = grid_points("light-circle", "lcs.population_size=200,300;task.punishment=1,2")
    assert pts == [
        {"lcs.population_size": "200", "task.punishment": "1"},
        {"lcs.population_size": "200", "task.punishment": "2"},
        {"lcs.population_size": "300", "task.punishment": "1"},
        {"lcs.population_size": "300", "task.punishment": "2"},
    ]
    with pytest.raises(ValueError, match="lcs.population_size=many.*whole number"):
        grid_points("light-circle", "lcs.population_size=200,many")
    with pytest.raises(ValueError, match="unknown config key 'lcs.populaton_size'"):
        grid_points("light-circle", "lcs.populaton_size=200")


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    log = io.StringIO()
    res = sweep("light-circle", GRID, 2, str(out), cycles=200, jobs=2, log=log)
    return out, res, log.getvalue()


def test_sweep_writes_results_table_and_plot(local_sweep):
    out, res, log = local_sweep
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk["runs"] == json.loads(json.dumps(res["runs"]))
    assert [(r["settings"], r["seed"]) for r in res["runs"]] == [
        ({"lcs.population_size": "200"}, 0), ({"lcs.population_size": "200"}, 1),
        ({"lcs.population_size": "300"}, 0), ({"lcs.population_size": "300"}, 1),
    ]  # fmt: skip
    for r in res["runs"]:
        assert r["metrics"]["config"]["lcs"]["population_size"] == int(
            r["settings"]["lcs.population_size"]
        )
        assert r["metrics"]["cycles"] == 200 and len(r["episode_sha256"]) == 64
    # different seeds and settings: different episodes
    assert len({r["episode_sha256"] for r in res["runs"]}) == 4
    table = (out / "table.md").read_text().splitlines()
    assert table[0] == "| lcs.population_size | seeds | performance | performance / ceiling |"
    perf = [r["metrics"]["performance"] for r in res["runs"][:2]]
    mean = sum(perf) / 2
    assert table[2].startswith(f"| 200 | 2 | {mean:.3f} ± ")
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in out.iterdir() if ".tmp" in p.name]
    assert log.splitlines()[0].startswith("sweep light-circle: 2 grid point(s) x 2 seed(s) = 4")
    assert sum(1 for line in log.splitlines() if line.startswith("[")) == 4


def test_a_sweep_run_is_animat_run(local_sweep, tmp_path):
    """Each run's hash is that of `animat run PRESET --seed S --set KEY=V` (same cycles), and
    one worker in this process gives the same hashes as the pool."""
    _, res, _ = local_sweep
    r = res["runs"][3]
    run_episode("light-circle", cycles=200, seed=r["seed"], out_dir=str(tmp_path),
                overrides=["lcs.population_size=300"], progress=False)  # fmt: skip
    digest = hashlib.sha256((tmp_path / "episode.csv").read_bytes()).hexdigest()
    assert digest == r["episode_sha256"]
    serial = sweep("light-circle", GRID, 2, str(tmp_path / "s"), cycles=200, jobs=1, log=None)
    assert hashes(serial) == hashes(res)


@pytest.mark.skipif(not HAS_RAY, reason="Ray is not installed (pip install -e '.[ray]')")
def test_ray_executor_gives_identical_runs(local_sweep, tmp_path):
    """The target: --executor ray and --executor local give identical per-run hashes (a
    local Ray with 2 CPUs)."""
    _, res, _ = local_sweep
    log = io.StringIO()
    ray_res = sweep("light-circle", GRID, 2, str(tmp_path), cycles=200, jobs=2,
                    executor="ray", log=log)  # fmt: skip
    assert hashes(ray_res) == hashes(res)
    assert "2 ray worker(s) on a local Ray" in log.getvalue()
    import ray

    executors.wait_for_ray_shutdown(60)  # it shuts down in the background
    assert not ray.is_initialized()  # the Ray it started is shut down


def test_heartbeat_reports_cycles_done(monkeypatch):
    """While a run goes on the heartbeat says what runs and how many cycles it has done."""
    monkeypatch.setattr(executors, "REPORT_EVERY_S", 0.0)
    log = io.StringIO()
    from animat.reproduce import run_all

    run_all([1000], 1, scale=0.2, only=["light-circle"], log=log, heartbeat_s=1e-9)
    beats = [line for line in log.getvalue().splitlines() if line.startswith("... ")]
    assert beats, log.getvalue()
    assert any("light-circle seed 1000" in b and "/200 cycles" in b for b in beats), beats
    done = [int(b.split("light-circle seed 1000 ")[1].split("/")[0].replace(",", ""))
            for b in beats if "light-circle seed 1000 " in b]  # fmt: skip
    # a report every 64 cycles (REPORT_EVERY_S 0), each one beat (heartbeat_s tiny)
    assert sorted(set(done)) == [1, 65, 129, 193], done


def test_heartbeat_line():
    line = executors.heartbeat_line({3: ("x seed 1", 1200, 60000)}, 2, 10, 95.4)
    assert line == "... 1 running (x seed 1 1,200/60,000 cycles); 2/10 finished; 95 s elapsed"
    assert "workers starting" in executors.heartbeat_line({}, 0, 4, 1)


def test_interrupted_sweep_keeps_the_finished_runs(tmp_path):
    class StopAfterFirst(io.StringIO):
        def write(self, text):
            if text.startswith("[1/"):
                super().write(text)
                raise KeyboardInterrupt
            return super().write(text)

    with pytest.raises(KeyboardInterrupt):
        sweep("light-circle", GRID, 1, str(tmp_path), cycles=60, jobs=1, log=StopAfterFirst())
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["meta"]["interrupted"] == "KeyboardInterrupt" and len(res["runs"]) == 1
    assert (tmp_path / "table.md").exists() and (tmp_path / "sweep.png").exists()


def test_ray_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"pip install -e \"\.\[ray\]\""):
        executors.make_executor("ray")


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--grid", "lcs.population_size=2x"], "whole number"),
        (["--grid", "nope=1"], "unknown config key 'nope'"),
        (["--grid", GRID, "--seeds", "0"], "--seeds takes a whole number >= 1"),
        (["--grid", GRID, "--address", "ray://x:1"], "--address is the Ray cluster"),
        (["--grid", GRID, "--jobs", "0"], "--jobs takes a whole number >= 1"),
        (["--grid", GRID, "--heartbeat", "-1"], "--heartbeat takes seconds >= 0"),
        (
            ["--grid", "task.punishment=1", "--grid", "task.punishment=2"],
            "names task.punishment twice",
        ),
        (["--grid", "task.punishment=1,2", "--grid", " "], "an empty --grid"),
    ],
)
def test_sweep_mistakes_are_one_line(tmp_path, capsys, argv, says):
    code = main(["sweep", "light-circle", *argv, "--out", str(tmp_path / "o")])
    _, err = capsys.readouterr()
    assert code == 2 and len(err.splitlines()) == 1 and says in err, err
    assert not (tmp_path / "o").exists()


def test_sweep_cli(tmp_path, capsys):
    out = tmp_path / "cli"
    code = main(["sweep", "light-circle", "--grid", "task.punishment=1,2", "--seeds", "1",
                 "--cycles", "50", "--jobs", "1", "--out", str(out)])  # fmt: skip
    stdout, err = capsys.readouterr()
    assert code == 0, err
    assert stdout.startswith("2 runs in ") and "table.md" in stdout
    assert len(json.loads((out / "results.json").read_text())["runs"]) == 2


def test_sweep_cli_combines_every_grid_it_is_given(tmp_path, capsys):
    out = tmp_path / "two"
    code = main(["sweep", "light-circle", "--grid", "task.punishment=1,2",
                 "--grid", "lcs.population_size=100,200", "--seeds", "1", "--cycles", "20",
                 "--jobs", "1", "--heartbeat", "0", "--out", str(out)])  # fmt: skip
    _, err = capsys.readouterr()
    assert code == 0, err
    points = [r["settings"] for r in json.loads((out / "results.json").read_text())["runs"]]
    assert sorted((p["task.punishment"], p["lcs.population_size"]) for p in points) == [
        ("1", "100"), ("1", "200"), ("2", "100"), ("2", "200")]  # fmt: skip


@pytest.mark.skipif(not HAS_RAY, reason="Ray is not installed (pip install -e '.[ray]')")
def test_reproduce_on_ray_gives_the_local_results(tmp_path):
    from animat.reproduce import reproduce

    def numbers(res):
        return {k: [{f: v for f, v in r.items() if f != "wall_s"} for r in runs]
                for k, runs in res["runs"].items()}  # fmt: skip

    kw = dict(seeds=1, jobs=2, scale=0.03, only=["light-circle"], log=None)
    local = reproduce(out_dir=str(tmp_path / "l"), **kw)
    on_ray = reproduce(out_dir=str(tmp_path / "r"), executor="ray", **kw)
    assert numbers(on_ray) == numbers(local) and on_ray["meta"]["executor"] == "ray"
    assert on_ray["claims"] == local["claims"]


def test_reproduce_cli_takes_the_executor(tmp_path, capsys):
    code = main(["reproduce", "--seeds", "1", "--scale", "0.03", "--only", "light-circle",
                 "--jobs", "1", "--heartbeat", "0", "--out", str(tmp_path)])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "on 1 local worker(s)" in err
    code = main(["reproduce", "--address", "ray://x:1", "--out", str(tmp_path / "x")])
    _, err = capsys.readouterr()
    assert code == 2 and "--address is the Ray cluster" in err


def test_a_stopped_reproduce_keeps_its_finished_runs(tmp_path):
    from animat.reproduce import PARTIAL, reproduce

    class StopAtSecond(io.StringIO):
        def write(self, text):
            if text.startswith("[2/"):
                raise KeyboardInterrupt
            return super().write(text)

    kw = dict(seeds=1, out_dir=str(tmp_path), jobs=1, scale=0.03, only=["light-circle"])
    with pytest.raises(KeyboardInterrupt):
        reproduce(log=StopAtSecond(), **kw)
    kept = json.loads((tmp_path / PARTIAL).read_text())
    assert kept["meta"]["interrupted"] == "KeyboardInterrupt"
    assert kept["meta"]["runs_done"] == "2 of 2"  # the second finished, its line was cut
    assert sum(len(v) for v in kept["runs"].values()) == 2
    assert not (tmp_path / "results.json").exists()
    reproduce(log=None, **kw)  # a whole run replaces the partial one
    assert (tmp_path / "results.json").exists() and not (tmp_path / PARTIAL).exists()
