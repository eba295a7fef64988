"""Hands as inputs to GEO: wrist markers and hand clusters (3 markers, rigid) streamed with the cap,
found by mocap_client (a cluster fitted with the one Kabsch), published in HeadPose@3, and GEO's
person model follows them (without hand markers it keeps the posture)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shared_attention.interfaces.codec import decode, encode
from shared_attention.interfaces.messages import HeadPose
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.perspective import assess
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import GeoInputError, WorldModel
from shared_attention.modules.mocap_client.cap_model import from_person
from shared_attention.modules.mocap_client.hand_clusters import HandClusterTracker
from shared_attention.modules.mocap_client.head_pose import head_pose_message
from shared_attention.modules.mocap_client.tracker import MultiTracker
from shared_attention.modules.mocap_client.wrists import hand_trackers
from shared_attention.scene.scenario import BUILTIN_DIR, ScenarioError
from shared_attention.scene.transforms import T_from_pose, look_rotation, make_T
from shared_attention.sim.markers import MarkerSynth
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.truth import TruthOracle
from shared_attention.sim.world import load_scenario, parse_scenario


def test_the_wrist_and_the_cluster_give_the_hand_back():
    sc = load_scenario("moving_hand")
    person = sc.knowledge.person("alice")
    assert person.wrist_markers == ("right",) and person.hand_clusters == ("left",)
    for t in (0.0, 5.4, 7.0):
        posture = WorldPlayer(sc.knowledge, sc.world).posture(t)
        markers = person.hand_markers_world(posture)
        assert markers["left"].shape == (3, 3) and markers["right"].shape == (1, 3)
        back = person.posture_from_wrists(person.wrist_markers_world(posture), person.T_world_hands(posture))
        assert np.allclose(back.left_hand_m, posture.left_hand_m) and np.allclose(
            back.right_hand_m, posture.right_hand_m
        )
        # the cluster's orientation is the one the body model derives from the shoulder: same boxes
        for (n0, e0, T0), (n1, e1, T1) in zip(person.body_boxes(posture), person.body_boxes(back), strict=True):
            assert n0 == n1 and np.allclose(e0, e1) and np.allclose(T0, T1, atol=1e-9), n0
    assert load_scenario("face_to_face").knowledge.person("alice").wrist_markers == ()


def _knowledge_with(extra: str):
    """moving_hand's knowledge with its ``hand_clusters`` line replaced by ``extra``."""
    src = (BUILTIN_DIR / "moving_hand.yaml").read_text()
    return parse_scenario(src.replace("      hand_clusters: [left]", extra), "<test>").knowledge


def test_the_knowledge_refuses_bad_hand_markers():
    with pytest.raises(ScenarioError, match="wrist marker already"):
        _knowledge_with("      hand_clusters: [right]")
    with pytest.raises(ScenarioError, match="exactly 3 markers"):
        _knowledge_with("      hand_clusters: [left]\n      hand_cluster_in_hand_m: {A: [0, 0, 0], B: [0.05, 0, 0]}")
    with pytest.raises(ScenarioError, match="differ"):  # an equilateral cluster: markers not known apart
        _knowledge_with(
            "      hand_clusters: [left]\n"
            "      hand_cluster_in_hand_m: {A: [0, 0, 0], B: [0.06, 0, 0], C: [0.03, 0.052, 0]}"
        )
    k = _knowledge_with(
        "      hand_clusters: [left]\n"
        "      hand_cluster_in_hand_m: {A: [0, 0, 0.02], B: [0.08, 0, 0.02], C: [0.02, 0.045, 0.02]}"
    )
    assert np.allclose(k.person("alice").p_hand_cluster[1], [0.08, 0, 0.02])


