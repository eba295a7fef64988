"""The fault table (evaluation/faults.py): the schedule's order, one run of a fault on stand-ins for
the live session (no Zenoh), and each kind's verdict on its row."""

from __future__ import annotations

import signal
import time
from types import SimpleNamespace

import pytest
from shared_attention.evaluation import faults
from shared_attention.evaluation.faults import (
    FAULTS,
    FaultSession,
    Kill,
    SensorOut,
    row_failed,
    run_fault,
    run_faults,
    schedule,
)

KILLS = [f"kill -9 {c}" for c in ("sim", "mocap_client", "viman", "geo", "attention_behaviour", "head_ctrl")]
TAIL = ["flood all keys 5 s", "oversized marker cloud", "bad service arguments"]


def test_the_schedule_keeps_its_order_one_fault_per_gaze():
    sensors = ["garbage storm", "markers occluded 2 s", "camera paused 2 s"]
    assert [f.name for f in schedule(natnet=False)] == KILLS + sensors + TAIL
    assert [f.name for f in schedule(natnet=True)] == KILLS + sensors + ["natnet dropped 2 s"] + TAIL
    assert {type(f) for f in schedule(natnet=True)} == set(FAULTS.values())
    assert [f.hold_s(18.0) for f in schedule(False)].count(18.0) == len(schedule(False)) - 1  # the flood's is longer


class FakeWatch:
    """LoopHealth's answers, fixed; its clock the wall's."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self.t0

    def outage(self, t0, t_end, t_window):
        return 0.5, 0.25

    def lost(self, t0, t1):
        return 0

    def max_gaps(self, t0, t1):
        return {"geo/attention": 0.1}

    def names(self, t0, t1):
        return {"cup": 3}

    def truth_names(self, t0, t1):
        return {"cup": 3}


class FakeClient:
    """Records service calls; each state read counts one more rejected message on geo's in port."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.rejected = 0

    def call(self, comp, service, args=None, timeout_s=3.0):
        self.calls.append((comp, service, args))
        return {}

    def state(self, name, timeout_s=2.0):
        self.rejected += 1
        return SimpleNamespace(ports=[SimpleNamespace(direction="in", rejected=self.rejected)])


class FakeLaunch:
    """A launcher of one component that starts it again, under a new pid, once it was killed."""

    def __init__(self) -> None:
        self.alive = {"geo"}
        self.pid = 1000
        self.killed: list[tuple[int, int]] = []

    def kill(self, pid: int, sig: int) -> None:
        self.killed.append((pid, sig))
        self.pid += 1

    def pids(self) -> dict[str, int]:
        return {"geo": self.pid}


def _session(launch=None) -> FaultSession:
    live = SimpleNamespace(client=FakeClient(), launch=launch or SimpleNamespace(pids=lambda: {"geo": 1}))
    return FaultSession(live, FakeWatch(), ["geo"], sensor_s=0.2)


def test_a_sensor_fault_calls_its_service_and_ends_when_the_sensor_is_back():
    s = _session()
    row = run_fault(s, SensorOut("occlude_markers"), 0.0, s.watch.now_s(), s.watch.now_s() + 0.4, at_s=0.05)
    assert s.client.calls == [("sim", "occlude_markers", {"duration_s": 0.2})]
    assert row["fault"] == "markers occluded 2 s" and row["fault_s"] == 0.2
    assert row["outage_s"] == 0.5 and row["recovery_s"] == 0.25
    assert row["rejected"] == 1  # the count after less the count before
    assert 0.05 <= row["at_s"] < 0.3 and "extra" not in row
    assert not row_failed(row)


@pytest.mark.system
def test_a_kill_is_a_sigkill_and_ends_when_the_component_is_back_under_a_new_pid(monkeypatch):
    launch = FakeLaunch()
    monkeypatch.setattr(faults.os, "kill", launch.kill)
    s = _session(launch)
    row = run_fault(s, Kill("geo"), 0.0, s.watch.now_s(), s.watch.now_s() + 0.1, at_s=0.0)
    assert launch.killed == [(1000, signal.SIGKILL)]
    assert row["fault"] == "kill -9 geo" and row["fault_s"] < 1.0


def _row(fault: str, **extra) -> dict:
    row = {"fault": fault, "recovery_s": 0.3, "lost": 0}
    return {**row, "extra": extra} if extra else row


FLOOD_OK = {"latency_p95_ms": 40.0, "phase_accuracy": 1.0, "mem_back": True, "same_pids": True}


@pytest.mark.parametrize(
    ("row", "failed"),
    [
        (_row("kill -9 geo"), False),
        ({**_row("kill -9 geo"), "recovery_s": None}, True),
        ({**_row("garbage storm"), "lost": 2}, True),
        (_row("flood all keys 5 s", **FLOOD_OK), False),
        (_row("flood all keys 5 s", **{**FLOOD_OK, "latency_p95_ms": 150.0}), True),
        (_row("flood all keys 5 s", **{**FLOOD_OK, "latency_p95_ms": None}), True),
        (_row("flood all keys 5 s", **{**FLOOD_OK, "phase_accuracy": 0.5}), True),
        (_row("flood all keys 5 s", **{**FLOOD_OK, "mem_back": False}), True),
        (_row("oversized marker cloud", same_pids=True), False),
        (_row("oversized marker cloud", same_pids=False), True),
        (_row("bad service arguments", same_pids=False, calls=[], typed_errors=0), True),
        ({**_row("launcher kill -9"), "recovery_s": None}, True),
        (_row("launcher kill -9"), False),
    ],
)
def test_each_kind_judges_its_row(row, failed):
    assert row_failed(row) is failed


def test_an_unknown_fault_name_is_refused_before_anything_starts(tmp_path):
    with pytest.raises(ValueError, match="no fault named .*garbage storm"):
        run_faults(tmp_path, only=["no such fault"], quiet=True)
    assert not any(tmp_path.iterdir())
