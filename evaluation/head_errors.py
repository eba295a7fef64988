"""Each person's estimated head pose against the true head: orientation and position errors.

The estimate is what the source of persons published on its ``head_pose`` port (mocap_client's
cap fit, face_tracker's face pose, ...); the truth is the simulator's ``GroundTruth.T_world_head``
of the same person. Both are the same frame: the head's centre, X the gaze, Z up through the
crown (sim/player.py ``head_pose``; modules/mocap_client/head_pose.py). The truth ticks at 12 Hz,
the estimates come at the source's rate: the true head at an estimate's stamp is interpolated
between the two truth ticks around it (position linearly, rotation by slerp), and an estimate
with no tick on either side within ``MAX_TRUTH_GAP_S`` is left out. Stale poses (held, with a
reason) are not scored; their share is reported.

The orientation error is the angle of ``R_true^T R_est``; the position error the distance between
the two centres. ``yaw_to_camera_deg`` is the reference of the by-yaw bins: the true head's X
axis against the line from the head to the robot's head camera (its view point, at the neck's
angles at the stamp), both in the world's horizontal plane; 0 faces the camera, positive turns
the head counter-clockwise seen from above (to the person's left).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

#: An estimate further than this from the nearest truth tick on either side is not scored (s).
MAX_TRUTH_GAP_S = 0.2
#: The width of the by-yaw bins (deg).
YAW_BIN_DEG = 15.0
#: The histograms that let runs be pooled: orientation in 0.1 deg bins, position in 1 mm bins; the
#: last bin holds everything beyond.
HIST_BIN_DEG, HIST_MAX_DEG = 0.1, 45.0
HIST_BIN_MM, HIST_MAX_MM = 1.0, 300.0


def rotation_error_deg(R_true: np.ndarray, R_est: np.ndarray) -> np.ndarray:
    """The angle of the rotation between each pair, ``(n, 3, 3)`` float each -> ``(n,)`` deg."""
    R_true, R_est = np.asanyarray(R_true, dtype=float), np.asanyarray(R_est, dtype=float)
    if R_true.shape != R_est.shape or R_true.shape[-2:] != (3, 3):
        raise ValueError(f"expected two (n, 3, 3) arrays, got {R_true.shape} and {R_est.shape}")
    R_delta = np.einsum("...ji,...jk->...ik", R_true, R_est)
    cos = (np.trace(R_delta, axis1=-2, axis2=-1) - 1.0) / 2.0
    axis = np.stack(
        [
            R_delta[..., 2, 1] - R_delta[..., 1, 2],
            R_delta[..., 0, 2] - R_delta[..., 2, 0],
            R_delta[..., 1, 0] - R_delta[..., 0, 1],
        ],
        axis=-1,
    )
    sin = 0.5 * np.linalg.norm(axis, axis=-1)  # atan2 of both: exact near 0, where arccos loses half the digits
    return np.degrees(np.arctan2(sin, cos))


def yaw_to_camera_deg(T_world_head: np.ndarray, p_world_camera: np.ndarray) -> np.ndarray:
    """The head's yaw from facing the camera, ``(n, 4, 4)`` heads and ``(n, 3)`` or ``(3,)`` camera
    positions -> ``(n,)`` deg in (-180, 180]: the signed angle, about the world's Z, from the
    horizontal line head -> camera to the head's horizontal X axis."""
    T = np.asanyarray(T_world_head, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"T_world_head: expected (n, 4, 4), got {T.shape}")
    d = np.broadcast_to(np.asanyarray(p_world_camera, dtype=float), (len(T), 3)) - T[:, :3, 3]
    x = T[:, :3, 0]
    cross_z = d[:, 0] * x[:, 1] - d[:, 1] * x[:, 0]
    dot = d[:, 0] * x[:, 0] + d[:, 1] * x[:, 1]
    return np.degrees(np.arctan2(cross_z, dot))


