"""Polling for tests: wait until a condition over a live system holds (never in codels)."""

from __future__ import annotations

import time


def wait_until(predicate, timeout_s: float, step_s: float = 0.02) -> bool:
    """Poll ``predicate`` until true or ``timeout_s``; returns its last value."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step_s)
    return bool(predicate())
