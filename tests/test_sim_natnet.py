"""The NatNet server, decoded by the `natnet` PyPI client over UDP loopback: what it sends is what
Motive sends (its own clock frequency in the server info, Y up, model ids in the labelled list)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from natnet import NatNetClient
from shared_attention.scene.transforms import pose_from_T
from shared_attention.sim import natnet_packets as nn
from shared_attention.sim.markers import MarkerSynth, natnet_frame, natnet_model
from shared_attention.sim.natnet_server import NatNetServer
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import load_scenario


@pytest.fixture()
def link():
    sc = load_scenario("face_to_face")
    person = sc.knowledge.person("alice")
    server = NatNetServer(command_port=0, model_definitions=natnet_model(person, cap="rigid-body")).start()
    client = NatNetClient(
        server_ip_address="127.0.0.1",
        local_ip_address="127.0.0.1",
        command_port=server.port,
        use_multicast=False,
    )
    frames, descs = [], []
    client.on_data_frame_received_event.handlers.append(frames.append)
    client.on_data_description_received_event.handlers.append(descs.append)
    client.connect(timeout=3.0)
    yield sc, person, server, client, frames, descs
    client.shutdown()
    server.stop()


def _pump(client, until, timeout_s=2.0):
    t0 = time.monotonic()
    while not until() and time.monotonic() - t0 < timeout_s:
        client.update_sync()
        time.sleep(0.005)


def test_connect_model_and_frames_decode_to_what_was_sent(link):
    sc, person, server, client, frames, descs = link
    assert client.server_info.nat_net_protocol_version == nn_version(3, 0)
    assert client.server_info.application_name == "shared-attention sim"
    client.request_modeldef()
    _pump(client, lambda: descs)
    assert descs[0].marker_sets[0].name == "cap_alice"
    assert descs[0].marker_sets[0].marker_names == person.marker_labels
    rb = descs[0].rigid_bodies[0]
    assert rb.name == "cap_alice" and rb.id_num == 1
    Y = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # our Z-up world as Motive's Y-up one
    assert np.allclose([m.pos for m in rb.markers], person.p_head_markers @ Y.T, atol=1e-6)
    import socket
    import struct

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:  # a connect, read byte by byte
        raw.settimeout(2.0)
        raw.sendto(struct.pack("<HH", nn.NAT_CONNECT, 5) + b"Ping\0", ("127.0.0.1", server.port))
        info, _ = raw.recvfrom(4096)
        raw.sendto(struct.pack("<HH", nn.NAT_DISCONNECT, 1) + b"\0", ("127.0.0.1", server.port))
        deadline = time.monotonic() + 2.0
        while len(server.clients) > 1 and time.monotonic() < deadline:
            time.sleep(0.01)
    assert struct.unpack_from("<H", info)[0] == nn.NAT_SERVERINFO
    assert struct.unpack_from("<Q", info, 4 + 264)[0] == server.clock.hz == nn.SIM_CLOCK_HZ != 10**9

    player = WorldPlayer(sc.knowledge, sc.world)
    synth = MarkerSynth(person, noise_mm=0.5, dropout=0.2, strays=1, seed=4)
    sent = []
    for i in range(20):
        T = player.head_pose(3.0 + i / 120)[0]
        s = synth.frame(T)
        sent.append((s, T))
        assert (
            server.send_frame(
                nn.frame_of_data(natnet_frame(100 + i, s, person, T, 10**9 + i, i / 120, cap="rigid-body"))
            )
            == 1
        )
    _pump(client, lambda: len(frames) >= 20)
    assert [f.prefix.frame_number for f in frames] == list(range(100, 120))
    M = np.eye(4)
    M[:3, :3] = Y
    for f, (s, T) in zip(frames, sent, strict=True):
        seen = [p @ Y.T for p in s.labelled_m if p is not None]
        assert np.allclose(f.unlabeled_marker_pos, seen, atol=1e-6)  # "other markers": the asset's own
        labelled = [(0.0, 0.0, 0.0) if p is None else p @ Y.T for p in s.labelled_m]
        assert np.allclose(f.marker_sets[0].marker_pos_list, labelled, atol=1e-6)
        cap = [m for m in f.labeled_markers if m.model_id == 1]
        strays = [m for m in f.labeled_markers if m.model_id == 0]
        assert [m.occluded for m in cap] == [p is None for p in s.labelled_m]
        assert np.allclose([m.pos for m in strays], s.strays_m @ Y.T, atol=1e-6)
        if sum(p is not None for p in s.labelled_m) >= 3:
            pos, quat = pose_from_T(M @ T @ M.T)
            assert f.rigid_bodies[0].tracking_valid
            assert np.allclose(f.rigid_bodies[0].pos, pos, atol=1e-6)
            assert np.allclose(f.rigid_bodies[0].rot, quat, atol=1e-6)
    assert frames[-1].suffix.stamp_camera_mid_exposure == 10**9 + 19
    assert frames[-1].suffix.stamp_transmit >= server.clock.ticks(time.time_ns()) - nn.SIM_CLOCK_HZ  # sent now
    assert sum(len(s.unlabelled_m) for s, _ in sent) < 20 * 6  # dropouts happened


def test_drop_makes_the_server_silent(link):
    _, person, server, client, frames, _ = link
    frame = nn.frame_of_data(nn.Frame(1, unlabelled_m=[(0.1, 0.2, 0.3)]))
    server.drop(0.3)
    assert server.send_frame(frame) == 0
    _pump(client, lambda: frames, timeout_s=0.1)
    assert not frames
    time.sleep(0.35)
    assert server.send_frame(frame) == 1
    _pump(client, lambda: frames)
    assert np.allclose(frames[0].unlabeled_marker_pos, [(0.1, 0.2, 0.3)])


def test_bad_request_is_answered_and_server_keeps_running(link):
    _, _, server, client, frames, _ = link
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(b"\x01", ("127.0.0.1", server.port))  # too short
    s.sendto(nn.packet(77, b"x\0"), ("127.0.0.1", server.port))  # unknown request
    s.settimeout(1.0)
    data, _ = s.recvfrom(1024)
    assert nn.parse_request(data)[0] == nn.NAT_UNRECOGNIZED_REQUEST
    s.close()
    assert server.bad_requests == 2
    assert server.send_frame(nn.frame_of_data(nn.Frame(5))) >= 1
    _pump(client, lambda: frames)
    assert frames[0].prefix.frame_number == 5


def nn_version(*c):
    from natnet import Version

    return Version(*c)
