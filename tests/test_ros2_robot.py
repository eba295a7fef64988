"""A ROS 2 robot's side of the loop without Zenoh: the codecs (runtime/ros2_codec.py), the key's
type check (runtime/ros2_wire.py), and the robot-facing inputs of viman and head_ctrl on a
stand-in session that routes puts to subscribers in-process. Every bad input from the ROS side is
a counted reject with its reason, and nothing is measured or commanded from it."""

from __future__ import annotations

import argparse
import math
from fnmatch import fnmatchcase

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from shared_attention.interfaces.messages import CameraInfo, Image, JointCommand, JointState, Pose
from shared_attention.modules.head_ctrl.ros2_neck import RosNeck
from shared_attention.modules.viman.ros2_input import RosStereoInput
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros2_wire as wire
from shared_attention.runtime.session import robot_args
from shared_attention.scene.scenario import load_knowledge
from shared_attention.sim.ros2_robot import TrajectoryFollower

#: rosbags' own store: what a ROS 2 user's tools decode with (not our wrapper)
JAZZY = get_typestore(Stores.ROS2_JAZZY)


def now_ns() -> int:
    return 1_700_000_000_000_000_000


# --- a stand-in Zenoh session: puts reach the subscribers whose key expression matches -----------


class _Bytes:
    def __init__(self, data: bytes):
        self.data = data

    def to_bytes(self) -> bytes:
        return self.data


class _Sample:
    def __init__(self, key: str, payload: bytes, attachment: bytes | None):
        self.key_expr, self.payload = key, _Bytes(payload)
        self.attachment = None if attachment is None else _Bytes(attachment)


class _Handle:
    def __init__(self, on_undeclare=None):
        self.on_undeclare = on_undeclare

    def undeclare(self) -> None:
        if self.on_undeclare:
            self.on_undeclare()


