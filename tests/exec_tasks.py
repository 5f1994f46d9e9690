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
