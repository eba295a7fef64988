"""runtime/stop_signals.py: the signal's handler takes no lock (the event is set by the watcher
thread, never in the handler: a handler that set it itself deadlocked now and then, 1 storm in 40
here, and left a component of a test's killed launch hung for half an hour); a storm of SIGTERM
and SIGINT stops a process waiting on its event."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

WAITER = """
import sys, threading
sys.path.insert(0, sys.argv[1])
from shared_attention.runtime.stop_signals import stop_on_signals
stop = threading.Event()
stop_on_signals(stop)
print("ready", flush=True)
while not stop.wait(0.2):  # as ComponentShell.serve waits in the main thread
    pass
print("stopped", flush=True)
"""


@pytest.mark.system
def test_a_storm_of_signals_always_stops_the_waiting_process() -> None:
    hung = 0
    for _ in range(15):
        p = subprocess.Popen([sys.executable, "-c", WAITER, str(ROOT)], stdout=subprocess.PIPE, text=True)
        try:
            assert p.stdout.readline().strip() == "ready"
            for _ in range(40):
                os.kill(p.pid, signal.SIGTERM)
                os.kill(p.pid, signal.SIGINT)
            try:
                out, _ = p.communicate(timeout=5)
                assert out.strip() == "stopped"  # by the event (the storm's tail may hit its exit)
            except subprocess.TimeoutExpired:
                hung += 1
        finally:
            if p.poll() is None:
                p.kill()
                p.wait(5)
    assert hung == 0


class _Recording(threading.Event):
    """An event that remembers which thread set it."""

    def set(self) -> None:
        self.by = threading.current_thread().name
        super().set()


def test_the_handler_takes_no_lock_the_watcher_sets_the_event() -> None:
    from shared_attention.runtime import stop_signals

    stop = _Recording()
    old = signal.getsignal(signal.SIGUSR1)
    try:
        stop_signals.stop_on_signals(stop, (signal.SIGUSR1,))
        assert signal.getsignal(signal.SIGUSR1) is stop_signals._ignore
        os.kill(os.getpid(), signal.SIGUSR1)
        assert stop.wait(2.0) and stop.by == "stop-signals"  # not the main thread, in a handler
    finally:
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGUSR1, old)


def test_only_the_signals_asked_set_the_event_and_a_later_call_takes_over() -> None:
    from shared_attention.runtime.stop_signals import stop_on_signals

    first, second = threading.Event(), threading.Event()
    old = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT, signal.SIGUSR1)}
    try:
        stop_on_signals(first, (signal.SIGUSR1,))
        stop_on_signals(second, (signal.SIGUSR1,))
        os.kill(os.getpid(), signal.SIGUSR1)
        assert second.wait(2.0) and not first.is_set()
        third = threading.Event()
        stop_on_signals(third, (signal.SIGTERM,))
        signal.signal(signal.SIGUSR1, lambda *_: None)  # handled, but not one of those asked
        os.kill(os.getpid(), signal.SIGUSR1)
        assert not third.wait(0.3)
    finally:
        signal.set_wakeup_fd(-1)
        for s, h in old.items():
            signal.signal(s, h)
