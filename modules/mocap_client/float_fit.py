"""The rigid fit and the nearest-point search of a tracked cap, on Python floats.

A cap has 3 to 8 markers and a frame a few dozen points: the arithmetic of a fit is a few hundred
float operations. As numpy calls on arrays that small, each call's overhead (about a microsecond)
outweighs its arithmetic, and a fit takes a few dozen calls; on floats it takes a few microseconds,
with one OpenCV call for the 3x3 SVD. The results equal ``scene.rigid.kabsch`` up to rounding.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

#: above this many point-to-marker distances a frame's nearest-point table is one numpy call
NEAREST_FLOATS_MAX = 400


def transform(R: Mat3, t: Vec3, points: list[Vec3]) -> list[Vec3]:
    """``R p + t`` for each point (R as rows)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    tx, ty, tz = t
    return [
        (r00 * x + r01 * y + r02 * z + tx, r10 * x + r11 * y + r12 * z + ty, r20 * x + r21 * y + r22 * z + tz)
        for x, y, z in points
    ]


def nearest(rows: list[Vec3], points: np.ndarray | list[Vec3]) -> tuple[list[int], list[float]]:
    """For each row, the index of its nearest point (the first of equals) and the squared distance
    (m^2); ``points`` (M, 3) or a list of M (x, y, z), M > 0. On floats up to ``NEAREST_FLOATS_MAX``
    distances, above in numpy (a lab's cloud of hundreds of points)."""
    if len(rows) * len(points) > NEAREST_FLOATS_MAX:
        r = np.array(rows)
        r, q = r - r[0], np.asarray(points, dtype=float) - r[0]  # centred: the expansion below cancels less
        d2 = np.einsum("ki,ki->k", r, r)[:, None] + np.einsum("mi,mi->m", q, q) - 2.0 * (r @ q.T)
        near = np.argmin(d2, axis=1)
        return near.tolist(), np.maximum(d2[np.arange(len(rows)), near], 0.0).tolist()
    pts = points if isinstance(points, list) else points.tolist()
    near, dist2 = [], []
    for x, y, z in rows:
        best, best_d2 = 0, math.inf
        for m, (px, py, pz) in enumerate(pts):
            dx, dy, dz = px - x, py - y, pz - z
            d2 = dx * dx + dy * dy + dz * dz
            if d2 < best_d2:
                best, best_d2 = m, d2
        near.append(best)
        dist2.append(best_d2)
    return near, dist2


def kabsch_floats(a: list[Vec3], b: list[Vec3]) -> tuple[Mat3, Vec3, list[float]]:
    """``R`` (rows), ``t`` minimising ``sum |R a_i + t - b_i|^2`` with a proper rotation, and each
    pair's residual ``|R a_i + t - b_i|`` (m), for 3 or more point pairs."""
    ax = ay = az = bx = by = bz = 0.0
    for (x, y, z), (u, v, w) in zip(a, b, strict=True):
        ax, ay, az, bx, by, bz = ax + x, ay + y, az + z, bx + u, by + v, bz + w
    inv_n = 1.0 / len(a)
    ax, ay, az, bx, by, bz = ax * inv_n, ay * inv_n, az * inv_n, bx * inv_n, by * inv_n, bz * inv_n
    h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = 0.0
    for (x, y, z), (u, v, w) in zip(a, b, strict=True):
        x, y, z, u, v, w = x - ax, y - ay, z - az, u - bx, v - by, w - bz
        h00 += x * u
        h01 += x * v
        h02 += x * w
        h10 += y * u
        h11 += y * v
        h12 += y * w
        h20 += z * u
        h21 += z * v
        h22 += z * w
    _, U, Vt = cv2.SVDecomp(np.array(((h00, h01, h02), (h10, h11, h12), (h20, h21, h22))))
    (u00, u01, u02), (u10, u11, u12), (u20, u21, u22) = U.tolist()
    (v00, v01, v02), (v10, v11, v12), (v20, v21, v22) = Vt.tolist()
    # R = V U^T (Vt's rows are V's columns); with det(R) < 0 the last singular pair flips
    R = [
        [v00 * u00 + v10 * u01 + v20 * u02, v00 * u10 + v10 * u11 + v20 * u12, v00 * u20 + v10 * u21 + v20 * u22],
        [v01 * u00 + v11 * u01 + v21 * u02, v01 * u10 + v11 * u11 + v21 * u12, v01 * u20 + v11 * u21 + v21 * u22],
        [v02 * u00 + v12 * u01 + v22 * u02, v02 * u10 + v12 * u11 + v22 * u12, v02 * u20 + v12 * u21 + v22 * u22],
    ]
    det = (
        R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
        - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
        + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0])
    )
    if det < 0.0:
        vz, uz = (v20, v21, v22), (u02, u12, u22)
        for i in range(3):
            for j in range(3):
                R[i][j] -= 2.0 * vz[i] * uz[j]
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    tx = bx - (r00 * ax + r01 * ay + r02 * az)
    ty = by - (r10 * ax + r11 * ay + r12 * az)
    tz = bz - (r20 * ax + r21 * ay + r22 * az)
    res = []
    for (x, y, z), (u, v, w) in zip(a, b, strict=True):
        ex = r00 * x + r01 * y + r02 * z + tx - u
        ey = r10 * x + r11 * y + r12 * z + ty - v
        ez = r20 * x + r21 * y + r22 * z + tz - w
        res.append(math.sqrt(ex * ex + ey * ey + ez * ez))
    return ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (tx, ty, tz), res


def pose_matrix(R: Mat3, t: Vec3) -> np.ndarray:
    """The (4, 4) transform of a rotation (rows) and a translation."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    return np.array(
        ((r00, r01, r02, t[0]), (r10, r11, r12, t[1]), (r20, r21, r22, t[2]), (0.0, 0.0, 0.0, 1.0)), dtype=float
    )


def quat_from_rows(R: Mat3) -> tuple[float, float, float, float]:
    """``scene.transforms.quat_from_R`` of a rotation given as rows of floats (x, y, z, w; w >= 0):
    Shepperd's method, the same operations in the same order, so the same floats."""
    (a, b, c), (d, e, f), (g, h, i) = R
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
    x, y, z, w = q
    n = math.sqrt(sum(v * v for v in q))
    sign = -1.0 if w < 0.0 else 1.0
    return (sign * x / n, sign * y / n, sign * z / n, sign * w / n)
