"""mocap_client's NatNet source on packets built here to the NatNet 3.0 byte layout, as Motive 2.1 sends
them (the layout read from real captures), through the real client path (the ``natnet``
library's sockets and threads, our source): a clock of 3 312 787 Hz, model ids in the labelled list,
the rigid body's own markers in "other markers", Y up. Written from the specification, not from
sim/natnet_packets.py."""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from shared_attention.modules.mocap_client.component import rigid_body_name
from shared_attention.modules.mocap_client.sources.natnet import NatNetSource, unlabelled_points

CLOCK_HZ = 3_312_787  # Motive 2.1's high-resolution clock in one real capture
RATE_HZ = 120.0
A_YUP_FROM_ZUP = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Motive: X, Y up, Z toward the viewer


# --- NatNet 3.0 packets, byte by byte (little endian; uint16 message id, uint16 payload size) -----------


def _pkt(message_id: int, payload: bytes) -> bytes:
    return struct.pack("<HH", message_id, len(payload)) + payload


def server_info(version=(3, 0, 0, 0), clock_hz=CLOCK_HZ) -> bytes:
    name = b"Motive".ljust(256, b"\0")
    return _pkt(
        1, name + bytes([2, 1, 0, 0]) + bytes(version) + struct.pack("<QHB4B", clock_hz, 1511, 0, 239, 255, 42, 99)
    )


def model_def(version=(3, 0)) -> bytes:
    p_body = [(0.08, 0.05, 0.0), (-0.07, 0.06, 0.03), (-0.07, -0.05, 0.04), (0.02, 0.0, 0.1)]
    out = struct.pack("<I", 2)
    out += struct.pack("<I", 0) + b"cap\0" + struct.pack("<I", 4) + b"M1\0M2\0M3\0M4\0"  # marker set
    out += struct.pack("<I", 1) + b"cap\0" + struct.pack("<iifff", 2, -1, 0, 0, 0)  # rigid body id 2
    out += struct.pack("<I", 4) + b"".join(struct.pack("<fff", *p) for p in p_body)
    out += b"".join(struct.pack("<i", i + 1) for i in range(4))  # active labels (3.0+)
    if version >= (4, 0):
        out += b"M1\0M2\0M3\0M4\0"  # marker names (4.0+)
    return _pkt(5, out)


def frame(number: int, p_rb, q_xyzw, markers, strays, mid: int, tx: int, bad_name: bool = False) -> bytes:
    """Frame of data: marker sets, other markers, rigid bodies, skeletons, labelled markers, force
    plates, devices, suffix (timecode, timestamp, 3 high-resolution stamps, params, end of data)."""
    out = struct.pack("<I", number) + struct.pack("<I", 1)
    out += (b"\xff\xfecap\0" if bad_name else b"cap\0") + struct.pack("<I", len(markers))
    out += b"".join(struct.pack("<fff", *m) for m in markers)
    out += struct.pack("<I", len(markers)) + b"".join(struct.pack("<fff", *m) for m in markers)  # other markers
    out += struct.pack("<I", 1) + struct.pack("<i3f4ffh", 2, *p_rb, *q_xyzw, 0.0002, 0x01)
    out += struct.pack("<I", 0)  # skeletons
    lab = [((2 << 16) | (i + 1), m) for i, m in enumerate(markers)] + [(100 + k, s) for k, s in enumerate(strays)]
    out += struct.pack("<I", len(lab)) + b"".join(struct.pack("<i3ffhf", i, *p, 0.014, 0, 0.0) for i, p in lab)
    out += struct.pack("<II", 0, 0)  # force plates, devices
    out += struct.pack("<IIdQQQhi", 0, 0, mid / CLOCK_HZ, mid, mid + 4000, tx, 0, 0)
    return _pkt(7, out)


