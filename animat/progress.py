"""A one-line progress bar on stderr, shown only on a terminal (an episode hook)."""

from __future__ import annotations

import sys
import time

from animat.episode import CycleRecord, EpisodeInfo, Hook


class ProgressBar(Hook):
    """``LABEL [#####     ] done/total N cycles/s`` on stderr, redrawn every 1 %.

    Args:
        total: cycles expected.
        label: text before the bar.
        enabled: draw it (default: when stderr is a terminal).
    """

    def __init__(self, total: int, label: str, enabled: bool | None = None):
        self.total = max(1, total)
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else bool(enabled)
        self.next = 0
        self.t0 = time.perf_counter()

    def on_start(self, info: EpisodeInfo) -> None:
        self.t0 = time.perf_counter()

    def on_cycle(self, record: CycleRecord) -> None:
        if self.enabled:
            self.update(record.index + 1)

    def update(self, done: int, extra: str = "") -> None:
        """Redraw for ``done`` cycles (only every 1 % of the total)."""
        if not self.enabled or done < self.next:
            return
        self.next = done + max(1, self.total // 100)
        frac = done / self.total
        bar = "#" * int(30 * frac)
        rate = done / max(1e-9, time.perf_counter() - self.t0)
        sys.stderr.write(
            f"\r{self.label} [{bar:<30}] {done}/{self.total} {rate:,.0f} cycles/s {extra}"
        )
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()
