"""Files that are never half-written: every write goes to a temporary name, then a rename.

A failed or interrupted write removes its temporary file; the target is either the old file
or the whole new one. :func:`check_writable` and :func:`check_folder` say, before any work,
when a file or folder cannot be written where the user asked.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from typing import Any


def write_atomic(path: str | os.PathLike, data: str | bytes) -> None:
    """Write ``data`` (text or bytes) to ``path`` through a temporary file and a rename.

    On any failure or interrupt the temporary file is removed and the exception raised
    again; ``path`` keeps its old content (or stays absent).
    """
    path = os.fspath(path)
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        if isinstance(data, bytes):
            with open(tmp, "wb") as fh:
                fh.write(data)
        else:
            with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def save_figure(fig: Any, path: str | os.PathLike, dpi: int = 110) -> None:
    """A matplotlib figure as a PNG, written atomically (rendered first, then one write)."""
    import io

    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=dpi)
    write_atomic(path, png.getvalue())


def write_json(path: str | os.PathLike, obj: Any, indent: int = 2) -> None:
    """``obj`` as indented JSON (one trailing newline), written atomically."""
    write_atomic(path, json.dumps(obj, indent=indent) + "\n")


def check_folder(folder: str | os.PathLike, hint: str) -> str:
    """Check that ``folder`` is a folder that takes new files, or can be created as one;
    returns its absolute path. Nothing is created (a probe file in the nearest existing
    folder is made and removed at once).

    Args:
        folder: the folder to check.
        hint: how to fix it, ending the message (e.g. "give --out another folder").

    Raises:
        ValueError: naming the file in the way, or the folder that refuses new files.
    """
    folder = os.path.abspath(os.fspath(folder))
    existing = folder
    while not os.path.exists(existing):
        parent = os.path.dirname(existing)
        if parent == existing:
            break
        existing = parent
    if not os.path.isdir(existing):
        what = "is a file" if existing == folder else f"cannot be made: {existing} is a file"
        raise ValueError(f"{folder} {what}, not a folder; {hint}")
    from animat.interrupts import deferred

    with deferred():  # the probe never stays behind, not even after a Ctrl-C
        try:
            fd, probe = tempfile.mkstemp(prefix=".animat-probe-", dir=existing)
        except OSError as exc:
            raise ValueError(
                f"cannot write to {existing} ({exc.strerror or exc}); {hint}"
            ) from None
        os.close(fd)
        os.remove(probe)
    return folder


def check_writable(path: str | os.PathLike, hint: str) -> str:
    """Check that the file ``path`` can be written (its folder exists or can be made and
    takes new files; ``path`` is not a folder); returns its absolute path.

    Raises:
        ValueError: naming the problem and ending with ``hint``.
    """
    path = os.path.abspath(os.fspath(path))
    if os.path.isdir(path):
        raise ValueError(f"{path} is a folder, not a file; {hint}")
    check_folder(os.path.dirname(path), hint)
    return path
