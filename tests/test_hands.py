"""Hands as inputs to GEO: wrist markers streamed with the cap, found by mocap_client, published
in HeadPose@2, and GEO's person model follows them (without wrist markers it keeps the posture)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from interfaces.codec import decode, encode
from interfaces.messages import HeadPose
from modules.geo.mental_rotation import MentalRotation
from modules.geo.perspective import assess
from modules.geo.view import eye_view
from modules.geo.world_model import GeoInputError, WorldModel
from modules.mocap_client.cap_model import from_person
from modules.mocap_client.head_pose import head_pose_message
from modules.mocap_client.tracker import MultiTracker
from modules.mocap_client.wrists import WristTracker
from sim.markers import MarkerSynth
from sim.player import WorldPlayer
from sim.truth import TruthOracle
from sim.world import load_scenario


def test_the_wrist_is_on_the_arm_and_gives_the_hand_back():
    sc = load_scenario("moving_hand")
    person = sc.knowledge.person("alice")
    assert person.wrist_markers == ("left", "right")
    for t in (0.0, 5.4, 7.0):
        posture = WorldPlayer(sc.knowledge, sc.world).posture(t)
        back = person.posture_from_wrists(person.wrist_markers_world(posture))
        assert np.allclose(back.left_hand_m, posture.left_hand_m) and np.allclose(
            back.right_hand_m, posture.right_hand_m
        )
    assert load_scenario("face_to_face").knowledge.person("alice").wrist_markers == ()


def test_mocap_finds_the_wrists_among_the_cap_markers_as_the_hand_rises():
    sc = load_scenario("moving_hand")
    person = sc.knowledge.person("alice")
    player = WorldPlayer(sc.knowledge, sc.world)
    synth = MarkerSynth(person, noise_mm=0.5, dropout=0.05, seed=3)
    tracker = MultiTracker([from_person(person)])
    wrists = WristTracker(person.wrist_markers, person.wrist_markers_world())
    errs, seen = [], 0
    for k in range(int(12.0 * 120)):
        t = k / 120.0
        stamp = int(t * 1e9)
        T_head, posture = player.head_pose(t)[0], player.posture(t)
        f = synth.frame(T_head, posture=posture)
        outs = tracker.step(stamp, f.unlabelled_m)
        free = np.ones(len(f.unlabelled_m), dtype=bool)
        for o in outs:
            free[o.assignment[o.assignment >= 0]] = False
        got = wrists.step(stamp, f.unlabelled_m, free, T_head[:3, 3])
        true = person.wrist_markers_world(posture)
        for side, (p, age) in got.items():
            if age == 0.0:
                seen += 1
                errs.append(np.linalg.norm(p - true[side]))
        if k == 7 * 120:  # the hand up: the message carries it
            msg = decode(encode(head_pose_message(outs[0], got)), HeadPose)
            assert {h.side for h in msg.hands} == {"left", "right"}
    assert seen > 0.9 * 2 * 12 * 120 * 0.95 and np.percentile(errs, 99) < 0.003


@pytest.fixture(scope="module")
def laptop_views():
    """GEO's Watch of the laptop at 7 s of hand_occlusion (left hand raised), with and without the
    wrist markers, and the truth's."""
    sc = load_scenario("hand_occlusion")
    k = sc.knowledge
    person = k.person("alice")
    st = WorldPlayer(k, sc.world).state(7.0)
    world = WorldModel(k)
    mr = MentalRotation(list(world.elements.values()))
    try:
        for o in k.objects:
            world.set_object(o.object_id, st.T_world_objects[o.name], 1)
        world.set_head("alice", st.T_world_head, 1)
        world.set_neck(sc.world.pan_rad, sc.world.tilt_rad, 1)
        view = eye_view("alice", st.T_world_head, person.p_head_eyes, person.fov_deg, 320, 240)

        def laptop() -> float:
            a = assess(world, mr, view, viewer=world.person_ids["alice"])
            return next(e.watch for e in a.elements if e.name == "laptop")

        before = laptop()
        world.set_hands("alice", person.wrist_markers_world(st.posture))
        after = laptop()
    finally:
        mr.close()
    truth = next(w.watch for w in TruthOracle(k).see(st, sc.world.pan_rad, sc.world.tilt_rad) if w.name == "laptop")
    return before, after, truth, world


