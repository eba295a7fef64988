"""The launcher's supervision sleeps until a child exits (a pidfd each), not on a fast poll."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from shared_attention.runtime.launcher import wait_exits


@pytest.mark.system
def test_wait_exits_wakes_on_an_exit_and_sleeps_while_every_process_runs():
    long = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    short = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.5)"])
    pidfds: dict[int, int] = {}
    try:
        t0 = time.monotonic()
        wait_exits([long, short], pidfds, timeout_s=10.0)
        woke_s = time.monotonic() - t0
        assert short.poll() is not None and woke_s < 5.0, woke_s  # the exit woke it, not the timeout
        assert set(pidfds) == {long.pid, short.pid}

        t0 = time.monotonic()
        wait_exits([long], pidfds, timeout_s=0.3)  # the one left runs: the whole timeout, one sleep
        assert 0.25 <= time.monotonic() - t0 < 2.0
        assert set(pidfds) == {long.pid}  # the ended one's pidfd closed
    finally:
        long.kill()
        long.wait()
        wait_exits([], pidfds, timeout_s=0.0)
        assert pidfds == {}
