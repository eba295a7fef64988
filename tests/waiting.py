"""Polling for tests: wait until a condition over a live system holds (never in codels)."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_until(predicate: Callable[[], object], timeout_s: float, what: str | None = None, *, step_s: float = 0.02):
    """Poll ``predicate`` every ``step_s`` until it is true or ``timeout_s`` has passed.

    With ``what`` (the condition in words), a timeout fails the test with a message naming it;
    without, returns the predicate's last truth value, for an ``assert`` that says more.
    """
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step_s)
    held = bool(predicate())
    if not held and what is not None:
        raise AssertionError(f"waited {timeout_s:g} s for {what}, in vain")
    return held


_CLI_START_S: list[float] = []


def cli_start_s() -> float:
    """What starting ``python -m shared_attention --version`` costs on this machine now (the
    faster of two runs, measured once per test process): the reference that a command's own
    time limit is added to, so that a loaded machine's slow imports do not read as a slow command."""
    if not _CLI_START_S:
        import subprocess
        import sys

        runs = []
        for _ in range(2):
            t0 = time.monotonic()
            subprocess.run([sys.executable, "-m", "shared_attention", "--version"], capture_output=True, check=True)
            runs.append(time.monotonic() - t0)
        _CLI_START_S.append(min(runs))
    return _CLI_START_S[0]
