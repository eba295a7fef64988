"""The truth's clock: a fixed grid of instants from the timeline's start, each judged once, in order.

The truth task runs at a low priority beside the loop and its cycles start late under load. A
periodic task that skips the cycles it missed (runtime/tasks.py, right for a controller) made the
truth tick at 7 to 10 Hz on a busy machine instead of its nominal 12. The truth judges instants of
the true world, which the simulator can replay (the timeline is a function of time, the neck keeps
a history of 2.5 s), so a late cycle judges every instant of the grid that has passed since the
last one, stamped with its own instant, not with the time the computation ran. A cycle that finds
more than ``max_backlog`` instants due (the task starved for longer than that) judges the newest
ones and counts the others as ``skipped``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class TruthClock:
    """Instants ``origin_ns + k * period_ns`` (k >= 0) due at a time, none twice (``due``)."""

    period_ns: int
    max_backlog: int = 4
    skipped: int = 0
    _next_ns: int | None = None
    _origin_ns: int | None = None

    def __post_init__(self) -> None:
        if self.period_ns <= 0:
            raise ValueError(f"the truth's period must be positive, not {self.period_ns} ns")
        if self.max_backlog < 1:
            raise ValueError(f"max_backlog must be at least 1, not {self.max_backlog}")

    def due(self, now_ns: int, origin_ns: int) -> list[int]:
        """The grid's instants in ``(last judged, now_ns]``, oldest first (at most ``max_backlog``).

        The first call, and the first after the origin moves (the timeline started or resumed),
        judges the latest instant at or before ``now_ns`` only: nothing before it was asked for."""
        if now_ns < origin_ns:
            return []
        if self._next_ns is None or origin_ns != self._origin_ns:
            self._origin_ns = origin_ns
            self._next_ns = origin_ns + (now_ns - origin_ns) // self.period_ns * self.period_ns
        if now_ns < self._next_ns:
            return []
        n = (now_ns - self._next_ns) // self.period_ns + 1
        if n > self.max_backlog:
            self.skipped += n - self.max_backlog
            self._next_ns += (n - self.max_backlog) * self.period_ns
            n = self.max_backlog
        out = [self._next_ns + k * self.period_ns for k in range(n)]
        self._next_ns += n * self.period_ns
        return out
