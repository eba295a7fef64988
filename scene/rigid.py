"""The closed-form rigid fit of two point sets (Kabsch / Arun / Umeyama, no scale).

Shared by mocap_client (cap markers onto the cap model) and ViMan (tag corners onto the object).
"""

from __future__ import annotations

import cv2
import numpy as np


def degenerate(points: np.ndarray, min_spread_m: float = 0.005) -> bool:
    """True when the points are (nearly) collinear: the rotation about their line is unknown."""
    points = np.asarray(points, dtype=float)
    if len(points) < 3:
        return True
    s = cv2.SVDecomp(np.ascontiguousarray(points - points.mean(axis=0)), flags=cv2.SVD_NO_UV)[0]
    return float(s[1, 0]) / np.sqrt(len(points)) < min_spread_m


def kabsch(a: np.ndarray, b: np.ndarray, w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``R, t`` minimising ``sum w_i |R a_i + t - b_i|^2`` with a proper rotation (det +1), for
    (N, 3) point sets, N >= 3, optional weights (N,)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if w is None:
        inv_n = 1.0 / len(a)
        ca, cb = a.sum(axis=0) * inv_n, b.sum(axis=0) * inv_n
        H = (a - ca).T @ (b - cb)
    else:
        w = np.asarray(w, dtype=float) / np.sum(w)
        ca, cb = w @ a, w @ b
        H = ((a - ca) * w[:, None]).T @ (b - cb)
    R = _proper_rotation(H)
    return R, cb - R @ ca


def kabsch_residuals(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``kabsch(a, b)`` and each point's residual ``|R a_i + t - b_i|`` (N,), from the same centred
    points (the fit of a marker frame: its residuals decide which marker is an outlier)."""
    inv_n = 1.0 / len(a)
    ca, cb = a.sum(axis=0) * inv_n, b.sum(axis=0) * inv_n
    A, B = a - ca, b - cb
    R = _proper_rotation(A.T @ B)
    e = A @ R.T - B
    return R, cb - R @ ca, np.sqrt(np.einsum("ni,ni->n", e, e))


def _proper_rotation(H: np.ndarray) -> np.ndarray:
    """``V diag(1, 1, d) U^T`` of ``H = U S V^T``, ``d = det(V U^T)``: the rotation of a Kabsch fit.
    OpenCV's SVD of a 3x3 costs a quarter of numpy's (whose per-call overhead dominates a fit)."""
    _, U, Vt = cv2.SVDecomp(np.ascontiguousarray(H))
    R = Vt.T @ U.T
    if cv2.determinant(R) < 0.0:
        R -= 2.0 * np.outer(Vt[2], U[:, 2])
    return R


def kabsch_many(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``kabsch`` of S problems in one pass: (S, N, 3) point sets and (S, N) weights (zero for a point
    that is not in that problem, each row with >= 3 positive), giving ``R`` (S, 3, 3) and ``t`` (S, 3).
    The cross-covariances in a few numpy calls; their 3x3 SVDs one by one through OpenCV up to
    ``SVD_ONE_BY_ONE`` problems (a few microseconds each), in one numpy call above."""
    w = w / np.sum(w, axis=1, keepdims=True)
    ca, cb = (w[:, None] @ a)[:, 0], (w[:, None] @ b)[:, 0]
    H = np.transpose(a * w[:, :, None], (0, 2, 1)) @ b - ca[:, :, None] * cb[:, None, :]
    if len(H) <= SVD_ONE_BY_ONE:
        R = np.empty_like(H)
        for s, h in enumerate(H):
            R[s] = _proper_rotation(h)
    else:
        U, _, Vt = np.linalg.svd(H)
        V, Ut = np.transpose(Vt, (0, 2, 1)), np.transpose(U, (0, 2, 1))
        # V diag(1, 1, d) U^T, d = det(V U^T): a proper rotation (not det(H)'s sign: 3 markers, or a
        # flat cap, make H singular)
        V[:, :, 2] *= np.where(np.linalg.det(V @ Ut) < 0.0, -1.0, 1.0)[:, None]
        R = V @ Ut
    return R, cb - (R @ ca[:, :, None])[:, :, 0]


#: up to this many problems ``kabsch_many`` takes their SVDs one by one (cheaper than numpy's batch)
SVD_ONE_BY_ONE = 12
