"""The launch's fork server: what the launcher asks it for a start or a restart and what it answers
(no processes)."""

from __future__ import annotations

import io
import json
import os
import threading
import time

import pytest
from shared_attention.runtime import run
from shared_attention.runtime.fork_server import FORK_SERVER, ForkedProcess, serve_forks
from shared_attention.runtime.launcher import SPARE_ARG, Launch, LaunchCancelled
from shared_attention.runtime.proc_stats import SHARED_SPARE, launch_pids


class FakeServer:
    """A fork server's Popen: alive, its stdin a buffer, its stdout a pipe holding ``answers``."""

    pid = 4242

    def __init__(self, *answers: str) -> None:
        self.stdin = io.BytesIO()
        self.stdin.close = lambda: None  # the buffer stays readable
        r, w = os.pipe()
        os.write(w, "".join(a + "\n" for a in answers).encode())
        os.close(w)
        self.stdout = os.fdopen(r, "rb")
        self.killed = False

    def poll(self):
        return 0 if self.killed else None

    def kill(self) -> None:
        self.killed = True

    def wait(self, timeout=None) -> int:
        return 0

    def requests(self) -> list[dict]:
        lines = self.stdin.getvalue().decode().splitlines()
        assert all(line.startswith("fork ") for line in lines)
        return [json.loads(line[5:]) for line in lines]


def _launch(tmp_path) -> Launch:
    return Launch(["sim", "geo", "head_ctrl"], tmp_path, router="tcp/127.0.0.1:1", quiet=True)


def _events(lc: Launch) -> list[dict]:
    return [json.loads(x) for x in (lc.run_dir / "events.jsonl").read_text().splitlines()]


def test_a_restart_is_forked_with_the_whole_argv_its_log_and_the_launchs_environment(tmp_path):
    lc = _launch(tmp_path)
    server = FakeServer("pid 4343")
    lc.spare = server
    lc.children["geo"].argv += ["--connect", "joint_state=head_ctrl/joint_state"]  # a live rewiring
    lc._spawn(lc.children["geo"])
    (req,) = server.requests()
    assert req["argv"][0] == "geo" and req["argv"][-2:] == ["--connect", "joint_state=head_ctrl/joint_state"]
    assert req["argv"] == lc.children["geo"].argv[3:]  # what a cold start runs
    assert req["log"].endswith("logs/geo.log")
    assert req["env"]["SA_ROUTER"] == lc.router and req["env"]["SA_RECORDING_ID"] == lc.recording_id
    proc = lc.children["geo"].proc
    assert isinstance(proc, ForkedProcess) and proc.pid == 4343
    assert _events(lc)[-1] == {**_events(lc)[-1], "event": "started", "component": "geo", "pid": 4343, "warm": True}
    lc._events.close()


def test_a_server_that_refuses_is_stopped_and_the_launcher_starts_cold(tmp_path):
    lc = _launch(tmp_path)
    server = FakeServer("error the middle process forked nothing")
    lc.spare = server
    assert lc._fork(lc.children["head_ctrl"]) is None
    assert lc.spare is None and server.killed
    failed = [e for e in _events(lc) if e["event"] == "fork_server_failed"]
    assert failed and "forked nothing" in failed[0]["why"]
    assert lc._fork(lc.children["head_ctrl"]) is None  # no server: cold
    lc._events.close()


def test_a_ctrl_c_while_the_server_still_loads_ends_the_wait_at_once(tmp_path):
    lc = _launch(tmp_path)
    server = FakeServer()
    r, w = os.pipe()  # a server that is still importing: its output open and silent
    server.stdout = os.fdopen(r, "rb")
    lc.spare = server
    threading.Timer(0.2, lc.cancel.set).start()
    t0 = time.monotonic()
    with pytest.raises(LaunchCancelled):
        lc._spawn(lc.children["geo"], first=True)
    assert time.monotonic() - t0 < 2.0  # the server's load timeout is far longer
    assert not server.killed and lc.children["geo"].proc is None
    os.close(w)
    server.stdout.close()
    lc._events.close()


def test_the_bill_lists_the_fork_server_once(tmp_path):
    lc = _launch(tmp_path)
    lc.spare = FakeServer()
    pids = launch_pids(lc)
    assert pids[SHARED_SPARE + "*"] == FakeServer.pid
    assert [n for n in pids if n.endswith("*")] == [SHARED_SPARE + "*"]
    lc._events.close()


def test_the_server_loads_first_and_answers_a_bad_request_with_an_error_line():
    loaded, out = [], io.StringIO()
    lines = io.StringIO('hello\nfork {"log": "x"}\nfork not-json\n\n')
    assert serve_forks(lambda: loaded.append(1), lambda argv: 0, stdin=lines, stdout=out) == 0
    answers = out.getvalue().splitlines()
    assert loaded == [1] and len(answers) == 3 and all(a.startswith("error ") for a in answers)


def test_a_process_that_is_not_this_ones_child_is_not_taken_for_ended():
    assert ForkedProcess(os.getpid(), ["x"]).poll() is None  # alive, and no child of its own


def test_the_server_is_started_by_its_own_first_arguments():
    assert SPARE_ARG == run.SPARE and FORK_SERVER == "--fork-server"