def interpolate_heads(
    stamp_ns_truth: np.ndarray, T_truth: np.ndarray, stamp_ns: np.ndarray, max_gap_s: float = MAX_TRUTH_GAP_S
) -> tuple[np.ndarray, np.ndarray]:
    """The true head at each of ``stamp_ns`` ``(n,)`` from the truth's ticks (``(m,)`` stamps in
    increasing order, ``(m, 4, 4)`` poses): ``(n, 4, 4)`` poses and an ``(n,)`` bool mask of the
    stamps that lie between two ticks at most ``max_gap_s`` from each (the rest are left as nan)."""
    ts = np.asanyarray(stamp_ns_truth, dtype=np.int64)
    T_truth = np.asanyarray(T_truth, dtype=float)
    q = np.asanyarray(stamp_ns, dtype=np.int64)
    out = np.full((len(q), 4, 4), np.nan)
    if len(ts) < 2 or not len(q):
        return out, np.zeros(len(q), dtype=bool)
    if np.any(np.diff(ts) <= 0):
        raise ValueError("stamp_ns_truth must increase strictly")
    hi = np.searchsorted(ts, q, side="left").clip(1, len(ts) - 1)
    lo = hi - 1
    gap_ns = max_gap_s * 1e9
    ok = (q >= ts[0]) & (q <= ts[-1]) & (q - ts[lo] <= gap_ns) & (ts[hi] - q <= gap_ns)
    if not ok.any():
        return out, ok
    w = ((q[ok] - ts[lo[ok]]) / (ts[hi[ok]] - ts[lo[ok]]))[:, None]
    out[ok, :3, 3] = (1.0 - w) * T_truth[lo[ok], :3, 3] + w * T_truth[hi[ok], :3, 3]
    slerp = Slerp(ts.astype(float), Rotation.from_matrix(T_truth[:, :3, :3]))
    out[ok, :3, :3] = slerp(q[ok].astype(float)).as_matrix()
    out[ok, 3] = (0.0, 0.0, 0.0, 1.0)
    return out, ok


def yaw_bins(yaw_deg: np.ndarray, err_deg: np.ndarray, width_deg: float = YAW_BIN_DEG) -> dict[str, tuple[int, float]]:
    """The errors grouped by yaw, bins ``[lo, lo + width)``: ``"lo..hi"`` -> (count, median error
    deg), in increasing yaw."""
    yaw_deg, err_deg = np.asanyarray(yaw_deg, dtype=float), np.asanyarray(err_deg, dtype=float)
    lo = np.floor(yaw_deg / width_deg) * width_deg
    out = {}
    for b in np.unique(lo):
        sel = err_deg[lo == b]
        out[f"{b:g}..{b + width_deg:g}"] = (int(sel.size), float(np.median(sel)))
    return out


def histogram(values: np.ndarray, bin_width: float, top: float) -> list[int]:
    """Counts of ``values`` (``(n,)``, >= 0) in bins ``[k w, (k + 1) w)`` up to ``top``, the last bin
    holding everything beyond; trailing empty bins left out."""
    k = np.minimum(np.floor(np.asanyarray(values, dtype=float) / bin_width), round(top / bin_width)).astype(int)
    counts = np.bincount(k[k >= 0]) if k.size else np.zeros(0, dtype=int)
    return [int(c) for c in np.trim_zeros(counts, "b")]


def pooled_quantile(hists: list[list[int]], q: float, bin_width: float) -> float | None:
    """The ``q`` quantile (0..1) of the values behind several ``histogram``s together, to one bin:
    interpolated within the bin that holds it (its values taken as spread evenly); None without
    values."""
    n = max((len(h) for h in hists), default=0)
    total = np.zeros(n, dtype=np.int64)
    for h in hists:
        total[: len(h)] += np.asarray(h, dtype=np.int64)
    if not total.sum():
        return None
    cum = np.cumsum(total)
    target = q * cum[-1]
    k = int(np.searchsorted(cum, target, side="left"))
    before = cum[k - 1] if k else 0
    return float((k + (target - before) / total[k]) * bin_width)


def pooled(rows: list[dict]) -> dict:
    """The head errors of several person-runs together (their histograms): poses, orientation
    median and p95 (deg), position median (m); empty without a scored pose."""
    deg = [r["head_err_hist_deg"] for r in rows if r.get("head_err_hist_deg")]
    mm = [r["head_pos_err_hist_mm"] for r in rows if r.get("head_pos_err_hist_mm")]
    if not deg:
        return {}
    pos_mm = pooled_quantile(mm, 0.5, HIST_BIN_MM)
    return {
        "person_runs": len(deg),
        "head_poses_scored": int(sum(sum(h) for h in deg)),
        "head_err_median_deg": pooled_quantile(deg, 0.5, HIST_BIN_DEG),
        "head_err_p95_deg": pooled_quantile(deg, 0.95, HIST_BIN_DEG),
        "head_pos_err_median_m": None if pos_mm is None else pos_mm / 1000.0,
    }


