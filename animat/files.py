"""Files that are never half-written: every write goes to a temporary name, then a rename."""

from __future__ import annotations

import json
import os
from typing import Any


def write_atomic(path: str | os.PathLike, data: str | bytes) -> None:
    """Write ``data`` (text or bytes) to ``path`` through a temporary file and a rename."""
    path = os.fspath(path)
    tmp = f"{path}.tmp{os.getpid()}"
    if isinstance(data, bytes):
        with open(tmp, "wb") as fh:
            fh.write(data)
    else:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(data)
    os.replace(tmp, path)


def write_json(path: str | os.PathLike, obj: Any, indent: int = 2) -> None:
    """``obj`` as indented JSON (one trailing newline), written atomically."""
    write_atomic(path, json.dumps(obj, indent=indent) + "\n")
