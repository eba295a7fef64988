"""Sensor loss and slow consumers: a NatNet server that drops out and comes back (the
mocap source reconnects by itself), a subscriber whose callback blocks (the producer's task keeps
its period), and an in port's bounded queue (drops the oldest, counted)."""

from __future__ import annotations

import logging
import threading
import time

import pytest
import zenoh
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.declaration import InPort
from shared_attention.interfaces.messages import HeadPose, JointState
from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch
from shared_attention.runtime.ports import InPortBinding
from shared_attention.runtime.ratelimit import RateLimitedLog
from shared_attention.runtime.session import component_args
from shared_attention.runtime.zenoh_session import free_tcp_port

from tests.waiting import wait_until

pytestmark = pytest.mark.system


def _reaped(launch: Launch) -> None:
    pids = list(launch.pids().values())
    launch.stop()
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                assert f.read().split()[2] == "Z", f"process {pid} still running"
        except FileNotFoundError:
            pass


def test_natnet_drop_and_the_mocap_source_reconnects(tmp_path):
    import argparse

    port = free_tcp_port()
    launch = Launch(
        ["sim", "mocap_client"],
        tmp_path / "run",
        record_rrd=False,
        quiet=True,
        extra_args=component_args(argparse.Namespace(), port),
    )
    try:
        launch.start(timeout_s=90)
        with Client(launch.router) as client:
            poses = client.collect("mocap_client", "head_pose", HeadPose)
            client.call("sim", "start")
            assert wait_until(lambda: len(poses) > 50 and not poses[-1].stale, 20.0), "no head poses over NatNet"
            assert client.call("mocap_client", "source")["connected"]
            before = client.call("mocap_client", "source")
            t_drop = launch.clock.now_ns()
            client.call("sim", "drop_natnet", {"duration_s": 2.0})
            back_ns = t_drop + int(2.0e9)
            # by source time (a loaded client may still be working through frames from before)
            assert wait_until(lambda: any(p.stamp_ns > back_ns and not p.stale for p in poses[-20:]), 10.0), (
                "head poses did not resume after the server came back"
            )
            away = [p for p in poses if t_drop + 0.3e9 < p.stamp_ns < back_ns - 0.3e9 and not p.stale]
            assert not away, f"{len(away)} fresh head poses stamped while the server was away"
            after = client.call("mocap_client", "source")
            assert after["connected"] and after["frames"] > before["frames"]
            first_back = min(p.stamp_ns for p in poses if p.stamp_ns > back_ns and not p.stale)
            assert (first_back - back_ns) * 1e-9 < 3.0, "the source took more than 3 s to reconnect"
    finally:
        _reaped(launch)


def test_blocked_subscriber_never_stalls_the_producer(tmp_path):
    launch = Launch(
        ["echo"], tmp_path / "run", spec={"echo": "shared_attention.bench.echo:Echo"}, record_rrd=False, quiet=True
    )
    try:
        launch.start(timeout_s=60)
        release = threading.Event()
        got = []
        with Client(launch.router) as client, Client(launch.router) as watcher:

            def stall(m) -> None:
                got.append(m)
                release.wait(10.0)  # the first message blocks this subscriber's callback

            client.subscribe("echo", "tick", JointState, stall)
            assert wait_until(lambda: got, 5.0)
            st0 = watcher.state("echo")
            c0 = next(t for t in st0.tasks if t.name == "tick")
            time.sleep(2.0)
            st1 = watcher.state("echo")
            release.set()
            c1 = next(t for t in st1.tasks if t.name == "tick")
            cycles = c1.cycles - c0.cycles
            # about 100 cycles per state period; a producer blocked by its subscriber would do ~0
            assert cycles >= 100, f"the producer ran {cycles} cycles in 2 s while a subscriber was blocked"
            assert abs(c1.mean_period_s - 0.01) < 0.005
            pong = next(p for p in st1.ports if p.name == "tick")
            assert pong.messages > 150
    finally:
        _reaped(launch)


def test_in_port_queue_drops_the_oldest_and_counts_it():
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    session = zenoh.open(conf)
    try:
        port = InPortBinding(
            session,
            InPort("ping", JointState, "driver/ping", queue=8),
            RateLimitedLog(logging.getLogger("test")),
            None,
            None,
        )
        port.ready = True
        key = keys.port_key("driver", "ping")
        for i in range(100):
            session.put(
                key,
                encode(
                    JointState(stamp_ns=i + 1, seq=i + 1, names=["pan"], position_rad=[float(i)], velocity_rad_s=[0.0])
                ),
            )
        assert wait_until(lambda: port.messages == 100, 5.0), port.messages
        assert port.dropped == 92 and port.stats().dropped == 92
        assert [m.seq for m in port.drain()] == list(range(93, 101))
        assert port.drain() == []
        port.close()
    finally:
        session.close()
