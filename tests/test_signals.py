"""Ctrl-C and SIGTERM at any moment of `animat run` (issue 11): the exit status is 130 or 143,
never 0; metrics.json, episode.csv and episode.rrd are all there and agree (the csv's rows
are metrics' cycles and the recording's, and `rerun rrd verify` passes), or, when the signal
came before the first cycle, none of them; no temporary file is left. Then the same
guarantees in process, at chosen moments, and the guards themselves.

Every child is started by ``procs`` (its own process group, SIGINT and SIGTERM at their
defaults whatever the suite inherited, the group killed at the end)."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import procs
import pytest

from animat import interrupts
from animat.cli import main
from animat.episode import Hook
from animat.recording import Recorder
from animat.runner import run_episode
from animat.viewer import viewer_binary

CYCLES = 600
RUN_FILES = {"metrics.json", "episode.csv", "episode.rrd"}


def run_cmd(out, cycles=CYCLES):
    return [sys.executable, "-m", "animat", "run", "light-circle", "--cycles", str(cycles),
            "--out", str(out), "-q"]  # fmt: skip


def handling(pid, deadline=60.0):
    """Wait until ``animat`` handles SIGTERM (its CLI installed its handlers: the kernel's
    SigCgt mask says so). Before that the process is the Python interpreter starting up,
    whose own handling of a signal is CPython's (see README, "Interrupting a run")."""
    end = time.monotonic() + deadline
    bit = 1 << (signal.SIGTERM - 1)
    while time.monotonic() < end:
        try:
            with open(f"/proc/{pid}/status") as fh:
                caught = next(int(ln.split()[1], 16) for ln in fh if ln.startswith("SigCgt:"))
        except (OSError, StopIteration):
            return False
        if caught & bit:
            return True
        time.sleep(0.002)
    return False


def zombie(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def recorded_cycles(path):
    from rerun.chunk import RrdReader

    cycles = []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path == "/world/robot" and not chunk.is_static:
            cycles += chunk.to_record_batch().to_pydict()["cycle"]
    return sorted(cycles)


def check_run_folder(out, cycles=CYCLES, ruleset=True):
    """The guarantees on a run folder; returns where the signal landed: "start-up" (no
    files), "loop" (an interrupted run) or "end" (every cycle ran)."""
    names = set(os.listdir(out)) if out.exists() else set()
    assert not [n for n in names if ".tmp" in n or n.startswith(".animat")], names
    if not names & RUN_FILES:
        assert not names, names  # no ruleset.json either
        return "start-up"
    assert RUN_FILES | ({"ruleset.json"} if ruleset else set()) == names, names
    m = json.loads((out / "metrics.json").read_text())
    lines = (out / "episode.csv").read_text().splitlines()
    assert [int(r.split(",", 1)[0]) for r in lines[1:]] == list(range(1, m["cycles"] + 1))
    verify = procs.run([viewer_binary(), "rrd", "verify", str(out / "episode.rrd")])
    assert verify.returncode == 0, verify.stderr
    assert recorded_cycles(out / "episode.rrd") == list(range(1, m["cycles"] + 1))
    if m["cycles"] < cycles:
        assert m["interrupted"] in ("KeyboardInterrupt", "Terminated")
        return "loop"
    return "end"


def status_ok(code, sig):
    """130 / 143, or death by the signal itself (its first and last instants, before the
    CLI's handlers and after its status is known), which the shell also reports as 128 + N."""
    return code in (128 + sig, -sig)


@pytest.fixture(scope="module")
def wall(tmp_path_factory):
    """Seconds one uninterrupted run takes here, from the CLI's start (its handlers in place)
    to its exit: start-up, loop, writes."""
    out = tmp_path_factory.mktemp("calibrate") / "run"
    with procs.owned(run_cmd(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                     text=True) as proc:  # fmt: skip
        assert handling(proc.pid)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=120)
        took = time.monotonic() - t0
    assert proc.returncode == 0, err
    assert check_run_folder(out) == "end"
    return took


def trials(n, seed):
    """(signal, SIGINT ignored, delay as a fraction of a run) for ``n`` trials: SIGINT,
    SIGTERM and SIGTERM to a run that ignores SIGINT (a background job), in turn; the delays
    spread evenly over the whole run, from a seeded generator."""
    rng = np.random.default_rng(seed)
    kinds = [(signal.SIGINT, False), (signal.SIGTERM, False), (signal.SIGTERM, True)]
    fractions = (np.arange(n) + rng.random(n)) / n
    order = rng.permutation(n)
    return [(*kinds[k % 3], float(fractions[i])) for k, i in enumerate(order)]


def one_trial(tmp_path, wall, k, sig, ignore_sigint, fraction):
    out = tmp_path / f"run{k}"
    with procs.owned(run_cmd(out), ignore_sigint=ignore_sigint, stdout=subprocess.PIPE,
                     stderr=subprocess.PIPE, text=True) as proc:  # fmt: skip
        assert handling(proc.pid)
        if ignore_sigint:  # ignored: it changes nothing; SIGTERM still stops the run
            time.sleep(fraction * wall / 2)
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGINT)
            time.sleep(fraction * wall / 2)
        else:
            time.sleep(fraction * wall)
        if proc.poll() is not None or zombie(proc.pid):
            proc.communicate(timeout=60)
            return "missed"  # it had finished: the signal would come too late
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0, err
    assert status_ok(proc.returncode, sig), (proc.returncode, err)
    assert "Exception ignored" not in err, err
    if proc.returncode > 0:
        said = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted"
        assert err.strip().splitlines()[-1].startswith(f"animat: {said}"), err
    return check_run_folder(out)


