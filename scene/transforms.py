"""Homogeneous transforms, named for what they map: ``p_world = T_world_head @ p_head``."""

from __future__ import annotations

import math

import numpy as np


def make_T(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    """The (4, 4) float transform of rotation ``R`` (3, 3) and translation ``p`` (3,) m; identity
    parts where None."""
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
    """The (3, 3) rotation by ``a_rad`` about X (right-handed)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a_rad: float) -> np.ndarray:
    """The (3, 3) rotation by ``a_rad`` about Y (right-handed)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a_rad: float) -> np.ndarray:
    """The (3, 3) rotation by ``a_rad`` about Z (right-handed)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def invert(T: np.ndarray) -> np.ndarray:
    """The inverse (4, 4) of a rigid transform (4, 4): ``T_b_a`` from ``T_a_b``, in closed form
    (``R.T``, ``-R.T @ p``), without a general matrix inverse.

    >>> T_world_head = make_T(rot_z(np.pi / 2), [1.0, 2.0, 0.5])
    >>> T_head_world = invert(T_world_head)
    >>> np.allclose(T_head_world @ T_world_head, np.eye(4))
    True
    >>> np.round(transform_points(T_head_world, [1.0, 2.0, 0.5]), 12).tolist()
    [0.0, 0.0, 0.0]
    """
    R, p = T[:3, :3], T[:3, 3]
    return make_T(R.T, -R.T @ p)


def transform_points(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply ``T`` (4, 4) to points ``p`` (3,) or (N, 3): float points of the same shape."""
    p = np.asarray(p, dtype=float)
    return p @ T[:3, :3].T + T[:3, 3]


# The conversions below run for every marker frame, head pose and object: written on floats, they
# cost a few microseconds where scipy's Rotation (its array-API layer) cost 30 to 120 on our machines.


def R_from_quat(quat_xyzw) -> np.ndarray:
    """The (3, 3) rotation of a quaternion ``quat_xyzw`` (4,), normalised first; ValueError for a
    zero or non-finite one.

    >>> np.round(R_from_quat([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]), 12).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    >>> R_from_quat([0.0, 0.0, 0.0, 0.0])
    Traceback (most recent call last):
    ...
    ValueError: quaternion (0.0, 0.0, 0.0, 0.0) has zero or non-finite norm
    """
    x, y, z, w = (float(v) for v in quat_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"quaternion {tuple(quat_xyzw)} has zero or non-finite norm")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_R(R) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w), w >= 0, of a rotation ``R`` (3, 3) (or the rotation part of
    a (4, 4) transform), by Shepperd's method: the largest of the four squares first, so that no
    division is by a small number.

    >>> [round(v, 12) for v in quat_from_R(rot_x(math.pi / 2))]
    [0.707106781187, 0.0, 0.0, 0.707106781187]
    >>> q = quat_from_R(rot_z(0.3) @ rot_y(-1.2))
    >>> np.allclose(R_from_quat(q), rot_z(0.3) @ rot_y(-1.2))
    True
    """
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(R, dtype=float)[:3, :3].tolist()
    tr = a + e + i
    if tr >= a and tr >= e and tr >= i:
        r = math.sqrt(max(0.0, 1.0 + tr)) * 2.0
        q = ((h - f) / r, (c - g) / r, (d - b) / r, r / 4.0)
    elif a >= e and a >= i:
        r = math.sqrt(max(0.0, 1.0 + a - e - i)) * 2.0
        q = (r / 4.0, (b + d) / r, (c + g) / r, (h - f) / r)
    elif e >= i:
        r = math.sqrt(max(0.0, 1.0 + e - a - i)) * 2.0
        q = ((b + d) / r, r / 4.0, (f + h) / r, (c - g) / r)
    else:
        r = math.sqrt(max(0.0, 1.0 + i - a - e)) * 2.0
        q = ((c + g) / r, (f + h) / r, r / 4.0, (d - b) / r)
    n = math.sqrt(sum(v * v for v in q))
    sign = -1.0 if q[3] < 0.0 else 1.0
    return (sign * q[0] / n, sign * q[1] / n, sign * q[2] / n, sign * q[3] / n)


def T_from_pose(position_m, quat_xyzw) -> np.ndarray:
    """The (4, 4) transform of a pose: ``position_m`` (3,) and ``quat_xyzw`` (4,)."""
    return make_T(R_from_quat(quat_xyzw), np.asarray(position_m, dtype=float))


def pose_from_T(T: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """The pose of a transform ``T`` (4, 4): its position (3 floats, m) and ``quat_xyzw`` (4 floats)."""
    p = T[:3, 3].tolist()
    return (float(p[0]), float(p[1]), float(p[2])), quat_from_R(T)


def look_rotation(forward: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """The (3, 3) rotation of a body frame (X forward, Y left, Z up) whose X axis points along
    ``forward`` (3,), with Z as near ``up`` (3,; default world Z) as it can be."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else up
    x = np.asarray(forward, dtype=float)
    x = x / np.linalg.norm(x)
    y = _cross(up, x)
    if np.linalg.norm(y) < 1e-9:
        y = _cross(np.array([0.0, 1.0, 0.0]) if abs(x[1]) < 0.9 else np.array([1.0, 0.0, 0.0]), x)
    y = y / np.linalg.norm(y)
    z = _cross(x, y)
    return np.column_stack([x, y, z])


def _cross(a, b) -> np.ndarray:
    """The cross product of two 3-vectors (numpy's ``cross`` costs tens of microseconds a call)."""
    a0, a1, a2 = (float(v) for v in a)
    b0, b1, b2 = (float(v) for v in b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


#: Rotation from a body frame (X forward, Y left, Z up) to the OpenCV optical frame
#: (X right, Y down, Z forward): the columns are the optical axes in the body frame.
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
