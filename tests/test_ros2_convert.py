"""The ROS 2 codels without Zenoh: REP-155 frames, ids and Gaze receivers, our messages -> ROS 2
messages, and their CDR read back by an independent decoder (mcap-ros2-support, from the
``ros2msg`` schema we write)."""

from __future__ import annotations

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic
from shared_attention.bench.ros2 import sample_messages
from shared_attention.interfaces.messages import Attention, HeadPose, JointState, Pose
from shared_attention.modules.ros2 import frames
from shared_attention.modules.ros2.convert import (
    RosBridge,
    T_of_transform,
    cone_segments,
    face_id_topic,
    gaze_receiver,
    make,
)
from shared_attention.modules.ros2.types import msgdef, serialize
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import T_from_pose, pose_from_T

COLLOCATED_M = 1e-6


@pytest.fixture(scope="module")
def knowledge():
    return load_knowledge("face_to_face")


def test_gaze_frame_is_optical_z_along_the_gaze():
    T = frames.T_world_gaze(np.eye(4), np.array([0.1, 0.0, 1.6]), np.array([2.0, 0.0, 0.0]))
    R = T[:3, :3]
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)  # z: the gaze
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)  # x: the head's right
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)  # y: down
    assert np.isclose(np.linalg.det(R), 1.0) and np.allclose(T[:3, 3], [0.1, 0.0, 1.6])
    down = frames.T_world_gaze(np.eye(4), np.zeros(3), np.array([1.0, 0.0, -1.0]))
    assert np.isclose(np.linalg.det(down[:3, :3]), 1.0) and down[2, 1] < 0  # y still points down-ish
    with pytest.raises(ValueError, match="no length"):
        frames.T_world_gaze(np.eye(4), np.zeros(3), np.zeros(3))


def test_every_topic_decodes_with_an_independent_cdr_reader(knowledge):
    bridge = RosBridge(knowledge)
    msgs = sample_messages(knowledge)
    topics = set()
    # alice looking at the robot: the one attention that is also a REP-155 Gaze in face_to_face
    msgs["on_robot"] = Attention(
        stamp_ns=msgs["attention"].stamp_ns,
        person="alice",
        element_id=0,
        name="robot",
        target_kind="robot",
        candidates=[],
    )
    for name in ("head_pose", "joint_state", "objects", "attention", "on_robot", "events", "stereo"):
        for m in bridge.convert(msgs[name]):
            data = serialize(m.msg, m.typename)
            assert data[:4] == b"\x00\x01\x00\x00"
            decoded = generate_dynamic(m.typename, msgdef(m.typename))[m.typename](data)
            if m.typename == "std_msgs/msg/String":  # a latched face id has no header
                assert decoded.data == frames.face_id(msgs["head_pose"].person)
                topics.add(m.topic)
                continue
            headers = (
                [decoded.header]
                if hasattr(decoded, "header")
                else [x.header for x in getattr(decoded, "transforms", []) + getattr(decoded, "markers", [])]
            )
            assert headers and all(h.stamp.sec * 1_000_000_000 + h.stamp.nanosec == m.stamp_ns for h in headers)
            topics.add(m.topic)
    assert topics == set(bridge.topics())  # one sample of each port reaches every topic
    att = [m for m in bridge.convert(msgs["attention"]) if m.topic == "/shared_attention/attention"][0]
    d = generate_dynamic(att.typename, msgdef(att.typename))[att.typename](serialize(att.msg, att.typename))
    assert (d.person, d.target, d.target_kind, d.shared) == ("alice", knowledge.objects[0].name, "object", True)
    assert np.isclose(d.watch, 0.8) and len(d.candidates) == len(knowledge.objects)


def test_no_target_and_bad_joint_state(knowledge):
    bridge = RosBridge(knowledge)
    out = bridge.convert(Attention(stamp_ns=5, person="alice", element_id=-1, name="", candidates=[]))
    att = next(m.msg for m in out if m.topic == "/shared_attention/attention")
    assert (att.target, att.target_kind, att.target_id, att.watch) == ("", "", -1, 0.0)
    assert not any(m.topic == "/humans/interactions/gazing" for m in out)  # nobody is gazed at
    on_object = bridge.convert(
        Attention(stamp_ns=6, person="alice", element_id=1, name=knowledge.objects[0].name, candidates=[])
    )
    assert not any(m.topic == "/humans/interactions/gazing" for m in on_object)  # objects: Attention only
    with pytest.raises(ValueError, match="lacks joint"):
        bridge.convert(JointState(stamp_ns=5, names=["pan"], position_rad=[0.0], velocity_rad_s=[0.0]))


def test_make_refuses_unknown_fields_and_cone_is_a_line_list():
    with pytest.raises(TypeError, match="no field"):
        make("std_msgs/msg/Header", frame="world")
    segs = cone_segments(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.radians(15), 1.0, 16)
    assert segs.shape == (2 * (8 + 16), 3)
    rim = segs[16:]
    np.testing.assert_allclose(rim[:, 0], 1.0)
    np.testing.assert_allclose(np.linalg.norm(rim[:, 1:], axis=1), np.tan(np.radians(15)), rtol=1e-9)


# --- REP-155 ------------------------------------------------------------------------------------