class FakeSession:
    def __init__(self):
        self.subs: list[tuple[str, object]] = []
        self.tokens: list[str] = []
        self.info = argparse.Namespace(zid=lambda: "0123456789abcdef0123456789abcdef")

    def liveliness(self):
        return argparse.Namespace(declare_token=lambda t: (self.tokens.append(t), _Handle())[1])

    def declare_subscriber(self, key: str, cb):
        entry = (key, cb)
        self.subs.append(entry)
        return _Handle(lambda: self.subs.remove(entry))

    def declare_publisher(self, key: str):
        session = self

        class Pub(_Handle):
            def put(self, payload: bytes, attachment: bytes | None = None) -> None:
                session.put(key, payload, attachment)

        return Pub()

    def put(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        for pattern, cb in list(self.subs):
            if len(pattern.split("/")) == len(key.split("/")) and fnmatchcase(key, pattern):
                cb(_Sample(key, payload, attachment))


def put_ros(session: FakeSession, topic: str, typename: str, msg) -> None:
    """What any ROS 2 publisher would put: rosbags' CDR on the topic's key, with an attachment."""
    payload = bytes(JAZZY.serialize_cdr(msg, typename))
    session.put(wire.topic_key(0, topic, typename), payload, wire.encode_attachment(1, now_ns(), bytes(16)))


def ros_image(w: int, h: int, encoding: str = "rgb8", stamp_ns: int = 5, step: int | None = None, fill: int = 7):
    ch = codec.ENCODINGS.get(encoding, 3)
    step = step or w * ch
    return wire.make(
        codec.IMAGE,
        header=wire.header(stamp_ns, "left_camera_optical_frame"),
        height=h,
        width=w,
        encoding=encoding,
        step=step,
        data=np.full(h * step, fill, dtype=np.uint8),
    )


def ros_info(w: int, h: int, stamp_ns: int = 5):
    return codec.camera_info_to_ros(
        CameraInfo(
            camera="left",
            width=w,
            height=h,
            K=(100.0, 0, w / 2, 0, 100.0, h / 2, 0, 0, 1),
            T_head_camera=Pose(position_m=(0.0, 0.0, 0.0), quat_xyzw=(0.0, 0.0, 0.0, 1.0)),
        ),
        stamp_ns,
        "left_camera_optical_frame",
    )


def joint_state(names, positions, velocities=()):
    return wire.make(
        codec.JOINT_STATE,
        header=wire.header(42),
        name=list(names),
        position=np.asarray(positions, dtype=np.float64),
        velocity=np.asarray(velocities, dtype=np.float64),
    )


@pytest.fixture(scope="module")
def knowledge():
    return load_knowledge("face_to_face")


# --- codecs -------------------------------------------------------------------------------------


def test_joint_state_round_trip_through_rosbags_in_the_robots_names():
    js = JointState(stamp_ns=1_234_000_000_567, names=["pan", "tilt"], position_rad=[0.1, -0.2], velocity_rad_s=[0, 1])
    ros = codec.joint_state_to_ros(js, ("head_1_joint", "head_2_joint"))
    decoded = JAZZY.deserialize_cdr(wire.serialize(ros, codec.JOINT_STATE), codec.JOINT_STATE)
    assert list(decoded.name) == ["head_1_joint", "head_2_joint"]
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (1234, 567)
    back = codec.joint_state_from_ros(decoded, ("head_1_joint", "head_2_joint"))
    assert back.names == ["pan", "tilt"] and back.position_rad == [0.1, -0.2] and back.stamp_ns == js.stamp_ns


def test_joint_state_picks_the_neck_among_other_joints():
    msg = joint_state(["arm_1", "tilt", "pan", "torso"], [9.0, 0.3, -0.1, 8.0], [0, 0.5, 0.25, 0])
    js = codec.joint_state_from_ros(msg)
    assert js.position_rad == [-0.1, 0.3] and js.velocity_rad_s == [0.25, 0.5]


@pytest.mark.parametrize(
    ("names", "positions", "velocities", "reason"),
    [
        (["arm_1", "arm_2"], [0.0, 0.0], [], "lacks the neck's joint(s) pan, tilt"),
        (["pan", "tilt"], [0.0, math.nan], [], "non-finite"),
        (["pan", "tilt"], [0.0, 0.0], [math.inf, 0.0], "non-finite"),
        (["pan", "tilt"], [0.0], [], "2 names and 1 positions"),
    ],
)
def test_a_bad_joint_state_says_why(names, positions, velocities, reason):
    with pytest.raises(ValueError, match=reason.replace("(", r"\(").replace(")", r"\)")):
        codec.joint_state_from_ros(joint_state(names, positions, velocities))


def test_trajectory_round_trip_and_the_point_due():
    cmd = JointCommand(stamp_ns=0, names=["pan", "tilt"], position_rad=[0.3, -0.1], velocity_rad_s=[0.5, 0.0])
    ros = codec.trajectory_to_ros(cmd, ("a", "b"), time_from_start_s=0.01)
    decoded = JAZZY.deserialize_cdr(wire.serialize(ros, codec.TRAJECTORY), codec.TRAJECTORY)
    assert list(decoded.joint_names) == ["a", "b"]
    assert decoded.points[0].time_from_start.nanosec == 10_000_000
    traj = codec.trajectory_from_ros(decoded, ("a", "b"))
    assert traj.names == ("pan", "tilt") and traj.start_ns == 0
    assert traj.at(5.0).position_rad == [0.3, -0.1] and traj.at(0.0).velocity_rad_s == [0.5, 0.0]


def _trajectory(names, points):
    return wire.make(
        codec.TRAJECTORY,
        joint_names=list(names),
        points=[
            wire.make(
                "trajectory_msgs/msg/JointTrajectoryPoint",
                positions=np.asarray(p, dtype=np.float64),
                time_from_start=wire.make("builtin_interfaces/msg/Duration", sec=i, nanosec=0),
            )
            for i, p in enumerate(points)
        ],
    )


@pytest.mark.parametrize(
    ("names", "points", "reason"),
    [
        (["pan", "tilt"], [[0.0, math.nan]], "non-finite"),
        (["pan", "tilt"], [], "no point"),
        (["pan", "elbow"], [[0.0, 0.0]], "the neck's joints are pan, tilt"),
        (["pan", "tilt"], [[0.0, 0.0, 0.0]], "3 positions"),
    ],
)
def test_a_bad_trajectory_says_why(names, points, reason):
    with pytest.raises(ValueError, match=reason):
        codec.trajectory_from_ros(_trajectory(names, points))


def test_a_multi_point_trajectory_gives_each_point_in_its_time():
    traj = codec.trajectory_from_ros(_trajectory(["tilt", "pan"], [[0.1, 0.2], [0.3, 0.4]]))  # at 0 s and 1 s
    assert traj.names == ("tilt", "pan")
    assert traj.at(0.0).position_rad == [0.1, 0.2]
    assert traj.at(0.5).position_rad == [0.3, 0.4]
    assert traj.at(9.0).position_rad == [0.3, 0.4]


def test_follower_gives_a_set_point_once_and_a_new_trajectory_replaces_the_old():
    f = TrajectoryFollower()
    assert f.due(0) is None
    f.take(codec.trajectory_from_ros(_trajectory(["pan", "tilt"], [[0.1, 0.2]])), arrival_ns=10)
    assert f.due(20).position_rad == [0.1, 0.2]
    assert f.due(30) is None  # unchanged: the plant already has it
    f.take(codec.trajectory_from_ros(_trajectory(["pan", "tilt"], [[0.5, 0.2]])), arrival_ns=40)
    assert f.due(50).position_rad == [0.5, 0.2] and f.received == 2


def test_images_bgr_mono_padding_and_jpeg():
    bgr = ros_image(4, 2, "bgr8")
    bgr.data[:3] = [1, 2, 3]
    img = codec.image_from_ros(bgr, "left")
    assert img.encoding == "rgb8" and img.data[:3] == bytes([3, 2, 1])
    mono = codec.image_from_ros(ros_image(4, 2, "mono8", step=8), "left")  # 4 bytes of padding a row
    assert mono.encoding == "mono8" and len(mono.data) == 8
    rgb = Image(camera="left", width=16, height=8, encoding="rgb8", data=np.full(16 * 8 * 3, 200, np.uint8).tobytes())
    jpeg = codec.compressed_to_ros(rgb, 5, "left_camera_optical_frame")
    assert "jpeg" in jpeg.format
    back = codec.image_from_compressed(
        JAZZY.deserialize_cdr(wire.serialize(jpeg, codec.COMPRESSED), codec.COMPRESSED), "left"
    )
    assert (back.width, back.height, back.encoding) == (16, 8, "rgb8")
    assert abs(int(np.frombuffer(back.data, np.uint8).mean()) - 200) <= 2


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (ros_image(4, 2, "rgba8"), "encoding 'rgba8'"),
        (ros_image(4, 2, "rgb8", step=6), "step 6 < width 4"),
    ],
)
def test_a_bad_image_says_why(msg, reason):
    with pytest.raises(ValueError, match=reason):
        codec.image_from_ros(msg, "left")


