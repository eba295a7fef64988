"""The one timing helper of every benchmark: timed calls, interleaved medians, percentiles, goals.

Benchmarks on a shared 2-core machine compare things side by side in one run: ``interleaved_ms``
runs the candidates in turn within each repeat, so that they all see the same load, and a ratio
of two of its medians means something even when the absolute times drift. Each benchmark states
its goals as ``Goal`` values; ``goal_cells`` gives the two columns (goal, meets) that every table
prints and every ``--json`` row carries (``goal``, ``meets_goal``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from shared_attention.runtime.cli_args import JsonOut


def times_ms(fn: Callable[[], object], n: int, warm: int = 1) -> list[float]:
    """Wall time (ms) of ``n`` sequential calls of ``fn``, after ``warm`` untimed ones."""
    for _ in range(warm):
        fn()
    out = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - t0) / 1e6)
    return out


def interleaved_ms(
    fns: Sequence[Callable[[], object]], repeat: int, warm: int = 1, clock: Callable[[], int] = time.perf_counter_ns
) -> list[list[float]]:
    """Times (ms) of each function, run in turn within each of ``repeat`` rounds: wall time, or
    ``clock=time.thread_time_ns`` for this thread's CPU time (what a loaded machine does not
    stretch: preemption by other jobs is left out)."""
    for _ in range(warm):
        for fn in fns:
            fn()
    out: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for fn, ts in zip(fns, out, strict=True):
            t0 = clock()
            fn()
            ts.append((clock() - t0) / 1e6)
    return out


def interleaved_medians_ms(
    fns: Sequence[Callable[[], object]], repeat: int, warm: int = 1, clock: Callable[[], int] = time.perf_counter_ns
) -> list[float]:
    """The median of each function's times from ``interleaved_ms``."""
    return [float(np.median(ts)) for ts in interleaved_ms(fns, repeat, warm, clock)]


def percentile(values: Sequence[float], q: float) -> float | None:
    """The ``q``-th percentile (0..100), None for no values."""
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else None


def median(values: Sequence[float]) -> float | None:
    return percentile(values, 50.0)


@dataclass(frozen=True)
class Goal:
    """A budget for one figure: ``value <= limit`` (``at_most``) or ``value >= limit``."""

    limit: float
    at_most: bool = True
    unit: str = ""

    def text(self) -> str:
        return f"{'<=' if self.at_most else '>='} {self.limit:g}{self.unit}"

    def met(self, value: float | None) -> bool | None:
        if value is None:
            return None
        return value <= self.limit if self.at_most else value >= self.limit


def goal_cells(goal: Goal | None, value: float | None) -> tuple[str, str]:
    """The (goal, meets) columns of a table row: ``("<= 2x", "yes")``, ``("-", "-")`` without a goal."""
    if goal is None:
        return "-", "-"
    met = goal.met(value)
    return goal.text(), "-" if met is None else ("yes" if met else "NO")


def goal_fields(goal: Goal | None, value: float | None) -> dict:
    """The ``goal`` and ``meets_goal`` keys of a JSON row."""
    return {"goal": goal.text() if goal else None, "meets_goal": goal.met(value) if goal else None}


def write_json_rows(rows: Sequence[dict], dest: str) -> None:
    """The rows of a ``--json FILE`` run as one JSON list: to stdout for ``-``, else to the file
    ``dest`` (numpy scalars as plain numbers, anything else JSON cannot say as its text)."""
    JsonOut(dest).write(list(rows))


def _plain(v: object) -> object:
    return v.item() if isinstance(v, np.generic) else str(v)
