"""mocap_client's NatNet source against the simulator's NatNet server over UDP loopback, and the
libmotioncapture source with its "mock" system (no hardware)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from shared_attention.interfaces.codec import decode, encode
from shared_attention.interfaces.messages import MarkerFrame
from shared_attention.modules.mocap_client.cap_model import from_person, from_rigid_body
from shared_attention.modules.mocap_client.sources.libmotioncapture import LibMotionCaptureSource
from shared_attention.modules.mocap_client.sources.natnet import NatNetSource
from shared_attention.modules.mocap_client.tracker import PersonTracker
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import make_T, rot_z

natnet_server = pytest.importorskip("shared_attention.sim.natnet_server", reason="sim/natnet_server.py not written yet")
sim_markers = pytest.importorskip("shared_attention.sim.markers", reason="sim/markers.py not written yet")
from shared_attention.sim import natnet_packets  # noqa: E402

PERSON = load_knowledge("face_to_face").persons[0]


@pytest.mark.parametrize("cap", ["markers", "rigid-body"])
def test_natnet_udp_gives_the_same_head_poses_as_the_zenoh_port(cap):
    """The simulator streams as Motive does (its own 10 MHz clock, Y up, model ids in the labelled list):
    with the cap as unlabelled markers (no Motive asset) the tracker sees the same points as on the Zenoh
    port; with the cap as a Motive rigid body its markers are labelled (model id 1), only the strays are
    unlabelled, and the rigid body gives the pose."""
    model = sim_markers.natnet_model(PERSON, cap=cap)
    server = natnet_server.NatNetServer("127.0.0.1", 0, model_definitions=model).start()
    assert server.clock.hz != 1_000_000_000
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=server.port, retry_s=0.5)
    stop = threading.Event()
    got: list = []

    def consume() -> None:
        for f in src.frames(stop):
            got.append(f)

    th = threading.Thread(target=consume, daemon=True)
    th.start()
    synth = sim_markers.MarkerSynth(PERSON, noise_mm=0.5, dropout=0.2, strays=2, seed=3)
    zenoh_frames, truth = [], {}
    try:
        deadline = time.monotonic() + 5.0
        while not (server.clients and src.descriptions is not None) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert server.clients, "the NatNet source never connected"
        T0 = PERSON.T_world_head_nominal()
        t0 = time.time_ns()
        for i in range(120):
            stamp = t0 + i * 8_333_333
            while time.time_ns() < stamp:
                time.sleep(0.0005)
            T = T0 @ make_T(rot_z(0.4 * np.sin(i / 20)))
            truth[i] = T
            s = synth.frame(T)
            pts = [tuple(float(x) for x in p) for p in s.unlabelled_m]
            msg = MarkerFrame(stamp_ns=stamp, frame_number=i, positions_m=pts)
            zenoh_frames.append(decode(encode(msg), MarkerFrame))  # what the Zenoh port carries
            server.send_frame(
                natnet_packets.frame_of_data(
                    sim_markers.natnet_frame(i, s, PERSON, T, server.clock.ticks(stamp), stamp * 1e-9, cap=cap)
                )
            )
        deadline = time.monotonic() + 3.0
        while len(got) < 120 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        stop.set()
        th.join(timeout=3.0)
        server.stop()
    assert src.status["connected"] or len(got) == 120
    assert len(got) >= 115, f"only {len(got)} of 120 frames over UDP"
    assert src.status["clock_hz"] == server.clock.hz
    cap_model = from_person(PERSON)
    tz, tn = PersonTracker(cap_model), PersonTracker(cap_model)
    by_number = {f.frame_number: f for f in got}
    compared = 0
    for m in zenoh_frames:
        oz = tz.step(m.stamp_ns, np.array(m.positions_m).reshape(-1, 3))
        f = by_number.get(m.frame_number)
        if f is None:
            continue
        assert abs(f.stamp_ns - m.stamp_ns) < 2e6  # mid-exposure, through the server's own clock
        if cap == "rigid-body":
            assert len(f.positions_m) == 2  # the strays only: the cap's markers belong to the asset
            if "cap_alice" in f.rigid_bodies:
                np.testing.assert_allclose(f.rigid_bodies["cap_alice"], truth[m.frame_number], atol=2e-6)
                compared += 1
            continue
        on = tn.step(m.stamp_ns, f.positions_m)  # the same stamps: the filter's output depends on them
        if oz is None or on is None:
            assert oz is None and on is None
            continue
        assert on.stale == oz.stale and on.markers_used == oz.markers_used
        np.testing.assert_allclose(on.T_world_head, oz.T_world_head, atol=2e-5)  # float32 on the wire
        compared += 1
    assert compared >= 80
    if cap == "rigid-body":  # the rigid body's own marker definition (Y up on the wire) as the cap model
        names, p = src.rigid_body_markers("1")
        cap_rb = from_rigid_body("alice", names, p)
        np.testing.assert_allclose(cap_rb.p_head_markers, cap_model.p_head_markers, atol=1e-6)


def test_natnet_absent_server_says_so_and_retries():
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=1, retry_s=0.2)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [None for _ in src.frames(stop)], daemon=True)
    th.start()
    time.sleep(1.0)
    stop.set()
    th.join(timeout=2.0)
    assert not th.is_alive()
    assert src.status["connected"] is False and "cannot connect" in src.status["error"]
    assert src.status["reconnects"] >= 2


def test_libmotioncapture_mock_rigid_body():
    src = LibMotionCaptureSource("mock", options={"rigid_bodies": "cap(1.5,0.2,1.2,0.7071068,0,0,0.7071068)"})
    stop = threading.Event()
    frames = []
    for f in src.frames(stop):
        frames.append(f)
        if len(frames) == 3:
            stop.set()
    T = frames[-1].rigid_bodies["cap"]
    np.testing.assert_allclose(T[:3, 3], [1.5, 0.2, 1.2], atol=1e-6)
    np.testing.assert_allclose(T[:3, 0], [0.0, 1.0, 0.0], atol=1e-6)  # yawed 90 deg: X looks along +Y
    assert src.status["connected"]


def test_libmotioncapture_frames_are_stamped_by_the_components_clock():
    src = LibMotionCaptureSource(
        "mock", options={"rigid_bodies": "cap(1.5,0.2,1.2,1,0,0,0)"}, now_ns=lambda: 123_456_789
    )
    frame = next(iter(src.frames(threading.Event())))
    assert frame.stamp_ns == 123_456_789
