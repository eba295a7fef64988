"""Look-at: the neck pan and tilt that put a world point at the centre of the robot's image.

Works through the one robot model (``scene.robot.RobotModel``): the aim is a ray fixed in the head
frame, from the optical centre of the chosen view (``"view"``: the midpoint of the stereo pair, or
a camera name) through its image centre pixel ``((w - 1) / 2, (h - 1) / 2)``. Because that ray
does not pass through the joint axes (the cameras sit ahead of and above the tilt axis), the
angles are not ``atan2`` from the neck origin: a closed form for a ray parallel to the head's X
axis gives the first guess, and a few Gauss-Newton steps on the exact model remove what is left
(any mounting, any principal point). A solution outside the joint limits is replaced by the
reachable gaze closest in angle to the target, and reported as clamped.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from shared_attention.scene.robot import CameraModel, NeckLimits, RobotModel
from shared_attention.scene.transforms import invert, transform_points

#: Targets nearer than this to the aim's origin or to a camera are refused (m).
MIN_RANGE_M = 0.12
#: Targets farther than this from the robot are refused as nonsense (m).
MAX_RANGE_M = 100.0


class TargetRejected(ValueError):
    """A look-at target that cannot be used: not finite, inside the head, too close or absurd."""


@dataclass(frozen=True)
class Aim:
    """The aim ray in the head frame: ``origin_head`` (m) and unit ``dir_head``, plus the camera
    whose image centre it goes through (for projection checks)."""

    name: str
    origin_head: np.ndarray
    dir_head: np.ndarray
    camera: CameraModel


def make_aim(robot: RobotModel, view: str = "view") -> Aim:
    """The aim of ``view``: ``"view"`` (the stereo midpoint, a virtual camera with the first
    camera's intrinsics) or one of ``robot.cameras``."""
    if view == "view":
        first = next(iter(robot.cameras.values()))
        cam = CameraModel("view", first.width, first.height, first.K, robot.T_head_view)
    elif view in robot.cameras:
        cam = robot.cameras[view]
    else:
        raise ValueError(f"unknown view {view!r}: 'view' or one of {sorted(robot.cameras)}")
    centre = np.array([(cam.width - 1) / 2.0, (cam.height - 1) / 2.0, 1.0])
    d_cam = np.linalg.solve(cam.K, centre)
    d_head = cam.T_head_camera[:3, :3] @ (d_cam / np.linalg.norm(d_cam))
    return Aim(view, cam.T_head_camera[:3, 3].copy(), d_head, cam)


@dataclass(frozen=True)
class LookAtSolution:
    """Joint angles for a target. ``clamped``: the exact solution is outside the limits (or none
    exists in front), and these are the reachable angles closest in gaze; ``error_rad`` is the
    angle left between the aim and the target there (0 when not clamped); ``reason`` says why."""

    pan_rad: float
    tilt_rad: float
    clamped: bool
    error_rad: float
    reason: str = ""
    exact_pan_rad: float = float("nan")
    exact_tilt_rad: float = float("nan")


def aim_world(robot: RobotModel, aim: Aim, pan_rad: float, tilt_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """The aim ray in the world at these joint angles: (origin, unit direction)."""
    T = robot.T_world_head(pan_rad, tilt_rad)
    return T[:3, :3] @ aim.origin_head + T[:3, 3], T[:3, :3] @ aim.dir_head


def gaze_error_rad(robot: RobotModel, aim: Aim, pan_rad: float, tilt_rad: float, p_world: np.ndarray) -> float:
    """Angle between the aim ray at these joints and the direction from its origin to the point."""
    o, d = aim_world(robot, aim, pan_rad, tilt_rad)
    v = np.asarray(p_world, dtype=float) - o
    if np.linalg.norm(v) < 1e-12:
        return float(np.pi)
    return float(np.arctan2(np.linalg.norm(np.cross(d, v)), d @ v))


class AimRay:
    """The aim ray in the world at given joint angles in plain floats: the chain of
    ``RobotModel.T_world_head`` (base, pan about Z at ``pan_axis_m``, tilt about Y at
    ``tilt_offset_m``) applied to the aim's origin and direction, without 4x4 arrays (a gaze error
    through ``aim_world`` and ``np.cross`` cost ~60 us, a fifth of a control tick's work)."""

    def __init__(self, robot: RobotModel, aim: Aim) -> None:
        self._R = tuple(tuple(row) for row in robot.T_world_base[:3, :3].tolist())
        self._t = tuple(robot.T_world_base[:3, 3].tolist())
        self._pan_axis = tuple(robot.pan_axis_m.tolist())
        self._tilt_offset = tuple(robot.tilt_offset_m.tolist())
        self._origin = tuple(aim.origin_head.tolist())
        self._dir = tuple(aim.dir_head.tolist())

    def ray(self, pan_rad: float, tilt_rad: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(origin, unit direction) of the aim in the world (m), as ``aim_world``."""
        cp, sp, ct, st = math.cos(pan_rad), math.sin(pan_rad), math.cos(tilt_rad), math.sin(tilt_rad)
        (ox, oy, oz), (dx, dy, dz) = self._origin, self._dir
        tx, ty, tz = self._tilt_offset
        ox, oz = ct * ox + st * oz + tx, -st * ox + ct * oz + tz  # tilt about Y, then the tilt joint's origin
        oy += ty
        dx, dz = ct * dx + st * dz, -st * dx + ct * dz
        px, py, pz = self._pan_axis
        ox, oy, oz = cp * ox - sp * oy + px, sp * ox + cp * oy + py, oz + pz  # pan about Z, the pan joint's origin
        dx, dy = cp * dx - sp * dy, sp * dx + cp * dy
        (r0, r1, r2), t = self._R, self._t
        o = (
            r0[0] * ox + r0[1] * oy + r0[2] * oz + t[0],
            r1[0] * ox + r1[1] * oy + r1[2] * oz + t[1],
            r2[0] * ox + r2[1] * oy + r2[2] * oz + t[2],
        )
        d = (
            r0[0] * dx + r0[1] * dy + r0[2] * dz,
            r1[0] * dx + r1[1] * dy + r1[2] * dz,
            r2[0] * dx + r2[1] * dy + r2[2] * dz,
        )
        return o, d

    def gaze_error_rad(self, pan_rad: float, tilt_rad: float, p_world) -> float:
        """``gaze_error_rad`` of a world point (m) at these joints."""
        (ox, oy, oz), (dx, dy, dz) = self.ray(pan_rad, tilt_rad)
        vx, vy, vz = (float(x) for x in p_world)
        vx, vy, vz = vx - ox, vy - oy, vz - oz
        if math.sqrt(vx * vx + vy * vy + vz * vz) < 1e-12:
            return math.pi
        cross = math.sqrt((dy * vz - dz * vy) ** 2 + (dz * vx - dx * vz) ** 2 + (dx * vy - dy * vx) ** 2)
        return math.atan2(cross, dx * vx + dy * vy + dz * vz)


def within_deadband(p_world, aimed_world, origin_world, deadband_rad: float) -> bool:
    """Whether a point (m) is seen from ``origin_world`` within ``deadband_rad`` of the point aimed
    at: the chord between them against the aimed point's range (small angles; plain floats, cheap
    enough for a port handler)."""
    return math.dist(p_world, aimed_world) <= deadband_rad * math.dist(aimed_world, origin_world)


def check_target(robot: RobotModel, aim: Aim, p_world, pan_rad: float, tilt_rad: float) -> np.ndarray:
    """The target as a (3,) array, or ``TargetRejected`` saying what is wrong with it."""
    try:
        p = np.asarray(p_world, dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise TargetRejected(f"target {p_world!r} is not a point: {e}") from None
    if p.shape != (3,):
        raise TargetRejected(f"target must have 3 coordinates, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        raise TargetRejected(f"target {p.tolist()} is not finite")
    T_head = robot.T_world_head(pan_rad, tilt_rad)
    if np.linalg.norm(p - T_head[:3, 3]) > MAX_RANGE_M:
        raise TargetRejected(f"target {p.tolist()} is more than {MAX_RANGE_M:g} m from the robot")
    origins = {aim.name: aim.origin_head} | {n: c.T_head_camera[:3, 3] for n, c in robot.cameras.items()}
    dists = {n: float(np.linalg.norm(p - transform_points(T_head, o))) for n, o in origins.items()}
    name = min(dists, key=dists.__getitem__)
    if dists[name] < MIN_RANGE_M:
        raise TargetRejected(
            f"target {p.tolist()} is {dists[name] * 1000:.0f} mm from the {name} camera "
            f"(less than {MIN_RANGE_M * 1000:.0f} mm)"
        )
    return p


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


def _closed_form(robot: RobotModel, aim: Aim, p_world: np.ndarray) -> tuple[float, float] | None:
    """Exact for an aim ray parallel to the head's X axis; a first guess otherwise.

    In the base frame, with q the target from the pan joint, the aim's lateral offset
    ``d = c_y + o_y`` (camera and tilt-joint offsets along Y) must satisfy
    ``-sin(pan) q_x + cos(pan) q_y = d``; then in the pan frame, with s the target from the tilt
    joint, ``sin(tilt + alpha) |s_xz| = c_z`` where ``alpha = atan2(s_z, s_x)``.
    """
    q = transform_points(invert(robot.T_world_base), p_world) - robot.pan_axis_m
    o = robot.tilt_offset_m
    c = aim.origin_head
    d = c[1] + o[1]
    rho = float(np.hypot(q[0], q[1]))
    if rho <= abs(d) + 1e-9:
        return None
    pan = _wrap(np.arctan2(q[1], q[0]) - np.arcsin(d / rho))
    cp, sp = np.cos(pan), np.sin(pan)
    r = np.array([cp * q[0] + sp * q[1], -sp * q[0] + cp * q[1], q[2]])
    s = r - o
    sigma = float(np.hypot(s[0], s[2]))
    if sigma <= abs(c[2]) + 1e-9:
        return None
    # positive tilt pitches down: head z after tilt is sin(tilt) s_x + cos(tilt) s_z
    tilt = _wrap(np.arcsin(c[2] / sigma) - np.arctan2(s[2], s[0]))
    return pan, tilt


def _residual(robot: RobotModel, aim: Aim, p_world: np.ndarray, x: np.ndarray) -> np.ndarray | None:
    """Where the target lies off the aim ray, as two tangent-plane components (rad-like)."""
    o, d = aim_world(robot, aim, float(x[0]), float(x[1]))
    v = p_world - o
    along = float(d @ v)
    if along <= 1e-9:
        return None  # behind the aim
    T = robot.T_world_head(float(x[0]), float(x[1]))
    e1, e2 = _tangent_basis(tuple(float(c) for c in aim.dir_head))
    R = T[:3, :3]
    return np.array([(R @ e1) @ v, (R @ e2) @ v]) / along


@functools.lru_cache(maxsize=16)
def _tangent_basis(dir_head: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Two unit directions (3,) perpendicular to the aim, fixed in the head (head Z-ish and
    Y-ish): made once per aim, not in each of a solve's dozens of residuals."""
    e1 = np.cross(dir_head, [0.0, 0.0, 1.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(dir_head, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(dir_head, e1)
    e1.flags.writeable = e2.flags.writeable = False  # shared by every later call
    return e1, e2


def solve_exact(robot: RobotModel, aim: Aim, p_world: np.ndarray, iterations: int = 12) -> tuple[float, float] | None:
    """Joint angles (ignoring limits) that put the point on the aim ray, or None if there are none."""
    guess = _closed_form(robot, aim, p_world)
    if guess is None:
        return None
    x = np.array(guess, dtype=float)
    h = 1e-7
    for _ in range(iterations):
        r = _residual(robot, aim, p_world, x)
        if r is None:
            return None
        if np.max(np.abs(r)) < 1e-13:
            break
        J = np.empty((2, 2))
        for j in range(2):
            xh = x.copy()
            xh[j] += h
            rh = _residual(robot, aim, p_world, xh)
            if rh is None:
                return None
            J[:, j] = (rh - r) / h
        try:
            x = x - np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            return None
    r = _residual(robot, aim, p_world, x)
    if r is None or np.max(np.abs(r)) > 1e-9:
        return None
    return _wrap(x[0]), _wrap(x[1])


def _nearest_on_boundary(robot: RobotModel, aim: Aim, p_world: np.ndarray, lim: NeckLimits) -> tuple[float, float]:
    """The joint angles on the limits' boundary whose gaze is closest in angle to the point."""
    (p_lo, p_hi), (t_lo, t_hi) = lim.pan_rad, lim.tilt_rad
    edges = [  # (fixed joint index, fixed value, free range)
        (0, p_lo, (t_lo, t_hi)),
        (0, p_hi, (t_lo, t_hi)),
        (1, t_lo, (p_lo, p_hi)),
        (1, t_hi, (p_lo, p_hi)),
    ]
    best = (np.inf, p_lo, t_lo)
    for fixed, value, (lo, hi) in edges:

        def f(u: float, fixed: int = fixed, value: float = value) -> float:
            pan, tilt = (value, u) if fixed == 0 else (u, value)
            return gaze_error_rad(robot, aim, pan, tilt, p_world)

        grid = np.linspace(lo, hi, 13)
        k = int(np.argmin([f(u) for u in grid]))
        a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        res = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-6})
        u, err = (float(res.x), float(res.fun)) if res.fun <= f(grid[k]) else (float(grid[k]), f(grid[k]))
        if err < best[0]:
            best = (err, *((value, u) if fixed == 0 else (u, value)))
    return best[1], best[2]


def solve_look_at(robot: RobotModel, aim: Aim, p_world: np.ndarray, limits: NeckLimits | None = None) -> LookAtSolution:
    """The pan and tilt that centre ``p_world`` in the aim's image, within ``limits`` (default:
    the robot's). Check the target with ``check_target`` first."""
    lim = limits or robot.limits
    p = np.asarray(p_world, dtype=float)
    exact = solve_exact(robot, aim, p)
    if exact is not None and lim.contains(*exact):
        return LookAtSolution(exact[0], exact[1], False, 0.0, "", exact[0], exact[1])
    pan, tilt = _nearest_on_boundary(robot, aim, p, lim)
    err = gaze_error_rad(robot, aim, pan, tilt, p)
    if exact is None:
        reason = "no gaze reaches the target (behind or beside the head)"
        ex = (float("nan"), float("nan"))
    else:
        ex = exact
        parts = []
        if not lim.pan_rad[0] <= exact[0] <= lim.pan_rad[1]:
            parts.append(f"pan {np.degrees(exact[0]):.1f} deg")
        if not lim.tilt_rad[0] <= exact[1] <= lim.tilt_rad[1]:
            parts.append(f"tilt {np.degrees(exact[1]):.1f} deg")
        reason = "needs " + " and ".join(parts) + " (outside the limits)"
    return LookAtSolution(pan, tilt, True, err, f"{reason}; clamped, {np.degrees(err):.1f} deg off", ex[0], ex[1])
