"""The simulator renders and sends camera images only while a subscriber matches its stereo port
(a launch without viman pays nothing for its cameras), and again within a frame period of one."""

from __future__ import annotations

import time

import pytest
from shared_attention.interfaces.components import SIM
from shared_attention.interfaces.messages import JointState, StereoImages
from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch

from tests.waiting import wait_until

pytestmark = pytest.mark.system

FRAME_S = SIM.task("camera").period_s


def rendered(client: Client) -> int:
    st = client.state("sim")
    assert st is not None, "no state from sim"
    return int(st.info["stereo_rendered"])


def test_no_subscriber_no_images_then_a_subscriber_gets_them_within_a_frame_period(tmp_path) -> None:
    lc = Launch(["sim"], tmp_path, record_rrd=False, quiet=True, warm_spares=False)
    try:
        lc.start(timeout_s=40)
        with Client(lc.router) as watcher:
            time.sleep(1.0)  # 15 frame periods, nobody subscribed
            assert rendered(watcher) == 0
            assert watcher.state("sim").info["stereo"] == "idle: no subscriber"
            with Client(lc.router) as viewer:
                # the reference: a port that always publishes, subscribed at the same moment, gives how
                # long a new subscription takes to match through the router on this machine right now
                joints: list[float] = []
                arrivals: list[float] = []
                viewer.subscribe("sim", "joint_state", JointState, lambda m: joints.append(time.monotonic()))
                viewer.subscribe("sim", "stereo", StereoImages, lambda m: arrivals.append(time.monotonic()))
                wait_until(lambda: len(arrivals) >= 5 and joints, 5.0, "5 stereo pairs once subscribed")
                # the cameras resume within a frame period of the match (plus one render's margin)
                assert arrivals[0] - joints[0] < FRAME_S + 0.5, (arrivals[0] - joints[0], FRAME_S)
                wait_until(lambda: rendered(watcher) >= 5, 3.0, "the state to count the rendered pairs")
            # the subscriber gone: the cameras rest again
            wait_until(lambda: watcher.state("sim").info["stereo"] == "idle: no subscriber", 3.0, "sim to notice")
            n = rendered(watcher)
            time.sleep(1.5)  # the state is published at 1 Hz
            assert rendered(watcher) == n
    finally:
        lc.stop()