def run_trials(tmp_path, wall, n, seed):
    seen = {}
    for k, (sig, ignore, fraction) in enumerate(trials(n, seed)):
        where = one_trial(tmp_path, wall, k, sig, ignore, fraction)
        seen[where] = seen.get(where, 0) + 1
    return seen


def test_signals_at_spread_moments(tmp_path, wall):
    seen = run_trials(tmp_path, wall, 6, seed=11)
    assert seen.get("missed", 0) <= 2, seen


@pytest.mark.slow
def test_signals_at_spread_moments_full(tmp_path, wall):
    seen = run_trials(tmp_path, wall, 64, seed=12)
    print("where the signals landed:", seen)
    assert 64 - seen.get("missed", 0) >= 50, seen
    assert seen.get("start-up") and seen.get("loop") and seen.get("end"), seen


# -- in process, at chosen moments ---------------------------------------------------------


@pytest.fixture
def sigint_default():
    """SIGINT raises KeyboardInterrupt here, also when the suite inherited it ignored."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class SignalAt(Hook):
    """Sends a signal to this process at a chosen moment of the episode."""

    def __init__(self, sig, when, cycle=0):
        self.sig, self.when, self.cycle = sig, when, cycle

    def send(self, when):
        if when == self.when:
            os.kill(os.getpid(), self.sig)

    def on_start(self, info):
        self.send("start")

    def on_cycle(self, record):
        if record.cycle == self.cycle:
            self.send("cycle")

    def close(self):
        self.send("close")

    def metrics(self):
        self.send("metrics")
        return {}


SIGS = [signal.SIGINT, signal.SIGTERM]


def episode(tmp_path, sig, when, cycle=0, cycles=120):
    hooks = [SignalAt(sig, when, cycle), Recorder(tmp_path / "episode.rrd", name="light-circle")]
    expected = interrupts.Terminated if sig == signal.SIGTERM else KeyboardInterrupt
    with pytest.raises(expected):
        run_episode("light-circle", cycles=cycles, controller="oracle", out_dir=str(tmp_path),
                    progress=False, hooks=hooks)  # fmt: skip


@pytest.mark.parametrize("sig", SIGS)
def test_a_signal_in_a_cycle_stops_the_run_after_that_cycle(tmp_path, sigint_default, sig):
    episode(tmp_path, sig, "cycle", cycle=37)
    assert check_run_folder(tmp_path, cycles=120, ruleset=False) == "loop"
    assert json.loads((tmp_path / "metrics.json").read_text())["cycles"] == 37


@pytest.mark.parametrize("sig", SIGS)
def test_a_signal_while_the_files_are_written_is_raised_after_them(tmp_path, sigint_default, sig):
    # "close": the signal comes before the recorder closes (it finishes the file and drops
    # its stream meanwhile); "metrics": while the runner gathers metrics.json
    for when in ("close", "metrics"):
        out = tmp_path / when
        episode(out, sig, when)
        assert check_run_folder(out, cycles=120, ruleset=False) == "end"
        assert "interrupted" not in json.loads((out / "metrics.json").read_text())


@pytest.mark.parametrize("sig", SIGS)
def test_a_signal_before_the_first_cycle_leaves_no_files(tmp_path, sigint_default, sig):
    episode(tmp_path, sig, "start")
    assert check_run_folder(tmp_path) == "start-up"


@pytest.mark.parametrize("at,files", [(40, False), (95, True)])
def test_two_phase_training_stopped_in_phase_1_leaves_nothing(tmp_path, sigint_default, at,
                                                              files):  # fmt: skip
    """Phase 1 (30 cycles per module, 90 decisions) is the run's start-up: stopped there, no
    file; stopped in phase 2, the phase-1 files come with the others."""
    from animat.runner import build_controller, resolve_config

    sets = ["training.phase1_cycles=30"]
    cfg = resolve_config("three-switch-two-phase", sets)
    ctrl = build_controller(cfg, np.random.default_rng([1, 1]))
    decide, calls = ctrl.decide, []

    def counted(messages):
        calls.append(1)
        if len(calls) == at:
            os.kill(os.getpid(), signal.SIGINT)
        return decide(messages)

    ctrl.decide = counted
    with pytest.raises(KeyboardInterrupt):
        run_episode("three-switch-two-phase", cycles=60, seed=1, overrides=sets,
                    controller=ctrl, out_dir=str(tmp_path), progress=False)  # fmt: skip
    names = sorted(os.listdir(tmp_path))
    if not files:
        assert names == []
        return
    assert names == ["episode.csv", "metrics.json", "phase1_food.csv", "phase1_light.csv",
                     "phase1_predator.csv", "ruleset.json"]  # fmt: skip
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["cycles"] == 35 and m["interrupted"] == "KeyboardInterrupt"
    rows = (tmp_path / "episode.csv").read_text().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == ["31", "32", "33", "34", "35"]
    assert len((tmp_path / "phase1_food.csv").read_text().splitlines()) == 31


def test_the_recorder_drops_its_stream_while_signals_wait(tmp_path, monkeypatch):
    """The stream's last reference goes inside close(), so its __del__ (a flush, where an
    interrupt would be swallowed: issue 11's "Exception ignored in RecordingStream.__del__")
    runs while signals are held back, also outside the runner (here: a replay)."""
    import rerun as rr

    from animat.recording import replay

    run = tmp_path / "run"
    run_episode("light-circle", cycles=5, controller="oracle", out_dir=str(run), progress=False)
    held = []
    real = rr.RecordingStream.__del__

    def watched(stream):
        g = interrupts.current()
        held.append(g is not None and g.depth > 0)
        real(stream)

    monkeypatch.setattr(rr.RecordingStream, "__del__", watched)
    replay(run)
    assert held and all(held), held  # the blueprint stream at the start, ours at the end


def test_cli_signal_in_its_last_instants_exits_130(tmp_path, capsys, monkeypatch,
                                                  sigint_default):  # fmt: skip
    """A Ctrl-C after the command's work, while the CLI winds up: the status says 130."""
    real = interrupts.Guard.uninstall

    def late(guard, default=False):
        os.kill(os.getpid(), signal.SIGINT)
        real(guard, default)

    monkeypatch.setattr(interrupts.Guard, "uninstall", late)
    code = main(["run", "light-circle", "--cycles", "20", "--out", str(tmp_path), "-q"])
    monkeypatch.undo()
    out, err = capsys.readouterr()
    assert code == 130 and "wrote" in out
    assert err.strip() == "animat: interrupted; the files written so far are complete"
    assert check_run_folder(tmp_path, cycles=20) == "end"