def test_an_image_whose_data_disagrees_with_its_size_is_refused():
    msg = ros_image(4, 2)
    msg.data = msg.data[:-1]
    with pytest.raises(ValueError, match="23 bytes"):
        codec.image_from_ros(msg, "left")


def test_pairer_refuses_a_size_that_disagrees_with_the_camera_info(knowledge):
    T = knowledge.robot.cameras["left"].T_head_camera
    p = codec.StereoPairer("left", "right")
    with pytest.raises(ValueError, match="before any CameraInfo"):
        p.add_image(5, codec.image_from_ros(ros_image(4, 2), "left"))
    for cam in ("left", "right"):
        p.add_info(codec.camera_info_from_ros(ros_info(4, 2), cam, T))
    with pytest.raises(ValueError, match="left image is 8x2, its CameraInfo 4x2"):
        p.add_image(5, codec.image_from_ros(ros_image(8, 2), "left"))
    assert p.add_image(5, codec.image_from_ros(ros_image(4, 2), "left")) is None
    assert p.add_image(50_000_000, codec.image_from_ros(ros_image(4, 2), "right")) is None  # 50 ms apart
    pair = p.add_image(6, codec.image_from_ros(ros_image(4, 2), "left"))
    assert pair is None  # the right image of 50 ms is no partner of this left one either
    pair = p.add_image(7, codec.image_from_ros(ros_image(4, 2), "right"))
    assert (
        pair is not None and pair.stamp_ns == 6 and pair.left_info.T_head_camera.position_m == pytest.approx(T[:3, 3])
    )


def test_key_problem_names_a_wrong_type_or_hash():
    key = wire.topic_key(0, "/joint_states", codec.JOINT_STATE)
    assert wire.key_problem(key, 0, "/joint_states", codec.JOINT_STATE) == ""
    other = wire.topic_key(0, "/joint_states", "std_msgs/msg/String")
    assert "carries std_msgs::msg::dds_::String_" in wire.key_problem(other, 0, "/joint_states", codec.JOINT_STATE)
    stale = key.rsplit("/", 1)[0] + "/RIHS01_" + "0" * 64
    assert "type hash RIHS01_000" in wire.key_problem(stale, 0, "/joint_states", codec.JOINT_STATE)


