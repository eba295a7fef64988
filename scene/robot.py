"""The robot: an HRP-2-like body, a 2-joint neck (pan about Z, tilt about Y) and a stereo pair.

The kinematic chain, all frames X forward / Y left / Z up except the cameras' optical frames:

    world -T_world_base-> base -(pan_axis_m, Rz(pan))-> pan -(tilt_offset_m, Ry(tilt))-> head
    head -T_head_camera-> camera (optical: X right, Y down, Z forward)

A positive tilt pitches the head down (a positive rotation about Y, REP-103). This is the only
model of the robot's geometry: the simulator, ViMan, GEO and head_ctrl all use it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shared_attention.scene.transforms import R_BODY_OPTICAL, make_T, rot_y, rot_z


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera: intrinsics ``K`` (pixels) and its pose in the head frame."""

    name: str
    width: int
    height: int
    K: np.ndarray
    T_head_camera: np.ndarray
    D: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def hfov_rad(self) -> float:
        return 2.0 * float(np.arctan2(self.width / 2.0, self.K[0, 0]))

    @property
    def vfov_rad(self) -> float:
        return 2.0 * float(np.arctan2(self.height / 2.0, self.K[1, 1]))

    def project(self, p_camera: np.ndarray) -> np.ndarray:
        """Pixel coordinates (u, v) of points in the optical frame, shape (N, 2)."""
        p = np.atleast_2d(p_camera)
        uvw = p @ self.K.T
        return uvw[:, :2] / uvw[:, 2:3]


@dataclass(frozen=True)
class NeckLimits:
    pan_rad: tuple[float, float]
    tilt_rad: tuple[float, float]
    velocity_rad_s: float
    acceleration_rad_s2: float

    def clamp(self, pan_rad: float, tilt_rad: float) -> tuple[float, float]:
        return (float(np.clip(pan_rad, *self.pan_rad)), float(np.clip(tilt_rad, *self.tilt_rad)))

    def contains(self, pan_rad: float, tilt_rad: float, tol: float = 1e-9) -> bool:
        return (
            self.pan_rad[0] - tol <= pan_rad <= self.pan_rad[1] + tol
            and self.tilt_rad[0] - tol <= tilt_rad <= self.tilt_rad[1] + tol
        )


JOINT_NAMES = ("pan", "tilt")


@dataclass(frozen=True)
class RobotModel:
    name: str
    T_world_base: np.ndarray
    height_m: float
    width_m: float
    depth_m: float
    pan_axis_m: np.ndarray  # pan joint origin in the base frame
    tilt_offset_m: np.ndarray  # tilt joint origin in the pan frame
    limits: NeckLimits
    cameras: dict[str, CameraModel] = field(default_factory=dict)
    head_size_m: tuple[float, float, float] = (0.22, 0.2, 0.24)

    # --- kinematics ---------------------------------------------------------------------------

    def T_world_head(self, pan_rad: float, tilt_rad: float) -> np.ndarray:
        T_base_pan = make_T(rot_z(pan_rad), self.pan_axis_m)
        T_pan_head = make_T(rot_y(tilt_rad), self.tilt_offset_m)
        return self.T_world_base @ T_base_pan @ T_pan_head

    def T_world_camera(self, camera: str, pan_rad: float, tilt_rad: float) -> np.ndarray:
        return self.T_world_head(pan_rad, tilt_rad) @ self.cameras[camera].T_head_camera

    @property
    def T_head_view(self) -> np.ndarray:
        """The optical frame midway between the cameras (the robot's 'cyclopean' view)."""
        ps = np.array([c.T_head_camera[:3, 3] for c in self.cameras.values()])
        first = next(iter(self.cameras.values()))
        return make_T(first.T_head_camera[:3, :3], ps.mean(axis=0))

    def T_world_view(self, pan_rad: float, tilt_rad: float) -> np.ndarray:
        return self.T_world_head(pan_rad, tilt_rad) @ self.T_head_view

    # --- body, for rendering and occlusion ---------------------------------------------------

    def body_boxes(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """Fixed body parts as ``(name, extents_m, T_world_part)``: legs-and-torso, shoulders."""
        torso_h = self.pan_axis_m[2] - 0.12
        return [
            (
                "torso",
                np.array([self.depth_m, self.width_m * 0.75, torso_h]),
                self.T_world_base @ make_T(p=np.array([-0.05, 0.0, torso_h / 2.0])),
            ),
            (
                "shoulders",
                np.array([self.depth_m * 0.8, self.width_m, 0.12]),
                self.T_world_base @ make_T(p=np.array([-0.05, 0.0, torso_h - 0.06])),
            ),
        ]

    def head_box(self, pan_rad: float, tilt_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """The head as ``(extents_m, T_world_part)``, centred a little behind the cameras."""
        return np.array(self.head_size_m), self.T_world_head(pan_rad, tilt_rad) @ make_T(p=np.array([0.0, 0.0, 0.04]))


def stereo_pair(
    width: int,
    height: int,
    fx: float,
    fy: float,
    baseline_m: float,
    p_head_mid: np.ndarray,
    cx: float | None = None,
    cy: float | None = None,
) -> dict[str, CameraModel]:
    """A left and right camera looking along the head's X axis, ``baseline_m`` apart along Y."""
    K = np.array(
        [
            [fx, 0.0, (width - 1) / 2.0 if cx is None else cx],
            [0.0, fy, (height - 1) / 2.0 if cy is None else cy],
            [0.0, 0.0, 1.0],
        ]
    )
    cams = {}
    for name, sign in (("left", 1.0), ("right", -1.0)):
        p = np.asarray(p_head_mid, dtype=float) + np.array([0.0, sign * baseline_m / 2.0, 0.0])
        cams[name] = CameraModel(name, width, height, K, make_T(R_BODY_OPTICAL, p))
    return cams


#: where a person camera is fixed: to the robot's base (a torso camera) or to the world (a webcam)
CAMERA_MOUNTS = ("base", "world")


@dataclass(frozen=True)
class PersonCamera:
    """A camera that watches the persons, fixed to the robot's base or to the world (it does not
    move with the neck): intrinsics ``K`` (pixels) and its optical frame in the mount's frame."""

    name: str
    mount: str
    width: int
    height: int
    K: np.ndarray
    T_mount_camera: np.ndarray
    D: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def T_world_camera(self, T_world_base: np.ndarray) -> np.ndarray:
        """The optical frame in the world, given where the robot's base is."""
        return T_world_base @ self.T_mount_camera if self.mount == "base" else self.T_mount_camera.copy()
