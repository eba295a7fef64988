"""Encoding of OptiTrack NatNet 3.0 packets (little endian), as Motive 2.x sends them.

Every packet: ``uint16 message id, uint16 payload size, payload``. Implemented: server info
(reply to a connect), model definitions (marker sets and rigid bodies) and frames of data
(marker sets, unlabelled markers, rigid bodies, empty skeletons, labelled markers, force plates
and devices, and the frame suffix with timecode, timestamp, the three high-resolution stamps,
params and end of data). Positions are metres, in the frame as streamed (``sim.markers`` turns our
Z-up world into Motive's default Y up). The high-resolution clock is the server's own
(``TickClock``, ``SIM_CLOCK_HZ``), announced in the server info as Motive does.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_MESSAGESTRING = 8
NAT_DISCONNECT = 9
NAT_KEEPALIVE = 10
NAT_UNRECOGNIZED_REQUEST = 100

NATNET_VERSION = (3, 0, 0, 0)
SERVER_VERSION = (2, 1, 0, 0)
MAX_PACKET = 65503  # NatNet's MAX_PACKETSIZE
#: The simulated server's high-resolution clock (Hz): Windows' 10 MHz performance counter, as Motive 3
#: on Windows 10 reports it (Motive 2.1 in one capture: 3 312 787 Hz). Never 1e9.
SIM_CLOCK_HZ = 10_000_000


@dataclass(frozen=True)
class TickClock:
    """The server's high-resolution clock: ``hz`` ticks per second since ``epoch_ns`` (system time)."""

    hz: int = SIM_CLOCK_HZ
    epoch_ns: int = 0

    def ticks(self, t_ns: int) -> int:
        return (int(t_ns) - self.epoch_ns) * self.hz // 1_000_000_000


Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class RigidBodyFrame:
    id_num: int
    position_m: Vec3
    quat_xyzw: tuple[float, float, float, float]
    mean_error_m: float
    tracking_valid: bool


@dataclass(frozen=True)
class Frame:
    frame_number: int
    marker_sets: list[tuple[str, list[Vec3]]] = field(default_factory=list)
    unlabelled_m: list[Vec3] = field(default_factory=list)
    rigid_bodies: list[RigidBodyFrame] = field(default_factory=list)
    labelled: list[tuple[int, Vec3, bool]] = field(default_factory=list)  # (model<<16|marker, pos, occluded)
    timestamp_s: float = 0.0
    stamp_ticks: int = 0  # camera mid-exposure, in the server's high-resolution clock
    received_ticks: int | None = None  # data received (default: the mid-exposure tick)
    transmit_ticks: int | None = None  # transmit (default: received; NatNetServer stamps it when sending)


@dataclass(frozen=True)
class RigidBodyDef:
    name: str
    id_num: int
    markers_m: list[Vec3]  # marker positions in the rigid body's frame


def _cstr(s: str) -> bytes:
    return s.encode("utf-8") + b"\0"


def packet(message_id: int, payload: bytes) -> bytes:
    if len(payload) > MAX_PACKET:
        raise ValueError(f"NatNet payload of {len(payload)} bytes exceeds {MAX_PACKET}")
    return struct.pack("<HH", message_id, len(payload)) + payload


def server_info(
    app_name: str = "shared-attention sim",
    clock_hz: int = SIM_CLOCK_HZ,
    data_port: int = 1511,
    multicast: bool = False,
) -> bytes:
    """sServerDescription: name[256], server version[4], NatNet version[4], then (3.0) the clock
    frequency, data port, multicast flag and group address."""
    name = app_name.encode("utf-8")[:255]
    payload = name + b"\0" * (256 - len(name))
    payload += bytes(SERVER_VERSION) + bytes(NATNET_VERSION)
    payload += struct.pack("<QH?4B", clock_hz, data_port, multicast, 239, 255, 42, 99)
    return packet(NAT_SERVERINFO, payload)


def model_definitions(marker_sets: list[tuple[str, list[str]]], rigid_bodies: list[RigidBodyDef]) -> bytes:
    out = [struct.pack("<I", len(marker_sets) + len(rigid_bodies))]
    for name, labels in marker_sets:
        out.append(struct.pack("<I", 0) + _cstr(name) + struct.pack("<I", len(labels)))
        out.extend(_cstr(label) for label in labels)
    for rb in rigid_bodies:
        out.append(struct.pack("<I", 1) + _cstr(rb.name) + struct.pack("<IIfff", rb.id_num, 0xFFFFFFFF, 0, 0, 0))
        out.append(struct.pack("<I", len(rb.markers_m)))
        out.extend(struct.pack("<fff", *p) for p in rb.markers_m)
        out.extend(struct.pack("<I", i + 1) for i in range(len(rb.markers_m)))  # active labels
    return packet(NAT_MODELDEF, b"".join(out))


def frame_of_data(f: Frame) -> bytes:
    out = [struct.pack("<I", f.frame_number), struct.pack("<I", len(f.marker_sets))]
    for name, pts in f.marker_sets:
        out.append(_cstr(name) + struct.pack("<I", len(pts)))
        out.extend(struct.pack("<fff", *p) for p in pts)
    out.append(struct.pack("<I", len(f.unlabelled_m)))
    out.extend(struct.pack("<fff", *p) for p in f.unlabelled_m)
    out.append(struct.pack("<I", len(f.rigid_bodies)))
    for rb in f.rigid_bodies:
        out.append(
            struct.pack(
                "<I3f4ffH",
                rb.id_num,
                *rb.position_m,
                *rb.quat_xyzw,
                rb.mean_error_m,
                1 if rb.tracking_valid else 0,
            )
        )
    out.append(struct.pack("<I", 0))  # skeletons
    out.append(struct.pack("<I", len(f.labelled)))
    for id_num, p, occluded in f.labelled:
        out.append(struct.pack("<I3ffHf", id_num, *p, 0.014, 0x01 if occluded else 0x04, 0.0))
    out.append(struct.pack("<II", 0, 0))  # force plates, devices
    mid = f.stamp_ticks
    rx = mid if f.received_ticks is None else f.received_ticks
    tx = rx if f.transmit_ticks is None else f.transmit_ticks
    out.append(struct.pack("<IIdQQQhi", 0, 0, f.timestamp_s, mid, rx, tx, 0, 0))
    return packet(NAT_FRAMEOFDATA, b"".join(out))


def with_transmit_ticks(frame: bytes, ticks: int) -> bytes:
    """An encoded frame with its transmit stamp (the suffix's third uint64) replaced."""
    return frame[:-14] + struct.pack("<Q", ticks) + frame[-6:]


def parse_request(data: bytes) -> tuple[int, str] | None:
    """A client's request as (message id, text), or None when it is not a NatNet packet."""
    if len(data) < 4:
        return None
    message_id, size = struct.unpack_from("<HH", data)
    body = data[4 : 4 + size]
    return message_id, body.split(b"\0", 1)[0].decode("utf-8", "replace")
