"""A low-lag filter on a rigid pose: the One Euro filter (Casiez, Roussel, Vogel, CHI 2012) on SE(3).

Position and orientation are filtered apart. Each is a first-order low-pass whose cutoff rises with
the filtered speed: ``fc = min_cutoff_hz + beta * speed``. At rest the cutoff is low and the noise is
smoothed away; in motion it rises and the lag shrinks. Lag for a steady motion: a first-order low-pass
trails a ramp by its time constant ``tau = 1 / (2 pi fc)``; with the tracker's defaults (min 2 Hz,
beta 15 per rad/s for rotation) bench.py measures about 3 ms at 3 rad/s, 6 ms at 1 rad/s and 15 ms at
0.25 rad/s (noise-free steady yaw); at rest the 2 Hz cutoff smooths with tau = 80 ms. Orientation
is filtered on the rotation group (log/exp maps), never on raw quaternions.

A step is a few dozen float operations on 3-vectors and one 3x3 rotation: they run on Python floats
(``log3``, ``exp3``), a tenth of the cost of the same work as numpy calls on arrays that small (a
marker frame's budget is a fraction of a millisecond for every person at the table).
"""

from __future__ import annotations

import math

import numpy as np

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

#: a filtered rotation is made orthonormal again every this many steps (products of rotations
#: drift by rounding, ~1e-16 a step)
REORTHONORMALISE_EVERY = 64


def log3(R) -> Vec3:
    """Rotation vector (axis * angle, rad) of a 3x3 rotation given as nested sequences, exact up to pi.

    The skew part gives ``2 sin(angle) k``; near pi, where it vanishes, the axis comes from the
    symmetric part instead and its sign from the skew part."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    c = min(1.0, max(-1.0, (r00 + r11 + r22 - 1.0) * 0.5))
    vx, vy, vz = r21 - r12, r02 - r20, r10 - r01
    norm = math.sqrt(vx * vx + vy * vy + vz * vz)
    angle = math.atan2(0.5 * norm, c)  # atan2, not acos: exact near 0 and pi
    if angle < 1e-6:
        return 0.5 * vx, 0.5 * vy, 0.5 * vz
    if angle < math.pi - 1e-3:
        s = angle / norm
        return s * vx, s * vy, s * vz
    # S = (R + R^T) / 2 - c I = (1 - c) k k^T: its largest diagonal entry's column is the axis
    s00, s11, s22 = r00 - c, r11 - c, r22 - c
    cols = (
        (s00, 0.5 * (r10 + r01), 0.5 * (r20 + r02)),
        (0.5 * (r01 + r10), s11, 0.5 * (r21 + r12)),
        (0.5 * (r02 + r20), 0.5 * (r12 + r21), s22),
    )
    kx, ky, kz = cols[max(range(3), key=(s00, s11, s22).__getitem__)]
    n = math.sqrt(kx * kx + ky * ky + kz * kz)
    if kx * vx + ky * vy + kz * vz < 0.0:
        n = -n
    return angle * kx / n, angle * ky / n, angle * kz / n


def exp3(wx: float, wy: float, wz: float) -> Mat3:
    """The rotation of a rotation vector (Rodrigues), as rows: ``cos I + sin K + (1 - cos) k k^T``."""
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-12:
        return (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    kx, ky, kz = wx / angle, wy / angle, wz / angle
    c, s = math.cos(angle), math.sin(angle)
    c1 = 1.0 - c
    xy, xz, yz = c1 * kx * ky, c1 * kx * kz, c1 * ky * kz
    return (
        (c + c1 * kx * kx, xy - s * kz, xz + s * ky),
        (xy + s * kz, c + c1 * ky * ky, yz - s * kx),
        (xz - s * ky, yz + s * kx, c + c1 * kz * kz),
    )


def rot_log(R: np.ndarray) -> np.ndarray:
    """``log3`` of a rotation matrix, as an array (3,)."""
    return np.array(log3(np.asarray(R, dtype=float).tolist()))


def rot_exp(w: np.ndarray) -> np.ndarray:
    """``exp3`` of a rotation vector, as a matrix (3, 3)."""
    wx, wy, wz = np.asarray(w, dtype=float).tolist()
    return np.array(exp3(wx, wy, wz))


def orthonormal(R: np.ndarray) -> np.ndarray:
    """The rotations nearest to (..., 3, 3) matrices that are already nearly rotations (a product of
    rotations, rounding apart; a blend of two close ones): one Newton step of the polar
    decomposition, ``R (3 I - R^T R) / 2``, the error squared at each step, for a fraction of an
    SVD's cost."""
    return 0.5 * R @ (3.0 * np.eye(3) - np.swapaxes(R, -1, -2) @ R)


