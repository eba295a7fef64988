"""Execution tasks: periodic loops with measured period, jitter and overruns (optionally idle
between inputs); input-triggered tasks; periodic tasks locked to their inputs; free-running loops.
A body that raises is counted and logged, and the task goes on."""

from __future__ import annotations

import ctypes
import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from shared_attention.interfaces.messages import TaskStats
from shared_attention.runtime.priority import raise_thread_niceness
from shared_attention.runtime.ratelimit import RateLimitedLog

_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def name_os_thread(name: str) -> None:
    """Give the calling thread ``name`` in the OS too (top -H, /proc/PID/task/TID/comm; 15 bytes)."""
    if _libc is not None:
        _libc.prctl(15, name.encode()[:15])  # PR_SET_NAME


@dataclass
class TaskTimer:
    """Running statistics of a task's start-to-start period and execution time (wall seconds)."""

    nominal_s: float
    cycles: int = 0
    overruns: int = 0
    errors: int = 0
    max_exec_s: float = 0.0
    _last_start: float | None = None
    _n: int = 0
    _mean: float = 0.0
    _m2: float = 0.0
    periods: list[float] = field(default_factory=list)
    keep_periods: int = 0

    def started(self, t: float) -> None:
        if self._last_start is not None:
            dt = t - self._last_start
            self._n += 1
            delta = dt - self._mean
            self._mean += delta / self._n
            self._m2 += delta * (dt - self._mean)
            if self.keep_periods:
                self.periods.append(dt)
                if len(self.periods) > self.keep_periods:
                    del self.periods[: len(self.periods) - self.keep_periods]
        self._last_start = t
        self.cycles += 1

    def finished(self, exec_s: float) -> None:
        self.max_exec_s = max(self.max_exec_s, exec_s)

    def rested(self) -> None:
        """The task slept past its period on purpose (idle): that gap is no period of its own."""
        self._last_start = None

    @property
    def mean_period_s(self) -> float:
        return self._mean

    @property
    def jitter_s(self) -> float:
        return math.sqrt(self._m2 / self._n) if self._n > 1 else 0.0

    def stats(self, name: str) -> TaskStats:
        return TaskStats(
            name=name,
            period_s=self.nominal_s,
            cycles=self.cycles,
            mean_period_s=self.mean_period_s,
            jitter_s=self.jitter_s,
            max_exec_s=self.max_exec_s,
            overruns=self.overruns,
        )


class Task:
    """A thread that runs ``body``: every ``period_s`` (wall), when ``wake()`` is called, or once.

    Periodic *and* triggered: each cycle starts on a trigger, the first ``wake()`` once a period
    has passed, so that the newest input is fresh when the cycle reads it (a 30 Hz task fed at
    120 Hz reads it ~0 ms old instead of 0-8 ms); without triggers for a period, it runs anyway.
    With ``due``, the first trigger that ``due()`` accepts, however soon: the component picks its
    inputs by their own stamps (GEO's head-pose slots, one cycle a slot and person), so a replay
    picks the same ones, and several persons' cycles may come a fraction of a period apart.

    Periodic with ``idle``: after each cycle ``idle()`` says how long (wall s) there is nothing to
    do; the task then sleeps that long or until ``wake()`` (an input, a service call), and runs
    every period again from there. None (or no longer than a period): the next period, as usual."""

    def __init__(
        self,
        name: str,
        body: Callable[[], None],
        stopping: threading.Event,
        log: RateLimitedLog,
        period_s: float | None = None,
        triggered: bool = False,
        niceness: int = 0,
        due: Callable[[], bool] | None = None,
        idle: Callable[[], float | None] | None = None,
    ):
        self.name, self.body, self.stopping, self.log = name, body, stopping, log
        self.period_s, self.triggered, self.niceness = period_s, triggered, niceness
        self.due = due  # periodic and triggered: whether a trigger is the one to start a cycle on
        self.idle = idle  # periodic: after a cycle, how long to sleep until a wake() (None: a period)
        self.timer = TaskTimer(period_s or 0.0)
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"task-{name}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def wake(self) -> None:
        self._wake.set()

    def news(self) -> None:
        """A trigger port's news: wake the task only when it opens a cycle (``due``, checked here in
        the port's thread), not for every message only to find it is not due yet (GEO: 120 head
        poses a second a person, 30 cycles)."""
        try:
            if self.due is not None and not self.due():
                return
        except Exception as e:  # a failing due counts as an error and wakes the task, which asks again
            self.timer.errors += 1
            self.log.exception(f"task {self.name} due", e)
        self._wake.set()

    def join(self, timeout: float) -> None:
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def _call(self) -> None:
        t0 = time.perf_counter()
        self.timer.started(t0)
        try:
            self.body()
        except Exception as e:  # a failing codel never kills the component
            self.timer.errors += 1
            self.log.exception(f"task {self.name}", e)
        self.timer.finished(time.perf_counter() - t0)

    def _run(self) -> None:
        name_os_thread(f"task-{self.name}")
        if self.niceness:
            raise_thread_niceness(self.niceness)
        if self.period_s and self.triggered:
            self._run_locked(self.period_s)
        elif self.period_s:
            self._run_periodic(self.period_s)
        elif self.triggered:
            while not self.stopping.is_set():
                if self._wake.wait(0.1):
                    self._wake.clear()
                    if not self.stopping.is_set():
                        self._call()
        else:
            self._call()

    def _rest_s(self) -> float | None:
        """``idle()``'s answer; a failing ``idle`` counts as an error and means: no rest."""
        try:
            return self.idle()
        except Exception as e:
            self.timer.errors += 1
            self.log.exception(f"task {self.name} idle", e)
            return None

    def _run_periodic(self, period: float) -> None:
        next_t = time.perf_counter()
        while not self.stopping.is_set():
            if self.idle is not None:
                self._wake.clear()  # a wake() from here on is news for the rest below
            self._call()
            rest_s = self._rest_s() if self.idle is not None else None
            if rest_s is not None and rest_s > period:
                if self._wake.wait(rest_s) and self.stopping.is_set():
                    break
                self.timer.rested()
                next_t = time.perf_counter()
                continue
            next_t += period
            now = time.perf_counter()
            if now > next_t:
                self.timer.overruns += 1
                next_t = now  # skip missed cycles rather than bursting to catch up
            elif self.stopping.wait(next_t - now):
                break

    def _run_locked(self, period: float) -> None:
        last = time.perf_counter() - period
        while not self.stopping.is_set():
            # with due, the stamps decide (one cycle a slot and person): cycles may come an eighth
            # of a period apart (four persons' interleaved slots), never back to back in a spin
            early = period * 7.0 / 8.0 if self.due is not None else 0.0
            if self.stopping.wait(max(0.0, last + period - early - time.perf_counter())):
                break
            self._wake.clear()  # triggers of the wait are old news: wait for a fresh one,
            deadline = time.perf_counter() + period  # or run after a period of silence (stale
            # inputs are news too); with due, an input that came during the wait and opens the
            # cycle is not old news: waiting for the next one would only age it (a frame period)
            ready = self.due is not None and self.due()
            while not ready and self._wake.wait(max(0.0, deadline - time.perf_counter())):
                if self.stopping.is_set() or self.due is None or self.due():
                    break
                self._wake.clear()
            if self.stopping.is_set():
                break
            last = time.perf_counter()
            self._call()
            if time.perf_counter() - last > period:
                self.timer.overruns += 1
