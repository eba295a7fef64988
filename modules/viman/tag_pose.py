"""Tag poses from corners: mono IPPE with the two-fold ambiguity resolved, stereo triangulation, and a
least-squares refinement of a rigid pose over the reprojection error in any number of cameras.

Everything works in normalised image coordinates (distortion removed, ``K`` applied), so one code
path serves every camera model; reprojection errors are reported in pixels through ``fx``.
Frames: camera optical (X right, Y down, Z forward); tag frame of the AprilTag libraries (X right,
Y down, Z into the tag).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from shared_attention.scene.calibration import Calibration
from shared_attention.scene.objects import tag_corners_tag
from shared_attention.scene.rigid import degenerate, kabsch
from shared_attention.scene.transforms import invert, make_T, transform_points

#: Take the lower-error IPPE solution without looking at the prior when the other one's error is
#: this many times larger (a clear, unambiguous view).
CLEAR_RATIO = 4.0
#: Errors below this (px) count as equal when comparing the two solutions.
ERROR_FLOOR_PX = 0.05


def normalize(points_px: np.ndarray, cal: Calibration) -> np.ndarray:
    """Pixel coordinates (N, 2) to normalised, undistorted image coordinates (N, 2)."""
    p = np.asarray(points_px, dtype=np.float64).reshape(-1, 1, 2)
    if not cal.has_distortion:
        Kinv = np.linalg.inv(cal.K)
        return p.reshape(-1, 2) @ Kinv[:2, :2].T + Kinv[:2, 2]
    if cal.distortion_model == "equidistant":
        return cv2.fisheye.undistortPoints(p, cal.K, cal.D.reshape(-1, 1)).reshape(-1, 2)
    return cv2.undistortPoints(p, cal.K, cal.D).reshape(-1, 2)


def project_rays(rays: np.ndarray, cal: Calibration) -> np.ndarray:
    """Rays (N, 3) in the camera's optical frame (z > 0) to pixel coordinates (N, 2), distortion applied."""
    p = np.ascontiguousarray(rays, dtype=np.float64).reshape(-1, 1, 3)
    zero = np.zeros(3)
    if cal.distortion_model == "equidistant":
        return cv2.fisheye.projectPoints(p, zero, zero, cal.K, cal.D.reshape(-1, 1))[0].reshape(-1, 2)
    return cv2.projectPoints(p, zero, zero, cal.K, cal.D)[0].reshape(-1, 2)


@dataclass(frozen=True)
class MonoPose:
    """``T_cam_tag`` chosen among IPPE's two solutions, with both reprojection errors (px)."""

    T_cam_tag: np.ndarray
    error_px: float
    T_cam_tag_alt: np.ndarray
    error_alt_px: float
    ambiguous: bool


