"""The simulator as a ROS 2 robot (``sim --as ros2-robot``): what a robot with a stereo head and
a ros2_control neck puts on rmw_zenoh, and the neck commands it takes from there.

Published (node ``/robot``, rosbags' CDR, rmw_zenoh's keys, attachments and liveliness tokens):
``<prefix>/image_raw`` (sensor_msgs/Image, rgb8; with ``--ros-compressed`` also
``<prefix>/image_raw/compressed``, JPEG) and ``<prefix>/camera_info`` per camera
(``/head/left``, ``/head/right`` by default), ``/joint_states`` (the neck's two joints, in the
robot's names), ``/tf`` (``world`` -> ``head`` as the neck moves) and ``/tf_static`` (``head`` ->
each camera's optical frame, latched); with ``--ros-clock`` also ``/clock`` (rosgraph_msgs/Clock,
with each joint state) and every header in that robot time, which starts at zero when the robot
does (a simulator's time, for ``--use-sim-time`` on our side). Subscribed: ``/<controller>/joint_trajectory``
(trajectory_msgs/JointTrajectory) and, with ``--neck-action``, the
``/<controller>/follow_joint_trajectory`` action (runtime/ros2_action.py: goals, feedback, status,
results, cancel); their set-points go to the neck plant (sim/neck.py), which keeps
its velocity and acceleration limits. A bad trajectory (a NaN, foreign joints, no point) or a
sample of the wrong type is a counted reject and commands nothing. The truth is unchanged.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable

import msgspec
from shared_attention.interfaces.messages import JointCommand, JointState, StereoImages
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime.ros2_wire import CLOCK, CLOCK_TOPIC, RosNode, clock_to_ros
from shared_attention.scene.scenario import Knowledge

NODE = "robot"
WORLD = "world"
HEAD = "head"


def camera_frame(camera: str) -> str:
    """REP-103's optical frame of a camera (the name docs/ROS2.md gives it)."""
    return f"{camera}_camera_optical_frame"


class TrajectoryFollower:
    """The trajectory being executed and the set-point due at each step. No I/O."""

    def __init__(self):
        self._lock = threading.Lock()
        self._traj: codec.Trajectory | None = None
        self._start_ns = 0
        self._last: tuple | None = None
        self.received = 0
        self.current: JointCommand | None = None  # the set-point given last

    def take(self, traj: codec.Trajectory, arrival_ns: int) -> None:
        """A new trajectory replaces the one running (as the JointTrajectoryController does)."""
        with self._lock:
            self._traj = traj
            self._start_ns = traj.start_ns or arrival_ns
            self._last = None
            self.received += 1

    def due(self, now_ns: int) -> JointCommand | None:
        """The set-point to give the plant now, or None when it has not changed since the last one."""
        with self._lock:
            if self._traj is None:
                return None
            cmd = self._traj.at((now_ns - self._start_ns) * 1e-9)
            key = (tuple(cmd.names), tuple(cmd.position_rad), tuple(cmd.velocity_rad_s))
            if key == self._last:
                return None
            self._last, self.current = key, cmd
            return cmd


