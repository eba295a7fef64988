"""Keep freed heap for the next message, and give it back to the operating system after a burst.

``hold_freed_heap()`` (once, at a component's start) tells glibc to keep what a message freed:
by default it gives the top of each thread's arena back to the kernel as soon as a message is
freed (another thread's arena often: Zenoh's thread decodes, a task frees), and the next message
takes the pages again, one fault each: 15 faults and ~45 us more per 100 kB message in
``bench runtime``. Freed memory now stays up to ``TRIM_THRESHOLD_BYTES`` at the top of an arena,
and blocks below ``MMAP_THRESHOLD_BYTES`` (a stereo pair of 640x480 rgb8 is 1.8 MB) come from the
arenas, not from a fresh mapping each.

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


#: ``mallopt`` parameters (glibc's malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD_BYTES = 8 << 20
TRIM_THRESHOLD_BYTES = 32 << 20


def hold_freed_heap() -> bool:
    """Keep freed memory in the process for the next message (see above); False where the C
    library has no ``mallopt`` (not glibc) or refuses."""
    mallopt = getattr(_libc, "mallopt", None) if _libc is not None else None
    if mallopt is None:
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )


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