def _T(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    return make_T(cv2.Rodrigues(np.asarray(rvec, dtype=float))[0], np.asarray(tvec, dtype=float).ravel())


def rotation_angle_rad(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def mono_tag_pose(
    uv_norm: np.ndarray, size_m: float, fx: float, prior_R_cam_tag: np.ndarray | None = None, refine: bool = True
) -> MonoPose:
    """The tag's pose from its 4 corners (normalised, AprilTag 3 order) seen by one camera.

    IPPE gives two poses that both explain the corners (a plane seen nearly face-on flips about
    its centre); each is refined over the reprojection error (IPPE alone is not the minimum:
    that refinement moved the turntable photos' yaw by up to 3 deg). Take the clearly better one;
    when the two are close, the one nearer to ``prior_R_cam_tag`` (the tag's previous orientation
    in this camera frame), so that the choice stays the same from frame to frame; with no prior,
    the lower error. Errors are RMS per corner in pixels (``fx`` converts).
    """
    obj = tag_corners_tag(size_m)
    uv = np.ascontiguousarray(uv_norm, dtype=np.float64).reshape(-1, 2)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj, uv.reshape(-1, 1, 2), np.eye(3), None, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    if n < 1:
        raise ValueError("IPPE found no pose for these corners")
    sols = [(_T(rvecs[i], tvecs[i]), float(np.ravel(errs)[i]) * fx * np.sqrt(2.0)) for i in range(n)]
    sols = [s for s in sols if s[0][2, 3] > 0] or sols
    if refine:
        o = [Observation(np.eye(4), obj, uv, fx)]
        sols = [refine_pose(T, o) for T, _ in sols]
    sols.sort(key=lambda s: s[1])
    (Ta, ea), (Tb, eb) = sols[0], sols[-1]
    if len(sols) == 1 or rotation_angle_rad(Ta[:3, :3], Tb[:3, :3]) < np.radians(0.5):
        return MonoPose(Ta, ea, Tb, eb, False)
    clear = eb > CLEAR_RATIO * max(ea, ERROR_FLOOR_PX)
    if not clear and prior_R_cam_tag is not None:
        if rotation_angle_rad(Tb[:3, :3], prior_R_cam_tag) < rotation_angle_rad(Ta[:3, :3], prior_R_cam_tag):
            (Ta, ea), (Tb, eb) = (Tb, eb), (Ta, ea)
    return MonoPose(Ta, ea, Tb, eb, not clear)


def triangulate(uv_a: np.ndarray, uv_b: np.ndarray, T_a_b: np.ndarray) -> np.ndarray:
    """Points seen at normalised ``uv_a`` in camera a and ``uv_b`` in camera b, in frame a (N, 3)."""
    P_a = np.hstack([np.eye(3), np.zeros((3, 1))])
    P_b = invert(T_a_b)[:3, :]
    X = cv2.triangulatePoints(P_a, P_b, np.asarray(uv_a, float).T, np.asarray(uv_b, float).T)
    return (X[:3] / X[3]).T


def fit_rigid(p_model: np.ndarray, p_measured: np.ndarray) -> np.ndarray:
    """``T`` minimising ``|T @ p_model - p_measured|``; ValueError for (nearly) collinear points."""
    if degenerate(p_model, min_spread_m=1e-4):
        raise ValueError("rigid fit: the model points are (nearly) collinear")
    R, t = kabsch(p_model, p_measured)
    return make_T(R, t)


@dataclass(frozen=True)
class Observation:
    """Points ``p_body`` (N, 3) of a rigid body seen at normalised ``uv`` (N, 2) by a camera whose
    pose in the reference frame is ``T_ref_cam``; ``fx`` converts errors to pixels."""

    T_ref_cam: np.ndarray
    p_body: np.ndarray
    uv: np.ndarray
    fx: float = 1.0


def reprojection_rms_px(T_ref_body: np.ndarray, obs: list[Observation]) -> float:
    res = _residuals_px(T_ref_body, obs)
    return float(np.sqrt(np.mean(res**2) * 2.0)) if res.size else 0.0


def _residuals_px(T_ref_body: np.ndarray, obs: list[Observation]) -> np.ndarray:
    out = []
    for o in obs:
        p_cam = transform_points(invert(o.T_ref_cam) @ T_ref_body, o.p_body)
        z = np.maximum(p_cam[:, 2:3], 1e-6)
        out.append(((p_cam[:, :2] / z) - o.uv).ravel() * o.fx)
    return np.concatenate(out) if out else np.zeros(0)


#: ``refine_pose`` stops once a proposed step would move the pose by less than this (rad and m,
#: 0.1 um and 6e-6 deg): the minimum is reached (3 steps from IPPE or a stereo fit), and the failed
#: steps that would follow only raise the damping (up to 12 evaluations a fit, finding nothing new)
STEP_TOL = 1e-7

#: Index orders of a cross product: (q x a)_i = q_{i+1} a_{i+2} - q_{i+2} a_{i+1}.
_NEXT, _PREV = np.array([1, 2, 0]), np.array([2, 0, 1])


def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    """The rotation matrix of a rotation vector (Rodrigues' formula; no scipy object per call)."""
    theta = float(np.sqrt(w @ w))
    if theta < 1e-12:
        return np.eye(3)
    kx, ky, kz = w / theta
    K = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)


def refine_pose(T_ref_body: np.ndarray, obs: list[Observation], iterations: int = 12) -> tuple[np.ndarray, float]:
    """Refine a rigid pose over the reprojection error in every observation (Levenberg-Marquardt,
    analytic Jacobian, rotation perturbed on the left); returns the pose and the RMS error (px).

    Vectorised over every point of every camera at once: about 15 numpy calls per evaluation,
    whatever the number of points (the fit of 6 tags per stereo pair is call-bound, not flop-bound).
    """
    p_body = np.concatenate([o.p_body for o in obs])
    uv = np.concatenate([o.uv for o in obs])
    fx = np.concatenate([np.full(len(o.p_body), float(o.fx)) for o in obs])
    T_cam_ref = np.concatenate([np.repeat(invert(o.T_ref_cam)[None], len(o.p_body), 0) for o in obs])
    Rc, tc = T_cam_ref[:, :3, :3], T_cam_ref[:, :3, 3]
    n = len(p_body)
    Jp = np.zeros((n, 2, 3))

    def evaluate(R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = p_body @ R.T  # rotated body points, (N, 3)
        p_cam = (Rc @ (q + t)[:, :, None])[:, :, 0] + tc
        z = np.maximum(p_cam[:, 2], 1e-6)
        fz = fx / z
        res = (p_cam[:, :2] * fz[:, None] - uv * fx[:, None]).ravel()
        Jp[:, 0, 0] = Jp[:, 1, 1] = fz
        Jp[:, :, 2] = -p_cam[:, :2] * (fz / z)[:, None]
        JR = Jp @ Rc  # d res / d p_ref, (N, 2, 3)
        # d p_ref / d omega = -[q]x, so each row a of JR gives a @ -[q]x = q x a
        qa, qb = q[:, None, _NEXT], q[:, None, _PREV]
        J = np.concatenate([qa * JR[:, :, _PREV] - qb * JR[:, :, _NEXT], JR], axis=2)
        return res, J.reshape(-1, 6)

    R, t = T_ref_body[:3, :3].copy(), T_ref_body[:3, 3].copy()
    res, J = evaluate(R, t)
    cost, lam = float(res @ res), 1e-3
    for _ in range(iterations):
        H, g = J.T @ J, J.T @ res
        step = -np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-9), g)
        if float(np.max(np.abs(step))) < STEP_TOL:
            break
        R_new = _rotvec_matrix(step[:3]) @ R
        t_new = t + step[3:]
        res_new, J_new = evaluate(R_new, t_new)
        cost_new = float(res_new @ res_new)
        if cost_new < cost:
            R, t, res, J, lam = R_new, t_new, res_new, J_new, max(lam / 10.0, 1e-7)
            done = cost - cost_new < 1e-10 * max(cost, 1e-12) or float(step @ step) < 1e-20
            cost = cost_new
            if done:
                break
        else:
            lam *= 10.0
            if lam > 1e6:
                break
    rms = float(np.sqrt(cost / max(n, 1)))
    return make_T(R, t), rms


def stereo_tag_pose(
    uv_left: np.ndarray,
    uv_right: np.ndarray,
    T_left_right: np.ndarray,
    size_m: float,
    fx_left: float = 1.0,
    fx_right: float = 1.0,
    refine: bool = True,
) -> tuple[np.ndarray, float]:
    """``T_left_tag`` from the 4 corners seen by both cameras: triangulated corners fitted rigidly,
    then (``refine``) refined over the reprojection error in both images. Returns the pose and RMS
    error (px). Unrefined, it is a starting point for a fit over more corners (an object's tags),
    which refines it anyway."""
    p_left = triangulate(uv_left, uv_right, T_left_right)
    if np.any(p_left[:, 2] <= 0):
        raise ValueError("triangulated corners behind the camera (left and right detections disagree)")
    obj = tag_corners_tag(size_m)
    T0 = fit_rigid(obj, p_left)
    obs = [Observation(np.eye(4), obj, uv_left, fx_left), Observation(T_left_right, obj, uv_right, fx_right)]
    return refine_pose(T0, obs) if refine else (T0, reprojection_rms_px(T0, obs))