def head_pose(stamp_ns: int, person: str = "alice", stale: bool = False) -> HeadPose:
    """A head turned 30 deg left and pitched 10 deg down, the eyes 8.7 cm ahead of its origin."""
    yaw, pitch = np.radians(30.0), np.radians(10.0)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rz @ Ry, (0.3, -0.2, 1.6)
    eyes = T[:3, :3] @ np.array([0.087, 0.0, 0.02]) + T[:3, 3]
    p, q = pose_from_T(T)
    return HeadPose(
        stamp_ns=stamp_ns,
        person=person,
        T_world_head=Pose(position_m=p, quat_xyzw=q),
        gaze_origin_m=tuple(eyes),
        gaze_dir=tuple(T[:3, 0]),
        rms_mm=0.5,
        markers_used=5,
        stale=stale,
    )


def transforms(out) -> dict[str, tuple[str, np.ndarray]]:
    return {
        t.child_frame_id: (t.header.frame_id, T_of_transform(t.transform))
        for m in out
        if m.topic == "/tf"
        for t in m.msg.transforms
    }


def test_face_gaze_and_person_frames_are_collocated_at_the_sellion(knowledge):
    hp = head_pose(1_000)
    tf = transforms(RosBridge(knowledge).convert(hp))
    face, gaze, person = "face_mocap_alice", "gaze_mocap_alice", "person_alice"
    assert {face, gaze, person} <= set(tf)
    assert tf[face][0] == "world" and tf[gaze][0] == face and tf[person][0] == "world"
    T_world_face = tf[face][1]
    T_head = T_from_pose(hp.T_world_head.position_m, hp.T_world_head.quat_xyzw)
    assert np.linalg.norm(T_world_face[:3, 3] - np.asarray(hp.gaze_origin_m)) < COLLOCATED_M  # origin: the eyes
    assert np.linalg.norm(T_head[:3, 3] - np.asarray(hp.gaze_origin_m)) > 0.08  # not the head's own origin
    np.testing.assert_allclose(T_world_face[:3, :3], T_head[:3, :3], atol=1e-9)  # X forward, Z up
    T_world_gaze = T_world_face @ tf[gaze][1]
    assert np.linalg.norm(tf[gaze][1][:3, 3]) < COLLOCATED_M
    assert np.linalg.norm(T_world_gaze[:3, 3] - T_world_face[:3, 3]) < COLLOCATED_M
    np.testing.assert_allclose(T_world_gaze[:3, 2], T_head[:3, 0], atol=1e-9)  # z: the gaze (the head's X here)
    np.testing.assert_allclose(T_world_gaze[:3, 0], -T_head[:3, 1], atol=1e-9)  # x: right
    np.testing.assert_allclose(T_world_gaze[:3, 1], -T_head[:3, 2], atol=1e-9)  # y: down
    assert np.linalg.norm(tf[person][1][:3, 3] - T_world_face[:3, 3]) < COLLOCATED_M
    np.testing.assert_allclose(tf[person][1][:3, :3], T_world_face[:3, :3], atol=1e-9)


def test_tracked_lists_and_the_latched_face_id(knowledge):
    bridge = RosBridge(knowledge)
    first = bridge.convert(head_pose(1_000))
    by_topic = {m.topic: m.msg for m in first}
    assert list(by_topic["/humans/faces/tracked"].ids) == ["mocap_alice"]
    assert list(by_topic["/humans/persons/tracked"].ids) == ["alice"]
    assert by_topic[face_id_topic("alice")].data == "mocap_alice"
    assert face_id_topic("alice") in bridge.latched() and "/tf_static" in bridge.latched()
    again = {m.topic: m.msg for m in bridge.convert(head_pose(2_000))}
    assert face_id_topic("alice") not in again  # latched: published once
    lost = {m.topic: m.msg for m in bridge.convert(head_pose(3_000, stale=True))}
    assert list(lost["/humans/faces/tracked"].ids) == [] and list(lost["/humans/persons/tracked"].ids) == []


def test_gaze_receivers_are_persons_or_the_robot(knowledge):
    assert gaze_receiver("alice", "bob", "person") == "bob"
    assert gaze_receiver("alice", "robot", "robot") == ""  # REP-155: an unset receiver is the robot
    assert gaze_receiver("alice", "cup", "object") is None
    assert gaze_receiver("alice", "alice", "person") is None
    assert gaze_receiver("alice", "", "") is None
    bridge = RosBridge(knowledge)
    out = bridge.convert(
        Attention(stamp_ns=5, person="alice", element_id=0, name="robot", target_kind="robot", candidates=[])
    )
    gazes = [m.msg for m in out if m.topic == "/humans/interactions/gazing"]
    assert [(g.sender, g.receiver) for g in gazes] == [("alice", "")]


def test_camera_frames_go_once_on_tf_static(knowledge):
    bridge = RosBridge(knowledge)
    js = JointState(stamp_ns=5, names=["pan", "tilt"], position_rad=[0.1, 0.2], velocity_rad_s=[0.0, 0.0])
    first = bridge.convert(js)
    static = [t for m in first if m.topic == "/tf_static" for t in m.msg.transforms]
    cameras = {frames.camera_frame(c) for c in knowledge.robot.cameras}
    assert {t.child_frame_id for t in static} == cameras and {t.header.frame_id for t in static} == {"head"}
    assert {t.child_frame_id for m in first if m.topic == "/tf" for t in m.msg.transforms} == {"head"}
    assert not any(m.topic == "/tf_static" for m in bridge.convert(js))


def test_ids_must_be_ros_name_tokens():
    assert frames.face_id("alice_2") == "mocap_alice_2"
    for bad in ("", "2alice", "alice smith", "a/b", "é"):
        with pytest.raises(ValueError, match="cannot be a ROS 2 id"):
            frames.face_id(bad)
