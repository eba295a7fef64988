"""ViMan's inputs from a ROS 2 robot (``--robot ros2``): the stereo pair and the neck's joints.

Subscribes, on rmw_zenoh's keys, to ``<prefix>/image_raw`` (sensor_msgs/Image: rgb8, bgr8,
mono8) or ``<prefix>/image_raw/compressed`` (sensor_msgs/CompressedImage: JPEG, PNG) and
``<prefix>/camera_info`` of each camera, and to ``/joint_states``. Images of one instant become a
``StereoImages`` with each camera's CameraInfo and its mounting from the knowledge; joint states
become our ``JointState``, the neck's joints only. What a robot sends wrong (a size that disagrees
with the CameraInfo, a JointState without the neck's joints, a
sample of another type or type hash) is rejected on the matching in port (``stereo``,
``joint_state``) with its reason, and nothing is computed from it. Images that come before
their camera's first CameraInfo (a subscription joining a running robot) wait for it, uncounted.
With ``frames_from="tf"`` each pair's ``T_world_head`` and cameras' ``T_head_camera`` come from
the robot's ``/tf`` and ``/tf_static`` at the pair's stamp (``TfFrames``) instead of the knowledge.
With ``use_sim_time`` the robot's stamps are its ``/clock`` time, mapped to ours (ros2_wire.RosClock).
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable

import msgspec
from shared_attention.interfaces.messages import JointState, Pose, StereoImages
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros2_wire
from shared_attention.runtime.ros2_wire import RosNode, stamp_ns_of
from shared_attention.scene.robot import RobotModel
from shared_attention.scene.tf_buffer import TfBuffer, TfExtrapolationError
from shared_attention.scene.transforms import T_from_pose, pose_from_T

NODE = "viman"
#: the robot's tf frames of the world and of the head (what sim/ros2_robot.py publishes)
TF_WORLD, TF_HEAD = "world", "head"
#: a pair stamped this much after the head's newest /tf sample takes that sample (ns)
TF_LATEST_TOLERANCE_NS = 50_000_000
#: joint states kept between two detect cycles (100 Hz for 1/15 s, with room)
JOINT_QUEUE = 512


class RosStereoInput:
    """The robot's cameras and joints over ROS 2; ``reject(port, kind, detail)`` counts a bad sample,
    ``on_pair()`` is told a new pair is waiting (to wake the detect task)."""

    def __init__(
        self,
        session,
        domain_id: int,
        robot: RobotModel,
        now_ns: Callable[[], int],
        reject: Callable[[str, str, str], None],
        on_pair: Callable[[], None],
        camera_prefix: str = codec.CAMERA_PREFIX,
        compressed: bool = False,
        ros_joints: tuple[str, str] = ("pan", "tilt"),
        use_sim_time: bool = False,
        frames_from: str = "knowledge",
    ):
        self.robot, self.reject, self.on_pair, self.ros_joints = robot, reject, on_pair, ros_joints
        if frames_from not in ("knowledge", "tf"):
            raise ValueError(f"frames from {frames_from!r}: knowledge or tf")
        cams = list(robot.cameras)
        if len(cams) != 2:
            raise ValueError(f"a stereo head has two cameras, the knowledge's robot has {len(cams)}")
        self.pairer = StereoLock(codec.StereoPairer(cams[0], cams[1]))
        self._lock = threading.Lock()
        self._pair: StereoImages | None = None
        self._T_world_head = None  # the latest pair's head in the world, from /tf (frames from tf)
        self.tf = TfFrames() if frames_from == "tf" else None
        self._joints: deque[JointState] = deque(maxlen=JOINT_QUEUE)
        self.pairs = 0
        self.before_info = 0  # images dropped, uncounted, before their camera's first CameraInfo
        self._frame_ids: dict[str, str] = {}  # each camera's optical frame, as its images name it
        self.before_tf = 0  # pairs dropped, uncounted, before their frames' first /tf or /tf_static
        self.node = RosNode(
            session, domain_id, NODE, now_ns, use_sim_time=use_sim_time, reject=self._rejecter("stereo")
        )
        self.topics: list[str] = [ros2_wire.CLOCK_TOPIC] if use_sim_time else []
        for cam in cams:
            prefix = codec.camera_prefix(cam, camera_prefix)
            image_type = codec.COMPRESSED if compressed else codec.IMAGE
            image_topic = codec.image_topic(prefix, compressed)
            self.node.subscribe(
                codec.camera_info_topic(prefix), codec.CAMERA_INFO, self._info_cb(cam), self._rejecter("stereo")
            )
            self.node.subscribe(image_topic, image_type, self._image_cb(cam, compressed), self._rejecter("stereo"))
            self.topics += [image_topic, codec.camera_info_topic(prefix)]
        self.node.subscribe(codec.JOINT_STATES, codec.JOINT_STATE, self._on_joint_state, self._rejecter("joint_state"))
        self.topics.append(codec.JOINT_STATES)
        if self.tf is not None:
            for topic in (codec.TF, codec.TF_STATIC):
                static = topic == codec.TF_STATIC
                self.node.subscribe(
                    topic, codec.TF_MESSAGE, self._tf_cb(static), self._rejecter("stereo"), latched=static
                )
                self.topics.append(topic)

    def _rejecter(self, port: str):
        return lambda kind, detail: self.reject(port, f"ros2_{kind}", detail)

    def _info_cb(self, cam: str):
        T = self.robot.cameras[cam].T_head_camera

        def on_info(msg, _source_ns: int) -> None:
            try:
                self.pairer.add_info(codec.camera_info_from_ros(msg, cam, T))
            except ValueError as e:
                self.reject("stereo", "ros2_camera_info", str(e))

        return on_info

    def _tf_cb(self, static: bool):
        def on_tf(msg, _source_ns: int) -> None:
            for t in msg.transforms:
                try:
                    self.tf.add(t, self.node.clock.to_local(stamp_ns_of(t.header)), static)
                except ValueError as e:
                    self.reject("stereo", "ros2_tf", str(e))

        return on_tf

    def _image_cb(self, cam: str, compressed: bool):
        def on_image(msg, _source_ns: int) -> None:
            self._frame_ids[cam] = str(msg.header.frame_id)
            if not self.pairer.has_info(cam):  # joining a running robot: its CameraInfo comes next
                self.before_info += 1
                return
            try:
                img = codec.image_from_compressed(msg, cam) if compressed else codec.image_from_ros(msg, cam)
                pair = self.pairer.add_image(self.node.clock.to_local(stamp_ns_of(msg.header)), img)
            except ValueError as e:
                self.reject("stereo", "ros2_image", str(e))
                return
            if pair is None:
                return
            T_world_head = None
            if self.tf is not None:
                try:
                    placed = self.tf.place(pair, self._frame_ids)
                except LookupError as e:
                    self.reject("stereo", "ros2_tf", str(e))
                    return
                if placed is None:  # a frame not yet on /tf or /tf_static: joining a running robot
                    self.before_tf += 1
                    return
                pair, T_world_head = placed
            with self._lock:
                self._pair, self._T_world_head = pair, T_world_head
                self.pairs += 1
            self.on_pair()

        return on_image

    def _on_joint_state(self, msg, _source_ns: int) -> None:
        try:
            js = codec.joint_state_from_ros(msg, self.ros_joints)
        except ValueError as e:
            self.reject("joint_state", "ros2_joint_state", str(e))
            return
        js = msgspec.structs.replace(js, stamp_ns=self.node.clock.to_local(js.stamp_ns))
        with self._lock:
            self._joints.append(js)

    def latest_pair(self) -> StereoImages | None:
        with self._lock:
            return self._pair

    def latest(self):
        """The latest pair and its ``T_world_head`` from /tf (None: from the kinematics)."""
        with self._lock:
            return self._pair, self._T_world_head

    def drain_joints(self) -> list[JointState]:
        with self._lock:
            out = list(self._joints)
            self._joints.clear()
        return out

    def close(self) -> None:
        self.node.close()


class StereoLock:
    """A ``StereoPairer`` shared by the Zenoh threads of both cameras."""

    def __init__(self, pairer: codec.StereoPairer):
        self.pairer, self._lock = pairer, threading.Lock()

    def add_info(self, info) -> None:
        with self._lock:
            self.pairer.add_info(info)

    def has_info(self, camera: str) -> bool:
        with self._lock:
            return camera in self.pairer.infos

    def add_image(self, stamp_ns: int, img):
        with self._lock:
            return self.pairer.add_image(stamp_ns, img)


class TfFrames:
    """The robot's /tf and /tf_static (scene/tf_buffer.py) for a stereo pair: ``T_world_head`` and
    each camera's ``T_head_camera`` at the pair's stamp, in place of the knowledge's kinematics.
    The frames are ``world`` and ``head`` (sim/ros2_robot.py's names) and each image's
    ``frame_id``; until each has been on /tf or /tf_static, pairs wait uncounted (``before_tf``).
    A stamp at most ``TF_LATEST_TOLERANCE_NS`` after the head's newest /tf sample (the image came
    first) takes that sample, counted in ``latest``; anything else is a LookupError naming the edge."""

    def __init__(self, world: str = TF_WORLD, head: str = TF_HEAD):
        self.world, self.head = world, head
        self.buffer = TfBuffer()
        self._lock = threading.Lock()
        self.latest = 0

    def add(self, t, stamp_ns: int, static: bool) -> None:
        """One ``geometry_msgs/TransformStamped`` (ValueError: a non-rigid one, a loop)."""
        tr, q = t.transform.translation, t.transform.rotation
        T = T_from_pose((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
        with self._lock:
            self.buffer.add(str(t.header.frame_id), str(t.child_frame_id), T, stamp_ns, static)

    def _lookup(self, target: str, source: str, stamp_ns: int):
        try:
            return self.buffer.lookup(target, source, stamp_ns)
        except TfExtrapolationError:
            newest = self.buffer.latest_stamp_ns(target, source)  # the head's edge, when it is one
            if newest is None or not 0 < stamp_ns - newest <= TF_LATEST_TOLERANCE_NS:
                raise
            self.latest += 1
            return self.buffer.lookup(target, source, None)

    def place(self, pair: StereoImages, frame_ids: dict[str, str]):
        """``pair`` with each CameraInfo's ``T_head_camera`` from tf, and ``T_world_head``; None
        while a frame has not yet been on /tf or /tf_static (a robot just joined)."""
        cameras = [frame_ids.get(info.camera) for info in (pair.left_info, pair.right_info)]
        if not all(cameras):
            raise LookupError(f"{pair.left.camera} or {pair.right.camera} images name no frame_id")
        with self._lock:
            if not {self.world, self.head, *cameras} <= self.buffer.frames():
                return None
            T_world_head = self._lookup(self.world, self.head, pair.stamp_ns)
            infos = []
            for info, frame in zip((pair.left_info, pair.right_info), cameras, strict=True):
                p, q = pose_from_T(self._lookup(self.head, frame, pair.stamp_ns))
                pose = Pose(position_m=tuple(map(float, p)), quat_xyzw=tuple(map(float, q)))
                infos.append(msgspec.structs.replace(info, T_head_camera=pose))
        return msgspec.structs.replace(pair, left_info=infos[0], right_info=infos[1]), T_world_head