def _alpha(cutoff_hz: float, dt: float) -> float:
    return 1.0 / (1.0 + 1.0 / (2.0 * math.pi * cutoff_hz * dt))


class OneEuroPose:
    """One Euro filter on a 4x4 pose. ``min_cutoff_hz`` is the ``filter_cutoff_hz`` attribute."""

    def __init__(
        self, min_cutoff_hz: float = 2.0, beta_rot: float = 15.0, beta_pos: float = 40.0, d_cutoff_hz: float = 2.0
    ):
        self.set_cutoff(min_cutoff_hz)
        self.beta_rot = beta_rot
        self.beta_pos = beta_pos
        self.d_cutoff_hz = d_cutoff_hz
        self._T: np.ndarray | None = None  # the filtered pose as an array, made when read (``T``)
        self._on = False  # a pose is held
        self._R: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        self._p: Vec3 = (0.0, 0.0, 0.0)
        self._v: Vec3 = (0.0, 0.0, 0.0)  # filtered velocity, m/s (world frame)
        self._w: Vec3 = (0.0, 0.0, 0.0)  # filtered angular velocity, rad/s (filtered body frame)
        self._steps = 0

    def set_cutoff(self, min_cutoff_hz: float) -> None:
        if not (math.isfinite(min_cutoff_hz) and 0.01 <= min_cutoff_hz <= 1000.0):
            raise ValueError(f"filter cutoff must be in [0.01, 1000] Hz, got {min_cutoff_hz}")
        self.min_cutoff_hz = float(min_cutoff_hz)

    @property
    def T(self) -> np.ndarray | None:
        """The filtered pose (4, 4), None before the first; the filter's own, not to be changed."""
        if self._T is None and self._on:
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._R
            x, y, z = self._p
            self._T = np.array(
                ((r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z), (0.0, 0.0, 0.0, 1.0)), dtype=float
            )
        return self._T

    @T.setter
    def T(self, T: np.ndarray | None) -> None:
        """None forgets the pose (the next step restarts); a pose restarts there (``reset``)."""
        if T is None:
            self._T, self._on = None, False
        else:
            self.reset(T)

    def reset(self, T: np.ndarray) -> np.ndarray:
        """Restart at ``T`` (4, 4); returns a copy of the filter's ``T``."""
        self._T, self._on = np.array(T, dtype=float), True
        rows = self._T.tolist()
        self._R = tuple(tuple(r[:3]) for r in rows[:3])  # the filtered rotation as rows (floats)
        self._p = (rows[0][3], rows[1][3], rows[2][3])
        self._v = self._w = (0.0, 0.0, 0.0)
        return self._T.copy()

    @property
    def pose_rows(self) -> tuple[Mat3, Vec3]:
        """The filtered pose as floats: rotation rows and position (m), as in ``T``."""
        return self._R, self._p

    def __call__(self, T: np.ndarray, dt: float) -> np.ndarray:
        """The filtered pose for the raw pose ``T`` (4, 4) ``dt`` seconds after the last one; with no
        pose yet, or ``dt`` not > 0, the filter restarts at ``T``."""
        return self.step(T, dt).copy()

    def step(self, T: np.ndarray, dt: float) -> np.ndarray:
        """``__call__`` without the copy: the returned array is the filter's own ``T``, not to be
        changed by the caller."""
        T = np.asarray(T, dtype=float)
        if not self._on or not (dt > 0.0):
            self.reset(T)
            return self._T
        (b00, b01, b02, qx), (b10, b11, b12, qy), (b20, b21, b22, qz) = T[:3].tolist()
        self.step_rows(((b00, b01, b02), (b10, b11, b12), (b20, b21, b22)), (qx, qy, qz), dt)
        return self.T

    def step_rows(self, R_raw: Mat3, t_raw: Vec3, dt: float) -> None:
        """``step`` of a raw pose given as floats (rotation rows, position m), what a fit on floats
        gives: the filtered pose is then ``pose_rows`` (floats), its array ``T`` made when read."""
        if not self._on or not (dt > 0.0):
            self._R, self._p = tuple(tuple(r) for r in R_raw), tuple(t_raw)
            self._T, self._on = None, True
            self._v = self._w = (0.0, 0.0, 0.0)
            return
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = self._R
        (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = R_raw
        qx, qy, qz = t_raw
        px, py, pz = self._p
        sx, sy, sz = qx - px, qy - py, qz - pz
        # R_prev^T R: the step in the filtered body frame
        dx, dy, dz = log3(
            (
                (
                    a00 * b00 + a10 * b10 + a20 * b20,
                    a00 * b01 + a10 * b11 + a20 * b21,
                    a00 * b02 + a10 * b12 + a20 * b22,
                ),
                (
                    a01 * b00 + a11 * b10 + a21 * b20,
                    a01 * b01 + a11 * b11 + a21 * b21,
                    a01 * b02 + a11 * b12 + a21 * b22,
                ),
                (
                    a02 * b00 + a12 * b10 + a22 * b20,
                    a02 * b01 + a12 * b11 + a22 * b21,
                    a02 * b02 + a12 * b12 + a22 * b22,
                ),
            )
        )
        a_d, inv_dt = _alpha(self.d_cutoff_hz, dt), 1.0 / dt
        (vx, vy, vz), (wx, wy, wz) = self._v, self._w
        vx, vy, vz = vx + a_d * (sx * inv_dt - vx), vy + a_d * (sy * inv_dt - vy), vz + a_d * (sz * inv_dt - vz)
        wx, wy, wz = wx + a_d * (dx * inv_dt - wx), wy + a_d * (dy * inv_dt - wy), wz + a_d * (dz * inv_dt - wz)
        self._v, self._w = (vx, vy, vz), (wx, wy, wz)
        a_p = _alpha(self.min_cutoff_hz + self.beta_pos * math.sqrt(vx * vx + vy * vy + vz * vz), dt)
        a_r = _alpha(self.min_cutoff_hz + self.beta_rot * math.sqrt(wx * wx + wy * wy + wz * wz), dt)
        (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = exp3(a_r * dx, a_r * dy, a_r * dz)
        R = (
            (a00 * e00 + a01 * e10 + a02 * e20, a00 * e01 + a01 * e11 + a02 * e21, a00 * e02 + a01 * e12 + a02 * e22),
            (a10 * e00 + a11 * e10 + a12 * e20, a10 * e01 + a11 * e11 + a12 * e21, a10 * e02 + a11 * e12 + a12 * e22),
            (a20 * e00 + a21 * e10 + a22 * e20, a20 * e01 + a21 * e11 + a22 * e21, a20 * e02 + a21 * e12 + a22 * e22),
        )
        self._steps += 1
        if self._steps % REORTHONORMALISE_EVERY == 0:
            R = tuple(tuple(r) for r in orthonormal(np.array(R)).tolist())
        self._R, self._p = R, (px + a_p * sx, py + a_p * sy, pz + a_p * sz)
        self._T = None


def filter_many(filters: list[OneEuroPose], T, dt) -> np.ndarray:
    """Each filter's next pose (P, 4, 4) for its new raw pose ``T[k]`` (4, 4) after ``dt[k]`` seconds
    (several persons' heads in one marker frame)."""
    out = np.empty((len(filters), 4, 4))
    for k, f in enumerate(filters):
        out[k] = f.step(T[k], float(dt[k]))
    return out