def test_mocap_finds_the_wrist_and_the_cluster_among_the_cap_markers_as_the_hand_rises():
    sc = load_scenario("moving_hand")
    person = sc.knowledge.person("alice")
    player = WorldPlayer(sc.knowledge, sc.world)
    synth = MarkerSynth(person, noise_mm=0.5, dropout=0.05, strays=2, seed=3)
    tracker = MultiTracker([from_person(person)])
    wrists, clusters = hand_trackers([person], {"alice"})
    errs, rot_deg, seen = {"left": [], "right": []}, [], {"left": 0, "right": 0}
    n = int(12.0 * 120)
    for k in range(n):
        t = k / 120.0
        stamp = int(t * 1e9)
        T_head, posture = player.head_pose(t)[0], player.posture(t)
        f = synth.frame(T_head, posture=posture)
        outs = tracker.step(stamp, f.unlabelled_m)
        free = np.ones(len(f.unlabelled_m), dtype=bool)
        for o in outs:
            free[o.assignment[o.assignment >= 0]] = False
        got = clusters["alice"].step(stamp, f.unlabelled_m, free, T_head[:3, 3])
        got |= wrists["alice"].step(stamp, f.unlabelled_m, free, T_head[:3, 3])
        true_T = person.T_world_hands(posture)["left"]
        if "left" in got and got["left"][1] == 0.0:
            T = got["left"][0]
            seen["left"] += 1
            errs["left"].append(np.linalg.norm(T[:3, 3] - true_T[:3, 3]))
            c = (np.trace(T[:3, :3].T @ true_T[:3, :3]) - 1.0) / 2.0
            rot_deg.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
        if "right" in got and got["right"][1] == 0.0:
            seen["right"] += 1
            errs["right"].append(np.linalg.norm(got["right"][0] - person.wrist_markers_world(posture)["right"]))
        if k == 7 * 120:  # the hand up before the eyes: the message carries both
            msg = decode(encode(head_pose_message(outs[0], got)), HeadPose)
            by_side = {h.side: h for h in msg.hands}
            assert set(by_side) == {"left", "right"} and by_side["right"].quat_xyzw is None
            assert np.allclose(by_side["left"].p_world_m, true_T[:3, 3], atol=0.004)
    # a cluster is seen whole in 0.95^3 of the frames, a wrist in 0.95
    assert seen["left"] > 0.95 * n * 0.95**3 and seen["right"] > 0.95 * n * 0.95
    assert np.percentile(errs["left"], 99) < 0.003 and np.percentile(rot_deg, 99) < 2.0
    assert np.percentile(errs["right"], 99) < 0.003


def test_a_cluster_is_known_by_its_distances_not_by_nearness():
    """Beside a decoy nearer the hand's last place (the cluster with one marker 10 mm off: two
    distances of three right) and loose points, the tracker takes the three that fit; with one
    marker gone it holds the last fit, then lets go."""
    person = load_scenario("moving_hand").knowledge.person("alice")
    T = person.T_world_hands()["left"]
    tr = HandClusterTracker(("left",), person.p_hand_cluster, {"left": T})
    true = person.hand_markers_world()["left"]
    decoy = true + [0.0, 0.05, -0.01]
    decoy[2] += 0.012 * (decoy[2] - decoy[0]) / np.linalg.norm(decoy[2] - decoy[0])  # edge 0-2 12 mm long
    true = true + [0.0, 0.0, 0.02]
    T = T.copy()
    T[2, 3] += 0.02
    loose = T[:3, 3] + np.array([[0.0, -0.15, 0.0], [0.0, 0.0, -0.16]])  # beyond any edge from the rest
    cloud = np.vstack([loose, decoy, true[::-1]])
    free = np.ones(len(cloud), dtype=bool)
    got = tr.step(0, cloud, free, None)
    assert np.allclose(got["left"][0], T, atol=1e-9)
    assert free.tolist() == [True] * 5 + [False] * 3  # its points are taken, the rest left free
    got = tr.step(int(0.2e9), cloud[:7], np.ones(7, dtype=bool), None)  # one marker gone: held
    assert got["left"][1] == pytest.approx(0.2) and np.allclose(got["left"][0], T)
    assert tr.step(int(0.6e9), cloud[[0, 1, 5, 6]], np.ones(4, dtype=bool), None) == {}  # past hold_s


C3D = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "c3d" / "vicon_zerowire.c3d"


