"""The simulator's ROS4HRI faces (``sim --as ros2-robot --hri-faces``): what hri_face_detect publishes for
the faces its cameras see, made from the true heads.

Per camera (the head's first camera, which moves with the neck, and each of the knowledge's person
cameras), every person whose sellion lies in the image, in range and whose face is turned towards the
camera gets a face id, kept while the face stays in that camera's view and new when it comes back (as a
detector's track). Published with the camera image's stamp: ``/humans/faces/tracked`` (hri_msgs/IdsList)
and, on ``/tf``, ``face_<id>`` under the camera's optical frame (REP-155: origin at the sellion, the head's
axes) with a small noise of a monocular estimate, and ``gaze_<id>`` under it, collocated (zero
translation), Z along the face's X axis. The person cameras' optical frames go on ``/tf_static`` (latched;
their mounts do not move). The faces are not occluded by objects or hands here, and a detector's misses and
its processing delay are not modelled: the simulator sends the faces of an instant before it renders its
images.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros4hri_codec as hri
from shared_attention.scene.rep155 import T_FACE_GAZE_FORWARD, face_from_head
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import invert, rot_x, rot_y, rot_z

#: 1-sigma noise of a face's position across the image and along the line of sight (m), as a monocular
#: landmark fit gives at a metre or two (depth from the face's size is the weaker estimate)
LATERAL_NOISE_M = 0.004
DEPTH_NOISE_M = 0.012
#: 1-sigma noise of a face's orientation, per axis (deg)
ANGLE_NOISE_DEG = 1.0
#: farther than this a face is too small to detect (m)
MAX_RANGE_M = 4.0
#: a face turned further than this from the camera is not detected (deg)
MAX_TURN_DEG = 75.0


def camera_frame(camera: str) -> str:
    """REP-103's optical frame of a camera, as sim/ros2_robot.py names the head's."""
    return f"{camera}_camera_optical_frame"


def in_view(T_world_camera: np.ndarray, K: np.ndarray, size: tuple[int, int], T_world_face: np.ndarray) -> bool:
    """Whether a face (4, 4) is detectable in a camera: its sellion in front, within ``MAX_RANGE_M`` and inside
    the ``size`` (width, height) image of intrinsics ``K`` (3, 3), and the face turned towards the camera."""
    T_camera_face = invert(T_world_camera) @ T_world_face
    p = T_camera_face[:3, 3]
    if not 0.05 < p[2] <= MAX_RANGE_M:
        return False
    u, v = (K @ p)[:2] / p[2]
    if not (0.0 <= u < size[0] and 0.0 <= v < size[1]):
        return False
    to_camera = -p / np.linalg.norm(p)  # in the camera frame, from the face
    facing = T_camera_face[:3, 0] @ to_camera
    return facing >= math.cos(math.radians(MAX_TURN_DEG))


def noisy(T_camera_face: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``T_camera_face`` with a monocular estimate's noise: more along the line of sight (optical Z)."""
    a = np.radians(rng.normal(0.0, ANGLE_NOISE_DEG, 3))
    dp = rng.normal(0.0, 1.0, 3) * np.array([LATERAL_NOISE_M, LATERAL_NOISE_M, DEPTH_NOISE_M])
    T = np.array(T_camera_face, dtype=float)
    T[:3, :3] = rot_z(a[2]) @ rot_y(a[1]) @ rot_x(a[0]) @ T[:3, :3]
    T[:3, 3] += dp
    return T


class FaceIds:
    """Face ids as a detector's tracks: one per (camera, person) while in view, a new one when it comes back."""

    def __init__(self):
        self._ids: dict[tuple[str, str], str] = {}
        self._next = 1

    def update(self, seen: set[tuple[str, str]]) -> dict[tuple[str, str], str]:
        self._ids = {k: v for k, v in self._ids.items() if k in seen}
        for k in sorted(seen - set(self._ids)):
            self._ids[k] = f"f{self._next:04d}"
            self._next += 1
        return dict(self._ids)


