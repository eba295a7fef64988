"""Work done alongside a call that releases the GIL: GEO's silhouettes while llvmpipe rasterises.

A segmentation render spends about 40 % of its time rasterising and reading back inside one
``glReadPixels``, with Python's GIL released and the second core free. A ``Job`` is prepared
before the render, started by the render just before that call (``start``), run by the process's
one helper thread, and collected after (``result``); a job never started runs in the caller. The
helper is woken at the read-back, not before: started earlier, it holds the GIL whenever the
render's draw calls return from the GL, and the render waits for all of it (measured: 1.6-2.1x
one render against 1.2-1.7x).

Whether it pays depends on the machine: the helper runs slower beside the rasteriser than alone,
and the hand-over costs tens of microseconds, so a short render (160x120) or a second core taken
by another process can make it a loss. ``Chooser`` measures both ways per kind of call and keeps
the faster, trying the other one again now and then.

The helper has the niceness of the thread that made it (Linux niceness is per thread and
inherited, docs/ARCHITECTURE.md): a job started from a thread of another niceness runs in its
caller, so that GEO's ``place`` task (+10) neither waits behind nor borrows the priority of the
assessment's helper. GEO makes the helper at set-up, from its main thread (``start_helper``).
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

T = TypeVar("T")

_QUEUE: queue.SimpleQueue[Job] = queue.SimpleQueue()
_HELPER: threading.Thread | None = None
_HELPER_NICE = 0  # the helper's niceness: its maker's
_HELPER_LOCK = threading.Lock()


class Job(Generic[T]):
    """One call of ``fn``, in the helper thread once started, else in the caller of ``result``."""

    def __init__(self, fn: Callable[[], T]) -> None:
        self._fn = fn
        self._started = False
        self._done = threading.Event()
        self._value: T | None = None
        self._error: BaseException | None = None

    def start(self) -> None:
        """Hand the job to the helper thread (once; later calls do nothing); from a thread whose
        niceness is not the helper's, nothing: the job then runs in the caller of ``result``."""
        if self._started or start_helper() != _niceness():
            return
        self._started = True
        _QUEUE.put(self)

    def result(self) -> T:
        """The job's value (its exception raised here): waits for the helper, or runs it now."""
        if not self._started:
            self._started = True
            self._run()
        self._done.wait()
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]

    def _run(self) -> None:
        try:
            self._value = self._fn()
        except BaseException as e:  # noqa: BLE001 - handed to the caller of result()
            self._error = e
        finally:
            self._done.set()


def start_helper() -> int:
    """Make the process's helper thread if there is none (from this thread: its niceness); the
    helper's niceness."""
    global _HELPER, _HELPER_NICE
    if _HELPER is None:
        with _HELPER_LOCK:
            if _HELPER is None:
                _HELPER_NICE = _niceness()
                _HELPER = threading.Thread(target=_serve, name="geo-alongside", daemon=True)
                _HELPER.start()
    return _HELPER_NICE


def _niceness() -> int:
    """The calling thread's niceness (Linux: ``PRIO_PROCESS`` 0 is the calling thread)."""
    try:
        return os.getpriority(os.PRIO_PROCESS, 0)
    except OSError:
        return 0


def _serve() -> None:
    while True:
        _QUEUE.get()._run()


class Chooser:
    """Whether to run a kind of job alongside (``key``: e.g. a view's name and size): the mean wall
    time of each way, an exponential average over the last calls of that way, each way tried
    ``warm`` times first and the slower one again every ``explore`` calls."""

    def __init__(self, explore: int = 16, warm: int = 3, weight: float = 0.2) -> None:
        self.explore, self.warm, self.weight = explore, warm, weight
        self._means: dict[Hashable, list[float | None]] = {}  # key -> [inline, alongside] seconds
        self._counts: dict[Hashable, list[int]] = {}
        self._lock = threading.Lock()

    def alongside(self, key: Hashable) -> bool:
        """Run the next call of ``key`` alongside?"""
        with self._lock:
            n = self._counts.setdefault(key, [0, 0])
            if min(n) < self.warm:
                return n[1] < n[0]  # alternate: inline first
            inline, along = self._means[key]
            faster = along < inline  # type: ignore[operator]
            return faster != (sum(n) % self.explore == 0)

    def record(self, key: Hashable, alongside: bool, seconds: float) -> None:
        """The wall time of a call of ``key`` made that way."""
        with self._lock:
            means = self._means.setdefault(key, [None, None])
            self._counts.setdefault(key, [0, 0])[int(alongside)] += 1
            m = means[int(alongside)]
            means[int(alongside)] = seconds if m is None else m + self.weight * (seconds - m)

    def means(self, key: Hashable) -> tuple[float | None, float | None]:
        """The mean seconds (inline, alongside) of ``key`` so far (None: never made that way)."""
        with self._lock:
            inline, along = self._means.get(key, (None, None))
            return inline, along
