"""Work done alongside a call that releases the GIL: GEO's silhouettes while llvmpipe rasterises.

A segmentation render spends about 40 % of its time rasterising and reading back inside
``glFlush`` and ``glReadPixels``, with Python's GIL released and the second core free. A
``Job`` is prepared before the render, started by the render at its flush (``start``), run by
the process's one helper thread, and collected after (``result``); a job never started runs in
the caller. The helper takes the GIL only while the caller is in the GL: it is woken at the flush,
not before, so the render's own Python (its draw calls) never waits for it.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")

_QUEUE: queue.SimpleQueue[Job] = queue.SimpleQueue()
_HELPER: threading.Thread | None = None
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
        """Hand the job to the helper thread (once; later calls do nothing)."""
        if self._started:
            return
        self._started = True
        _helper()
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


def _helper() -> None:
    global _HELPER
    if _HELPER is not None:
        return
    with _HELPER_LOCK:
        if _HELPER is None:
            _HELPER = threading.Thread(target=_serve, name="geo-alongside", daemon=True)
            _HELPER.start()


def _serve() -> None:
    while True:
        _QUEUE.get()._run()