class Ros2Robot:
    """The ROS 2 side of the simulated robot, over the simulator's Zenoh session."""

    def __init__(
        self,
        session,
        domain_id: int,
        knowledge: Knowledge,
        now_ns: Callable[[], int],
        reject: Callable[[str, str], None],
        camera_prefix: str = codec.CAMERA_PREFIX,
        controller: str = codec.CONTROLLER,
        ros_joints: tuple[str, str] = ("pan", "tilt"),
        compressed: bool = False,
        publish_clock: bool = False,
        neck_action: bool = False,
    ):
        self.robot, self.now_ns, self.reject = knowledge.robot, now_ns, reject
        #: the robot's time is ours less this (0: the same clock; with /clock, zero at the start)
        self.epoch_ns = now_ns() if publish_clock else 0
        self.compressed = compressed
        self.ros_joints = ros_joints
        self.node = RosNode(session, domain_id, NODE, now_ns)
        self.follower = TrajectoryFollower()
        self.joint_states = self.node.publisher(codec.JOINT_STATES, codec.JOINT_STATE)
        self.tf = self.node.publisher(codec.TF, codec.TF_MESSAGE)
        self.tf_static = self.node.publisher(codec.TF_STATIC, codec.TF_MESSAGE, latched=True)
        self.clock = self.node.publisher(CLOCK_TOPIC, CLOCK) if publish_clock else None
        self.cameras = {}
        for name in self.robot.cameras:
            prefix = codec.camera_prefix(name, camera_prefix)
            self.cameras[name] = (
                self.node.publisher(codec.image_topic(prefix), codec.IMAGE),
                self.node.publisher(codec.camera_info_topic(prefix), codec.CAMERA_INFO),
                self.node.publisher(codec.image_topic(prefix, compressed=True), codec.COMPRESSED)
                if compressed
                else None,
            )
        self.trajectory_topic = codec.trajectory_topic(controller)
        self.node.subscribe(self.trajectory_topic, codec.TRAJECTORY, self._on_trajectory, reject)
        self._last_js: JointState | None = None
        self.action = None
        if neck_action:  # the JointTrajectoryController's action beside its topic
            from shared_attention.runtime import ros2_action

            self.action = ros2_action.ActionServer(
                self.node,
                ros2_action.action_name(controller),
                ros_joints,
                now_ns,
                lambda traj: self.follower.take(traj, self.now_ns()),
                self._hold,
                reject,
                robot_to_local=lambda ns: ns + self.epoch_ns,
            )
        self.tf_static.put(
            codec.tf_to_ros(
                self.ros_ns(now_ns()), [(HEAD, camera_frame(n), c.T_head_camera) for n, c in self.robot.cameras.items()]
            )
        )

    def _on_trajectory(self, msg, _source_ns: int) -> None:
        try:
            traj = codec.trajectory_from_ros(msg, self.ros_joints)
        except ValueError as e:
            self.reject("trajectory", f"{self.trajectory_topic}: {e}")
            return
        if traj.start_ns:  # the header's stamp is the robot's time
            traj = dataclasses.replace(traj, start_ns=traj.start_ns + self.epoch_ns)
        self.follower.take(traj, self.now_ns())

    def _hold(self) -> None:
        """A canceled goal: the neck holds where it is."""
        js = self._last_js
        if js is not None:
            hold = codec.Waypoint(0.0, tuple(js.position_rad), (0.0,) * len(js.position_rad))
            self.follower.take(codec.Trajectory(tuple(js.names), 0, (hold,)), self.now_ns())

    def ros_ns(self, stamp_ns: int) -> int:
        """One of our stamps in the robot's time."""
        return stamp_ns - self.epoch_ns

    def due(self, now_ns: int) -> JointCommand | None:
        return self.follower.due(now_ns)

    def publish_joints(self, js: JointState) -> None:
        stamp = self.ros_ns(js.stamp_ns)
        if self.clock is not None:
            self.clock.put(clock_to_ros(stamp))
        robot_js = msgspec.structs.replace(js, stamp_ns=stamp)
        self.joint_states.put(codec.joint_state_to_ros(robot_js, self.ros_joints))
        self._last_js = js
        if self.action is not None:
            self.action.step(js.stamp_ns, self.follower.current, robot_js)
        pan, tilt = js.position_rad[0], js.position_rad[1]
        self.tf.put(codec.tf_to_ros(stamp, [(WORLD, HEAD, self.robot.T_world_head(pan, tilt))]))

    def publish_stereo(self, st: StereoImages) -> None:
        for img, info in ((st.left, st.left_info), (st.right, st.right_info)):
            image_pub, info_pub, jpeg_pub = self.cameras[info.camera]
            frame, stamp = camera_frame(info.camera), self.ros_ns(st.stamp_ns)
            info_pub.put(codec.camera_info_to_ros(info, stamp, frame))
            image_pub.put(codec.image_to_ros(img, stamp, frame))
            if jpeg_pub is not None:
                jpeg_pub.put(codec.compressed_to_ros(img, stamp, frame))

    def close(self) -> None:
        if self.action is not None:
            self.action.close()
        self.node.close()
