"""runtime.tasks.Task with ``idle``: periodic while there is work, asleep until ``wake()`` when not."""

from __future__ import annotations

import logging
import threading
import time

from shared_attention.runtime.ratelimit import RateLimitedLog
from shared_attention.runtime.tasks import Task

from tests.waiting import wait_until

LOG = RateLimitedLog(logging.getLogger("test_task_idle"))


class Body:
    """Counts its cycles; ``busy`` cycles to go before it says it may rest."""

    def __init__(self, rest_s: float | None) -> None:
        self.cycles, self.busy, self.rest_s = 0, 0, rest_s
        self.starts: list[float] = []

    def __call__(self) -> None:
        self.cycles += 1
        self.starts.append(time.perf_counter())
        self.busy = max(0, self.busy - 1)

    def idle(self) -> float | None:
        return None if self.busy else self.rest_s


def run(body: Body, idle=None) -> tuple[Task, threading.Event]:
    stopping = threading.Event()
    task = Task("t", body, stopping, LOG, period_s=0.01, idle=idle or body.idle)
    task.start()
    return task, stopping


def test_a_resting_task_sleeps_until_woken_then_runs_at_its_period_while_busy() -> None:
    body = Body(rest_s=5.0)
    task, stopping = run(body)
    try:
        wait_until(lambda: body.cycles >= 1, 2.0, "the first cycle")
        time.sleep(0.3)
        assert body.cycles == 1  # resting: 30 periods passed without a cycle
        body.busy = 20
        t_wake = time.perf_counter()
        task.wake()
        wait_until(lambda: body.cycles >= 21, 3.0, "20 busy cycles after the wake")
        assert body.starts[1] - t_wake < 0.1  # the wake starts a cycle at once, not after the rest
        busy = body.starts[2:21]
        assert 0.008 < (busy[-1] - busy[0]) / (len(busy) - 1) < 0.03  # the period while busy
        n = body.cycles
        time.sleep(0.3)
        assert body.cycles <= n + 1  # resting again
        assert task.timer.mean_period_s < 0.05  # the rests are no periods of the task's statistics
    finally:
        stopping.set()
        task.join(2.0)
    assert not task._thread.is_alive()


def test_a_rest_wakes_on_its_timeout_and_join_ends_it() -> None:
    body = Body(rest_s=0.1)
    task, stopping = run(body)
    try:
        time.sleep(0.55)
        assert 3 <= body.cycles <= 8  # ~every 0.1 s, not every 10 ms
    finally:
        stopping.set()
        t0 = time.perf_counter()
        task.join(2.0)
    assert time.perf_counter() - t0 < 0.5 and not task._thread.is_alive()


def test_no_rest_and_a_failing_idle_keep_the_period() -> None:
    for idle in (lambda: None, lambda: 0.005, lambda: 1 / 0):
        body = Body(rest_s=None)
        task, stopping = run(body, idle)
        try:
            time.sleep(0.3)
        finally:
            stopping.set()
            task.join(2.0)
        assert body.cycles >= 12, (idle, body.cycles)  # 30 periods; a loaded machine loses some
    assert task.timer.errors == body.cycles  # each failing idle() is counted
