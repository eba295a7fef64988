"""A ROS 2 robot's sensors and neck in our messages and back: plain functions, no I/O.

What a robot with a stereo head and a ros2_control neck publishes and reads:

- ``sensor_msgs/Image`` (``rgb8``, ``bgr8``, ``mono8``) or ``sensor_msgs/CompressedImage`` (JPEG,
  PNG) with ``sensor_msgs/CameraInfo`` per camera, on ``<prefix>/image_raw``,
  ``<prefix>/image_raw/compressed`` and ``<prefix>/camera_info`` (image_transport's names);
- ``sensor_msgs/JointState`` on ``/joint_states`` (the neck's two joints among any others);
- ``trajectory_msgs/JointTrajectory`` on ``/<controller>/joint_trajectory`` (ros2_control's
  JointTrajectoryController topic): the neck's set-points.

Each decoder checks what a robot can get wrong and raises ``ValueError`` saying what: an image
whose size disagrees with its data or its CameraInfo, a JointState without the neck's joints or
with a non-finite value, a trajectory with a NaN, unknown joints or no point. The callers count
that as a reject and command nothing from it. Stamps are ROS time: the header's stamp in ns.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from shared_attention.interfaces.messages import CameraInfo, Image, JointCommand, JointState, Pose, StereoImages
from shared_attention.runtime.ros2_wire import header, make, stamp_ns_of
from shared_attention.scene.robot import JOINT_NAMES
from shared_attention.scene.transforms import pose_from_T

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
JOINT_STATE = "sensor_msgs/msg/JointState"
TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

JOINT_STATES = "/joint_states"
TF = "/tf"
TF_STATIC = "/tf_static"
#: where a camera's topics are by default: ``/head/<camera>/image_raw``, ``.../camera_info``
CAMERA_PREFIX = "/head/{camera}"
#: ros2_control's controller of the neck by default (TIAGo's name for it)
CONTROLLER = "head_controller"
#: encodings taken as they come (bgr8 is turned to rgb8)
ENCODINGS = {"rgb8": 3, "bgr8": 3, "mono8": 1}
#: a left and a right image belong to one stereo pair when their stamps are this close
PAIR_SKEW_NS = 5_000_000


def camera_prefix(camera: str, template: str = CAMERA_PREFIX) -> str:
    return template.format(camera=camera).rstrip("/")


def image_topic(prefix: str, compressed: bool = False) -> str:
    return f"{prefix}/image_raw/compressed" if compressed else f"{prefix}/image_raw"


def camera_info_topic(prefix: str) -> str:
    return f"{prefix}/camera_info"


def trajectory_topic(controller: str) -> str:
    return f"/{controller.strip('/')}/joint_trajectory"


def ros_joint_names(spec: str) -> tuple[str, str]:
    """``--ros-joints head_1_joint,head_2_joint`` -> the robot's names of (pan, tilt); "" -> ours."""
    if not spec:
        return tuple(JOINT_NAMES)
    names = tuple(n.strip() for n in spec.split(","))
    if len(names) != len(JOINT_NAMES) or not all(names) or len(set(names)) != len(names):
        raise ValueError(f"ros joints {spec!r}: want {len(JOINT_NAMES)} distinct names for {', '.join(JOINT_NAMES)}")
    return names


def _finite(values, what: str) -> list[float]:
    out = [float(v) for v in values]
    bad = [i for i, v in enumerate(out) if not math.isfinite(v)]
    if bad:
        raise ValueError(f"{what} has a non-finite value at index {bad[0]} ({out[bad[0]]})")
    return out


# --- joint states ----------------------------------------------------------------------------


def joint_state_to_ros(js: JointState, ros_names: Sequence[str] = JOINT_NAMES):
    """Our neck's ``JointState`` as ``sensor_msgs/JointState`` with the robot's joint names."""
    rename = dict(zip(JOINT_NAMES, ros_names, strict=True))
    return make(
        JOINT_STATE,
        header=header(js.stamp_ns),
        name=[rename.get(n, n) for n in js.names],
        position=np.asarray(js.position_rad, dtype=np.float64),
        velocity=np.asarray(js.velocity_rad_s, dtype=np.float64),
        effort=np.zeros(0, dtype=np.float64),
    )


