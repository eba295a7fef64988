"""SIGTERM and SIGINT as a stop request, set from a thread of its own, never from the handler.

A Python signal handler runs in the main thread between two bytecodes, wherever that thread is.
``lambda *_: stop.set()`` deadlocks when a second signal comes while the first handler is inside
``Event.set`` (the Event's lock is not re-entrant: the second handler waits for the lock the first
holds, in the same thread, for ever). It happened: the echo component of a launch that a test
killed (tests/test_cli_failfast.py) got three signals in a row and hung, orphaned, for half an
hour with its main thread in three nested ``Event.set`` calls (py-spy). Here the handler does
nothing; the interpreter's C-level handler writes the signal's number to a pipe
(``signal.set_wakeup_fd``, async-signal-safe), and a watcher thread reading it sets the event
(tests/test_stop_signals.py).
"""

from __future__ import annotations

import os
import signal
import threading

DEFAULT_SIGNALS = (signal.SIGTERM, signal.SIGINT)

# one pipe and one watcher a process: the event that signals set now, and which signals do
_target: dict = {"stop": None, "wanted": frozenset()}
_pipe: tuple[int, int] | None = None


def stop_on_signals(stop: threading.Event, signals: tuple[int, ...] = DEFAULT_SIGNALS) -> None:
    """``stop.set()`` whenever one of ``signals`` arrives (a later call takes the signals over);
    call from the main thread (Python's rule for signal handlers). The process's signal wakeup fd
    is this module's from then on."""
    global _pipe
    _target["stop"], _target["wanted"] = stop, frozenset(int(s) for s in signals)
    if _pipe is None:
        r, w = os.pipe()
        os.set_blocking(w, False)
        _pipe = (r, w)
        threading.Thread(target=_watch, args=(r,), name="stop-signals", daemon=True).start()
    signal.set_wakeup_fd(_pipe[1], warn_on_full_buffer=False)
    for sig in signals:
        signal.signal(sig, _ignore)


def _watch(fd: int) -> None:
    while True:
        try:
            data = os.read(fd, 512)
        except OSError:
            return
        if not data:
            return
        stop = _target["stop"]
        if stop is not None and _target["wanted"].intersection(data):
            stop.set()


def _ignore(signum, frame) -> None:
    """The Python-level handler: the wakeup fd carries the signal (see the module's docstring)."""
