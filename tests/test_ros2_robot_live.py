"""The ROS 2 robot path on a real Zenoh router: the simulator as a ROS 2 robot (sim/ros2_robot.py),
viman's and head_ctrl's ROS 2 sides, and a plain session that reads every key the way a ROS 2
node on rmw_zenoh would. Each payload is decoded with rosbags' own Jazzy store (not our
wrapper), each attachment's GID is checked against XXH3-128 of its publisher's liveliness token,
and head_ctrl's trajectory moves the simulated neck within its limits."""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np
import pytest
import xxhash
import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_typestore
from shared_attention.interfaces.messages import JointCommand
from shared_attention.modules.head_ctrl.ros2_neck import RosNeck
from shared_attention.modules.viman.ros2_input import RosStereoInput
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros2_wire as wire
from shared_attention.runtime.zenoh_session import free_tcp_port, open_client, router_config
from shared_attention.sim.core import SimCore
from shared_attention.sim.ros2_robot import Ros2Robot
from shared_attention.sim.world import load_scenario

JAZZY = get_typestore(Stores.ROS2_JAZZY)
#: what the ROS 2 robot sends and reads, by topic
ROBOT_TOPICS = {
    "/head/left/image_raw": codec.IMAGE,
    "/head/right/image_raw": codec.IMAGE,
    "/head/left/image_raw/compressed": codec.COMPRESSED,
    "/head/left/camera_info": codec.CAMERA_INFO,
    "/joint_states": codec.JOINT_STATE,
    "/tf": codec.TF_MESSAGE,
    "/head_controller/joint_trajectory": codec.TRAJECTORY,
}


def xxh3_gid(token: str) -> bytes:
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, "little")


