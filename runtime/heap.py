"""Give freed heap back to the operating system after a burst (a flood, a big payload).

glibc keeps freed memory in its arenas: after a flood a component's resident size stays at its
peak though nothing uses it. ``HeapTrimmer.tick()`` (once a second, from the state loop) calls
``malloc_trim(0)`` when the resident size is more than ``margin`` above the lowest level seen, at
most once every ``min_interval_s`` (a trim walks the heap: a few milliseconds), and in any case
every ``every_s``: a slow creep (pages freed in the middle of the heap, never given back) is
returned too, so that a long session's resident size stays flat. What a trim cannot give back is
live: the level after it becomes the floor, so that a process that grew on purpose (its start-up,
a bigger scene) is not trimmed every ``min_interval_s`` from then on (a trim holds the heap's lock).
"""

from __future__ import annotations

import ctypes
import os
import sys
import time

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096
_libc = ctypes.CDLL(None) if sys.platform.startswith("linux") else None


def rss_bytes() -> int:
    """This process's resident set size (0 where /proc is not there)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * _PAGE
    except (OSError, ValueError, IndexError):
        return 0


class HeapTrimmer:
    def __init__(self, margin: float = 0.15, min_interval_s: float = 5.0, every_s: float = 60.0):
        self.margin, self.min_interval_s, self.every_s = margin, min_interval_s, every_s
        self.floor = 0
        self.trims = 0
        self._last = -1e9
        self._next_periodic: float | None = None

    def tick(self) -> None:
        rss = rss_bytes()
        if not rss or _libc is None or not hasattr(_libc, "malloc_trim"):
            return
        if not self.floor or rss < self.floor:
            self.floor = rss
            return
        now = time.monotonic()
        if self._next_periodic is None:
            self._next_periodic = now + self.every_s
        burst = rss > self.floor * (1.0 + self.margin) and now - self._last >= self.min_interval_s
        if burst or now >= self._next_periodic:
            self._last, self._next_periodic = now, now + self.every_s
            _libc.malloc_trim(0)
            self.trims += 1
            self.floor = max(self.floor, rss_bytes())
