"""The hands over real Zenoh between processes: the simulator streams moving_hand's hand markers (a
3-marker cluster on the left hand, a wrist marker on the right) with the cap, mocap_client publishes
them in HeadPose@3 (the cluster as a fitted hand pose), where they follow the truth."""

from __future__ import annotations

import time

import numpy as np
import pytest
from shared_attention.interfaces.messages import GroundTruth, HeadPose
from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import load_scenario

pytestmark = pytest.mark.system


def test_mocap_client_publishes_the_hands_the_simulator_streams(tmp_path):
    sc = load_scenario("moving_hand")
    person = sc.knowledge.person("alice")
    player = WorldPlayer(sc.knowledge, sc.world)
    lc = Launch(
        ["sim", "mocap_client"], tmp_path, scenario="moving_hand", record_rrd=False, quiet=True, warm_spares=False
    )
    poses: list[HeadPose] = []
    truths: list[GroundTruth] = []
    try:
        lc.start(timeout_s=90)
        client = Client(lc.router)
        try:
            client.subscribe("mocap_client", "head_pose", HeadPose, poses.append)
            client.subscribe("sim", "ground_truth", GroundTruth, truths.append)
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and (not truths or truths[-1].t_s < 8.0):
                time.sleep(0.2)
        finally:
            client.close()
    finally:
        lc.stop()
    assert truths and truths[-1].t_s >= 8.0, "the simulator's timeline did not run"
    start_ns = truths[-1].stamp_ns - int(truths[-1].t_s * 1e9)
    with_hands = [p for p in poses if p.hands]
    assert len(with_hands) > 0.8 * len(poses) > 40  # 120 Hz, fewer on a starved machine
    errs, up = [], 0
    for p in with_hands[:: max(1, len(with_hands) // 100)]:
        t_s = (p.stamp_ns - start_ns) * 1e-9
        posture = player.posture(t_s)
        true = {
            **person.wrist_markers_world(posture),
            **{s: T[:3, 3] for s, T in person.T_world_hands(posture).items()},
        }
        for h in p.hands:
            assert (h.quat_xyzw is not None) == (h.side == "left")  # the left hand's cluster: a pose
            if h.age_s == 0.0:
                errs.append(float(np.linalg.norm(np.array(h.p_world_m) - true[h.side])))
                up += h.side == "left" and 6.0 <= t_s <= 8.5
    assert up > 3  # seen while the left hand was up before the eyes
    assert np.percentile(errs, 95) < 0.005, np.percentile(errs, [50, 95, 100])