def joint_state_from_ros(msg, ros_names: Sequence[str] = JOINT_NAMES) -> JointState:
    """The neck's joints of a ``sensor_msgs/JointState`` (which may name many more), in our names.
    ValueError: a neck joint missing, lengths that differ, a non-finite position or velocity."""
    names = list(msg.name)
    if len(msg.position) != len(names):
        raise ValueError(f"JointState has {len(names)} names and {len(msg.position)} positions")
    if len(msg.velocity) not in (0, len(names)):
        raise ValueError(f"JointState has {len(names)} names and {len(msg.velocity)} velocities")
    index = {n: i for i, n in enumerate(names)}
    missing = [n for n in ros_names if n not in index]
    if missing:
        raise ValueError(
            f"JointState lacks the neck's joint(s) {', '.join(missing)} (has {', '.join(names) or 'none'})"
        )
    pos = _finite([msg.position[index[n]] for n in ros_names], "JointState position")
    vel = (
        _finite([msg.velocity[index[n]] for n in ros_names], "JointState velocity") if len(msg.velocity) else [0.0] * 2
    )
    return JointState(stamp_ns=stamp_ns_of(msg.header), names=list(JOINT_NAMES), position_rad=pos, velocity_rad_s=vel)


# --- trajectories ----------------------------------------------------------------------------


def trajectory_to_ros(cmd: JointCommand, ros_names: Sequence[str] = JOINT_NAMES, time_from_start_s: float = 0.01):
    """One set-point as a one-point ``JointTrajectory``: positions and velocities, reached
    ``time_from_start_s`` after its arrival (a zero header stamp: start at once, as the
    JointTrajectoryController reads it)."""
    rename = dict(zip(JOINT_NAMES, ros_names, strict=True))
    sec, nanosec = divmod(round(time_from_start_s * 1e9), 1_000_000_000)
    point = make(
        "trajectory_msgs/msg/JointTrajectoryPoint",
        positions=np.asarray(cmd.position_rad, dtype=np.float64),
        velocities=np.asarray(cmd.velocity_rad_s, dtype=np.float64),
        time_from_start=make("builtin_interfaces/msg/Duration", sec=sec, nanosec=nanosec),
    )
    return make(TRAJECTORY, header=header(0), joint_names=[rename[n] for n in cmd.names], points=[point])


@dataclass(frozen=True)
class Waypoint:
    t_s: float  # time from the trajectory's start
    position_rad: tuple[float, ...]
    velocity_rad_s: tuple[float, ...]


@dataclass(frozen=True)
class Trajectory:
    """A checked ``JointTrajectory`` in our joint names: waypoints in time order."""

    names: tuple[str, ...]
    start_ns: int  # header stamp; 0: start on arrival
    points: tuple[Waypoint, ...]

    def at(self, elapsed_s: float) -> JointCommand:
        """The set-point due ``elapsed_s`` after the start: the first waypoint not yet passed (the
        last one after the end), with its velocity as feed-forward; the plant moves toward it
        within its own limits, as a joint controller's interpolation would."""
        wp = next((p for p in self.points if p.t_s >= elapsed_s), self.points[-1])
        return JointCommand(
            stamp_ns=0,
            names=list(self.names),
            position_rad=list(wp.position_rad),
            velocity_rad_s=list(wp.velocity_rad_s),
        )


def trajectory_from_ros(msg, ros_names: Sequence[str] = JOINT_NAMES) -> Trajectory:
    """A ``JointTrajectory`` for the neck, checked. ValueError: no point, a joint that is not the
    neck's, lengths that differ, a NaN or infinite value, times that go back."""
    rename = dict(zip(ros_names, JOINT_NAMES, strict=True))
    names = list(msg.joint_names)
    unknown = [n for n in names if n not in rename]
    if unknown or not names:
        raise ValueError(f"JointTrajectory names {names}: the neck's joints are {', '.join(ros_names)}")
    if len(set(names)) != len(names):
        raise ValueError(f"JointTrajectory names a joint twice: {names}")
    if not msg.points:
        raise ValueError("JointTrajectory has no point")
    points, last_t = [], -1.0
    for i, p in enumerate(msg.points):
        if len(p.positions) != len(names) or len(p.velocities) not in (0, len(names)):
            raise ValueError(
                f"JointTrajectory point {i}: {len(p.positions)} positions, {len(p.velocities)} velocities "
                f"for {len(names)} joints"
            )
        pos = _finite(p.positions, f"JointTrajectory point {i} positions")
        vel = (
            _finite(p.velocities, f"JointTrajectory point {i} velocities") if len(p.velocities) else [0.0] * len(names)
        )
        t = int(p.time_from_start.sec) + int(p.time_from_start.nanosec) * 1e-9
        if t < last_t:
            raise ValueError(f"JointTrajectory point {i}: time_from_start {t:.3f} s goes back")
        last_t = t
        points.append(Waypoint(t, tuple(pos), tuple(vel)))
    return Trajectory(tuple(rename[n] for n in names), stamp_ns_of(msg.header), tuple(points))


