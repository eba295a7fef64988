"""ROS time on the robot path: the /clock codel (runtime/ros2_wire.RosClock) and use_sim_time in
viman's and head_ctrl's inputs, the simulator as a robot that publishes /clock; and the camera and
head frames from the robot's /tf (viman's TfFrames). On the in-process stand-in session."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from shared_attention.interfaces.messages import JointState, StereoImages
from shared_attention.modules.head_ctrl.ros2_neck import RosNeck
from shared_attention.modules.viman.ros2_input import RosStereoInput
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros2_wire as wire
from shared_attention.runtime.session import robot_args
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import make_T, rot_z
from shared_attention.sim.ros2_robot import Ros2Robot, camera_frame
from test_ros2_robot import JAZZY, FakeSession, joint_state, put_ros, ros_image, ros_info


@pytest.fixture(scope="module")
def knowledge():
    return load_knowledge("face_to_face")


class Clock:
    def __init__(self, ns: int = 1_000_000_000_000):
        self.ns = ns

    def __call__(self) -> int:
        return self.ns


def test_ros_time_is_ours_without_use_sim_time():
    c = wire.RosClock(Clock(7_000), use_sim_time=False)
    c.on_clock(100, 7_000)
    assert c.now_ns() == 7_000 and c.to_local(123) == 123 and c.to_ros(123) == 123


def test_use_sim_time_is_zero_before_the_first_clock_then_its_latest():
    local = Clock(5_000_000_000)
    c = wire.RosClock(local, use_sim_time=True)
    assert c.now_ns() == 0 and c.to_local(42) == 42  # nothing to map by yet
    c.on_clock(2_000_000_000, 5_000_100_000)  # arrived 0.1 ms after our 5 s
    local.ns += 10_000_000
    assert c.now_ns() == 2_000_000_000  # holds between /clock samples, as rclcpp's clock
    assert c.to_local(2_000_000_000) == 5_000_100_000
    assert c.to_ros(c.to_local(1_999_000_000)) == 1_999_000_000
    c.on_clock(2_010_000_000, 5_020_100_000)  # a robot at half our rate: the map follows it
    assert c.to_local(2_010_000_000) == 5_020_100_000 and c.jumps_back == 0
    c.on_clock(0, 5_030_000_000)  # a bag looping
    assert c.jumps_back == 1 and c.to_local(0) == 5_030_000_000


def test_clock_message_round_trip_and_a_bad_one():
    msg = JAZZY.deserialize_cdr(bytes(JAZZY.serialize_cdr(wire.clock_to_ros(3_500_000_001), wire.CLOCK)), wire.CLOCK)
    assert wire.clock_from_ros(msg) == 3_500_000_001
    bad = wire.make(wire.CLOCK, clock=wire.make("builtin_interfaces/msg/Time", sec=-1, nanosec=0))
    with pytest.raises(ValueError, match="not a time"):
        wire.clock_from_ros(bad)


def put_clock(s: FakeSession, clock_ns: int) -> None:
    put_ros(s, wire.CLOCK_TOPIC, wire.CLOCK, wire.clock_to_ros(clock_ns))


def test_head_ctrl_maps_the_robots_joint_stamps_through_its_clock():
    s, states, rejects, local = FakeSession(), [], [], Clock(9_000_000_000)
    RosNeck(s, 0, local, lambda k, d: rejects.append(k), states.append, use_sim_time=True)
    put_clock(s, 40)  # header stamps of joint_state() are 42
    put_ros(s, "/joint_states", codec.JOINT_STATE, joint_state(["pan", "tilt"], [0.1, 0.2]))
    assert states[0].stamp_ns == 9_000_000_002 and rejects == []
    put_ros(s, wire.CLOCK_TOPIC, "std_msgs/msg/String", wire.make("std_msgs/msg/String", data="t"))
    assert rejects == ["ros2_type_hash"]  # a /clock of another type: counted on the joint_state port


def test_viman_pairs_on_our_clock_with_use_sim_time(knowledge):
    s, local = FakeSession(), Clock(9_000_000_000)
    vin = RosStereoInput(s, 0, knowledge.robot, local, lambda *a: None, lambda: None, use_sim_time=True)
    put_clock(s, 5)
    for cam in ("left", "right"):
        put_ros(s, f"/head/{cam}/camera_info", codec.CAMERA_INFO, ros_info(4, 2))
    for cam in ("left", "right"):
        put_ros(s, f"/head/{cam}/image_raw", codec.IMAGE, ros_image(4, 2, stamp_ns=5))
    assert vin.latest_pair().stamp_ns == 9_000_000_000 and "/clock" in vin.topics


def test_the_simulated_robot_publishes_clock_and_stamps_in_its_time(knowledge, monkeypatch):
    import zenoh.ext  # the latched /tf_static's advanced publisher, as a plain one on the stand-in

    monkeypatch.setattr(
        zenoh.ext, "declare_advanced_publisher", lambda session, key, **_kw: session.declare_publisher(key)
    )
    s, got, local = FakeSession(), {}, Clock(50_000_000_000)
    for topic, typename in ((wire.CLOCK_TOPIC, wire.CLOCK), ("/joint_states", codec.JOINT_STATE)):
        s.declare_subscriber(wire.topic_key(0, topic, typename), lambda smp, t=typename: got.setdefault(t, smp))
    robot = Ros2Robot(s, 0, knowledge, local, lambda *a: None, publish_clock=True)
    local.ns += 250_000_000
    robot.publish_joints(
        JointState(stamp_ns=local.ns, names=["pan", "tilt"], position_rad=[0, 0], velocity_rad_s=[0, 0])
    )
    clock = wire.clock_from_ros(JAZZY.deserialize_cdr(got[wire.CLOCK].payload.to_bytes(), wire.CLOCK))
    js = JAZZY.deserialize_cdr(got[codec.JOINT_STATE].payload.to_bytes(), codec.JOINT_STATE)
    assert clock == 250_000_000 == wire.stamp_ns_of(js.header)  # robot time: zero at its start


def test_use_sim_time_and_frames_from_reach_the_components():
    ns = argparse.Namespace(
        robot="ros2",
        ros_domain=None,
        ros_joints="",
        ros_cameras=None,
        ros_controller=None,
        ros_compressed=False,
        use_sim_time=True,
        frames_from="tf",
    )
    extra = robot_args(ns)
    assert extra["sim"][-1] == "--ros-clock" and extra["head_ctrl"][-1] == "--use-sim-time"
    assert extra["viman"][-3:] == ["--use-sim-time", "--frames-from", "tf"]


# --- frames from /tf -------------------------------------------------------------------------


def camera_image(cam: str, stamp_ns: int):
    img = ros_image(4, 2, stamp_ns=stamp_ns)
    img.header.frame_id = camera_frame(cam)
    return img


def put_tf(s: FakeSession, topic: str, stamp_ns: int, edges) -> None:
    put_ros(s, topic, codec.TF_MESSAGE, codec.tf_to_ros(stamp_ns, edges))


def tf_input(knowledge, monkeypatch):
    import zenoh.ext  # /tf_static's transient-local subscription, as a plain one on the stand-in

    monkeypatch.setattr(
        zenoh.ext, "declare_advanced_subscriber", lambda s, key, cb, **_kw: s.declare_subscriber(key, cb)
    )
    s, rejects = FakeSession(), []
    vin = RosStereoInput(
        s, 0, knowledge.robot, Clock(), lambda p, k, d: rejects.append((k, d)), lambda: None, frames_from="tf"
    )
    for cam in ("left", "right"):
        put_ros(s, f"/head/{cam}/camera_info", codec.CAMERA_INFO, ros_info(4, 2))
    return s, vin, rejects


def test_viman_places_the_head_and_cameras_from_tf_at_the_images_stamp(knowledge, monkeypatch):
    s, vin, rejects = tf_input(knowledge, monkeypatch)
    T_head_left = make_T(p=[0.0, 0.05, 0.1])
    put_tf(s, "/tf_static", 0, [("head", camera_frame(c), T_head_left) for c in ("left", "right")])
    put_tf(s, "/tf", 1_000, [("world", "head", make_T(rot_z(0.0), [0.0, 0.0, 1.0]))])
    put_tf(s, "/tf", 3_000, [("world", "head", make_T(rot_z(0.0), [0.0, 0.0, 2.0]))])
    for cam in ("left", "right"):
        put_ros(s, f"/head/{cam}/image_raw", codec.IMAGE, camera_image(cam, 2_000))
    pair, T_world_head = vin.latest()
    assert isinstance(pair, StereoImages) and rejects == []
    assert np.allclose(T_world_head[:3, 3], [0.0, 0.0, 1.5])  # interpolated at the images' stamp
    assert np.allclose(pair.left_info.T_head_camera.position_m, [0.0, 0.05, 0.1])


def test_viman_waits_for_the_frames_then_counts_a_pair_it_cannot_place(knowledge, monkeypatch):
    s, vin, rejects = tf_input(knowledge, monkeypatch)
    put_tf(s, "/tf", 1_000, [("world", "head", make_T())])  # no /tf_static yet: cameras unknown
    for cam in ("left", "right"):
        put_ros(s, f"/head/{cam}/image_raw", codec.IMAGE, camera_image(cam, 1_000))
    assert vin.latest() == (None, None) and vin.before_tf == 1 and rejects == []  # waits, uncounted
    put_tf(s, "/tf_static", 0, [("head", camera_frame(c), make_T()) for c in ("left", "right")])
    put_tf(s, "/tf", 2_000_000, [("world", "head", make_T())])
    for stamp in (20_000_000, 900_000_000):  # 18 ms after the newest /tf: taken; 0.9 s: refused
        for cam in ("left", "right"):
            put_ros(s, f"/head/{cam}/image_raw", codec.IMAGE, camera_image(cam, stamp))
    assert vin.latest()[0].stamp_ns == 20_000_000 and vin.tf.latest == 1
    assert [k for k, _ in rejects] == ["ros2_tf"] and "outside its history" in rejects[0][1]
    msg = codec.tf_to_ros(3_000_000, [("world", "head", make_T())])
    msg.transforms[0].transform.rotation.w = 0.0  # a zero quaternion: no rotation at all
    put_ros(s, "/tf", codec.TF_MESSAGE, msg)
    assert len(rejects) == 2 and rejects[-1][0] == "ros2_tf"  # counted, not kept


def test_restamp_puts_every_header_of_a_message_in_the_robots_time():
    msg = codec.tf_to_ros(5_000_000_123, [("world", "head", make_T()), ("head", "left", make_T())])
    c = wire.RosClock(Clock(), use_sim_time=True)
    c.on_clock(1_000_000_000, 5_000_000_000)  # the robot's 1 s is our 5 s
    wire.restamp(msg, c.to_ros)
    assert [wire.stamp_ns_of(t.header) for t in msg.transforms] == [1_000_000_123, 1_000_000_123]
    js = wire.restamp(
        codec.joint_state_to_ros(
            JointState(stamp_ns=5_500_000_000, names=["pan", "tilt"], position_rad=[0, 0], velocity_rad_s=[0, 0])
        ),
        c.to_ros,
    )
    assert wire.stamp_ns_of(js.header) == 1_500_000_000


def test_use_sim_time_also_reaches_the_ros2_component():
    ns = argparse.Namespace(
        robot="ros2", ros_domain=None, ros_joints="", ros_cameras=None, ros_controller=None, ros_compressed=False
    )
    assert "ros2" not in robot_args(ns)
    ns.use_sim_time = True
    assert robot_args(ns)["ros2"] == ["--use-sim-time"]
