"""The disk guard: will the recording fill the disk, and when to stop it (never the loop).

At the launch's start and every ``CHECK_S`` the launcher compares the free space of the run's
file system with the recording's rate (measured from the bytes the run holds; the budget,
``BUDGET_BYTES_S``, until there is a measurement): fewer than ``WARN_S`` left warns, fewer than
``STOP_S`` writes the STOP file that makes every component stop recording (runtime/recording.py).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from shared_attention.runtime.recording import STOP_FILE, recording_bytes

BUDGET_BYTES_S = 0.5e6
CHECK_S = 60.0
WARN_S = 30 * 60.0
STOP_S = 2 * 60.0


def verdict(free_bytes: int, rate_bytes_s: float) -> tuple[str, float]:
    """("ok" | "warn" | "stop", seconds of recording left at ``rate_bytes_s``)."""
    left_s = free_bytes / rate_bytes_s if rate_bytes_s > 0 else float("inf")
    return ("stop" if left_s < STOP_S else "warn" if left_s < WARN_S else "ok"), left_s


@dataclass
class DiskCheck:
    state: str
    free_bytes: int
    rate_bytes_s: float
    left_s: float


class DiskGuard:
    """``check(t_s)`` once a minute; ``free`` is ``shutil.disk_usage``'s free space (a test gives its own)."""

    def __init__(
        self, run_dir: Path, free: Callable[[Path], int] | None = None, budget_bytes_s: float = BUDGET_BYTES_S
    ):
        self.run_dir = Path(run_dir)
        self.free = free or (lambda p: shutil.disk_usage(p).free)
        self.budget = budget_bytes_s
        self.stopped = False
        self._t0: float | None = None
        self._bytes0 = 0

    def rate(self, t_s: float) -> float:
        """Bytes per second the recording grew since the first check (the budget before that)."""
        b = recording_bytes(self.run_dir)
        if self._t0 is None:
            self._t0, self._bytes0 = t_s, b
        dt = t_s - self._t0
        return (b - self._bytes0) / dt if dt >= 10.0 and b > self._bytes0 else self.budget

    def check(self, t_s: float) -> DiskCheck:
        rate = self.rate(t_s)
        free = int(self.free(self.run_dir))
        state, left_s = verdict(free, rate)
        if state == "stop" and not self.stopped:
            stop = self.run_dir / "rrd" / STOP_FILE
            stop.parent.mkdir(parents=True, exist_ok=True)
            stop.write_text(f"free {free} bytes, recording {rate:.0f} B/s: {left_s:.0f} s left\n")
            self.stopped = True
        return DiskCheck("stopped" if self.stopped else state, free, rate, left_s)
