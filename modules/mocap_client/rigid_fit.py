"""Least-squares rigid fit of model points onto observed points, with outlier rejection.

``fit_rigid`` repeats the closed-form fit (``scene.rigid.kabsch``), dropping
the worst marker while its residual exceeds a gate and more than 3 markers remain.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from shared_attention.scene.rigid import degenerate, kabsch_residuals


class FitResult:
    """A fitted ``T_world_head`` and its quality: which model markers were used (``used``, model
    indices), their residuals (``residuals_m``, distances after the fit), those rejected as outliers.

    A fit on floats (the tracker's predicted frames) gives its pose as ``rows`` (rotation rows,
    translation m), ``used`` and ``residuals_m`` as lists and its observed points as
    ``observed_rows``: the arrays are made when first read, the tracker reads the floats."""

    __slots__ = ("_T", "_used", "_residuals", "rejected", "rows", "observed_rows")

    def __init__(
        self,
        T: np.ndarray | None,
        used,
        residuals_m,
        rejected: np.ndarray,
        rows: tuple | None = None,
        observed_rows: list | None = None,
    ):
        if T is None and rows is None:
            raise ValueError("a fit needs T or its rows")
        self._T, self._used, self._residuals, self.rejected = T, used, residuals_m, rejected
        self.rows, self.observed_rows = rows, observed_rows

    def __repr__(self) -> str:
        return f"FitResult(used={self.used_list()}, rms_mm={self.rms_m * 1000:.3f})"

    @property
    def T(self) -> np.ndarray:
        if self._T is None:
            ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (x, y, z) = self.rows
            self._T = np.array(
                ((r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z), (0.0, 0.0, 0.0, 1.0)), dtype=float
            )
        return self._T

    @property
    def used(self) -> np.ndarray:
        if not isinstance(self._used, np.ndarray):
            self._used = np.array(self._used, dtype=int)
        return self._used

    @property
    def residuals_m(self) -> np.ndarray:
        if not isinstance(self._residuals, np.ndarray):
            self._residuals = np.array(self._residuals, dtype=float)
        return self._residuals

    @property
    def n_used(self) -> int:
        return len(self._used)

    def used_list(self) -> list[int]:
        u = self._used
        return u.tolist() if isinstance(u, np.ndarray) else list(u)

    def residual_list(self) -> list[float]:
        r = self._residuals
        return r.tolist() if isinstance(r, np.ndarray) else list(r)

    def pose_rows(self) -> tuple[tuple[tuple[float, float, float], ...], tuple[float, float, float]]:
        """``T``'s rotation rows and translation as floats (cached: ``T`` is not changed after a fit)."""
        if self.rows is None:
            (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z) = self._T[:3].tolist()
            self.rows = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (x, y, z)
        return self.rows

    @property
    def rms_m(self) -> float:
        r = self._residuals
        if not isinstance(r, np.ndarray):
            return math.sqrt(sum(x * x for x in r) / len(r)) if len(r) else float("nan")
        return math.sqrt(float(r @ r) / len(r)) if len(r) else float("nan")


def fit_rigid(
    model: np.ndarray,
    observed: np.ndarray,
    model_idx: np.ndarray,
    gate_m: float = 0.010,
    min_markers: int = 3,
    fixes_pose: Callable[[np.ndarray], bool] | None = None,
) -> FitResult | None:
    """Fit ``model[model_idx]`` onto ``observed`` (same order). None when fewer than 3 usable markers.

    Outliers: while the largest residual is above ``gate_m`` and more than ``min_markers`` remain,
    each marker is left out in turn and the subset whose fit has the smallest largest residual is kept
    (one outlier drags a least-squares fit, so its own residual alone does not always point at it).
    ``fixes_pose(idx)``: whether the model's markers ``idx`` fix a pose (3 or more, not collinear);
    by default computed (a tracker passes its cached answer).
    """
    idx = np.asarray(model_idx, dtype=int)
    obs = np.asarray(observed, dtype=float)
    if fixes_pose is None:
        fixes_pose = lambda sub: not degenerate(model[sub])  # noqa: E731
    keep = np.arange(len(idx))
    if len(keep) < min_markers or not fixes_pose(idx):
        return None
    rejected: list[int] = []
    R, t, res = kabsch_residuals(model[idx], obs)
    while res.max() > gate_m and len(keep) > min_markers:
        best = None
        for j in range(len(keep)):
            sub = np.delete(keep, j)
            if not fixes_pose(idx[sub]):
                continue
            cand = kabsch_residuals(model[idx[sub]], obs[sub])
            if best is None or cand[2].max() < best[1][2].max():
                best = (j, cand)
        if best is None:
            break
        rejected.append(int(idx[keep[best[0]]]))
        keep = np.delete(keep, best[0])
        R, t, res = best[1]
    T = np.zeros((4, 4))
    T[:3, :3], T[:3, 3], T[3, 3] = R, t, 1.0
    return FitResult(T, idx[keep], res, np.array(rejected, dtype=int))