class SpecServer:
    """A NatNet 3.0 server on UDP loopback: answers connect and model-definition requests, sends frames
    to the client's command socket (unicast, as Motive does)."""

    def __init__(self, version=(3, 0, 0, 0)):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port, self.version = self.sock.getsockname()[1], version
        self.client: tuple | None = None
        self.last_latency_ms = 0.0
        self.epoch_ns = time.time_ns() - 86_400 * 10**9  # Motive's clock counts from its machine's boot
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._serve, daemon=True)
        self._th.start()

    def ticks(self, t_ns: int) -> int:
        return (t_ns - self.epoch_ns) * CLOCK_HZ // 10**9

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            mid = struct.unpack_from("<H", data)[0]
            if mid == 0:
                self.client = addr
                self.sock.sendto(server_info(self.version), addr)
            elif mid == 4:
                self.sock.sendto(model_def(tuple(self.version[:2])), addr)
            elif mid == 10:
                self.client = addr

    def send(self, packet: bytes) -> None:
        if self.client is not None:
            self.sock.sendto(packet, self.client)

    def close(self) -> None:
        self._stop.set()
        self._th.join(1.0)
        self.sock.close()


def _head_T(i: int) -> np.ndarray:
    """A head moving and turning in our Z-up world."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("zyx", [0.4 * np.sin(i / 30), 0.1 * np.sin(i / 17), 0.0]).as_matrix()
    T[:3, 3] = [1.0 + 0.002 * i, -0.3, 1.55]
    return T


def _run(server: SpecServer, src: NatNetSource, n: int, strays=((0.5, 0.02, 0.3),), bad_at: int | None = None):
    got, stop = [], threading.Event()
    th = threading.Thread(target=lambda: [got.append(f) for f in src.frames(stop)], daemon=True)
    th.start()
    deadline = time.monotonic() + 5
    while (server.client is None or src.descriptions is None) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert server.client is not None, "the client never connected"
    sent = []
    t0 = time.time_ns() + 20_000_000
    p_body = np.array([(0.08, 0.05, 0.0), (-0.07, 0.06, 0.03), (-0.07, -0.05, 0.04), (0.02, 0.0, 0.1)])
    for i in range(n):
        t_mid = t0 + int(round(i * 1e9 / RATE_HZ))
        while time.time_ns() < t_mid + 3_000_000:  # Motive transmits a few ms after mid-exposure
            time.sleep(0.0005)
        T = _head_T(i)
        Ty = np.eye(4)
        Ty[:3, :3] = A_YUP_FROM_ZUP @ T[:3, :3] @ A_YUP_FROM_ZUP.T
        Ty[:3, 3] = A_YUP_FROM_ZUP @ T[:3, 3]
        pos = tuple(np.float32(Ty[:3, 3]))
        quat = tuple(Rotation.from_matrix(Ty[:3, :3]).as_quat())
        markers = [tuple(Ty[:3, :3] @ (A_YUP_FROM_ZUP @ p) + Ty[:3, 3]) for p in p_body]
        mid, tx = server.ticks(t_mid), server.ticks(time.time_ns())
        server.send(frame(1000 + i, pos, quat, markers, list(strays), mid, tx, bad_name=(i == bad_at)))
        server.last_latency_ms = (tx - mid) * 1e3 / CLOCK_HZ
        sent.append((1000 + i, t_mid, pos))
    deadline = time.monotonic() + 5
    while len(got) < n - (bad_at is not None) * 40 and time.monotonic() < deadline:
        time.sleep(0.02)
    stop.set()
    th.join(3.0)
    return got, sent


def test_spec_packets_give_evenly_spaced_stamps_and_exact_y_up_positions():
    server = SpecServer()
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=server.port, retry_s=0.5)
    try:
        got, sent = _run(server, src, 240)
    finally:
        server.close()
    assert len(got) >= 235, f"{len(got)} of 240 frames"
    assert src.status["clock_hz"] == CLOCK_HZ and src.status["natnet"] == "3.0.0.0"
    by_number = {f.frame_number: f for f in got}
    stamps = []
    for number, t_mid, pos in sent:
        f = by_number.get(number)
        if f is None:
            continue
        stamps.append((number, f.stamp_ns))
        # rigid bodies by name and by id, as --rigid-body PERSON=cap and PERSON=2 give them
        assert rigid_body_name("cap", f.rigid_bodies, f.rigid_body_ids) == "cap"
        assert rigid_body_name("2", f.rigid_bodies, f.rigid_body_ids) == "cap"
        assert rigid_body_name("3", f.rigid_bodies, f.rigid_body_ids) is None
        T = f.rigid_bodies["cap"]
        X, Y, Z = (float(v) for v in pos)  # Y up on the wire -> ours: (X, -Z, Y), exactly
        np.testing.assert_array_equal(T[:3, 3], [X, -Z, Y])
        np.testing.assert_allclose(T[:3, :3], _head_T(number - 1000)[:3, :3], atol=1e-6)
        # unlabelled by NatNet's rules: only the model-id-0 stray, not the rigid body's own markers
        np.testing.assert_allclose(f.positions_m, [[0.5, -0.3, 0.02]], atol=1e-6)
        # the stamp is the mid-exposure time on our clock (loopback: within 2 ms)
        assert abs(f.stamp_ns - t_mid) < 2e6, f"stamp {(f.stamp_ns - t_mid) / 1e6:.2f} ms off mid-exposure"
    gaps = [(s2 - s1) / (n2 - n1) for (n1, s1), (n2, s2) in zip(stamps, stamps[1:], strict=False)]
    assert max(abs(g - 1e9 / RATE_HZ) for g in gaps) < 0.1e6, "consecutive stamps are not 1/rate apart"
    # Motive's own latency (transmit minus mid-exposure): 3 ms here, plus the sender's lateness
    assert src.status["latency_ms"] >= 2.99
    assert abs(src.status["latency_ms"] - server.last_latency_ms) < 0.01


def test_unlabelled_rule_on_a_decoded_frame():
    from natnet.data_frame import DataFrame
    from natnet.packet_buffer import PacketBuffer
    from natnet.version import Version

    m = [(0.1, 1.6, 0.2), (0.2, 1.6, 0.2), (0.1, 1.7, 0.2)]
    pkt = frame(1, (0.1, 1.6, 0.2), (0, 0, 0, 1), m, [(0.9, 0.1, 0.0), (0.8, 0.2, 0.1)], 1, 2)
    buf = PacketBuffer(pkt)
    buf.pointer = 4
    df = DataFrame.read_from_buffer(buf, Version(3, 0))
    assert [lm.model_id for lm in df.labeled_markers] == [2, 2, 2, 0, 0]
    assert len(df.unlabeled_marker_pos) == 3  # "other markers": the rigid body's own markers
    np.testing.assert_allclose(unlabelled_points(df), [(0.9, 0.1, 0.0), (0.8, 0.2, 0.1)], atol=1e-6)


def test_garbage_frame_is_counted_reported_and_the_receive_path_restarts():
    server = SpecServer()
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=server.port, retry_s=0.2)
    seen: list[dict] = []
    stop = threading.Event()

    def watch() -> None:
        while not stop.is_set():
            seen.append(dict(src.status))
            time.sleep(0.005)

    w = threading.Thread(target=watch, daemon=True)
    w.start()
    try:
        got, _ = _run(server, src, 240, bad_at=60)
    finally:
        stop.set()
        w.join(1.0)
        server.close()
    assert src.status["bad_packets"] == 1
    down = [s for s in seen if not s["connected"] and "bad packet" in s["error"]]
    assert down and "UnicodeDecodeError" in down[0]["error"], "the bad packet was not reported in status"
    assert src.status["reconnects"] >= 1
    assert max(f.frame_number for f in got) >= 1200, "no frames after the receive path restarted"


@pytest.mark.parametrize("version", [(2, 9, 0, 0), (4, 2, 0, 0), (5, 0, 0, 0)])
def test_unsupported_natnet_version_is_named(version):
    server = SpecServer(version)
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=server.port, retry_s=0.2)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [None for _ in src.frames(stop)], daemon=True)
    th.start()
    time.sleep(0.8)
    stop.set()
    th.join(2.0)
    server.close()
    assert not src.status["connected"]
    assert f"NatNet {'.'.join(map(str, version))}" in src.status["error"]
    assert "3.0 to 4.1" in src.status["error"]


def test_natnet_4_0_decodes():
    server = SpecServer((4, 0, 0, 0))
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=server.port, retry_s=0.5)
    try:
        got, _ = _run(server, src, 30)
    finally:
        server.close()
    assert len(got) >= 25 and src.status["natnet"] == "4.0.0.0"
    names, p = src.rigid_body_markers("2")
    assert names == ["M1", "M2", "M3", "M4"]
    np.testing.assert_allclose(p[0], [0.08, 0.0, 0.05], atol=1e-6)  # sent (0.08, 0.05, 0) Y up -> (x, -z, y)
    assert "cap" in got[-1].rigid_bodies


def test_a_backlog_at_start_keeps_stamps_increasing():
    """Frames that waited in a socket buffer (a stalled client at start-up) arrive together: the clock
    map must not take their waiting for the offset, and stamps must keep increasing."""
    server = SpecServer()
    src = NatNetSource("127.0.0.1", "127.0.0.1", command_port=server.port, retry_s=0.5)
    got, stop = [], threading.Event()
    th = threading.Thread(target=lambda: [got.append(f) for f in src.frames(stop)], daemon=True)
    th.start()
    deadline = time.monotonic() + 5
    while (server.client is None or src.descriptions is None) and time.monotonic() < deadline:
        time.sleep(0.01)
    t0 = time.time_ns() - 40 * int(1e9 / RATE_HZ)  # 40 frames ago
    q = Rotation.from_matrix(A_YUP_FROM_ZUP @ _head_T(0)[:3, :3] @ A_YUP_FROM_ZUP.T).as_quat()
    try:
        for i in range(100):
            t_mid = t0 + int(round(i * 1e9 / RATE_HZ))
            while time.time_ns() < t_mid + 3_000_000:
                time.sleep(0.0005)
            # the first 40 were sent on time but sat in the buffer: all arrive now
            server.send(
                frame(i, (1.0, 1.5, 0.3), tuple(q), [], [], server.ticks(t_mid), server.ticks(t_mid + 3_000_000))
            )
        time.sleep(0.3)
    finally:
        stop.set()
        th.join(3.0)
        server.close()
    stamps = np.array([f.stamp_ns for f in got])
    numbers = np.array([f.frame_number for f in got])
    assert np.all(np.diff(stamps) > 0)  # frames stamped before the last one (a step back) are dropped
    assert src.status["dropped_stamp_back"] == 100 - len(got) < 45, src.status
    late = numbers >= 45
    assert list(numbers[late]) == list(range(45, 100))  # after the backlog: every frame, evenly spaced
    gaps = np.diff(stamps[late]) / np.diff(numbers[late])
    assert np.max(np.abs(gaps - 1e9 / RATE_HZ)) < 0.1e6
    true_mid = t0 + np.round(numbers[late] * 1e9 / RATE_HZ)
    assert np.max(np.abs(stamps[late] - true_mid)) < 2e6  # the waiting was not taken for the offset


def test_unicast_keep_alives_are_spaced_not_one_a_packet():
    """The library sends a keep-alive before each packet it waits for (120 a second with a stream):
    ours go at most every KEEPALIVE_S."""
    from shared_attention.modules.mocap_client.sources.natnet import KEEPALIVE_S, _client_class

    class Silent:  # a command socket with nothing to read
        def recvfrom(self, n):
            raise TimeoutError

    client = _client_class()(server_ip_address="127.0.0.1", local_ip_address="127.0.0.1")
    sent: list[int] = []
    client.send_request = lambda command, command_str="": sent.append(command)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 3 * KEEPALIVE_S:
        client._NatNetClient__process_socket(Silent(), send_keep_alive=True)
    assert 3 <= len(sent) <= 4 and set(sent) == {client.NAT_KEEPALIVE}
    client._NatNetClient__process_socket(Silent(), send_keep_alive=False)
    assert len(sent) <= 4
