"""The simulator streaming NatNet as Motive does (10 MHz clock, Y up, the cap as a Motive rigid body
with model ids in the labelled list) and mocap_client taking the head pose from that rigid body by
id and by name (``--rigid-body alice=1`` / ``alice=cap_alice``), between real processes."""

from __future__ import annotations

import time

import numpy as np
import pytest
from shared_attention.interfaces.messages import HeadPose
from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch
from shared_attention.runtime.zenoh_session import free_tcp_port
from shared_attention.scene.scenario import load_knowledge

pytestmark = pytest.mark.system


def _wait(predicate, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < end:
        time.sleep(0.02)
    return bool(predicate())


@pytest.mark.parametrize("body", ["1", "cap_alice"])
def test_rigid_body_by_id_or_name_over_natnet(tmp_path, body):
    port = free_tcp_port()
    extra = {
        "sim": ["--wait-start", "--natnet-port", str(port), "--natnet-cap", "rigid-body"],
        "mocap_client": ["--source", "natnet", "--natnet-command-port", str(port), "--rigid-body", f"alice={body}"],
    }
    launch = Launch(["sim", "mocap_client"], tmp_path / "run", record_rrd=False, quiet=True, extra_args=extra)
    try:
        launch.start(timeout_s=90)
        with Client(launch.router) as client:
            poses = client.collect("mocap_client", "head_pose", HeadPose)
            client.call("sim", "start")
            assert _wait(lambda: len(poses) > 100, 20.0), "no head poses from the rigid body"
            src = client.call("mocap_client", "source")
        assert src["connected"] and src["clock_hz"] == 10_000_000 and src["natnet"] == "3.0.0.0"
        assert src["up_axis"] == "y" and src["bad_packets"] == 0
        assert 0.0 <= src["latency_ms"] < 50.0
        nominal = load_knowledge("face_to_face").person("alice").T_world_head_nominal()
        p = np.array([m.T_world_head.position_m for m in poses[-50:]])
        assert np.all(np.abs(p[:, 2] - nominal[2, 3]) < 0.3), "the head is not where the person sits (Y up?)"
        assert all(m.markers_used == 0 and not m.stale for m in poses[-50:])  # Motive's pose, not our fit
        stamps = np.array([m.stamp_ns for m in poses])
        assert np.all(np.diff(stamps) > 0)
        assert abs(stamps[-1] - launch.clock.now_ns()) < 1e9  # mid-exposure on our clock, not 302x slow
    finally:
        launch.stop()
