"""Homogeneous transforms, named for what they map: ``p_world = T_world_head @ p_head``."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def make_T(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def checked_transform(T: np.ndarray, what: str, atol: float = 1e-3) -> np.ndarray:
    """``T`` as a float 4x4 array; ValueError, naming ``what``, unless it is a finite rigid transform."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{what}: expected a 4x4 transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{what}: transform has NaN or infinite entries")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > atol or abs(np.linalg.det(R) - 1.0) > atol:
        raise ValueError(f"{what}: the rotation part is not a rotation")
    return T


def rot_x(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def invert(T: np.ndarray) -> np.ndarray:
    R, p = T[:3, :3], T[:3, 3]
    return make_T(R.T, -R.T @ p)


def transform_points(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply ``T`` to points ``p`` of shape (3,) or (N, 3)."""
    p = np.asarray(p, dtype=float)
    return p @ T[:3, :3].T + T[:3, 3]


def T_from_pose(position_m, quat_xyzw) -> np.ndarray:
    return make_T(Rotation.from_quat(quat_xyzw).as_matrix(), np.asarray(position_m, dtype=float))


def pose_from_T(T: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    q = Rotation.from_matrix(T[:3, :3]).as_quat()
    p = T[:3, 3]
    return (float(p[0]), float(p[1]), float(p[2])), (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def look_rotation(forward: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Rotation of a body frame (X forward, Y left, Z up) whose X axis points along ``forward``."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else up
    x = np.asarray(forward, dtype=float)
    x = x / np.linalg.norm(x)
    y = np.cross(up, x)
    if np.linalg.norm(y) < 1e-9:
        y = np.cross(np.array([0.0, 1.0, 0.0]) if abs(x[1]) < 0.9 else np.array([1.0, 0.0, 0.0]), x)
    y = y / np.linalg.norm(y)
    z = np.cross(x, y)
    return np.column_stack([x, y, z])


#: Rotation from a body frame (X forward, Y left, Z up) to the OpenCV optical frame
#: (X right, Y down, Z forward): the columns are the optical axes in the body frame.
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
