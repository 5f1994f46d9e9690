"""``episode.csv``: one row per cycle, written by a hook and read back by :func:`read_episode`.

Columns: ``cycle, robot_x, robot_y, motor, correct, reward, behaviour``, then
``NAME_x, NAME_y, dist_NAME`` for every source and ``msg_MODALITY`` (bit strings) for every
message of the observation. Positions and messages are those at the end of the cycle;
positions and distances have 4 decimals, the reward ``%g``. The same preset, config and
seed give a byte-identical file.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

from animat.episode import CycleRecord, EpisodeInfo, Hook
from animat.files import write_atomic
from contract import message_text
from sim2real.packing import read_regular_file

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

    def outputs(self) -> list[str]:
        """The episode file, once :meth:`close` has written it."""
        return [self.path] if os.path.isfile(self.path) else []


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


#: Largest absolute position or distance (m) a row may hold: far beyond any arena.
MAX_COORDINATE = 1e6
#: Widest message a row may hold (bits; the widest modality has 6, a monolithic input 20).
MAX_MESSAGE_BITS = 62
_BITS = frozenset("01")


def read_text(path: str | os.PathLike, what: str) -> str:
    """A regular file's text (UTF-8), refusing a folder, FIFO or device before reading
    (:func:`sim2real.packing.read_regular_file`; ``what`` names the file in errors).

    Raises:
        FileNotFoundError: No such file (the message names it).
        PermissionError: It cannot be read.
        ValueError: It is not a regular UTF-8 file, or reading it fails.
    """
    data = read_regular_file(path, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{os.fspath(path)} is not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None


def _number(text: str, what: str) -> float:
    v = float(text)
    if not math.isfinite(v) or abs(v) > MAX_COORDINATE:
        raise ValueError(f"{what} {text!r} is not a finite number within +-{MAX_COORDINATE:g}")
    return v


def _bits(text: str, width: int, what: str) -> int:
    if len(text) != width or not _BITS.issuperset(text):
        raise ValueError(f"{what} {text[:20]!r} is not a {width}-bit string of 0 and 1")
    return int(text, 2)


def read_episode(path: str | os.PathLike) -> Episode:
    """Parse an ``episode.csv`` written by :class:`EpisodeCsv`.

    Every cell is checked: cycles are whole numbers, positions, distances and rewards finite
    numbers (within :data:`MAX_COORDINATE`), the motor a 4-bit string and every message a
    bit string of its column's width (the first row's, at most :data:`MAX_MESSAGE_BITS`).

    Raises:
        FileNotFoundError: when the file is missing.
        ValueError: naming the line that is malformed, when it has no header, or when the
            file is not a regular UTF-8 file.
    """
    path = os.fspath(path)
    text = read_text(path, "episode")
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        try:
            header = next(reader)
        except StopIteration:
            raise ValueError(
                f"{path} is empty; it must have the columns animat run writes"
            ) from None
        lines = list(reader)
    except csv.Error as exc:
        raise ValueError(
            f"{path} line {reader.line_num} is not a CSV row animat run writes ({exc})"
        ) from None
    names = tuple(c[4:] for c in header if c.startswith("msg_"))
    sources = tuple(c[5:] for c in header if c.startswith("dist_"))
    need = columns(sources, names)
    if header != need:
        raise ValueError(f"{path}: unexpected header {header[:8]}...; expected {need[:8]}...")
    col = {c: i for i, c in enumerate(header)}
    widths: dict[str, int] = {}
    if lines:
        first = lines[0]
        for m in names:
            k = col[f"msg_{m}"]
            w = len(first[k]) if k < len(first) else 0
            if not 1 <= w <= MAX_MESSAGE_BITS:
                raise ValueError(
                    f"{path} line 2: msg_{m} must be a bit string of 1..{MAX_MESSAGE_BITS} "
                    "bits; it must have the columns animat run writes"
                )
            widths[m] = w
    rows = []
    for lineno, cells in enumerate(lines, start=2):
        try:
            if len(cells) != len(header):
                raise ValueError(f"{len(cells)} cells for {len(header)} columns")
            if not (cells[0].isascii() and cells[0].isdigit() and len(cells[0]) <= 15):
                raise ValueError(f"cycle {cells[0][:20]!r} is not a whole number")
            rows.append(
                Row(
                    cycle=int(cells[0]),
                    robot=(_number(cells[1], "robot_x"), _number(cells[2], "robot_y")),
                    motor=_bits(cells[3], 4, "motor"),
                    correct=cells[4] == "1",
                    reward=_number(cells[5], "reward"),
                    behaviour=cells[6],
                    sources={
                        s: (
                            _number(cells[col[f"{s}_x"]], f"{s}_x"),
                            _number(cells[col[f"{s}_y"]], f"{s}_y"),
                        )
                        for s in sources
                    },
                    messages={
                        m: _bits(cells[col[f"msg_{m}"]], widths[m], f"msg_{m}") for m in names
                    },
                )
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"{path} line {lineno} is malformed ({exc}); it must have the columns "
                "animat run writes"
            ) from None
    return Episode(sources, names, widths, rows)