def wait_until(cond, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


@pytest.fixture(scope="module")
def live():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(router_config(endpoint))
    robot_s, ours_s, reader = open_client(endpoint), open_client(endpoint), open_client(endpoint)
    scenario = load_scenario("face_to_face")
    core = SimCore(scenario, time.time_ns())
    core.start(time.time_ns())
    rejects: list = []
    robot = Ros2Robot(
        robot_s,
        0,
        core.knowledge,
        time.time_ns,
        lambda k, d: rejects.append(("sim", k, d)),
        compressed=True,
        neck_action=True,
    )
    vin = RosStereoInput(ours_s, 0, core.knowledge.robot, time.time_ns, lambda *a: rejects.append(a), lambda: None)
    neck = RosNeck(ours_s, 0, time.time_ns, lambda *a: rejects.append(a), lambda js: None)
    # the same robot through its FollowJointTrajectory action, and its frames from /tf
    action_neck = RosNeck(ours_s, 0, time.time_ns, lambda *a: rejects.append(a), lambda js: None, neck_action=True)
    vin_tf = RosStereoInput(
        ours_s, 0, core.knowledge.robot, time.time_ns, lambda *a: rejects.append(a), lambda: None, frames_from="tf"
    )
    samples: dict[str, list] = {t: [] for t in ROBOT_TOPICS}
    lock = threading.Lock()

    def on_sample(sample) -> None:
        key = str(sample.key_expr)
        for topic, typename in ROBOT_TOPICS.items():
            if key == wire.topic_key(0, topic, typename):
                with lock:
                    samples[topic].append(sample)

    sub = reader.declare_subscriber("0/**", on_sample)
    time.sleep(0.5)  # the subscriptions reach the router
    stop = threading.Event()

    def plant() -> None:
        """The simulator's neck and camera tasks, reduced: 100 Hz joints, 15 Hz images."""
        n = 0
        while not stop.is_set():
            now = time.time_ns()
            cmd = robot.due(now)
            if cmd is not None:
                core.command(cmd)
            robot.publish_joints(core.neck_step(now))
            if n % 7 == 0:
                st = core.camera(now)
                if st is not None:
                    robot.publish_stereo(st)
            n += 1
            time.sleep(0.01)

    t = threading.Thread(target=plant, daemon=True)
    t.start()
    try:
        yield argparse.Namespace(
            core=core,
            robot=robot,
            vin=vin,
            neck=neck,
            action_neck=action_neck,
            vin_tf=vin_tf,
            reader=reader,
            samples=samples,
            lock=lock,
            rejects=rejects,
        )
    finally:
        stop.set()
        t.join(2.0)
        sub.undeclare()
        for x in (robot, vin, neck, action_neck, vin_tf):
            x.close()
        for s in (robot_s, ours_s, reader, router):
            s.close()


@pytest.mark.system
def test_the_neck_follows_head_ctrls_trajectory_within_its_limits(live):
    assert wait_until(lambda: live.neck.latest() is not None, 10), "head_ctrl saw no /joint_states"
    lim = live.core.knowledge.robot.limits
    live.neck.command(JointCommand(stamp_ns=0, names=["pan", "tilt"], position_rad=[0.3, 0.2], velocity_rad_s=[0, 0]))
    assert wait_until(lambda: np.allclose(live.neck.latest().position_rad, [0.3, 0.2], atol=0.01), 10)
    live.neck.command(JointCommand(stamp_ns=0, names=["pan", "tilt"], position_rad=[9.0, 0.2], velocity_rad_s=[0, 0]))
    assert wait_until(lambda: abs(live.neck.latest().position_rad[0] - lim.pan_rad[1]) < 0.01, 10)  # clamped
    assert live.robot.follower.received == 2 and live.rejects == []


@pytest.mark.system
def test_viman_gets_stereo_pairs_and_joint_states(live):
    assert wait_until(lambda: live.vin.latest_pair() is not None, 10)
    pair = live.vin.latest_pair()
    assert (pair.left.width, pair.left.height) == (pair.left_info.width, pair.left_info.height)
    assert pair.left.encoding == "rgb8" and pair.left_info.K[0] > 0
    assert live.vin.drain_joints()


@pytest.mark.system
def test_every_robot_topic_decodes_with_rosbags_and_its_gid_is_xxh3_of_its_token(live):
    live.neck.command(JointCommand(stamp_ns=0, names=["pan", "tilt"], position_rad=[0.0, 0.1], velocity_rad_s=[0, 0]))
    assert wait_until(lambda: all(live.samples[t] for t in ROBOT_TOPICS), 10), {
        t: len(v) for t, v in live.samples.items()
    }
    tokens = [str(r.ok.key_expr) for r in live.reader.liveliness().get("@ros2_lv/0/**", timeout=2.0) if r.ok]
    publishers = {}
    for tok in tokens:
        parts = tok.split("/")
        if parts[5] == "MP":
            publishers[(parts[9].replace("%", "/"), parts[10], parts[11])] = tok
    with live.lock:
        taken = {t: list(v[-3:]) for t, v in live.samples.items()}
    for topic, typename in ROBOT_TOPICS.items():
        token = publishers[(topic, wire.dds_type_name(typename), JAZZY.hash_rihs01(typename))]
        for sample in taken[topic]:
            msg = JAZZY.deserialize_cdr(sample.payload.to_bytes(), typename)  # rosbags, not our decoder
            att = wire.decode_attachment(sample.attachment.to_bytes())
            assert att.gid == xxh3_gid(token), topic
            if typename == codec.IMAGE:
                assert msg.encoding == "rgb8" and len(msg.data) == msg.height * msg.step and msg.step == 3 * msg.width
                assert msg.header.frame_id.endswith("_camera_optical_frame")
            elif typename == codec.JOINT_STATE:
                assert list(msg.name) == ["pan", "tilt"] and np.all(np.isfinite(msg.position))
            elif typename == codec.TRAJECTORY:
                assert list(msg.joint_names) == ["pan", "tilt"] and len(msg.points) == 1
            elif typename == codec.TF_MESSAGE:
                assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == [("world", "head")]
            elif typename == codec.CAMERA_INFO:
                cam = live.core.knowledge.robot.cameras["left"]
                assert (msg.width, msg.height) == (cam.width, cam.height) and msg.k[0] == pytest.approx(cam.K[0, 0])
            elif typename == codec.COMPRESSED:
                assert "jpeg" in msg.format and bytes(msg.data[:2]) == b"\xff\xd8"


@pytest.mark.system
def test_a_late_subscriber_gets_the_robots_latched_camera_frames(live):
    key = wire.topic_key(0, "/tf_static", codec.TF_MESSAGE)
    sub = zenoh.ext.declare_advanced_subscriber(
        live.reader, key, history=zenoh.ext.HistoryConfig(detect_late_publishers=True), subscriber_detection=True
    )
    try:
        sample, deadline = None, time.monotonic() + 10.0
        while sample is None and time.monotonic() < deadline:
            sample = sub.try_recv()
            time.sleep(0.05)
    finally:
        sub.undeclare()
    assert sample is not None, "no /tf_static from the robot's publisher cache"
    msg = JAZZY.deserialize_cdr(sample.payload.to_bytes(), codec.TF_MESSAGE)
    assert {(t.header.frame_id, t.child_frame_id) for t in msg.transforms} == {
        ("head", "left_camera_optical_frame"),
        ("head", "right_camera_optical_frame"),
    }
    token = live.robot.node.tokens["MP /tf_static"]
    assert token.endswith(wire.LATCHED_QOS)


@pytest.mark.system
def test_action_goals_move_the_neck_and_viman_places_the_head_from_tf(live):
    from shared_attention.runtime import ros2_action as act

    target = [0.1, -0.1]
    live.action_neck.command(
        JointCommand(stamp_ns=0, names=["pan", "tilt"], position_rad=target, velocity_rad_s=[0, 0])
    )
    assert wait_until(lambda: np.allclose(live.neck.latest().position_rad, target, atol=0.005), 10)
    assert wait_until(lambda: live.action_neck.action.latest_status == act.SUCCEEDED, 5)
    fb = live.action_neck.action.latest_feedback
    assert live.action_neck.action.counts["accepted"] == 1 and fb is not None and len(fb.actual_rad) == 2
    time.sleep(0.3)  # a pair taken with the neck at rest
    pair, T_world_head = live.vin_tf.latest()
    assert pair is not None and T_world_head is not None
    pan, tilt = live.neck.latest().position_rad
    assert np.allclose(T_world_head, live.core.knowledge.robot.T_world_head(pan, tilt), atol=2e-3)
    cam = live.core.knowledge.robot.cameras["left"]
    assert np.allclose(pair.left_info.T_head_camera.position_m, cam.T_head_camera[:3, 3], atol=1e-9)
    assert live.rejects == []
