"""Least-squares rigid fit of model points onto observed points, with outlier rejection.

``kabsch`` is the closed-form SVD solution (Arun / Umeyama, no scale) minimising
``sum w_i |R a_i + t - b_i|^2`` with a proper rotation (det +1). ``fit_rigid`` repeats it, dropping
the worst marker while its residual exceeds a gate and more than 3 markers remain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def kabsch(a: np.ndarray, b: np.ndarray, w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``R, t`` with ``b ~ R a + t`` for (N, 3) point sets, N >= 3, optional weights (N,)."""
    if w is None:
        ca, cb = a.mean(axis=0), b.mean(axis=0)
        H = (a - ca).T @ (b - cb)
    else:
        w = w / w.sum()
        ca, cb = w @ a, w @ b
        H = ((a - ca) * w[:, None]).T @ (b - cb)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    if d == 0:
        d = 1.0
    D = np.diag([1.0, 1.0, d])
    R = Vt.T @ D @ U.T
    return R, cb - R @ ca


@dataclass
class FitResult:
    """A fitted ``T_world_head`` and its quality: which model markers were used, their residuals."""

    T: np.ndarray
    used: np.ndarray  # model indices used in the final fit
    residuals_m: np.ndarray  # (len(used),) distances after the fit
    rejected: np.ndarray  # model indices rejected as outliers

    @property
    def rms_m(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_m ** 2))) if len(self.residuals_m) else float("nan")


def degenerate(points: np.ndarray, min_spread_m: float = 0.005) -> bool:
    """True when the points are (nearly) collinear: the rotation about their line is unknown."""
    c = points - points.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return len(s) < 2 or s[1] / np.sqrt(len(points)) < min_spread_m


def _fit(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    R, t = kabsch(a, b)
    return R, t, np.linalg.norm(a @ R.T + t - b, axis=1)


def fit_rigid(model: np.ndarray, observed: np.ndarray, model_idx: np.ndarray,
              gate_m: float = 0.010, min_markers: int = 3) -> FitResult | None:
    """Fit ``model[model_idx]`` onto ``observed`` (same order). None when fewer than 3 usable markers.

    Outliers: while the largest residual is above ``gate_m`` and more than ``min_markers`` remain,
    each marker is left out in turn and the subset whose fit has the smallest largest residual is kept
    (one outlier drags a least-squares fit, so its own residual alone does not always point at it).
    """
    idx = np.asarray(model_idx, dtype=int)
    obs = np.asarray(observed, dtype=float)
    keep = np.arange(len(idx))
    if len(keep) < min_markers or degenerate(model[idx]):
        return None
    rejected: list[int] = []
    R, t, res = _fit(model[idx], obs)
    while res.max() > gate_m and len(keep) > min_markers:
        best = None
        for j in range(len(keep)):
            sub = np.delete(keep, j)
            if degenerate(model[idx[sub]]):
                continue
            cand = _fit(model[idx[sub]], obs[sub])
            if best is None or cand[2].max() < best[1][2].max():
                best = (j, cand)
        if best is None:
            break
        rejected.append(int(idx[keep[best[0]]]))
        keep = np.delete(keep, best[0])
        R, t, res = best[1]
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return FitResult(T, idx[keep], res, np.array(rejected, dtype=int))
