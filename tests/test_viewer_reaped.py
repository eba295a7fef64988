"""A web viewer ends with its session: no ``rerun --serve-web`` of a launch is left behind, whether
the launch ends by itself, by SIGTERM or killed outright (runtime/viewer.py)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from shared_attention.runtime.viewer import stop_group

#: how long a launch of the simulator alone may take to come up and end on a loaded 2-core machine
LAUNCH_TIMEOUT_S = 240.0
#: how long the server may take to exit once its launcher is gone
GONE_WITHIN_S = 10.0


def rerun_pids_marked(mark: str) -> list[int]:
    """The live ``rerun`` processes whose environment carries ``SA_VIEWER_TEST=<mark>``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            env = (d / "environ").read_bytes().split(b"\0")
            state = next((ln for ln in (d / "status").read_text().splitlines() if ln.startswith("State:")), "")
        except OSError:
            continue
        if "Z" in state.split()[1:2]:
            continue  # a zombie has exited; its parent has not reaped it yet
        if any(b"rerun" in Path(c.decode(errors="replace")).name.encode() for c in cmd[:2]) and (
            f"SA_VIEWER_TEST={mark}".encode() in env
        ):
            out.append(int(d.name))
    return out


def wait_gone(mark: str, within_s: float = GONE_WITHIN_S) -> list[int]:
    end = time.monotonic() + within_s
    while (left := rerun_pids_marked(mark)) and time.monotonic() < end:
        time.sleep(0.2)
    return left


def launch_web(tmp_path: Path, mark: str, duration_s: float) -> subprocess.Popen:
    env = {**os.environ, "SA_VIEWER_TEST": mark}
    argv = [sys.executable, "-m", "shared_attention.cli", "launch", "face_to_face", "--web"]
    argv += ["--components", "sim", "--duration", str(duration_s), "--out", str(tmp_path / "runs"), "--quiet"]
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for_viewer(proc: subprocess.Popen, mark: str, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not rerun_pids_marked(mark):
        assert proc.poll() is None, f"launch exited early: {proc.stdout.read()}"
        assert time.monotonic() < end, "no web viewer came up"
        time.sleep(0.2)


@pytest.mark.system
def test_a_launch_that_ends_leaves_no_web_viewer(tmp_path):
    mark = uuid.uuid4().hex
    proc = launch_web(tmp_path, mark, duration_s=3.0)
    wait_for_viewer(proc, mark)
    out, _ = proc.communicate(timeout=LAUNCH_TIMEOUT_S)
    assert proc.returncode == 0, out
    assert wait_gone(mark) == []


@pytest.mark.system
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["sigterm", "sigkill"])
def test_a_launcher_stopped_by_a_signal_leaves_no_web_viewer(tmp_path, sig):
    mark = uuid.uuid4().hex
    proc = launch_web(tmp_path, mark, duration_s=600.0)
    try:
        wait_for_viewer(proc, mark)
        proc.send_signal(sig)
        proc.communicate(timeout=LAUNCH_TIMEOUT_S)
        assert wait_gone(mark) == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in rerun_pids_marked(mark):  # never leave one, even when the test fails
            os.kill(pid, signal.SIGKILL)


@pytest.mark.system
def test_stop_group_ends_a_wrapper_and_its_child():
    """What the ``rerun`` wrapper does (runs the binary as its child), ended as one group."""
    mark = uuid.uuid4().hex
    proc = subprocess.Popen(
        ["sh", "-c", "sleep 300 & wait"], start_new_session=True, env={**os.environ, "SA_VIEWER_TEST": mark}
    )
    time.sleep(0.3)
    children = [int(p) for p in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
    assert children
    stop_group(proc, wait_s=2.0)
    assert proc.returncode is not None
    time.sleep(0.2)
    alive = [c for c in children if Path(f"/proc/{c}").exists() and "Z" not in Path(f"/proc/{c}/stat").read_text()]
    assert alive == []