@pytest.mark.skipif(not C3D.exists(), reason=f"real recording not found: {C3D} (see the data MANIFEST.md)")
def test_real_vicon_wrist_bar_and_finger_markers_as_hand_clusters():
    """vicon_zerowire.c3d (Plug-in Gait, 100 Hz, walking): each hand's wrist bar (WRA, WRB) and finger
    (FIN) markers as a 3-marker cluster. The layout is taken from the first frame; in every frame
    the tracker finds the hand among all 39 body markers (unlabelled, shuffled) and fits it."""
    from shared_attention.modules.mocap_client.sources.c3d import read_c3d

    rec = read_c3d(C3D)
    rng = np.random.default_rng(0)
    for side in "LR":
        names = [f"{side}WRA", f"{side}WRB", f"{side}FIN"]
        idx = [rec.labels.index(n) for n in names]
        P0 = rec.points_m[0, idx]
        c0 = P0.mean(axis=0)
        R0 = look_rotation(P0[2] - (P0[0] + P0[1]) / 2.0)  # X from the wrist to the finger
        layout = (P0 - c0) @ R0  # the markers in that hand frame
        tr = HandClusterTracker(("hand",), layout, {"hand": make_T(R0, c0)}, tol_m=0.008, max_rms_m=0.004)
        found, rms, errs = 0, [], []
        for f in range(rec.n_frames):
            pts = rec.points_m[f]
            ok = np.all(np.isfinite(pts), axis=1)
            order = rng.permutation(np.nonzero(ok)[0])
            got = tr.step(int(f * 1e7), pts[order], np.ones(len(order), dtype=bool), None)
            if "hand" in got and got["hand"][1] == 0.0:
                found += 1
                rms.append(tr.rms_m["hand"])
                T = got["hand"][0]
                errs.append(np.max(np.linalg.norm(layout @ T[:3, :3].T + T[:3, 3] - pts[idx], axis=1)))
        assert found == rec.n_frames, (side, found)
        # the wrist flexes a little under the finger marker: millimetres, not a wrong triple
        assert np.median(rms) < 0.0015 and np.max(errs) < 0.006, (side, np.median(rms), np.max(errs))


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


def test_geo_follows_the_hand_cluster_and_agrees_with_the_truth():
    """moving_hand at 7 s: the left hand (a cluster) is up before the eyes. GEO's Watch of the laptop
    from the knowledge's posture, then from the cluster's fit through HeadPose@3, against the truth."""
    sc = load_scenario("moving_hand")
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
        rng = np.random.default_rng(1)
        markers = person.hand_markers_world(st.posture)["left"] + rng.normal(0.0, 0.0005, (3, 3))
        hand = HandClusterTracker(("left",), person.p_hand_cluster, person.T_world_hands())
        got = hand.step(1, markers, np.ones(3, dtype=bool), None)
        o = MultiTracker([from_person(person)]).step(1, person.markers_world(st.T_world_head))[0]
        msg = decode(encode(head_pose_message(o, got)), HeadPose)
        hands = {h.side: T_from_pose(h.p_world_m, h.quat_xyzw) for h in msg.hands}
        world.set_hands("alice", {}, hands)
        after = laptop()
        with pytest.raises(GeoInputError, match="no proper rotation"):
            world.set_hands("alice", {}, {"left": np.diag([1.0, 1.0, -1.0, 1.0]) @ hands["left"]})
    finally:
        mr.close()
    truth = next(w.watch for w in TruthOracle(k).see(st, sc.world.pan_rad, sc.world.tilt_rad) if w.name == "laptop")
    assert truth < 0.5 < before  # the raised hand ends the attention; the knowledge's posture does not know
    assert after == pytest.approx(truth, abs=0.01), (before, after, truth)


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
def test_the_hand_markers_go_over_natnet_with_the_cap(cap):
    """The simulator's NatNet stream (decoded by the `natnet` PyPI client) carries the wrist
    markers among NatNet's unlabelled markers (model id 0: they belong to no Motive asset), where
    mocap_client's wrist tracker finds them; with the cap as unlabelled markers too, or as a rigid body."""
    import time

    from natnet import NatNetClient
    from shared_attention.modules.mocap_client.sources.natnet import axis_rotation, unlabelled_points
    from shared_attention.sim import natnet_packets as nn
    from shared_attention.sim.markers import natnet_frame, natnet_model
    from shared_attention.sim.natnet_server import NatNetServer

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
        assert len(s.unlabelled_m) == len(person.marker_labels) + 4  # a wrist marker, a 3-marker cluster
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
    true = np.vstack(list(person.hand_markers_world(posture).values()))
    if cap == "rigid-body":  # the cap is Motive's asset: only the hand markers are unlabelled
        assert len(cloud) == 4
        for p in true:
            assert np.min(np.linalg.norm(cloud - p, axis=1)) < 1e-5
        return
    tracker = MultiTracker([from_person(person)])
    outs = tracker.step(10**9, cloud)
    free = np.ones(len(cloud), dtype=bool)
    free[outs[0].assignment[outs[0].assignment >= 0]] = False
    wrists, clusters = hand_trackers([person], {"alice"})
    got = clusters["alice"].step(10**9, cloud, free, T[:3, 3]) | wrists["alice"].step(10**9, cloud, free, T[:3, 3])
    assert set(got) == {"left", "right"}
    assert np.linalg.norm(got["right"][0] - person.wrist_markers_world(posture)["right"]) < 1e-5  # float32
    assert np.allclose(got["left"][0], person.T_world_hands(posture)["left"], atol=1e-4)
