"""``episode.csv``: one row per cycle, written by a hook and read back by :func:`read_episode`.

Columns: ``cycle, robot_x, robot_y, motor, correct, reward, behaviour``, then
``NAME_x, NAME_y, dist_NAME`` for every source and ``msg_MODALITY`` (bit strings) for every
message of the observation. Positions and messages are those at the end of the cycle;
positions and distances have 4 decimals, the reward ``%g``. The same preset, config and
seed give a byte-identical file.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

from animat.episode import CycleRecord, EpisodeInfo, Hook
from animat.files import write_atomic
from contract import message_text

BASE_COLUMNS = ("cycle", "robot_x", "robot_y", "motor", "correct", "reward", "behaviour")


def columns(sources: Sequence[str], message_names: Sequence[str]) -> list[str]:
    """The header of an episode with these sources and messages."""
    cols = list(BASE_COLUMNS)
    for name in sources:
        cols += [f"{name}_x", f"{name}_y", f"dist_{name}"]
    cols += [f"msg_{m}" for m in message_names]
    return cols


class EpisodeCsv(Hook):
    """The hook that writes ``episode.csv`` (rows kept in memory, written at :meth:`close`).

    Args:
        path: the file to write (atomically, also after an interruption).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self.lines: list[str] = []

    def on_start(self, info: EpisodeInfo) -> None:
        self.sources = info.sources
        self.names = info.message_names
        self.widths = info.widths
        self.lines = [",".join(columns(self.sources, self.names))]

    def on_cycle(self, record: CycleRecord) -> None:
        j, scene = record.judgement, record.scene
        rx, ry = scene.robot_after
        parts = [
            f"{record.cycle},{rx:.4f},{ry:.4f},{record.decision.motor:04b},{int(j.correct)},"
            f"{j.reward:g},{j.behaviour}"
        ]
        after = scene.sources_after
        for s in self.sources:
            sx, sy = after[s]
            parts.append(f"{sx:.4f},{sy:.4f},{math.hypot(sx - rx, sy - ry):.4f}")
        msgs, widths = record.obs.messages, self.widths
        parts.append(",".join(message_text(msgs[m], widths[m]) for m in self.names))
        self.lines.append(",".join(parts))

    def close(self) -> None:
        if self.lines:
            os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
            write_atomic(self.path, "\n".join(self.lines) + "\n")


@dataclass(frozen=True)
class Row:
    """One parsed row of ``episode.csv``."""

    cycle: int
    robot: tuple[float, float]
    motor: int
    correct: bool
    reward: float
    behaviour: str
    sources: dict[str, tuple[float, float]]
    messages: dict[str, int]


@dataclass(frozen=True)
class Episode:
    """A whole ``episode.csv``: its sources, message modalities and widths, and its rows."""

    sources: tuple[str, ...]
    message_names: tuple[str, ...]
    widths: dict[str, int]
    rows: list[Row]


def read_episode(path: str | os.PathLike) -> Episode:
    """Parse an ``episode.csv`` written by :class:`EpisodeCsv`.

    Raises:
        FileNotFoundError: when the file is missing.
        ValueError: naming the line that is malformed, or when it has no header.
    """
    path = os.fspath(path)
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise ValueError(
                f"{path} is empty; it must have the columns animat run writes"
            ) from None
        lines = list(reader)
    names = tuple(c[4:] for c in header if c.startswith("msg_"))
    sources = tuple(c[5:] for c in header if c.startswith("dist_"))
    need = columns(sources, names)
    if header != need:
        raise ValueError(f"{path}: unexpected header {header[:8]}...; expected {need[:8]}...")
    col = {c: i for i, c in enumerate(header)}
    widths = {m: len(lines[0][col[f"msg_{m}"]]) for m in names} if lines else {}
    rows = []
    for lineno, cells in enumerate(lines, start=2):
        try:
            if len(cells) != len(header):
                raise ValueError(f"{len(cells)} cells for {len(header)} columns")
            rows.append(
                Row(
                    cycle=int(cells[0]),
                    robot=(float(cells[1]), float(cells[2])),
                    motor=int(cells[3], 2),
                    correct=cells[4] == "1",
                    reward=float(cells[5]),
                    behaviour=cells[6],
                    sources={
                        s: (float(cells[col[f"{s}_x"]]), float(cells[col[f"{s}_y"]]))
                        for s in sources
                    },
                    messages={m: int(cells[col[f"msg_{m}"]], 2) for m in names},
                )
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"{path} line {lineno} is malformed ({exc}); it must have the columns "
                "animat run writes"
            ) from None
    return Episode(sources, names, widths, rows)
