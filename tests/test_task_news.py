"""runtime.tasks.Task.news: a trigger port's message wakes a task with ``due`` only when it opens a
cycle; a failing ``due`` wakes it and counts an error."""

from __future__ import annotations

import logging
import threading

from shared_attention.runtime.ratelimit import RateLimitedLog
from shared_attention.runtime.tasks import Task

LOG = RateLimitedLog(logging.getLogger("test_task_news"))


def _task(due) -> Task:
    return Task("t", lambda: None, threading.Event(), LOG, period_s=0.01, triggered=True, due=due)


def test_news_wakes_only_when_due():
    state = {"due": False}
    task = _task(lambda: state["due"])
    task.news()
    assert not task._wake.is_set()
    state["due"] = True
    task.news()
    assert task._wake.is_set()


def test_news_without_due_always_wakes_and_a_failing_due_wakes_with_an_error():
    task = _task(None)
    task.news()
    assert task._wake.is_set()

    def broken() -> bool:
        raise RuntimeError("boom")

    task = _task(broken)
    task.news()
    assert task._wake.is_set() and task.timer.errors == 1