class HriFaces:
    """The faces of one instant as transforms, no I/O: ``faces(...)`` -> (ids, [(parent, child, T)])."""

    def __init__(self, knowledge: Knowledge, seed: int = 0):
        self.k = knowledge
        self.rng = np.random.default_rng(seed + 155)
        self.ids = FaceIds()
        head = next(iter(knowledge.robot.cameras.values()))
        self.head_camera = head
        T_world_base = knowledge.robot.T_world_base
        #: camera name -> (K, (width, height), T_world_camera or None for the head camera, which moves)
        self.cameras: dict[str, tuple[np.ndarray, tuple[int, int], np.ndarray | None]] = {
            head.name: (head.K, (head.width, head.height), None)
        }
        for c in knowledge.person_cameras:
            self.cameras[c.name] = (c.K, (c.width, c.height), c.T_world_camera(T_world_base))
        self.eyes = {p.name: p.p_head_eyes for p in knowledge.persons}

    def static_frames(self) -> list[tuple[str, str, np.ndarray]]:
        """The person cameras' optical frames in the world (constant): for ``/tf_static``."""
        return [("world", camera_frame(n), T) for n, (_, _, T) in self.cameras.items() if T is not None]

    def faces(
        self, T_world_heads: dict[str, np.ndarray], pan_rad: float, tilt_rad: float
    ) -> tuple[list[str], list[tuple[str, str, np.ndarray]]]:
        """The tracked ids and their ``face_<id>`` (under the camera's optical frame) and ``gaze_<id>`` (under
        the face) transforms, for the true heads and the neck's angles of one instant."""
        T_world_head_cam = self.k.robot.T_world_head(pan_rad, tilt_rad) @ self.head_camera.T_head_camera
        T_world_face = {n: face_from_head(T, self.eyes[n]) for n, T in T_world_heads.items() if n in self.eyes}
        seen: dict[tuple[str, str], np.ndarray] = {}
        for cam, (K, size, T_world_cam) in self.cameras.items():
            T_world_cam = T_world_head_cam if T_world_cam is None else T_world_cam
            for person, T_face in T_world_face.items():
                if in_view(T_world_cam, K, size, T_face):
                    seen[(cam, person)] = invert(T_world_cam) @ T_face
        ids = self.ids.update(set(seen))
        tracked, transforms = [], []
        for key in sorted(seen, key=lambda k: ids[k]):
            face_id = ids[key]
            tracked.append(face_id)
            transforms.append((camera_frame(key[0]), hri.face_frame(face_id), noisy(seen[key], self.rng)))
            transforms.append((hri.face_frame(face_id), hri.gaze_frame(face_id), T_FACE_GAZE_FORWARD.copy()))
        return tracked, transforms


class HriFacePublisher:
    """The faces on a ROS 2 node: ``/humans/faces/tracked``, ``/tf``, and the person cameras on ``/tf_static``."""

    def __init__(
        self,
        node,
        knowledge: Knowledge,
        now_ns: Callable[[], int],
        seed: int = 0,
        ros_ns: Callable[[int], int] = lambda s: s,
    ):
        self.faces_of, self.ros_ns = HriFaces(knowledge, seed), ros_ns
        self.tracked = node.publisher(hri.FACES_TRACKED, hri.IDS_LIST)
        self.tf = node.publisher(codec.TF, codec.TF_MESSAGE)
        self.published = 0
        static = self.faces_of.static_frames()
        if static:
            self.tf_static = node.publisher(codec.TF_STATIC, codec.TF_MESSAGE, latched=True)
            self.tf_static.put(codec.tf_to_ros(ros_ns(now_ns()), static))

    def publish(self, stamp_ns: int, T_world_heads: dict[str, np.ndarray], pan_rad: float, tilt_rad: float) -> None:
        """The faces at the image stamp ``stamp_ns``: the frames first, so a reader of the list finds them."""
        ids, transforms = self.faces_of.faces(T_world_heads, pan_rad, tilt_rad)
        stamp = self.ros_ns(stamp_ns)
        if transforms:
            self.tf.put(codec.tf_to_ros(stamp, transforms))
        self.tracked.put(hri.ids_list_to_ros(stamp, ids))
        self.published += 1