def test_cli_signal_after_the_work_is_done_exits_130(tmp_path, capsys, monkeypatch,
                                                     sigint_default):  # fmt: skip
    """A Ctrl-C while the summary prints: every file is complete, and the status says 130."""
    import animat.runner

    real = animat.runner.performance_ratio

    def ratio(m):
        os.kill(os.getpid(), signal.SIGINT)
        return real(m)

    monkeypatch.setattr(animat.runner, "performance_ratio", ratio)
    code = main(["run", "light-circle", "--cycles", str(CYCLES), "--out", str(tmp_path), "-q"])
    err = capsys.readouterr().err
    assert code == 130 and err.strip() == (
        "animat: interrupted; the files written so far are complete"
    )
    assert check_run_folder(tmp_path) == "end"


# -- the guards ----------------------------------------------------------------------------


def test_deferred_holds_a_signal_back_until_its_end(sigint_default):
    done = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            done.append("after the signal")
            with interrupts.deferred():  # nested: the outermost end delivers
                done.append("nested")
            done.append("still")
    assert done == ["after the signal", "nested", "still"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_deferred_sigterm_is_raised_as_terminated():
    previous = signal.getsignal(signal.SIGTERM)
    with pytest.raises(interrupts.Terminated):
        with interrupts.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is previous
    assert interrupts.exit_status(interrupts.Terminated()) == 143
    assert interrupts.exit_status(KeyboardInterrupt()) == 130


def test_check_raises_a_held_back_signal(sigint_default):
    with interrupts.deferred():
        interrupts.check()  # nothing noted: nothing raised
        os.kill(os.getpid(), signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            interrupts.check()


def test_an_ignored_sigint_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interrupts.guarded() as g, interrupts.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        assert g.signum is None
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_guard_raises_once_and_notes_the_rest(sigint_default):
    with interrupts.guarded() as g:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        os.kill(os.getpid(), signal.SIGTERM)  # noted only: the command is winding up
        time.sleep(0.05)
    assert g.signum == signal.SIGINT and g.raised


# -- files written through a temporary name ------------------------------------------------


def test_a_failed_write_leaves_no_temporary_file(tmp_path):
    from animat.files import write_atomic

    target = tmp_path / "rules.bin"
    target.mkdir()  # a folder in the way: the rename fails
    with pytest.raises(IsADirectoryError):
        write_atomic(target, b"data")
    assert os.listdir(tmp_path) == ["rules.bin"]


def test_an_interrupted_write_keeps_the_old_file(tmp_path, monkeypatch):
    import animat.files

    target = tmp_path / "metrics.json"
    target.write_text("old\n")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(animat.files.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        animat.files.write_json(target, {"new": 1})
    assert os.listdir(tmp_path) == ["metrics.json"]
    assert target.read_text() == "old\n"
