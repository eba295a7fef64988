"""The ROS 2 codels without Zenoh: REP-155 frames, our messages -> ROS 2 messages, and their CDR
read back by an independent decoder (mcap-ros2-support, from the ``ros2msg`` schema we write)."""

from __future__ import annotations

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic
from shared_attention.bench.ros2 import sample_messages
from shared_attention.interfaces.messages import Attention, JointState
from shared_attention.modules.ros2 import frames
from shared_attention.modules.ros2.convert import RosBridge, cone_segments, make
from shared_attention.modules.ros2.types import msgdef, serialize
from shared_attention.scene.scenario import load_knowledge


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
    for name in ("head_pose", "joint_state", "objects", "attention", "events", "stereo"):
        for m in bridge.convert(msgs[name]):
            data = serialize(m.msg, m.typename)
            assert data[:4] == b"\x00\x01\x00\x00"
            decoded = generate_dynamic(m.typename, msgdef(m.typename))[m.typename](data)
            headers = (
                [decoded.header]
                if hasattr(decoded, "header")
                else [x.header for x in getattr(decoded, "transforms", []) + getattr(decoded, "markers", [])]
            )
            assert headers and all(h.stamp.sec * 1_000_000_000 + h.stamp.nanosec == m.stamp_ns for h in headers)
            topics.add(m.topic)
    assert topics == set(bridge.topics())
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
