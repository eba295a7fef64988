"""Per-person head tracking: identify the cap's markers, fit the head pose, filter it.

``PersonTracker.step`` is the codel the component calls for every marker frame. It never raises on
bad input (NaN or infinite points, empty frames, duplicated or stray markers, wrong shapes): such
points are ignored and the frame counts as one with fewer markers.

- 3 or more markers identified: least-squares fit with outlier rejection, then the filter.
- fewer than 3: the last pose is kept, ``stale`` is set and ``age_s`` says how old it is.
- the set of markers used changes (one drops out or comes back): a fit on a subset differs from the
  fit on all markers by the cap model's error on that subset, a step in the pose. Frames that see
  every marker teach where the markers really sit (the layout: the first such frame, then an
  average), kept aligned with the model by a Kabsch fit so that the head frame stays the model's;
  every fit is onto that layout, so a subset gives what the full set would have: the pose does not
  jump whichever markers drop out, and the correction adds no motion noise (it is never integrated).
- between frames the cap is predicted from the last fit and a velocity averaged over time, not over
  frames (``velocity_tau_s``): a source that delivers late and then in bursts (frames 1 ms apart,
  then a 35 ms gap) must not turn marker noise into a metre per second and mislead the prediction.
  A prediction that finds fewer than all the cap's markers is checked against the distances search
  near the last pose: a wrong 3-marker labelling can fit within ``max_rms_m``, the right 4 cannot lose.
  The search runs only where a free point lies near a missing marker's predicted place
  (``recheck_m``) at the cap's distances from the markers found: a marker that dropped out leaves
  none (or a stray, seldom at those distances), and most 3-marker frames are that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shared_attention.modules.mocap_client.cap_model import CapModel
from shared_attention.modules.mocap_client.float_fit import (
    Mat3,
    Vec3,
    kabsch_floats,
    nearest,
    pose_matrix,
    transform,
)
from shared_attention.modules.mocap_client.identify import MAX_SEARCH_POINTS, by_distances, by_labels, by_prediction
from shared_attention.modules.mocap_client.pose_filter import OneEuroPose, rot_log
from shared_attention.modules.mocap_client.rigid_fit import FitResult, fit_rigid
from shared_attention.scene.rigid import degenerate, kabsch, kabsch_many

#: the learnt layout is aligned with the cap model again every this many full frames
ALIGN_LAYOUT_EVERY = 16
#: a cloud of up to this many points is read as floats at once for the fits (a lab's larger cloud:
#: only the points near a predicted marker)
POINTS_AS_FLOATS_MAX = 64


@dataclass
class TrackerConfig:
    tol_m: float = 0.008  # inter-marker distance tolerance of identification
    gate_m: float = 0.025  # how far a marker may be from its predicted place
    recheck_m: float = 0.075  # a 3-marker prediction is searched again when a free point is this near a missing one
    outlier_m: float = 0.010  # residual above which a marker is rejected (when > 3 remain)
    max_rms_m: float = 0.006  # a fit worse than this is refused (a stray taken for a marker)
    layout_rate: float = 0.05  # learning rate of the cap's layout as observed (frames with every marker)
    reacquire_s: float = 0.5  # after this long without a fit, identify from distances again
    max_nodes: int = 20000  # identification search budget per frame
    max_turn_rad_s: float = 15.0  # a re-identification further than this from the last pose is refused
    max_speed_m_s: float = 3.0
    velocity_tau_s: float = 0.023  # the cap velocity's averaging time (0.3 of a new 120 Hz frame)
    ambiguity_ratio: float = 1.5  # acquisition refused when the runner-up fits within this rms ratio (of >= 0.3 mm)
    acquire_min_markers: int = 4  # markers needed to identify with no recent pose (caps of 3: all 3)
    acquire_every_s: float = 0.02  # a lost person's full-cloud search runs at most this often
    min_cutoff_hz: float = 2.0
    beta_rot: float = 15.0
    beta_pos: float = 40.0


class TrackOutput:
    """What one frame gives for one person: the head pose (filtered) and its quality.

    ``T_world_head`` (4, 4), ``gaze_origin_m`` (3,), ``gaze_dir`` (3,), ``assignment`` (N,) point
    index / -1, ``residuals_mm`` (N,) NaN where not used, ``T_fit`` (the raw least-squares pose of the
    frame, or None), ``reason`` (why the pose is stale, "" when it is not: lost, ambiguous, no fit).
    A fitted frame's output is made of floats (``rows``: the pose's rotation rows and position, the
    gaze as tuples, the residuals as a list) and its arrays are made when first read: the frame's
    head pose message reads the floats (``pose_rows``, ``gaze_floats``), no array between.
    """

    __slots__ = (
        "person",
        "stamp_ns",
        "rms_mm",
        "markers_used",
        "stale",
        "age_s",
        "reason",
        "_T",
        "_rows",
        "_eyes",
        "_gaze",
        "_assignment",
        "_residuals",
        "_T_fit",
        "_fit",
    )

    def __init__(
        self,
        person: str,
        stamp_ns: int,
        T_world_head: np.ndarray | None,
        gaze_origin_m,
        gaze_dir,
        rms_mm: float,
        markers_used: int,
        stale: bool,
        age_s: float,
        assignment=None,
        residuals_mm=None,
        T_fit: np.ndarray | None = None,
        reason: str = "",
        rows: tuple[Mat3, Vec3] | None = None,
        fit: FitResult | None = None,
    ):
        if T_world_head is None and rows is None:
            raise ValueError("a track output needs T_world_head or its rows")
        self.person, self.stamp_ns, self.rms_mm, self.markers_used = person, stamp_ns, rms_mm, markers_used
        self.stale, self.age_s, self.reason = stale, age_s, reason
        self._T, self._rows = T_world_head, rows
        self._eyes, self._gaze = gaze_origin_m, gaze_dir  # arrays, or tuples of floats
        self._assignment = np.zeros(0, dtype=int) if assignment is None else assignment
        self._residuals = np.zeros(0) if residuals_mm is None else residuals_mm
        self._T_fit, self._fit = T_fit, fit  # the raw pose, or the fit it is made from when read

    def __repr__(self) -> str:
        return (
            f"TrackOutput({self.person!r}, stamp_ns={self.stamp_ns}, markers_used={self.markers_used}, "
            f"stale={self.stale}, rms_mm={self.rms_mm:.3f}, reason={self.reason!r})"
        )

    @property
    def T_world_head(self) -> np.ndarray:
        if self._T is None:
            self._T = pose_matrix(*self._rows)
        return self._T

    @property
    def pose_rows(self) -> tuple[Mat3, Vec3]:
        """``T_world_head`` as floats: rotation rows and position (m)."""
        if self._rows is None:
            (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z) = np.asarray(self._T, dtype=float)[:3].tolist()
            self._rows = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (x, y, z)
        return self._rows

    @property
    def gaze_origin_m(self) -> np.ndarray:
        if not isinstance(self._eyes, np.ndarray):
            self._eyes = np.array(self._eyes, dtype=float)
        return self._eyes

    @property
    def gaze_dir(self) -> np.ndarray:
        if not isinstance(self._gaze, np.ndarray):
            self._gaze = np.array(self._gaze, dtype=float)
        return self._gaze

    @property
    def gaze_floats(self) -> tuple[Vec3, Vec3]:
        """``gaze_origin_m`` and ``gaze_dir`` as tuples of floats."""
        eyes, gaze = self._eyes, self._gaze
        if not isinstance(eyes, tuple):
            eyes = tuple(np.asarray(eyes, dtype=float).tolist())
        if not isinstance(gaze, tuple):
            gaze = tuple(np.asarray(gaze, dtype=float).tolist())
        return eyes, gaze

    @property
    def assignment(self) -> np.ndarray:
        if not isinstance(self._assignment, np.ndarray):
            self._assignment = np.array(self._assignment, dtype=int)
        return self._assignment

    @property
    def residuals_mm(self) -> np.ndarray:
        if not isinstance(self._residuals, np.ndarray):
            self._residuals = np.array(self._residuals, dtype=float)
        return self._residuals

    @property
    def T_fit(self) -> np.ndarray | None:
        if self._T_fit is None and self._fit is not None:
            self._T_fit = self._fit.T
        return self._T_fit


def clean_points(points) -> tuple[np.ndarray, np.ndarray]:
    """``(points (M, 3) float, valid (M,) bool)`` from anything; malformed input gives no points."""
    p, valid, _ = _clean(points)
    return p, valid


def _sound_floats(points) -> list[Vec3] | None:
    """``points`` itself when it is a list of (x, y, z) tuples of floats, each within 1e6 m (as
    ``clean_points`` wants them); else None (NaN, an infinity or another shape: ``clean_points``)."""
    if type(points) is not list:
        return None
    for q in points:
        if type(q) is not tuple or len(q) != 3:
            return None
        x, y, z = q
        if not (-1e6 < x < 1e6 and -1e6 < y < 1e6 and -1e6 < z < 1e6 and type(x) is type(y) is type(z) is float):
            return None
    return points


def _clean(points) -> tuple[np.ndarray, np.ndarray, bool]:
    """``clean_points`` and whether every point is valid (the common case, told apart for free)."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        return np.zeros((0, 3)), np.zeros(0, dtype=bool), True
    if p.size == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool), True
    if p.ndim != 2 or p.shape[1] != 3:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool), True
    if np.abs(p).max() < 1e6:  # False for NaN and infinities too: the common case, every point sound
        return p, np.ones(len(p), dtype=bool), True
    valid = np.all(np.abs(p) < 1e6, axis=1)
    return np.where(valid[:, None], p, 0.0), valid, False