def test_ros_joint_names_and_launch_arguments():
    assert codec.ros_joint_names("") == ("pan", "tilt")
    assert codec.ros_joint_names("head_1_joint, head_2_joint") == ("head_1_joint", "head_2_joint")
    with pytest.raises(ValueError, match="2 distinct names"):
        codec.ros_joint_names("a,a")
    args = argparse.Namespace(
        robot="ros2",
        ros_domain=3,
        ros_joints="a,b",
        ros_cameras="/cam/{camera}",
        ros_controller="neck",
        ros_compressed=False,
    )
    extra = robot_args(args)
    assert extra["sim"][:2] == ["--as", "ros2-robot"] and "--ros-controller" in extra["sim"]
    assert extra["viman"] == [
        "--robot",
        "ros2",
        "--ros-domain",
        "3",
        "--ros-joints",
        "a,b",
        "--ros-cameras",
        "/cam/{camera}",
    ]
    assert extra["head_ctrl"] == [
        "--robot",
        "ros2",
        "--ros-domain",
        "3",
        "--ros-joints",
        "a,b",
        "--ros-controller",
        "neck",
    ]
    assert robot_args(argparse.Namespace(robot="sim")) == {}


# --- the robot-facing inputs over the stand-in session ------------------------------------------


def test_head_ctrl_neck_counts_bad_joint_states_and_measures_only_good_ones():
    s, rejects, states = FakeSession(), [], []
    neck = RosNeck(s, 0, now_ns, lambda kind, d: rejects.append((kind, d)), states.append)
    put_ros(s, "/joint_states", codec.JOINT_STATE, joint_state(["arm"], [0.0]))
    put_ros(s, "/joint_states", codec.JOINT_STATE, joint_state(["pan", "tilt"], [0.0, math.nan]))
    put_ros(s, "/joint_states", "std_msgs/msg/String", wire.make("std_msgs/msg/String", data="pan=0"))
    key = wire.topic_key(0, "/joint_states", codec.JOINT_STATE)
    s.put(key, b"\x00\x01\x00\x00\x01", wire.encode_attachment(1, 0, bytes(16)))
    s.put(key, wire.serialize(joint_state(["pan", "tilt"], [0.0, 0.0]), codec.JOINT_STATE), bytes(20))
    assert [k for k, _ in rejects] == [
        "ros2_joint_state",
        "ros2_joint_state",
        "ros2_type_hash",
        "ros2_undecodable",
        "ros2_attachment",
    ]
    assert "lacks the neck's joint(s) pan, tilt" in rejects[0][1] and "non-finite" in rejects[1][1]
    assert neck.latest() is None and states == []  # nothing measured from them
    put_ros(s, "/joint_states", codec.JOINT_STATE, joint_state(["pan", "tilt"], [0.2, 0.1]))
    assert neck.latest().position_rad == [0.2, 0.1] and len(states) == 1


def test_head_ctrl_commands_a_trajectory_with_the_robots_joint_names_and_rmw_zenohs_attachment():
    s, got = FakeSession(), []
    neck = RosNeck(
        s, 0, now_ns, lambda *a: None, lambda js: None, controller="head_controller", ros_joints=("h1", "h2")
    )
    key = wire.topic_key(0, "/head_controller/joint_trajectory", codec.TRAJECTORY)
    s.declare_subscriber(key, got.append)
    neck.command(JointCommand(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.4, 0.0], velocity_rad_s=[0.0, 0.0]))
    neck.command(JointCommand(stamp_ns=2, names=["pan", "tilt"], position_rad=[0.5, 0.0], velocity_rad_s=[0.0, 0.0]))
    msg = JAZZY.deserialize_cdr(got[1].payload.to_bytes(), codec.TRAJECTORY)
    assert list(msg.joint_names) == ["h1", "h2"] and list(msg.points[0].positions) == [0.5, 0.0]
    att = wire.decode_attachment(got[1].attachment.to_bytes())
    token = neck.node.tokens["MP /head_controller/joint_trajectory"]
    assert att.sequence == 2 and att.source_timestamp_ns == now_ns() and att.gid == wire.gid_for(token)
    assert "/MP/%/%/head_ctrl/%head_controller%joint_trajectory/trajectory_msgs::msg::dds_::JointTrajectory_/" in token


