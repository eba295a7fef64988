"""The private directory's state files: a killed launcher's files are swept, a live one's kept."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from shared_attention.runtime import live_launches as ll

pytestmark = pytest.mark.system


@pytest.fixture
def private(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    d = ll.private_dir()
    assert d == tmp_path / "shared-attention" and d.stat().st_mode & 0o777 == 0o700
    return d


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _stale_launch(d, pid: int) -> list:
    """A killed launcher's three files: its state file, its router's socket and Zenoh's lock."""
    sock = d / f"r-stale{pid}.sock"
    lock = d / f"r-stale{pid}.sock.lock"
    state = d / f"launch-{pid}.json"
    state.write_text(json.dumps({"router": f"unixsock-stream/{sock}", "run_dir": "/nowhere", "pid": pid}))
    sock.touch()
    lock.touch()
    return [state, sock, lock]


def test_a_new_launch_sweeps_a_killed_launchers_files_and_keeps_a_live_ones(private, tmp_path):
    stale = _stale_launch(private, _dead_pid())
    live_router = f"unixsock-stream/{private / 'r-live.sock'}"
    live = ll.register(live_router, tmp_path / "run-live")  # this process: alive
    (private / "r-live.sock").touch()
    mine = ll.register(f"unixsock-stream/{private / 'r-mine.sock'}", tmp_path / "run-mine", pid=os.getppid())
    assert not any(p.exists() for p in stale)
    assert live.exists() and (private / "r-live.sock").exists() and mine.exists()
    assert oct(mine.stat().st_mode & 0o777) == "0o600"
    runs = [x["run_dir"] for x in ll.live_launches()]
    assert runs == [str((tmp_path / "run-live").resolve()), str((tmp_path / "run-mine").resolve())]


def test_listing_sweeps_too_and_unregister_takes_the_lock_file(private, tmp_path):
    stale = _stale_launch(private, _dead_pid())
    assert ll.live_launches() == []
    assert not any(p.exists() for p in stale)
    router = f"unixsock-stream/{private / 'r-x.sock'}"
    state = ll.register(router, tmp_path / "run")
    (private / "r-x.sock").touch()
    (private / "r-x.sock.lock").touch()
    ll.unregister(state, router)
    assert list(private.iterdir()) == []


def test_a_gone_components_peer_socket_is_swept_and_a_live_ones_kept(private):
    dead = _dead_pid()
    stale = [private / f"p-{dead}-abc123.sock", private / f"p-{dead}-abc123.sock.lock"]
    live = [private / f"p-{os.getpid()}-def456.sock", private / f"p-{os.getpid()}-def456.sock.lock"]
    for p in (*stale, *live):
        p.touch()
    ll.live_launches()
    assert not any(p.exists() for p in stale)
    assert all(p.exists() for p in live)


def test_a_peer_endpoint_is_a_socket_of_its_process_in_the_private_directory(private):
    endpoint = ll.new_peer_endpoint()
    path = ll.socket_path(endpoint)
    assert path is not None and path.parent == private
    assert path.name.startswith(f"p-{os.getpid()}-") and len(path.name) <= 20  # sun_path holds 108 bytes
