"""Tasks for the executor tests, importable by spawned workers and Ray actors."""

from __future__ import annotations

import os
import time


def sleep_task(path: str, seconds: float) -> str:
    """Write this process's pid to ``path``, then sleep."""
    with open(path, "w") as fh:
        fh.write(str(os.getpid()))
    time.sleep(seconds)
    return "slept"


def fail_task(message: str, after: float = 0.5) -> None:
    time.sleep(after)
    raise ValueError(message)


def report_task(seconds: float, total: int = 1000) -> int:
    """Report cycles done to the executor's progress sink (as a run's heartbeat hook does)
    every 50 ms for ``seconds``; returns the reports made."""
    from animat import executors

    t0, done = time.monotonic(), 0
    while time.monotonic() - t0 < seconds:
        done += 1
        index, label = executors._current
        executors._sink(index, label, done, total)
        time.sleep(0.05)
    return done
