"""A low-lag filter on a rigid pose: the One Euro filter (Casiez, Roussel, Vogel, CHI 2012) on SE(3).

Position and orientation are filtered apart. Each is a first-order low-pass whose cutoff rises with
the filtered speed: ``fc = min_cutoff_hz + beta * speed``. At rest the cutoff is low and the noise is
smoothed away; in motion it rises and the lag shrinks. Lag for a steady motion: a first-order low-pass
trails a ramp by its time constant ``tau = 1 / (2 pi fc)``; with the tracker's defaults (min 2 Hz,
beta 15 per rad/s for rotation) bench.py measures about 3 ms at 3 rad/s, 6 ms at 1 rad/s and 15 ms at
0.25 rad/s (noise-free steady yaw); at rest the 2 Hz cutoff smooths with tau = 80 ms. Orientation
is filtered on the rotation group (log/exp maps), never on raw quaternions.
"""

from __future__ import annotations

import math

import numpy as np


def rot_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad) of a rotation matrix, exact up to pi.

    Closed form (a tenth of scipy's per-call cost, which dominated a tracker step): the skew part gives
    ``2 sin(angle) k``; near pi, where it vanishes, the axis comes from the symmetric part instead.
    """
    R = np.asarray(R, dtype=float)
    c = min(1.0, max(-1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    angle = math.atan2(0.5 * math.sqrt(v @ v), c)  # atan2, not acos: exact near 0 and pi
    if angle < 1e-6:
        return 0.5 * v
    if angle < math.pi - 1e-3:
        return (angle / math.sqrt(v @ v)) * v
    S = 0.5 * (R + R.T) - c * np.eye(3)
    i = int(np.argmax(np.diag(S)))
    k = S[:, i] / math.sqrt(max(S[i, i], 1e-300))
    k /= np.linalg.norm(k)
    if k @ v < 0.0:
        k = -k
    return angle * k


def rot_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def rot_log_many(R: np.ndarray) -> np.ndarray:
    """``rot_log`` of each of (S, 3, 3) rotations in one pass, (S, 3); those within 1e-3 rad of pi
    (rare: the axis comes from the symmetric part) one by one."""
    R = np.asarray(R, dtype=float)
    c = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) * 0.5, -1.0, 1.0)
    v = (R - np.transpose(R, (0, 2, 1)))[:, _SKEW_ROW, _SKEW_COL]  # 2 sin(angle) * axis
    norm = np.sqrt(np.einsum("si,si->s", v, v))
    angle = np.arctan2(0.5 * norm, c)
    out = np.where(angle < 1e-6, 0.5, angle / np.maximum(norm, 1e-300))[:, None] * v
    if angle.max(initial=0.0) >= math.pi - 1e-3:
        for i in np.flatnonzero(angle >= math.pi - 1e-3):
            out[i] = rot_log(R[i])
    return out


_SKEW_ROW, _SKEW_COL = np.array([2, 0, 1]), np.array([1, 2, 0])  # (x, y, z) of a skew matrix


def rot_exp_many(w: np.ndarray) -> np.ndarray:
    """``rot_exp`` of each of (S, 3) rotation vectors in one pass, (S, 3, 3)."""
    w = np.asarray(w, dtype=float)
    angle = np.sqrt(np.einsum("si,si->s", w, w))
    small = angle < 1e-12
    k = w / np.where(small, 1.0, angle)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, _SKEW_ROW, _SKEW_COL] = k
    K -= np.transpose(K, (0, 2, 1))
    sin, cos1 = np.where(small, 0.0, np.sin(angle)), np.where(small, 0.0, 1.0 - np.cos(angle))
    return np.eye(3) + sin[:, None, None] * K + cos1[:, None, None] * (K @ K)


class OneEuroPose:
    """One Euro filter on a 4x4 pose. ``min_cutoff_hz`` is the ``filter_cutoff_hz`` attribute."""

    def __init__(
        self, min_cutoff_hz: float = 2.0, beta_rot: float = 15.0, beta_pos: float = 40.0, d_cutoff_hz: float = 2.0
    ):
        self.set_cutoff(min_cutoff_hz)
        self.beta_rot = beta_rot
        self.beta_pos = beta_pos
        self.d_cutoff_hz = d_cutoff_hz
        self.T: np.ndarray | None = None
        self._v = np.zeros(3)
        self._w = np.zeros(3)

    def set_cutoff(self, min_cutoff_hz: float) -> None:
        if not (math.isfinite(min_cutoff_hz) and 0.01 <= min_cutoff_hz <= 1000.0):
            raise ValueError(f"filter cutoff must be in [0.01, 1000] Hz, got {min_cutoff_hz}")
        self.min_cutoff_hz = float(min_cutoff_hz)

    def reset(self, T: np.ndarray) -> np.ndarray:
        self.T = np.array(T, dtype=float)
        self._v[:] = 0.0
        self._w[:] = 0.0
        return self.T.copy()

    def __call__(self, T: np.ndarray, dt: float) -> np.ndarray:
        return filter_many([self], np.asarray(T, dtype=float)[None], np.array([dt], dtype=float))[0]


def orthonormal(R: np.ndarray) -> np.ndarray:
    """The rotations nearest to (S, 3, 3) matrices that are already nearly rotations (a product of
    rotations, rounding apart; a blend of two close ones): one Newton step of the polar
    decomposition, ``R (3 I - R^T R) / 2``, the error squared at each step, for a fraction of an
    SVD's cost."""
    return 0.5 * R @ (3.0 * np.eye(3) - np.transpose(R, (0, 2, 1)) @ R)


def _alpha_many(cutoff_hz: np.ndarray, dt: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + 1.0 / (2.0 * math.pi * cutoff_hz * dt))


def filter_many(filters: list[OneEuroPose], T: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Each filter's next pose for its new raw pose ``T`` (P, 4, 4) after ``dt`` (P,) seconds, in one
    pass over the P filters (several persons' heads in one marker frame). A filter with no pose yet,
    or ``dt`` not > 0, restarts at its raw pose."""
    out = np.empty_like(T)
    live = []
    for k, f in enumerate(filters):
        if f.T is None or not (dt[k] > 0.0):
            out[k] = f.reset(T[k])
        else:
            live.append(k)
    if not live:
        return out
    F = [filters[k] for k in live]
    T_new, dt_l = T[live], dt[live]
    T_prev = np.stack([f.T for f in F])
    v_prev, w_prev = np.stack([f._v for f in F]), np.stack([f._w for f in F])
    params = np.array([(f.min_cutoff_hz, f.beta_pos, f.beta_rot, f.d_cutoff_hz) for f in F])
    a_d = _alpha_many(params[:, 3], dt_l)[:, None]
    p_prev, R_prev = T_prev[:, :3, 3], T_prev[:, :3, :3]
    step = T_new[:, :3, 3] - p_prev
    delta = rot_log_many(np.transpose(R_prev, (0, 2, 1)) @ T_new[:, :3, :3])  # in the filtered body frame
    v = v_prev + a_d * (step / dt_l[:, None] - v_prev)
    w = w_prev + a_d * (delta / dt_l[:, None] - w_prev)
    speed = np.sqrt(np.stack([np.einsum("si,si->s", v, v), np.einsum("si,si->s", w, w)], axis=1))
    a = _alpha_many(params[:, :1] + params[:, 1:3] * speed, dt_l[:, None])  # (P, 2): position, rotation
    R = R_prev @ rot_exp_many(a[:, 1:] * delta)
    T_out = np.zeros_like(T_prev)
    T_out[:, :3, :3] = orthonormal(R)  # keep R orthonormal over millions of steps
    T_out[:, :3, 3] = p_prev + a[:, :1] * step
    T_out[:, 3, 3] = 1.0
    for s, f in enumerate(F):
        f.T, f._v, f._w = T_out[s], v[s], w[s]
    out[live] = T_out
    return out