def summarize(err_deg: np.ndarray, pos_err_m: np.ndarray, yaw_deg: np.ndarray | None, stale: int) -> dict:
    """The per person-run figures of eval's table and JSON (none of them without a scored pose;
    no by-yaw bins without ``yaw_deg``)."""
    n = len(err_deg)
    out: dict = {"head_poses_scored": n, "head_stale_share": round(stale / (n + stale), 4) if n + stale else None}
    if not n:
        return out
    out.update(
        head_err_median_deg=float(np.median(err_deg)),
        head_err_p95_deg=float(np.percentile(err_deg, 95)),
        head_pos_err_median_m=float(np.median(pos_err_m)),
        head_pos_err_p95_m=float(np.percentile(pos_err_m, 95)),
    )
    out["head_err_hist_deg"] = histogram(err_deg, HIST_BIN_DEG, HIST_MAX_DEG)
    out["head_pos_err_hist_mm"] = histogram(np.asanyarray(pos_err_m) * 1000.0, HIST_BIN_MM, HIST_MAX_MM)
    if yaw_deg is not None:
        bins = yaw_bins(yaw_deg, err_deg)
        out["head_err_by_yaw_deg"] = {k: round(med, 3) for k, (_, med) in bins.items()}
        out["head_err_by_yaw_n"] = {k: cnt for k, (cnt, _) in bins.items()}
    return out


def view_point_of(robot) -> Callable[[float, float], np.ndarray]:
    """The robot's head camera (its view point between the pair) in the world at the neck's angles:
    the reference of the yaw bins (``robot``: scene/robot.py's model)."""
    return lambda pan_rad, tilt_rad: robot.T_world_view(pan_rad, tilt_rad)[:3, 3]


def _T(pose) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(pose.quat_xyzw).as_matrix()
    T[:3, 3] = pose.position_m
    return T


def score_heads(rec, person: str, view_point: Callable[[float, float], np.ndarray] | None = None) -> dict:
    """``person``'s head poses in ``rec`` (evaluation/monitor.py ``Recorder``) against the truth
    (``summarize``'s figures). ``view_point(pan_rad, tilt_rad)``: the robot's head camera in the
    world (``Robot.T_world_view``'s position), read at the neck's recorded angles nearest each
    stamp; without it the by-yaw bins are left out."""
    truth = sorted((s.msg for s in rec.truth if s.msg.person == person), key=lambda m: m.stamp_ns)
    truth = [m for k, m in enumerate(truth) if k == 0 or m.stamp_ns != truth[k - 1].stamp_ns]
    poses = [s.msg for s in rec.head_poses if s.msg.person == person]
    fresh = [m for m in poses if not m.stale]
    stale = len(poses) - len(fresh)
    if not fresh or len(truth) < 2:
        return summarize(np.empty(0), np.empty(0), None, stale) if poses else {}
    stamps = np.array([m.stamp_ns for m in fresh], dtype=np.int64)
    T_true, ok = interpolate_heads(
        np.array([m.stamp_ns for m in truth], dtype=np.int64), np.array([_T(m.T_world_head) for m in truth]), stamps
    )
    T_est = np.array([_T(m.T_world_head) for m, keep in zip(fresh, ok, strict=True) if keep]).reshape(-1, 4, 4)
    T_true, stamps = T_true[ok], stamps[ok]
    err = rotation_error_deg(T_true[:, :3, :3], T_est[:, :3, :3])
    pos = np.linalg.norm(T_est[:, :3, 3] - T_true[:, :3, 3], axis=1)
    yaw = None
    if view_point is not None and len(err):
        yaw = yaw_to_camera_deg(T_true, _camera_positions(rec, stamps, view_point))
    return summarize(err, pos, yaw, stale)


def _camera_positions(rec, stamp_ns: np.ndarray, view_point: Callable[[float, float], np.ndarray]) -> np.ndarray:
    """The robot's head camera at each stamp: at the neck's angles of the nearest recorded joint
    state (at rest, pan = tilt = 0, without any)."""
    joints = sorted((s.msg for s in rec.joints), key=lambda m: m.stamp_ns)
    if not joints:
        return np.broadcast_to(np.asarray(view_point(0.0, 0.0), dtype=float), (len(stamp_ns), 3))
    js = np.array([m.stamp_ns for m in joints], dtype=np.int64)
    k = np.searchsorted(js, stamp_ns).clip(1, len(js) - 1)
    k = np.where(np.abs(js[k - 1] - stamp_ns) <= np.abs(js[k] - stamp_ns), k - 1, k) if len(js) > 1 else k * 0
    cache: dict[int, np.ndarray] = {}
    out = np.empty((len(stamp_ns), 3))
    for i, j in enumerate(k):
        if j not in cache:
            pan, tilt = joints[j].position_rad[:2]
            cache[j] = np.asarray(view_point(float(pan), float(tilt)), dtype=float)
        out[i] = cache[j]
    return out