# --- images ----------------------------------------------------------------------------------


def image_to_ros(img: Image, stamp_ns: int, frame_id: str):
    channels = ENCODINGS[img.encoding]
    return make(
        IMAGE,
        header=header(stamp_ns, frame_id),
        height=img.height,
        width=img.width,
        encoding=img.encoding,
        is_bigendian=0,
        step=img.width * channels,
        data=np.frombuffer(img.data, dtype=np.uint8),
    )


def compressed_to_ros(img: Image, stamp_ns: int, frame_id: str, quality: int = 90):
    """An image as ``sensor_msgs/CompressedImage`` (JPEG, image_transport's ``rgb8; jpeg compressed bgr8``)."""
    import cv2

    ch = ENCODINGS[img.encoding]
    a = np.frombuffer(img.data, dtype=np.uint8).reshape(img.height, img.width, ch)
    ok, buf = cv2.imencode(".jpg", a[:, :, ::-1] if ch == 3 else a[:, :, 0], [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"{img.camera} image does not encode as JPEG")
    fmt = f"{img.encoding}; jpeg compressed {'bgr8' if ch == 3 else 'mono8'}"
    return make(COMPRESSED, header=header(stamp_ns, frame_id), format=fmt, data=np.asarray(buf, dtype=np.uint8).ravel())


def camera_info_to_ros(info: CameraInfo, stamp_ns: int, frame_id: str):
    """K, D, R = I, P = [K 0] (each camera rectified on its own: no stereo baseline in P)."""
    K = np.asarray(info.K, dtype=np.float64)
    return make(
        CAMERA_INFO,
        header=header(stamp_ns, frame_id),
        height=info.height,
        width=info.width,
        distortion_model=info.distortion_model,
        d=np.asarray(info.D if info.D else [0.0] * 5, dtype=np.float64),
        k=K,
        r=np.eye(3).ravel(),
        p=np.hstack([K.reshape(3, 3), np.zeros((3, 1))]).ravel(),
    )


def image_from_ros(msg, camera: str) -> Image:
    """A ``sensor_msgs/Image`` as our ``Image`` (rgb8 or mono8; bgr8 turned to rgb8; row padding
    removed). ValueError: another encoding, or data that is not ``height * step`` bytes."""
    enc = str(msg.encoding)
    if enc not in ENCODINGS:
        raise ValueError(f"{camera} image encoding {enc!r}: not one of {', '.join(ENCODINGS)}")
    w, h, step, ch = int(msg.width), int(msg.height), int(msg.step), ENCODINGS[enc]
    if w <= 0 or h <= 0:
        raise ValueError(f"{camera} image is {w}x{h}")
    if step < w * ch:
        raise ValueError(f"{camera} image step {step} < width {w} x {ch} bytes")
    data = np.asarray(msg.data, dtype=np.uint8)
    if data.size != h * step:
        raise ValueError(f"{camera} image has {data.size} bytes, {w}x{h} {enc} with step {step} needs {h * step}")
    a = data.reshape(h, step)[:, : w * ch]
    if enc == "bgr8":
        a = a.reshape(h, w, 3)[:, :, ::-1]
        enc = "rgb8"
    return Image(camera=camera, width=w, height=h, encoding=enc, data=np.ascontiguousarray(a).tobytes())


def image_from_compressed(msg, camera: str) -> Image:
    """A ``sensor_msgs/CompressedImage`` (JPEG or PNG; image_transport's ``format``) as rgb8 or mono8."""
    import cv2

    buf = np.asarray(msg.data, dtype=np.uint8)
    a = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if buf.size else None
    if a is None:
        raise ValueError(f"{camera} compressed image ({msg.format!r}, {buf.size} bytes) does not decode")
    if a.ndim == 2:
        return Image(camera=camera, width=a.shape[1], height=a.shape[0], encoding="mono8", data=a.tobytes())
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.dtype != np.uint8:
        raise ValueError(f"{camera} compressed image decodes to {a.shape} {a.dtype}: not 8-bit colour or grey")
    rgb = np.ascontiguousarray(a[:, :, 2::-1])  # OpenCV gives BGR(A)
    return Image(camera=camera, width=a.shape[1], height=a.shape[0], encoding="rgb8", data=rgb.tobytes())


def camera_info_from_ros(msg, camera: str, T_head_camera: np.ndarray) -> CameraInfo:
    """``sensor_msgs/CameraInfo`` with the camera's mounting on the head (from the knowledge)."""
    K = _finite(msg.k, f"{camera} CameraInfo K")
    if int(msg.width) <= 0 or int(msg.height) <= 0 or K[0] <= 0 or K[4] <= 0:
        raise ValueError(f"{camera} CameraInfo is {msg.width}x{msg.height} with fx={K[0]}, fy={K[4]}")
    p, q = pose_from_T(T_head_camera)
    return CameraInfo(
        camera=camera,
        width=int(msg.width),
        height=int(msg.height),
        K=tuple(K),
        D=_finite(msg.d, f"{camera} CameraInfo D"),
        distortion_model=str(msg.distortion_model) or "plumb_bob",
        T_head_camera=Pose(position_m=tuple(map(float, p)), quat_xyzw=tuple(map(float, q))),
    )


def check_size(img: Image, info: CameraInfo) -> None:
    """ValueError when an image's size disagrees with its CameraInfo."""
    if (img.width, img.height) != (info.width, info.height):
        raise ValueError(f"{img.camera} image is {img.width}x{img.height}, its CameraInfo {info.width}x{info.height}")


class StereoPairer:
    """Pairs the left and right images of one instant (stamps within ``PAIR_SKEW_NS``), each with
    its camera's latest CameraInfo. No I/O: ``add_info`` and ``add_image`` return what to do."""

    def __init__(self, left: str = "left", right: str = "right", skew_ns: int = PAIR_SKEW_NS):
        self.sides, self.skew_ns = (left, right), skew_ns
        self.infos: dict[str, CameraInfo] = {}
        self.images: dict[str, tuple[int, Image]] = {}

    def add_info(self, info: CameraInfo) -> None:
        self.infos[info.camera] = info

    def add_image(self, stamp_ns: int, img: Image) -> StereoImages | None:
        """The pair this image completes, or None. ValueError: no CameraInfo yet, or a size that
        disagrees with it (the image is dropped)."""
        info = self.infos.get(img.camera)
        if info is None:
            raise ValueError(f"{img.camera} image before any CameraInfo of that camera")
        check_size(img, info)
        self.images[img.camera] = (stamp_ns, img)
        left, right = (self.images.get(s) for s in self.sides)
        if left is None or right is None or abs(left[0] - right[0]) > self.skew_ns:
            return None
        del self.images[self.sides[0]], self.images[self.sides[1]]
        return StereoImages(
            stamp_ns=min(left[0], right[0]),
            left=left[1],
            right=right[1],
            left_info=self.infos[self.sides[0]],
            right_info=self.infos[self.sides[1]],
        )


def tf_to_ros(stamp_ns: int, transforms: Sequence[tuple[str, str, np.ndarray]]):
    """``tf2_msgs/TFMessage`` of ``(parent, child, T_parent_child)`` at one stamp."""
    out = []
    for parent, child, T in transforms:
        p, q = pose_from_T(T)
        tf = make(
            "geometry_msgs/msg/Transform",
            translation=make("geometry_msgs/msg/Vector3", x=float(p[0]), y=float(p[1]), z=float(p[2])),
            rotation=make("geometry_msgs/msg/Quaternion", x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        )
        out.append(
            make(
                "geometry_msgs/msg/TransformStamped",
                header=header(stamp_ns, parent),
                child_frame_id=child,
                transform=tf,
            )
        )
    return make(TF_MESSAGE, transforms=out)
