"""The MJCF files shipped with animat, and the one resolver that finds them.

``read_model("rob1")`` / ``read_model("rob2")`` / ``read_model("arena")`` or a path to an
``.xml`` file returns the resolved path; a missing file raises :class:`ModelError` that says
what to pass instead (like dm_control's ``suite.common.read_model``).
"""

from __future__ import annotations

import os

MODELS_DIR = os.path.dirname(os.path.abspath(__file__))
BUILTIN = ("rob1", "rob2", "rob2h", "arena", "rob1_diff", "rob2_diff", "rob2h_diff")


class ModelError(ValueError):
    """An MJCF model is missing, malformed or lacks a required named element."""


def model_path(name: str) -> str:
    """Resolve a built-in model name or an MJCF file path to an existing file path."""
    if name in BUILTIN:
        return os.path.join(MODELS_DIR, f"{name}.xml")
    path = os.path.abspath(os.path.expanduser(name))
    if not os.path.isfile(path):
        raise ModelError(
            f"MJCF file not found: {name} (use robot.model=rob1, rob2, rob2h or a path to an "
            ".xml file)"
        )
    return path
