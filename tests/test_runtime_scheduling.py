"""Task scheduling: niceness per task (GenoM's task priority), periodic tasks locked to their
triggers, and renicing whole processes (warm spares)."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time

import pytest
from shared_attention.interfaces.declaration import Task as TaskDecl
from shared_attention.runtime.priority import can_raise_priority, set_niceness
from shared_attention.runtime.ratelimit import RateLimitedLog
from shared_attention.runtime.tasks import Task


def _log() -> RateLimitedLog:
    return RateLimitedLog(logging.getLogger("test"))


def _thread_niceness(pid: int) -> list[int]:
    out = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/stat") as f:
            out.append(int(f.read().rsplit(")", 1)[1].split()[16]))
    return out


def test_a_task_runs_at_its_niceness_and_the_process_keeps_its_own():
    stopping = threading.Event()
    seen: list[int] = []

    def body() -> None:
        seen.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))

    base = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    t = Task("low", body, stopping, _log(), niceness=7)
    t.start()
    t.join(5.0)
    assert seen == [min(19, base + 7)]
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == base


def test_task_niceness_is_checked_in_the_declaration():
    with pytest.raises(ValueError, match="niceness -1 is outside 0..19"):
        TaskDecl("t", 0.1, niceness=-1)


def test_a_periodic_triggered_task_waits_for_a_fresh_trigger():
    """Each cycle starts on the first trigger after a period: with triggers coming a
    quarter period late, every cycle starts after its trigger, where a periodic task would not
    have waited."""
    stopping = threading.Event()
    starts: list[float] = []
    started = threading.Event()

    def body() -> None:
        starts.append(time.perf_counter())
        started.set()

    t = Task("locked", body, stopping, _log(), period_s=0.2, triggered=True)
    t.start()
    wakes = []
    try:
        for _ in range(4):
            assert started.wait(3.0)
            started.clear()
            time.sleep(0.25)  # a plain 0.2 s task would have run by now; silence runs it at >= 0.3 s
            wakes.append(time.perf_counter())
            t.wake()
        assert started.wait(3.0)
    finally:
        stopping.set()
        t.join(2.0)
    for w, s in zip(wakes, starts[1:], strict=False):
        assert s >= w, "a cycle started before its trigger"


def test_a_due_input_that_came_during_the_cycle_starts_the_next_at_once():
    """With ``due`` (GEO's head-pose slots), an input that opens the next cycle while the body still
    runs starts that cycle as soon as half a period has passed, not at the next trigger: waiting
    for it would age the input by a frame period for nothing."""
    stopping = threading.Event()
    starts: list[float] = []
    pending = threading.Event()

    def body() -> None:
        starts.append(time.perf_counter())
        pending.clear()
        if len(starts) == 1:
            pending.set()  # the next cycle's input arrives while this one runs
            t.wake()
            time.sleep(0.15)

    t = Task("due", body, stopping, _log(), period_s=0.2, triggered=True, due=pending.is_set)
    t.start()
    try:
        deadline = time.perf_counter() + 3.0
        while len(starts) < 2 and time.perf_counter() < deadline:
            time.sleep(0.01)
    finally:
        stopping.set()
        t.join(2.0)
    assert len(starts) >= 2
    # half a period after the first start (0.1 s), the body still ran: the second starts when it ends
    assert starts[1] - starts[0] < 0.15 + 0.08, starts  # no trigger came after it: it did not wait for one


def test_a_periodic_triggered_task_still_runs_when_its_triggers_stop():
    """Silence is news too (a stale head pose must be reported): without triggers the task runs
    about every other period."""
    stopping = threading.Event()
    starts: list[float] = []
    t = Task("silent", lambda: starts.append(time.perf_counter()), stopping, _log(), period_s=0.05, triggered=True)
    t.start()
    time.sleep(0.6)
    stopping.set()
    t.join(2.0)
    assert 3 <= len(starts) <= 15


@pytest.mark.system
def test_set_niceness_renices_every_thread_of_a_process():
    code = (
        "import threading, time\n[threading.Thread(target=time.sleep, args=(30,)).start() for _ in range(3)]\n"
        "print('ready', flush=True)\ntime.sleep(30)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        assert len(_thread_niceness(p.pid)) == 4
        set_niceness(12, p.pid)
        assert _thread_niceness(p.pid) == [12] * 4
        if can_raise_priority():
            set_niceness(0, p.pid)
            assert _thread_niceness(p.pid) == [0] * 4
        else:
            with pytest.raises(PermissionError):
                set_niceness(0, p.pid)
    finally:
        p.kill()
        p.wait(5)
    with pytest.raises(ProcessLookupError):
        set_niceness(1, p.pid)


def test_the_loop_asks_for_its_niceness_and_falls_back_to_its_own(monkeypatch):
    import shared_attention.runtime.priority as pr

    own = os.getpriority(os.PRIO_PROCESS, 0)
    monkeypatch.setenv("SA_LOOP_NICENESS", "-3")
    assert pr.wanted_loop_niceness() == max(-20, own - 3)
    monkeypatch.setattr(pr, "can_set_niceness", lambda n: False)  # an unprivileged user
    assert pr.loop_niceness() == own  # the launcher then says so once (event no_priority)
    monkeypatch.setenv("SA_LOOP_NICENESS", "0")
    assert pr.loop_niceness() == own == pr.wanted_loop_niceness()
