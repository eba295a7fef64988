"""The live ``ros2`` component against rmw_zenoh's documented formats (docs/ROS2.md).

The codels are checked against the examples of rmw_zenoh's docs/design.md and against GIDs that
rmw_zenoh's own hash code (``simplified_xxhash3.cpp``, compiled from its sources) gives; the live
component (sim + mocap_client + ros2 over a real router) is read by a plain Zenoh session that
subscribes to rmw_zenoh's key expressions, decodes the CDR with rosbags and checks the
attachments (their GID recomputed from the liveliness token with xxhash), the liveliness tokens,
the transient-local ``/tf_static`` a late subscriber still gets, and that ``/tf`` follows the
moving head.
"""

from __future__ import annotations

import struct
import threading
import time

import numpy as np
import pytest
import xxhash
import zenoh
import zenoh.ext
from shared_attention.interfaces.messages import HeadPose
from shared_attention.modules.ros2 import rmw_zenoh
from shared_attention.modules.ros2.convert import DIRECT_ATTENTION, SUBSCRIBED, T_of_transform, make, pose_T
from shared_attention.modules.ros2.types import deserialize, serialize, type_hash
from shared_attention.runtime.session import LiveSession
from shared_attention.runtime.zenoh_session import open_client
from shared_attention.scene.scenario import resolve

from tests.waiting import wait_until

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
TALKER_TOKEN = (
    "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
    f"{STRING_HASH}/::,7:,:,:,,"
)
#: GIDs printed by rmw_zenoh's simplified_XXH3_128bits (rmw_zenoh_cpp/src/detail/simplified_xxhash3.cpp,
#: compiled) with the low then high 64 bits copied out as Entity::Entity does, on x86-64
RMW_ZENOH_GIDS = {
    TALKER_TOKEN: "ac170f31eadcd9ff0cd86d7a17907d1c",
    "a": "1f4e961eb632c6e63468f15a70af6fa9",
    "x" * 300: "5435c87d60b4d1a57abcd72aea375212",
}


def xxh3_gid(token: str) -> bytes:
    """An entity's GID as liveliness_utils.cpp derives it: XXH3-128, low64 then high64, little-endian."""
    h = xxhash.xxh3_128(token.encode())
    return struct.pack("<QQ", int.from_bytes(h.digest()[8:], "big"), int.from_bytes(h.digest()[:8], "big"))


# --- the codels against the examples of rmw_zenoh's docs/design.md ------------------------------