class PersonTracker:
    """Identification, fit and filter for one person's cap."""

    def __init__(self, cap: CapModel, config: TrackerConfig | None = None):
        self.cap = cap
        self.config = config or TrackerConfig()
        c = self.config
        self.filter = OneEuroPose(c.min_cutoff_hz, c.beta_rot, c.beta_pos)
        self._dist = cap.distances()
        self._pair_dist_m = self._dist[np.triu_indices(cap.n, 1)]  # every inter-marker distance
        self._cap_radius = float(np.max(np.linalg.norm(cap.p_head_markers, axis=1)))
        self._p_head_eyes: Vec3 = tuple(np.asarray(cap.p_head_eyes, dtype=float).tolist())
        self.reset()

    def reset(self) -> None:
        self._last_fit: FitResult | None = None
        self._last_fit_ns: int | None = None
        self._last_stamp_ns: int | None = None
        self._subset_ok: dict[frozenset[int], bool] = {}  # subset -> fixes a pose (3+, not collinear)
        self._bits_ok: dict[int, bool] = {}  # _subset_ok by bit mask
        self.p_head_fit = self.cap.p_head_markers  # (N, 3) the layout every fit uses (a copy)
        self.layout_version = 0  # counts the changes of p_head_fit
        self._vel: Vec3 = (0.0, 0.0, 0.0)  # the cap's velocity, m/s (world)
        self._out: TrackOutput | None = None
        self.filter.T = None
        self.frames = 0
        self.searches = 0
        self._why = ""
        self._last_search_ns: int | None = None
        self.refused = 0  # searches refused: more than MAX_SEARCH_POINTS points

    @property
    def p_head_fit(self) -> np.ndarray:
        """The layout every fit uses (N, 3) in the head frame (m): kept as floats (``_layout``), the
        array made when read (a frame the prediction poses never reads it)."""
        if self._p_head_fit is None:
            self._p_head_fit = np.array(self._layout, dtype=float)
        return self._p_head_fit

    @p_head_fit.setter
    def p_head_fit(self, layout: np.ndarray) -> None:
        self._p_head_fit = np.array(layout, dtype=float)
        self._layout: list[Vec3] = [tuple(q) for q in self._p_head_fit.tolist()]

    def recent(self, stamp_ns: int) -> bool:
        """Whether a pose was fitted within ``reacquire_s`` (the tracker follows by prediction)."""
        return self._last_fit_ns is not None and (stamp_ns - self._last_fit_ns) * 1e-9 < self.config.reacquire_s

    @property
    def last(self) -> TrackOutput | None:
        return self._out

    def predicted_pose(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        """``(R, t)`` where the last fit and the cap's velocity put the head at ``stamp_ns``; None
        without a recent fit."""
        pose = self._predicted(stamp_ns)
        return None if pose is None else (self._last_fit.T[:3, :3], np.array(pose[1]))

    def _predicted(self, stamp_ns: int) -> tuple[Mat3, Vec3] | None:
        """``predicted_pose`` on floats: the rotation as rows and the position."""
        if self._last_fit is None or not self.recent(stamp_ns):
            return None
        R, (x, y, z) = self._last_fit.pose_rows()
        dt = min(0.05, max(0.0, (stamp_ns - (self._last_stamp_ns or stamp_ns)) * 1e-9))
        vx, vy, vz = self._vel
        return R, (x + vx * dt, y + vy * dt, z + vz * dt)

    def predicted_markers(self, stamp_ns: int) -> np.ndarray | None:
        """Where ``predicted_pose`` puts the cap's markers (N, 3); None without a recent fit."""
        pose = self.predicted_pose(stamp_ns)
        return None if pose is None else self.p_head_fit @ pose[0].T + pose[1]

    # --- identification ---------------------------------------------------------------------------

    def _identify(
        self, p: np.ndarray, valid: np.ndarray, labels: list[str] | None, stamp_ns: int, claimed: np.ndarray
    ) -> tuple[np.ndarray, FitResult | None]:
        cap, c = self.cap, self.config
        usable = valid & ~claimed
        self._why = ""
        n_usable = np.count_nonzero(usable)
        if n_usable < 3:
            self._why = f"lost: {n_usable} unclaimed points, a pose needs 3 markers"
            return np.full(cap.n, -1, dtype=int), None
        if labels is not None and len(labels) == len(p):
            assign = by_labels(cap.labels, labels, usable)
            if np.count_nonzero(assign >= 0) >= 3 or any(lab in cap.labels for lab in labels):
                return assign, self._fit(assign, p)
        every = n_usable == len(p)  # one person alone on a clean cloud: the points are the candidates
        cand = np.arange(len(p)) if every else np.flatnonzero(usable)
        pts = p if every else p[cand]
        predicted = None
        recent = self._last_fit_ns is not None and (stamp_ns - self._last_fit_ns) * 1e-9 < c.reacquire_s
        if recent and self._last_fit is not None and len(pts) > 0:
            pred = self.predicted_markers(stamp_ns)
            local = by_prediction(pred, pts, c.gate_m)
            assign = local if every else np.where(local >= 0, cand[np.maximum(local, 0)], -1)
            fit = self._fit(assign, p)
            if fit is not None and len(fit.used) >= min(c.acquire_min_markers, cap.n):
                return assign, fit  # as many markers as an acquisition needs: as trustworthy as one
            predicted = (assign, fit) if fit is not None else None  # 3 markers: weighed against the search
            if predicted is not None and not self._could_be_missing(pred, pts, local):
                return predicted  # no free point near a missing marker's place: nothing a search could add
            found = np.count_nonzero(local >= 0)
            if predicted is None and 0 < found < 3:  # the cap is where predicted, too few markers: no search
                self._why = f"lost: {found} markers where predicted, a pose needs 3"
                return assign, None
            # a re-identification must be plausible (_plausible): only points that close can be the cap
            since = max(0.0, (stamp_ns - self._last_fit_ns) * 1e-9)
            reach = self._cap_radius + 0.05 + c.max_speed_m_s * since
            near = np.linalg.norm(pts - self._last_fit.T[:3, 3], axis=1) <= reach
            cand, pts = cand[near], pts[near]
        elif (
            not recent
            and self._last_search_ns is not None
            and 0 <= stamp_ns - self._last_search_ns < c.acquire_every_s * 1e9
        ):
            self._why = "lost: waiting to search again"
            return np.full(cap.n, -1, dtype=int), None
        if not recent:
            self._last_search_ns = stamp_ns
        self.searches += 1
        if len(pts) > MAX_SEARCH_POINTS:
            if predicted is not None:
                return predicted
            self.refused += 1
            self._why = f"lost: {len(pts)} points, more than {MAX_SEARCH_POINTS} to search by distances"
            return np.full(cap.n, -1, dtype=int), None
        fits: list[tuple[np.ndarray, FitResult]] = [predicted] if predicted is not None else []
        labellings = by_distances(self._dist, pts, c.tol_m, c.max_nodes)
        assigns = [np.where(local >= 0, cand[np.maximum(local, 0)], -1) for local in labellings]
        for assign, fit in zip(assigns, self._fit_many(assigns, p), strict=True):
            if fit is None or fit.rms_m > c.max_rms_m:
                continue
            if recent and not self._plausible(fit.T, stamp_ns):
                continue
            if not recent and len(fit.used) < min(c.acquire_min_markers, cap.n):
                continue  # 3 markers of a 5-marker cap can match a near-congruent wrong triangle
            fits.append((assign, fit))
        none = (np.full(cap.n, -1, dtype=int), None)
        if not fits:
            self._why = (
                f"lost: no {min(c.acquire_min_markers, cap.n)} points match the cap's distances"
                if not recent
                else "lost: no points match the cap's distances near the last pose"
            )
            return none
        fits.sort(key=lambda af: (-len(af[1].used), af[1].rms_m))
        best = fits[0]
        if not recent:
            for _, other in fits[1:]:
                if len(other.used) < len(best[1].used) or other.rms_m >= c.ambiguity_ratio * max(best[1].rms_m, 3e-4):
                    break
                if np.linalg.norm(rot_log(best[1].T[:3, :3].T @ other.T[:3, :3])) > 0.1:
                    self._why = (
                        f"ambiguous: two labellings fit within {c.ambiguity_ratio:g}x rms "
                        f"({best[1].rms_m * 1000:.1f} and {other.rms_m * 1000:.1f} mm)"
                    )
                    return none  # two labellings fit about as well: wait for a frame that tells them apart
        return best

    def _could_be_missing(self, predicted: np.ndarray, pts: np.ndarray, local: np.ndarray) -> bool:
        """``_cap_point_near`` for a prediction's labelling ``local`` (N,) of ``pts``."""
        found = local[local >= 0]
        free = np.ones(len(pts), dtype=bool)
        free[found] = False
        return self._cap_point_near(predicted[local < 0], pts[free], pts[found])

    def _cap_point_near(self, p_missing: np.ndarray, p_free: np.ndarray, p_found: np.ndarray) -> bool:
        """Whether a point that the prediction left free lies within ``recheck_m`` of the predicted
        place of a marker it did not find, at one of the cap's inter-marker distances (within
        ``tol_m``) from every marker it found: a wrong labelling (a prediction off by centimetres
        after a gap) leaves the cap's own markers there, a marker that dropped out leaves nothing
        or a stray, which seldom sits at the cap's distances from all the others."""
        if not len(p_missing) or not len(p_free):
            return False
        g = p_missing[:, None, :] - p_free[None, :, :]
        near = (np.einsum("mfi,mfi->mf", g, g) < self.config.recheck_m**2).any(axis=0)
        if not near.any():
            return False
        e = p_free[near][:, None, :] - p_found[None, :, :]
        d = np.sqrt(np.einsum("fji,fji->fj", e, e))
        return bool((np.abs(d[:, :, None] - self._pair_dist_m) < self.config.tol_m).any(axis=2).all(axis=1).any())

    def _plausible(self, T: np.ndarray, stamp_ns: int) -> bool:
        """A head cannot turn or move further than ``max_rate`` allows since the last fit."""
        c = self.config
        dt = max(0.0, (stamp_ns - (self._last_fit_ns or stamp_ns)) * 1e-9)
        R_last, p_last = self._last_fit.T[:3, :3], self._last_fit.T[:3, 3]
        turn = float(np.linalg.norm(rot_log(R_last.T @ T[:3, :3])))
        move = float(np.linalg.norm(T[:3, 3] - p_last))
        return turn <= 0.2 + c.max_turn_rad_s * dt and move <= 0.05 + c.max_speed_m_s * dt

    def _fit_many(self, assigns: list[np.ndarray], p: np.ndarray) -> list[FitResult | None]:
        """``_fit`` of each assignment: those with no marker to reject fitted together (one batched
        Kabsch), the others one by one (``fit_rigid``'s outlier rejection)."""
        out: list[FitResult | None] = [None] * len(assigns)
        if not assigns:
            return out
        seen = np.stack(assigns) >= 0
        bits = seen @ (1 << np.arange(self.cap.n))
        ok = [k for k in range(len(assigns)) if seen[k].sum() >= 3 and self._usable_bits(int(bits[k]))]
        if not ok:
            return out
        w = seen[ok].astype(float)
        b = np.zeros((len(ok), self.cap.n, 3))
        b[seen[ok]] = p[np.stack(assigns)[ok][seen[ok]]]
        a = np.broadcast_to(self.p_head_fit, b.shape)
        R, t, res = _fit_batch(a, b, w)
        c = self.config
        for s, k in enumerate(ok):
            if res[s].max() > c.outlier_m:
                out[k] = self._fit(assigns[k], p)  # a marker to reject
                continue
            used = np.flatnonzero(seen[k])
            fit = _fit_result(R[s], t[s], used, res[s, used])
            out[k] = fit if fit.rms_m <= c.max_rms_m else None
        return out

    def _fit(self, assign: np.ndarray, p: np.ndarray) -> FitResult | None:
        idx = np.flatnonzero(assign >= 0)
        if len(idx) < 3:
            return None
        fit = fit_rigid(self.p_head_fit, p[assign[idx]], idx, self.config.outlier_m, fixes_pose=self._fixes_pose)
        if fit is None or fit.rms_m > self.config.max_rms_m:
            return None
        return fit

    # --- the codel ----------------------------------------------------------------------------------

    def step(
        self,
        stamp_ns: int,
        points,
        labels: list[str] | None = None,
        claimed: np.ndarray | None = None,
        cleaned: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> TrackOutput | None:
        """One marker frame (world positions, m). None until the first pose has ever been fitted.
        ``cleaned``: ``clean_points(points)`` when the caller has it (MultiTracker: once a frame)."""
        p, valid = cleaned if cleaned is not None else clean_points(points)
        if claimed is None or len(claimed) != len(p):
            claimed = np.zeros(len(p), dtype=bool)
        stamp_ns, assign, fit = self.identify(stamp_ns, p, valid, labels, claimed)
        if fit is None:
            return self.lost(stamp_ns, assign)
        return _update_many([(self, assign, fit)], stamp_ns, p)[0]

    def identify(
        self, stamp_ns, p: np.ndarray, valid: np.ndarray, labels: list[str] | None, claimed: np.ndarray
    ) -> tuple[int, np.ndarray, FitResult | None]:
        """The first half of ``step``: the frame's stamp (the last one when it is not a number),
        the cap's assignment and its fit (None: no pose this frame, ``lost`` says why)."""
        self.frames += 1
        try:
            stamp_ns = int(stamp_ns)
        except (TypeError, ValueError, OverflowError):
            stamp_ns = self._last_stamp_ns or 0
        assign, fit = self._identify(p, valid, labels, stamp_ns, claimed)
        return stamp_ns, assign, fit

    def lost(self, stamp_ns: int, assign: np.ndarray) -> TrackOutput | None:
        """The second half of ``step`` for a frame with no fit: the last pose, stale, with the reason."""
        out = self._stale(stamp_ns, np.count_nonzero(assign >= 0), assign, self._why or "lost: no fit")
        self._last_stamp_ns = stamp_ns
        return out

    def _stale(self, stamp_ns: int, found: int, assign: np.ndarray, reason: str) -> TrackOutput | None:
        if self._out is None:
            return None
        age = max(0.0, (stamp_ns - (self._last_fit_ns or stamp_ns)) * 1e-9)
        o = self._out
        self._out = TrackOutput(
            self.cap.person,
            stamp_ns,
            o._T,
            o._eyes,
            o._gaze,
            o.rms_mm,
            found,
            True,
            age,
            assign,
            [math.nan] * self.cap.n,
            None,
            reason,
            rows=o._rows,
        )
        return self._out

    def _update(self, stamp_ns: int, p: np.ndarray, assign: np.ndarray, fit: FitResult) -> TrackOutput:
        """The second half of ``step`` for a frame with a fit: the layout learnt from a full frame,
        the cap's velocity, the filter, the output."""
        c = self.config
        last = self._last_fit
        dt = (stamp_ns - self._last_fit_ns) * 1e-9 if self._last_fit_ns is not None else 0.0
        continuing = last is not None and 0.0 < dt < c.reacquire_s
        R, t = fit.pose_rows()
        if fit.n_used == self.cap.n:
            self._learn_layout_rows(R, t, fit.observed_rows if fit.observed_rows is not None else p[assign].tolist())
        if continuing:
            gain = 1.0 - math.exp(-dt / c.velocity_tau_s)  # by time: two frames 1 ms apart weigh little
            (qx, qy, qz), (px, py, pz) = t, last.pose_rows()[1]
            vx, vy, vz = self._vel
            inv_dt = 1.0 / dt
            self._vel = (
                vx + gain * ((qx - px) * inv_dt - vx),
                vy + gain * ((qy - py) * inv_dt - vy),
                vz + gain * ((qz - pz) * inv_dt - vz),
            )
        else:
            self._vel = (0.0, 0.0, 0.0)
        self._last_fit, self._last_fit_ns = fit, stamp_ns
        self.filter.step_rows(R, t, dt if continuing else 0.0)
        self._last_stamp_ns = stamp_ns
        return self._output(stamp_ns, assign, fit)

    def _output(self, stamp_ns: int, assign, fit: FitResult) -> TrackOutput:
        """The output of a fitted frame, the filter's pose (as floats) its pose."""
        res = [math.nan] * self.cap.n
        for i, r in zip(fit.used_list(), fit.residual_list(), strict=True):
            res[i] = r * 1000.0
        rows = self.filter.pose_rows
        ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (tx, ty, tz) = rows
        ex, ey, ez = self._p_head_eyes
        eyes = (
            r00 * ex + r01 * ey + r02 * ez + tx,
            r10 * ex + r11 * ey + r12 * ez + ty,
            r20 * ex + r21 * ey + r22 * ez + tz,
        )
        inv = 1.0 / math.sqrt(r00 * r00 + r10 * r10 + r20 * r20)
        gaze = (r00 * inv, r10 * inv, r20 * inv)
        rms_mm = fit.rms_m * 1000.0
        self._out = TrackOutput(
            self.cap.person,
            stamp_ns,
            None,
            eyes,
            gaze,
            rms_mm,
            fit.n_used,
            False,
            0.0,
            assign,
            res,
            None,
            rows=rows,
            fit=fit,
        )
        return self._out

    def _fixes_pose(self, idx: np.ndarray) -> bool:
        """``_usable_bits`` of the model markers ``idx``."""
        bits = 0
        for i in idx.tolist():
            bits |= 1 << i
        return self._usable_bits(bits)

    def _usable_bits(self, bits: int) -> bool:
        """``_usable_subset`` of the markers whose bits are set in ``bits`` (cached)."""
        ok = self._bits_ok.get(bits)
        if ok is None:
            ok = self._bits_ok[bits] = self._usable_subset(frozenset(i for i in range(self.cap.n) if bits >> i & 1))
        return ok

    def _usable_subset(self, subset: frozenset[int]) -> bool:
        """Whether a subset of the cap's markers fixes a pose (3 or more, not collinear): cached."""
        ok = self._subset_ok.get(subset)
        if ok is None:
            idx = sorted(subset)
            ok = len(idx) >= 3 and not degenerate(self.cap.p_head_markers[idx])
            self._subset_ok[subset] = ok
        return ok

    def _learn_layout(self, T_full: np.ndarray, p_obs: np.ndarray) -> None:
        """Move the layout the fits use toward this full frame's markers in its head frame,
        ``layout_rate`` of the way (the first full frame: all the way), and every
        ``ALIGN_LAYOUT_EVERY`` frames align it with the cap model (Kabsch): the head frame stays
        the model's, it cannot drift with the layout (a blend of aligned layouts stays aligned to
        first order: the drift between two alignments is far below the markers' noise)."""
        (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz) = T_full[:3].tolist()
        R = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
        self._learn_layout_rows(R, (tx, ty, tz), np.asarray(p_obs, dtype=float).tolist())

    def _learn_layout_rows(self, R: Mat3, t: Vec3, p_obs: list[Vec3]) -> None:
        """``_learn_layout`` of a fit given as floats (rotation rows, translation) and its observed
        markers as floats (N, in the cap's order)."""
        ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (tx, ty, tz) = R, t
        p_head = [
            (
                (x - tx) * r00 + (y - ty) * r10 + (z - tz) * r20,
                (x - tx) * r01 + (y - ty) * r11 + (z - tz) * r21,
                (x - tx) * r02 + (y - ty) * r12 + (z - tz) * r22,
            )
            for x, y, z in p_obs
        ]
        if self.layout_version > 0:
            k = self.config.layout_rate
            p_head = [
                (ax + k * (bx - ax), ay + k * (by - ay), az + k * (bz - az))
                for (ax, ay, az), (bx, by, bz) in zip(self._layout, p_head, strict=True)
            ]
        if self.layout_version % ALIGN_LAYOUT_EVERY == 0:
            layout = np.array(p_head)
            R_align, t_align = kabsch(layout, self.cap.p_head_markers)
            self.p_head_fit = layout @ R_align.T + t_align
        else:
            self._layout, self._p_head_fit = p_head, None
        self.layout_version += 1


def _update_many(
    items: list[tuple[PersonTracker, np.ndarray, FitResult]], stamp_ns: int, p: np.ndarray
) -> list[TrackOutput]:
    """Each person's accepted fit of this frame (tracker, assignment, fit) turned into its output
    (``PersonTracker._update``: the persons' filters and layouts are their own)."""
    return [tr._update(stamp_ns, p, assign, fit) for tr, assign, fit in items]


def _fit_batch(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fits of model points ``a`` onto observed ``b`` (S, N, 3), weights ``w`` (S, N) 1 or 0: ``R``
    (S, 3, 3), ``t`` (S, 3) and each point's residual (S, N), 0 where not used."""
    R, t = kabsch_many(a, b, w)
    e = a @ np.transpose(R, (0, 2, 1)) + t[:, None] - b
    return R, t, np.sqrt(np.einsum("sni,sni->sn", e, e)) * w


_NONE_REJECTED = np.zeros(0, dtype=int)


def _fit_result(R: np.ndarray, t: np.ndarray, used: np.ndarray, residuals_m: np.ndarray) -> FitResult:
    """One fit of a batch, with nothing rejected."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return FitResult(T, used, residuals_m, _NONE_REJECTED)


class MultiTracker:
    """One tracker per person over one unlabelled cloud; a marker belongs to one person at most.

    Every person followed by prediction (a recent pose) is predicted, identified and fitted at once
    (one nearest-point table, each fit on Python floats: float_fit.py) when that is unambiguous: no
    point within two predicted markers' gates, no outlier, and, for a person with only 3 markers found, no free point
    near a missing one's place. Those persons take their markers first. The others then go one by
    one through ``PersonTracker.step`` on the points nobody claimed: followed persons first (each
    within its gate of its own predicted cap, so heads 0.3 m apart never trade markers), then the
    persons being (re)acquired. A person whose fit fails is reported stale with the reason. The cost
    is linear in the persons and in the cloud.
    """

    def __init__(self, caps: list[CapModel], config: TrackerConfig | None = None):
        self.trackers = {c.person: PersonTracker(c, config) for c in caps}
        self.batched = 0  # person-frames posed by the prediction alone (the rest: one by one)
        self._trackers = list(self.trackers.values())
        self._gate2_max = max((tr.config.gate_m**2 for tr in self._trackers), default=0.0)

    def step(self, stamp_ns: int, points, labels: list[str] | None = None) -> list[TrackOutput]:
        """One frame's outputs, in the persons' order. ``points``: (M, 3) world m, anything array-like;
        a list of (x, y, z) tuples of floats (a decoded ``MarkerFrame``) is read as it is while every
        point is sound: a frame whose every person the prediction poses makes no array."""
        floats = _sound_floats(points)
        if floats is None:
            p, valid, every = _clean(points)
        else:
            p, valid, every = None, None, True
        outs: dict[str, TrackOutput] = {}
        try:
            now = int(stamp_ns)
        except (TypeError, ValueError, OverflowError):
            now = None
        items: list[tuple[PersonTracker, np.ndarray, FitResult]] = []  # fitted this frame, updated at once
        if now is not None and labels is None:
            predicted = self._predicted_fits(now, p, valid, every, floats)
            for name, (assign, fit) in predicted.items():
                tr = self.trackers[name]
                tr.frames += 1
                if fit is None:  # its cap where predicted, too few of its markers: what identify finds
                    tr._why = f"lost: {sum(m >= 0 for m in assign)} markers where predicted, a pose needs 3"
                    if (out := tr.lost(now, np.array(assign, dtype=int))) is not None:
                        outs[name] = out
                    continue
                items.append((tr, assign, fit))
            self.batched += len(items)
            if len(predicted) == len(self._trackers) and len(items) == len(predicted):  # every person posed
                return [tr._update(now, p, assign, fit) for tr, assign, fit in items]
            items = [(tr, np.array(assign, dtype=int), fit) for tr, assign, fit in items]
        if p is None:
            p, valid, every = _clean(floats)
        done = {tr.cap.person for tr, _, _ in items} | set(outs)
        rest = [tr for name, tr in self.trackers.items() if name not in done]
        claimed = np.zeros(len(p), dtype=bool)
        for _, assign, _ in items if rest else ():  # the predicted persons' markers are theirs
            claimed[assign[assign >= 0]] = True
        t = now or 0
        for tr in [tr for tr in rest if tr.recent(t)] + [tr for tr in rest if not tr.recent(t)]:
            stamp, assign, fit = tr.identify(stamp_ns, p, valid, labels, claimed)
            if fit is not None and stamp == now:
                items.append((tr, assign, fit))
            else:
                out = tr.lost(stamp, assign) if fit is None else _update_many([(tr, assign, fit)], stamp, p)[0]
                if out is not None:
                    outs[tr.cap.person] = out
            if fit is not None:
                a = assign[assign >= 0]
                claimed[a[a < len(claimed)]] = True
        for out in _update_many(items, now, p) if items else []:
            outs[out.person] = out
        return [outs[name] for name in self.trackers if name in outs]

    def _predicted_fits(
        self,
        now: int,
        p: np.ndarray | None,
        valid: np.ndarray | None,
        every: bool | None = None,
        floats: list[Vec3] | None = None,
    ) -> dict[str, tuple[list[int], FitResult | None]]:
        """The persons whose prediction alone identifies their cap, each with its assignment (point
        index per marker, -1: not found) and fit, and those whose cap it finds with 1 or 2 markers
        (fit None, lost): what ``PersonTracker.step`` would find for them, on Python floats
        (float_fit.py). ``floats``: the cloud as floats, every point sound (then ``p`` may be None)."""
        followed = []  # (tracker, its layout, its predicted markers)
        for tr in self._trackers:
            pose = tr._predicted(now)
            if pose is not None:
                layout = tr._layout
                followed.append((tr, layout, transform(pose[0], pose[1], layout)))
        if not followed:
            return {}
        if floats is not None:
            every, cand, P = True, None, None
            n_points = len(floats)
        else:
            if every is None:
                every = bool(valid.all())
            cand = None if every else np.flatnonzero(valid)  # (only the valid points are candidates)
            P = p if cand is None else p[cand]
            n_points = len(P)
        if n_points < 3:
            return {}
        rows = [q for _, _, pred in followed for q in pred]
        near, dist2 = nearest(rows, floats if floats is not None else P)
        if floats is not None:
            pts = floats
        elif len(P) <= POINTS_AS_FLOATS_MAX:
            pts = P.tolist()
        else:  # a lab's cloud: only the points a cap takes as floats
            pts = dict.fromkeys(m for m, d2 in zip(near, dist2, strict=True) if d2 < self._gate2_max)
            pts = {m: P[m].tolist() for m in pts}
        taken: set[int] = set()
        locals_, j = [], 0
        for tr, _, pred in followed:
            gate2 = tr.config.gate_m**2
            local = []
            for _ in pred:
                hit = dist2[j] < gate2
                if hit and near[j] in taken:
                    return {}  # a point within two predicted markers' gates: one by one, closest pairs first
                if hit:
                    taken.add(near[j])
                local.append(near[j] if hit else -1)
                j += 1
            locals_.append(local)
        out: dict[str, tuple[list[int], FitResult | None]] = {}
        fits = []  # (tracker, layout, predicted, local, used, R, t, residuals, sure)
        for (tr, layout, pred), local in zip(followed, locals_, strict=True):
            used = [i for i, m in enumerate(local) if m >= 0]
            if 0 < len(used) < 3:  # seen where predicted: too few
                out[tr.cap.person] = (self._assign(local, cand, every), None)
                continue
            bits = 0
            for i in used:
                bits |= 1 << i
            if not used or not tr._usable_bits(bits):
                continue
            observed = [pts[local[i]] for i in used]
            R, t, res = kabsch_floats([layout[i] for i in used], observed)
            c = tr.config
            if max(res) > c.outlier_m or math.sqrt(sum(r * r for r in res) / len(res)) > c.max_rms_m:
                continue
            sure = len(used) >= min(c.acquire_min_markers, tr.cap.n)
            fits.append((tr, pred, local, used, R, t, res, sure, observed))
        # a person found with fewer markers than an acquisition needs is searched for (one by one)
        # when a point no confident person took lies near a missing marker's predicted place
        sure_taken = {local[i] for _, _, local, used, _, _, _, sure, _ in fits if sure for i in used}
        for tr, pred, local, used, R, t, res, sure, observed in fits:
            if not sure:
                if P is None:
                    P = np.array(floats, dtype=float)
                found = [local[i] for i in used]
                free = np.ones(len(P), dtype=bool)
                free[list(sure_taken)] = False
                free[found] = False
                missing = [q for q, m in zip(pred, local, strict=True) if m < 0]
                if tr._cap_point_near(np.array(missing).reshape(-1, 3), P[free], P[found]):
                    continue
            out[tr.cap.person] = (
                self._assign(local, cand, every),
                FitResult(None, used, res, _NONE_REJECTED, (R, t), observed),
            )
        return out

    @staticmethod
    def _assign(local: list[int], cand: np.ndarray | None, every: bool) -> list[int]:
        """A cap's assignment (point index per marker, -1: not found) from its local labelling."""
        if every:
            return local
        return [int(cand[m]) if m >= 0 else -1 for m in local]