def test_geo_follows_the_hands_and_agrees_with_the_truth(laptop_views):
    before, after, truth, _ = laptop_views
    assert before == pytest.approx(0.759, abs=0.01)  # the knowledge's posture, as the issue measured
    assert after == pytest.approx(truth, abs=0.01) and truth == pytest.approx(0.634, abs=0.01)


def test_implausible_hands_are_refused_and_change_nothing(laptop_views):
    *_, world = laptop_views
    before = world.postures["alice"]
    with pytest.raises(GeoInputError, match="left wrist .* from the shoulder"):
        world.set_hands("alice", {"left": np.array([5.0, 0.0, 1.0])})
    with pytest.raises(GeoInputError, match="not a finite point"):
        world.set_hands("alice", {"right": np.array([np.nan, 0.0, 1.0])})
    with pytest.raises(GeoInputError, match="unknown person"):
        world.set_hands("bob", {"left": np.zeros(3)})
    assert world.postures["alice"] is before
    world.set_hands("alice", {"elbow": np.zeros(3)})  # not a hand with a wrist marker: ignored
    assert world.postures["alice"] is before
    assert replace(before) == before


@pytest.mark.parametrize("cap", ["markers", "rigid-body"])
def test_the_wrists_go_over_natnet_with_the_cap(cap):
    """The simulator's NatNet stream (decoded by the `natnet` PyPI client) carries the wrist
    markers among NatNet's unlabelled markers (model id 0: they belong to no Motive asset), where
    mocap_client's wrist tracker finds them; with the cap as unlabelled markers too, or as a rigid body."""
    import time

    from natnet import NatNetClient

    from modules.mocap_client.sources.natnet import axis_rotation, unlabelled_points
    from sim import natnet_packets as nn
    from sim.markers import natnet_frame, natnet_model
    from sim.natnet_server import NatNetServer

    sc = load_scenario("moving_hand")
    person = sc.knowledge.person("alice")
    player = WorldPlayer(sc.knowledge, sc.world)
    server = NatNetServer(command_port=0, model_definitions=natnet_model(person, cap=cap)).start()
    client = NatNetClient(
        server_ip_address="127.0.0.1", local_ip_address="127.0.0.1", command_port=server.port, use_multicast=False
    )
    frames = []
    client.on_data_frame_received_event.handlers.append(frames.append)
    try:
        client.connect(timeout=3.0)
        synth = MarkerSynth(person, noise_mm=0.0, seed=5)
        t = 7.0  # the left hand up before the eyes
        T, posture = player.head_pose(t)[0], player.posture(t)
        s = synth.frame(T, posture=posture)
        assert len(s.unlabelled_m) == len(person.marker_labels) + 2
        packet = nn.frame_of_data(natnet_frame(1, s, person, T, 10**9, t, cap=cap))
        t0 = time.monotonic()
        while not frames and time.monotonic() - t0 < 3.0:  # the client may drop frames while it connects
            assert server.send_frame(packet) == 1
            client.update_sync()
            time.sleep(0.02)
    finally:
        client.shutdown()
        server.stop()
    # the client's reading of the frame: NatNet's unlabelled markers, from Motive's Y up to our Z up
    R = axis_rotation("y")
    cloud = np.asarray(unlabelled_points(frames[0]), dtype=float) @ R.T
    true = person.wrist_markers_world(posture)
    if cap == "rigid-body":  # the cap is Motive's asset: only the wrists are unlabelled
        assert len(cloud) == 2
        for p in true.values():
            assert np.min(np.linalg.norm(cloud - p, axis=1)) < 1e-5
        return
    tracker = MultiTracker([from_person(person)])
    outs = tracker.step(10**9, cloud)
    free = np.ones(len(cloud), dtype=bool)
    free[outs[0].assignment[outs[0].assignment >= 0]] = False
    got = WristTracker(person.wrist_markers, person.wrist_markers_world(posture)).step(10**9, cloud, free, T[:3, 3])
    true = person.wrist_markers_world(posture)
    assert set(got) == {"left", "right"}
    assert all(np.linalg.norm(got[k][0] - true[k]) < 1e-5 for k in got)  # float32 on the wire
