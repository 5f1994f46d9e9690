"""Child processes a test owns: its own process group, its own signal dispositions, and the
whole group killed when the test is done (also when it fails).

The suite may run as a background job of a non-interactive shell, which starts it with
SIGINT ignored; a child inherits that. So every child starts with SIGINT and SIGTERM at their
defaults (or SIGINT ignored, when a test asks for it), whatever the suite inherited.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from collections.abc import Sequence


def _dispositions(ignore_sigint: bool):
    def set_them() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN if ignore_sigint else signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    return set_them


def start(cmd: Sequence[str], *, ignore_sigint: bool = False, **kwargs) -> subprocess.Popen:
    """Start ``cmd`` in a new session (its own process group) with SIGINT and SIGTERM at
    their defaults (SIGINT ignored when ``ignore_sigint``). Stop it with :func:`kill_group`."""
    return subprocess.Popen(
        list(cmd),
        start_new_session=True,
        preexec_fn=_dispositions(ignore_sigint),
        **kwargs,
    )


def kill_group(proc: subprocess.Popen) -> None:
    """Kill ``proc``'s whole process group (what is left of it) and reap ``proc``."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=30)
    for f in (proc.stdin, proc.stdout, proc.stderr):
        if f is not None:
            with contextlib.suppress(OSError):
                f.close()


@contextlib.contextmanager
def owned(cmd: Sequence[str], **kwargs):
    """``with owned(cmd) as proc:`` -- :func:`start`, and :func:`kill_group` at the end."""
    proc = start(cmd, **kwargs)
    try:
        yield proc
    finally:
        kill_group(proc)


def run(cmd: Sequence[str], timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    """Like ``subprocess.run(cmd, capture_output=True, text=True)``, in an owned group."""
    with owned(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs) as p:
        out, err = p.communicate(timeout=timeout)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)