def test_topic_keys_match_the_documented_examples():
    assert type_hash("std_msgs/msg/String") == STRING_HASH
    assert (
        rmw_zenoh.topic_key(0, "/chatter", "std_msgs/msg/String")
        == f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    assert (
        rmw_zenoh.topic_key(0, "/robot1/chatter", "std_msgs/msg/String")
        == f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    with pytest.raises(ValueError, match="domain"):
        rmw_zenoh.topic_key(300, "/chatter", "std_msgs/msg/String")


def test_liveliness_tokens_match_the_documented_examples():
    assert (
        rmw_zenoh.node_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "listener")
        == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    )
    assert (
        rmw_zenoh.entity_token(
            2,
            "8b20917502ee955ac4476e0266340d5c",
            0,
            10,
            "MP",
            "talker",
            "/chatter",
            "std_msgs/msg/String",
            qos="::,7:,:,:,,",
        )
        == f"@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
        f"{STRING_HASH}/::,7:,:,:,,"
    )
    assert (
        rmw_zenoh.entity_token(
            2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, 10, "MS", "listener", "/chatter", "std_msgs/msg/String"
        )
        == f"@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
        f"{STRING_HASH}/::,10:,:,:,,"
    )


def test_gid_is_rmw_zenohs_xxh3_of_the_token():
    for token, gid_hex in RMW_ZENOH_GIDS.items():
        assert rmw_zenoh.gid_for(token).hex() == gid_hex
        assert xxh3_gid(token).hex() == gid_hex


def test_qos_part_leaves_rmw_zenohs_defaults_empty():
    assert rmw_zenoh.qos_part() == rmw_zenoh.DEFAULT_QOS == "::,10:,:,:,,"  # the design document's listener
    assert rmw_zenoh.qos_part(depth=7) == "::,7:,:,:,,"  # its talker
    assert rmw_zenoh.qos_part(depth=42) == "::,:,:,:,,"  # 42 is rmw_zenoh's default depth: left empty
    assert rmw_zenoh.LATCHED_QOS == ":1:,1:,:,:,,"  # transient local, keep last 1
    assert rmw_zenoh.qos_part(reliability=2) == "2::,10:,:,:,,"
    for bad in ({"depth": 0}, {"durability": 3}, {"reliability": 0}, {"depth": True}):
        with pytest.raises(ValueError):
            rmw_zenoh.qos_part(**bad)


def test_attachment_layout_is_33_bytes_little_endian():
    gid = bytes(range(16))
    a = rmw_zenoh.encode_attachment(7, 1_765_000_000_123_456_789, gid)
    assert len(a) == 33
    assert a[:8] == (7).to_bytes(8, "little") and a[8:16] == (1_765_000_000_123_456_789).to_bytes(8, "little")
    assert a[16] == 16 and a[17:] == gid
    assert rmw_zenoh.decode_attachment(a) == rmw_zenoh.Attachment(7, 1_765_000_000_123_456_789, gid)
    with pytest.raises(ValueError, match="33"):
        rmw_zenoh.decode_attachment(a[:-1])


# --- the live component ------------------------------------------------------------------------

TF_KEY = rmw_zenoh.topic_key(0, "/tf", "tf2_msgs/msg/TFMessage")


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("ros2_live")
    with LiveSession(
        str(resolve("face_to_face")), run_dir, components="sim,mocap_client,ros2", record=False, startup_timeout_s=90
    ) as s:
        session = open_client(s.launch.router)
        samples: list[tuple[str, bytes, bytes]] = []
        heads: list[HeadPose] = []
        lock = threading.Lock()

        def on_tf(sample: zenoh.Sample) -> None:
            att = sample.attachment.to_bytes() if sample.attachment is not None else b""
            with lock:
                samples.append((str(sample.key_expr), sample.payload.to_bytes(), att))

        sub = session.declare_subscriber("0/tf/*/*", on_tf)
        s.client.subscribe("mocap_client", "head_pose", HeadPose, heads.append)  # closed with the client
        try:
            yield s, session, samples, heads, lock
        finally:
            sub.undeclare()
            session.close()
    result = s.result()
    assert result["reaped"], result
    log = (run_dir / "logs" / "ros2.log").read_text()
    assert "Traceback" not in log, log[-3000:]


@pytest.mark.system
def test_tf_on_the_rmw_zenoh_key_with_cdr_and_attachment(live):
    s, session, samples, heads, lock = live
    assert wait_until(lambda: len(samples) > 200, 20), f"{len(samples)} /tf samples"
    with lock:
        got = list(samples)
    keys = {k for k, _, _ in got}
    assert keys == {TF_KEY}, keys
    now = time.time_ns()
    by_gid: dict[bytes, list[int]] = {}
    for _, payload, att in got:
        assert payload[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation header
        msg = deserialize(payload, "tf2_msgs/msg/TFMessage")
        assert msg.transforms and all(t.header.frame_id for t in msg.transforms)
        assert len(att) == 33 and att[16] == 16
        seq, stamp = struct.unpack_from("<qq", att)
        assert abs(stamp - now) < 60e9  # a source timestamp in ns since the epoch
        by_gid.setdefault(att[17:], []).append(seq)
    assert len(by_gid) == 1  # one publisher, one GID
    seqs = next(iter(by_gid.values()))
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs) and seqs[0] >= 1
    tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**", timeout=2.0) if r.ok]
    tf_token = next(t for t in tokens if t.split("/")[5] == "MP" and t.split("/")[9] == "%tf")
    assert next(iter(by_gid)) == xxh3_gid(tf_token)  # the GID rmw_zenoh computes for this publisher


@pytest.mark.system
def test_liveliness_tokens_let_ros2_topic_list_see_us(live):
    s, session, *_ = live
    tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**", timeout=2.0) if r.ok]
    nodes = [t for t in tokens if t.split("/")[5] == "NN"]
    assert len(nodes) == 1 and nodes[0].endswith("/NN/%/%/shared_attention"), tokens
    zid = nodes[0].split("/")[2]
    pubs = {}
    for t in tokens:
        parts = t.split("/")
        if parts[5] != "MP":
            continue
        assert parts[:5] == ["@ros2_lv", "0", zid, "0", parts[4]] and parts[6:9] == ["%", "%", "shared_attention"]
        pubs[parts[9]] = (parts[10], parts[11], parts[12])
    assert pubs["%tf"] == ("tf2_msgs::msg::dds_::TFMessage_", type_hash("tf2_msgs/msg/TFMessage"), "::,10:,:,:,,")
    # latched: transient local, keep last 1, in the QoS chunk as rmw_zenoh writes it
    assert pubs["%tf_static"] == (
        "tf2_msgs::msg::dds_::TFMessage_",
        type_hash("tf2_msgs/msg/TFMessage"),
        ":1:,1:,:,:,,",
    )
    assert pubs["%humans%persons%alice%face_id"] == (
        "std_msgs::msg::dds_::String_",
        STRING_HASH,
        ":1:,1:,:,:,,",
    )
    for topic in (
        "%humans%faces%tracked",
        "%humans%persons%tracked",
        "%humans%interactions%gazing",
        "%shared_attention%attention",
        "%shared_attention%markers",
        "%robot%left%image_raw",
        "%robot%left%camera_info",
    ):
        assert topic in pubs, sorted(pubs)
    subs = [t for t in tokens if t.split("/")[5] == "MS"]
    assert (
        len(subs) == 1
        and "/%shared_attention%direct_attention/shared_attention_msgs::msg::dds_::DirectAttention_/" in subs[0]
    )


@pytest.mark.system
def test_a_late_subscriber_gets_the_latched_camera_frames(live):
    s, session, *_ = live
    tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**", timeout=2.0) if r.ok]
    static_token = next(t for t in tokens if t.split("/")[5] == "MP" and t.split("/")[9] == "%tf_static")
    key = rmw_zenoh.topic_key(0, "/tf_static", "tf2_msgs/msg/TFMessage")
    # joining long after the one publication, as a transient-local rmw_zenoh subscription does
    sub = zenoh.ext.declare_advanced_subscriber(
        session, key, history=zenoh.ext.HistoryConfig(detect_late_publishers=True), subscriber_detection=True
    )
    try:
        sample, deadline = None, time.monotonic() + 10.0
        while sample is None and time.monotonic() < deadline:
            sample = sub.try_recv()
            time.sleep(0.05)
    finally:
        sub.undeclare()
    assert sample is not None, "no /tf_static from the publisher's cache"
    msg = deserialize(sample.payload.to_bytes(), "tf2_msgs/msg/TFMessage")
    assert {(t.header.frame_id, t.child_frame_id) for t in msg.transforms} == {
        ("head", "left_camera_optical_frame"),
        ("head", "right_camera_optical_frame"),
    }
    att = rmw_zenoh.decode_attachment(sample.attachment.to_bytes())
    assert att.sequence == 1 and att.gid == xxh3_gid(static_token)


@pytest.mark.system
def test_tf_follows_the_moving_head(live):
    s, session, samples, heads, lock = live
    assert wait_until(lambda: len(heads) > 100, 20)
    time.sleep(2.5)  # the scripted person turns from one object to the next
    with lock:
        got = list(samples)
    faces: dict[int, np.ndarray] = {}
    for _, payload, _ in got:
        for t in deserialize(payload, "tf2_msgs/msg/TFMessage").transforms:
            if t.child_frame_id == "face_mocap_alice":
                assert t.header.frame_id == "world"
                faces[t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec] = T_of_transform(t.transform)
    assert len(faces) > 100
    matched = 0
    for hp in list(heads):
        if hp.stamp_ns in faces:  # REP-155: the head's rotation, the origin at the eyes' midpoint
            np.testing.assert_allclose(faces[hp.stamp_ns][:3, :3], pose_T(hp.T_world_head)[:3, :3], atol=1e-6)
            assert np.linalg.norm(faces[hp.stamp_ns][:3, 3] - np.asarray(hp.gaze_origin_m)) < 1e-6
            matched += 1
    assert matched > 100
    stamps = sorted(faces)
    x_axes = np.array([faces[t][:3, 0] for t in stamps])
    turned_deg = np.degrees(np.arccos(np.clip(x_axes @ x_axes[0], -1, 1))).max()
    assert turned_deg > 5.0, f"the head's forward axis turned by only {turned_deg:.2f} deg"


@pytest.mark.system
def test_direct_attention_requests_are_decoded_and_reported_unserved(live):
    s, session, *_ = live
    typename = SUBSCRIBED[DIRECT_ATTENTION]
    key = rmw_zenoh.topic_key(0, DIRECT_ATTENTION, typename)
    gid = rmw_zenoh.gid_for("@ros2_lv/0/test/0/1/MP/%/%/tester")
    good = make(typename, person="alice", target="cup", timeout_s=5.0)
    bad_target = make(typename, person="alice", target="unicorn", timeout_s=5.0)
    for i, payload in enumerate((serialize(good, typename), serialize(bad_target, typename), b"\x00\x01garbage")):
        session.put(key, payload, attachment=rmw_zenoh.encode_attachment(i + 1, time.time_ns(), gid))

    def counts():
        return s.client.call("ros2", "ros2")["direct_attention"]

    assert wait_until(lambda: counts()["received"] == 3, 5), counts()
    r = s.client.call("ros2", "ros2")
    assert r["direct_attention"] == {"received": 3, "rejected": 2, "unserved": 1}
    assert r["last_request"] == {"person": "alice", "target": "cup", "timeout_s": 5.0}
    assert r["topics"]["/tf"]["key"] == TF_KEY and r["topics"]["/tf"]["sent"] > 0
    log = (s.run_dir / "logs" / "ros2.log").read_text()
    assert "no behaviour component is running" in log and "unknown target 'unicorn'" in log
