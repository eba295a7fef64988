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
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable

from shared_attention.interfaces.messages import JointState, StereoImages
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime.ros2_wire import RosNode, stamp_ns_of
from shared_attention.scene.robot import RobotModel

NODE = "viman"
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
    ):
        self.robot, self.reject, self.on_pair, self.ros_joints = robot, reject, on_pair, ros_joints
        cams = list(robot.cameras)
        if len(cams) != 2:
            raise ValueError(f"a stereo head has two cameras, the knowledge's robot has {len(cams)}")
        self.pairer = StereoLock(codec.StereoPairer(cams[0], cams[1]))
        self._lock = threading.Lock()
        self._pair: StereoImages | None = None
        self._joints: deque[JointState] = deque(maxlen=JOINT_QUEUE)
        self.pairs = 0
        self.before_info = 0  # images dropped, uncounted, before their camera's first CameraInfo
        self.node = RosNode(session, domain_id, NODE, now_ns)
        self.topics: list[str] = []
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

    def _image_cb(self, cam: str, compressed: bool):
        def on_image(msg, _source_ns: int) -> None:
            if not self.pairer.has_info(cam):  # joining a running robot: its CameraInfo comes next
                self.before_info += 1
                return
            try:
                img = codec.image_from_compressed(msg, cam) if compressed else codec.image_from_ros(msg, cam)
                pair = self.pairer.add_image(stamp_ns_of(msg.header), img)
            except ValueError as e:
                self.reject("stereo", "ros2_image", str(e))
                return
            if pair is not None:
                with self._lock:
                    self._pair = pair
                    self.pairs += 1
                self.on_pair()

        return on_image

    def _on_joint_state(self, msg, _source_ns: int) -> None:
        try:
            js = codec.joint_state_from_ros(msg, self.ros_joints)
        except ValueError as e:
            self.reject("joint_state", "ros2_joint_state", str(e))
            return
        with self._lock:
            self._joints.append(js)

    def latest_pair(self) -> StereoImages | None:
        with self._lock:
            return self._pair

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