def test_viman_input_pairs_good_images_and_counts_bad_ones(knowledge):
    s, rejects, woken = FakeSession(), [], []
    vin = RosStereoInput(
        s, 0, knowledge.robot, now_ns, lambda p, k, d: rejects.append((p, k, d)), lambda: woken.append(1)
    )
    put_ros(s, "/head/left/image_raw", codec.IMAGE, ros_image(4, 2))  # before any CameraInfo: waits, uncounted
    assert vin.before_info == 1 and rejects == []
    for cam in ("left", "right"):
        put_ros(s, f"/head/{cam}/camera_info", codec.CAMERA_INFO, ros_info(4, 2))
    put_ros(s, "/head/left/image_raw", codec.IMAGE, ros_image(6, 2))  # disagrees with its CameraInfo
    put_ros(s, "/head/left/image_raw", "sensor_msgs/msg/CompressedImage", wire.make(codec.COMPRESSED))
    put_ros(s, "/joint_states", codec.JOINT_STATE, joint_state(["x"], [0.0]))
    assert [(p, k) for p, k, _ in rejects] == [
        ("stereo", "ros2_image"),
        ("stereo", "ros2_type_hash"),
        ("joint_state", "ros2_joint_state"),
    ]
    assert "left image is 6x2, its CameraInfo 4x2" in rejects[0][2]
    assert vin.latest_pair() is None and woken == [] and vin.drain_joints() == []
    put_ros(s, "/head/left/image_raw", codec.IMAGE, ros_image(4, 2, "bgr8", stamp_ns=9))
    put_ros(s, "/head/right/image_raw", codec.IMAGE, ros_image(4, 2, stamp_ns=9))
    put_ros(s, "/joint_states", codec.JOINT_STATE, joint_state(["pan", "tilt"], [0.0, 0.5]))
    pair = vin.latest_pair()
    assert pair is not None and pair.stamp_ns == 9 and pair.left.encoding == "rgb8" and woken == [1]
    assert pair.right_info.T_head_camera.position_m == pytest.approx(
        knowledge.robot.cameras["right"].T_head_camera[:3, 3]
    )
    assert [js.position_rad for js in vin.drain_joints()] == [[0.0, 0.5]]
    vin.close()
    assert s.subs == []


@pytest.mark.parametrize("bad", [["--ros-joints", "a,a"], ["--ros-domain", "300"], ["--ros-domain", "x"]])
def test_launch_refuses_bad_robot_options_before_anything_starts(bad, capsys):
    from shared_attention.runtime.session import add_launch_arguments

    p = argparse.ArgumentParser(prog="launch")
    add_launch_arguments(p)
    with pytest.raises(SystemExit) as e:
        p.parse_args(["face_to_face", "--robot", "ros2", *bad])
    assert e.value.code == 2 and bad[0] in capsys.readouterr().err
    ok = p.parse_args(["face_to_face", "--robot", "ros2", "--ros-joints", "h1,h2", "--ros-domain", "7"])
    assert robot_args(ok)["head_ctrl"][:4] == ["--robot", "ros2", "--ros-domain", "7"]


def test_without_a_simulator_the_robots_joint_states_reach_geo_and_attention_behaviour_through_head_ctrl():
    from shared_attention.runtime.session import LiveSession

    calls, rewired = [], []
    live = LiveSession.__new__(LiveSession)
    live.client = argparse.Namespace(call=lambda *a: calls.append(a))
    child = argparse.Namespace
    live.launch = argparse.Namespace(
        rewire=lambda *a: rewired.append(a),
        children={
            "viman": child(argv=["--robot", "ros2"]),
            "geo": child(argv=[]),
            "attention_behaviour": child(argv=[]),
            "head_ctrl": child(argv=["run", "head_ctrl", "--robot", "ros2"]),
        },
    )
    live._joints_from_robot()
    wired = {(c[0], c[2]["port"], c[2]["source"]) for c in calls}
    assert wired == {
        ("viman", "joint_state", "head_ctrl/joint_state"),
        ("geo", "joint_state", "head_ctrl/joint_state"),
        ("attention_behaviour", "joint_state", "head_ctrl/joint_state"),
    }
    assert set(rewired) == wired  # and in their argv, for a restart (test_ros2_robot_restart.py)
    calls.clear()
    live.launch.children["sim"] = child(argv=[])  # the simulator's own joint_state: nothing re-wired
    live._joints_from_robot()
    assert calls == []
