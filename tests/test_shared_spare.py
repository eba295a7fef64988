"""The launch's one warm spare: what the launcher tells it on a restart, and what it does with that
(no processes)."""

from __future__ import annotations

import io
import json

from shared_attention.runtime import run
from shared_attention.runtime.launcher import SPARE_ARG, Launch
from shared_attention.runtime.proc_stats import SHARED_SPARE, launch_pids


class FakeSpare:
    """A spare's Popen: alive, its stdin a buffer, no process."""

    pid = 4242

    def __init__(self) -> None:
        self.stdin = io.BytesIO()
        self.stdin.close = lambda: None  # the buffer stays readable

    def poll(self):
        return None


def _launch(tmp_path) -> Launch:
    return Launch(["geo", "head_ctrl"], tmp_path, router="tcp/127.0.0.1:1", quiet=True)


def test_a_restart_promotes_the_one_spare_with_the_whole_argv_and_the_component_log(tmp_path):
    lc = _launch(tmp_path)
    lc._may_renice = False
    spare = FakeSpare()
    lc.spare = spare
    for c in lc.children.values():
        c.spare = spare
    lc.children["geo"].argv += ["--connect", "joint_state=head_ctrl/joint_state"]  # after the spare started
    assert lc._promote_spare(lc.children["geo"])
    line = spare.stdin.getvalue().decode()
    assert line.startswith("go ") and line.endswith("\n")
    go = json.loads(line[3:])
    assert go["argv"][0] == "geo" and go["argv"][-2:] == ["--connect", "joint_state=head_ctrl/joint_state"]
    assert go["argv"] == lc.children["geo"].argv[3:]  # what a cold restart runs
    assert go["log"].endswith("logs/geo.log")
    assert lc.children["geo"].proc is spare
    assert lc.spare is None and all(c.spare is None for c in lc.children.values())  # taken: a new one warms up
    lc._events.close()


def test_without_a_spare_the_restart_is_cold(tmp_path):
    lc = _launch(tmp_path)
    assert not lc._promote_spare(lc.children["head_ctrl"])
    lc._events.close()


def test_the_bill_lists_the_shared_spare_once(tmp_path):
    lc = _launch(tmp_path)
    spare = FakeSpare()
    lc.spare = spare
    for c in lc.children.values():
        c.spare = spare
    pids = launch_pids(lc)
    assert pids[SHARED_SPARE + "*"] == spare.pid
    assert [n for n in pids if n.endswith("*")] == [SHARED_SPARE + "*"]
    lc._events.close()


def test_the_spare_loads_every_component_and_ends_when_its_stdin_closes():
    assert run.serve_spare(["attention_behaviour", "head_ctrl"], stdin=io.StringIO("")) == 0


def test_the_spare_is_started_by_its_own_first_argument():
    assert SPARE_ARG == run.SPARE
    assert run.wait_for_go(io.StringIO('go {"argv": ["geo"], "log": "x"}\n')) == {"argv": ["geo"], "log": "x"}
    assert run.wait_for_go(io.StringIO("go\n")) == []
    assert run.wait_for_go(io.StringIO("")) is None


def test_a_go_during_the_loading_stops_it_there():
    import os

    r, w = os.pipe()
    with os.fdopen(r) as reader, os.fdopen(w, "w") as writer:
        assert not run.go_waiting(reader)
        writer.write("\n")  # a line that is no 'go': the spare then ends
        writer.flush()
        assert run.go_waiting(reader)
        # nothing is loaded once a line waits: a spec that cannot load is never tried
        assert run.serve_spare(["no.such.module:Nothing"], stdin=reader) == 0
    assert not run.go_waiting(io.StringIO("go\n"))  # a stream that cannot be polled: load on
