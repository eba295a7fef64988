"""Ground truth of attention, decided from the true world by the paper's rules (never GEO's code).

Inputs: the true eye pose (from the true head), the true object poses, every person's true body
(hands included, as the timeline moves them), the robot's body and head (at the neck's true
angles) and the fixed obstacles. The truth's own eye camera is a pinhole at the eyes looking
along the head's X axis, ``fov_deg`` across its width, at GEO's resolution (320 x 240) or finer;
one ray goes through the centre of every pixel that can matter (``element_watches``: convex parts
clipped against their face planes, any other by Moller-Trumbore, sim/raycast.py; equal, pixel for
pixel, to every pixel's ray against every part, tests/test_sim_truth.py).

For each element that could hold attention (every object, every other person, the robot, named
``robot``; not the fixed obstacles, not the person themself) whose bounding box reaches the image:
``desired`` = pixels of its screen rectangle whose ray meets the element alone, ``visible`` =
those whose first hit among all elements is the element, ``watch = visible / desired``. Then
the rules of sim/truth_attention.py: the cone, mu, the tie by the smallest angle to the line of
sight, the dwell and its hysteresis, on the truth's own clock (the simulator's truth task: 12 Hz
nominal; 10 Hz offline). Between two ray casts the dwell rules also step at ``SUBSTEP_S`` (30 Hz),
with the angles of that instant (the true head and objects then: a gaze shift sweeps 100 deg/s
and more, faster than the ray casts resolve) and the Watch of the next ray cast, which weighs
every element that the cone holds at one of those instants (a gaze sweeping past a neighbour
leaves it before the cast).
The gaze script only moves the head: what the person looks "at" plays no part in the decision.

The robot's side of sharing (``robot_watch``): where something is attended, the same rays from each
of the robot's cameras (at the neck's true angles, half the cameras' resolution, the person's head
included, the robot's own head left out) give the attended element's Watch, the smaller of the two,
when the robot's view axis points at it (its centre of gravity within half the cone); -1 otherwise.
``robot_hidden``: the robot looks at it and still sees it with Watch < mu: the true world does not
let the robot share that attention, whatever GEO does.
A person or the robot is looked at in the face: its angle is to its head's centre (its Watch is
the whole body's, as for any element).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import trimesh
from shared_attention.scene.meshes import obstacle_mesh, person_head_mesh
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import R_BODY_OPTICAL, make_T
from shared_attention.sim.player import WorldState
from shared_attention.sim.raycast import RayMesh, convex_distances, ray_triangles
from shared_attention.sim.truth_attention import DwellAttention, DwellRules, instant_choice


def ray_grid(eye: np.ndarray, centre: np.ndarray, radius_m: float, n: int) -> np.ndarray:
    """Unit directions of an ``n x n`` grid from ``eye`` covering a sphere (centre, radius)."""
    axis = centre - eye
    dist = float(np.linalg.norm(axis))
    axis = axis / dist
    half = np.tan(np.arcsin(min(0.999, radius_m / dist)))
    b1 = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(b1) < 1e-6:
        b1 = np.cross(axis, [0.0, 1.0, 0.0])
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(axis, b1)
    u = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    uu, vv = np.meshgrid(u * half, u * half)
    d = axis + uu.reshape(-1, 1) * b1 + vv.reshape(-1, 1) * b2
    return d / np.linalg.norm(d, axis=1, keepdims=True)


_UNIT_BOX = RayMesh.from_trimesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)))


def box_mesh(extents_m: np.ndarray, T_world_part: np.ndarray) -> RayMesh:
    """A box of ``extents_m`` centred at ``T_world_part``, as triangles and planes (no trimesh, no
    convexity check per call: the unit box's planes, scaled and moved)."""
    ext = np.asarray(extents_m, dtype=float)
    n = _UNIT_BOX.planes[:, :3] / ext
    norm = np.linalg.norm(n, axis=1)
    local = RayMesh(
        _UNIT_BOX.triangles * ext,
        np.array([-ext / 2.0, ext / 2.0]),
        np.hstack([n / norm[:, None], (_UNIT_BOX.planes[:, 3] / norm)[:, None]]),
    )
    return local.transformed(T_world_part)


class SceneMeshes:
    """The scene's meshes as ``(name, kind, world RayMesh)``, kind: object, obstacle, person, robot.

    Built for 10 Hz ray casts: the fixed ones (obstacles, robot body, idle persons) once, the
    others moved from prebuilt triangles; an acting person's body is rebuilt only when their
    posture changes."""

    def __init__(self, knowledge: Knowledge):
        self.knowledge = knowledge
        # one mesh per part: each convex (a compound's union is not), so rays clip against planes
        self.object_meshes = {o.name: [RayMesh.from_trimesh(p.mesh()) for p in o.parts] for o in knowledge.objects}
        self.object_spheres = {}  # name -> (centre in the object frame, radius)
        for o in knowledge.objects:
            sphere = o.mesh().bounding_sphere.primitive
            self.object_spheres[o.name] = (np.asarray(sphere.center, dtype=float), float(sphere.radius))
        self.fixed = [(ob.name, "obstacle", RayMesh.from_trimesh(obstacle_mesh(ob))) for ob in knowledge.obstacles]
        robot = knowledge.robot
        self.fixed += [(f"{robot.name}.{part}", "robot", box_mesh(ext, T)) for part, ext, T in robot.body_boxes()]
        self.idle: dict[str, list[tuple[str, str, RayMesh]]] = {}
        self._head_unit = {}  # person -> head triangles in the head frame
        for p in knowledge.persons:
            head = person_head_mesh(p, np.eye(4))
            self._head_unit[p.name] = RayMesh.from_trimesh(head)
            parts = self._body(p, p.posture)
            parts.append((f"{p.name}.head", "person", self._head_unit[p.name].transformed(p.T_world_head_nominal())))
            self.idle[p.name] = parts
        self._posture_cache: dict[str, tuple[bytes, list[tuple[str, str, RayMesh]]]] = {}
        self._moved_cache: dict[object, tuple[bytes, RayMesh]] = {}

    def _moved(self, key: object, unit: RayMesh, T: np.ndarray) -> RayMesh:
        """``unit.transformed(T)``, kept per ``key`` while ``T`` stays (objects at rest, and each head
        seen by every other person at one instant: moved once, not once a viewer)."""
        pose = np.asarray(T, dtype=float).tobytes()
        kept = self._moved_cache.get(key)
        if kept is not None and kept[0] == pose:
            return kept[1]
        m = unit.transformed(T)
        self._moved_cache[key] = (pose, m)
        return m

    def _robot_head(self, pan_rad: float, tilt_rad: float) -> RayMesh:
        """The robot's head box at the neck's angles, kept while they stay."""
        key = ("robot.head", float(pan_rad), float(tilt_rad))
        kept = self._moved_cache.get("robot.head")
        if kept is not None and kept[0] == key:
            return kept[1]
        ext, T = self.knowledge.robot.head_box(pan_rad, tilt_rad)
        m = box_mesh(ext, T)
        self._moved_cache["robot.head"] = (key, m)
        return m

    @staticmethod
    def _body(p, posture) -> list[tuple[str, str, RayMesh]]:
        return [(f"{p.name}.{part}", "person", box_mesh(ext, T)) for part, ext, T in p.body_boxes(posture)]

    def _moving_body(self, p, posture) -> list[tuple[str, str, RayMesh]]:
        key = np.concatenate([np.ravel(posture.left_hand_m), np.ravel(posture.right_hand_m)]).tobytes()
        cache = self._posture_cache.get(p.name)
        if cache is None or cache[0] != key:
            cache = (key, self._body(p, posture))
            self._posture_cache[p.name] = cache
        return cache[1]

    def object_sphere(self, state: WorldState, name: str) -> tuple[np.ndarray, float]:
        """The bounding sphere (world centre, radius m) of object ``name`` in ``state``."""
        c, r = self.object_spheres[name]
        T = state.T_world_objects[name]
        return T[:3, :3] @ c + T[:3, 3], r

    def elements(
        self,
        state: WorldState,
        pan_rad: float,
        tilt_rad: float,
        with_own_head: bool = False,
        with_robot_head: bool = True,
    ) -> list[tuple[str, str, RayMesh]]:
        """Every element in ``state``; the person's (``state.person``) own head only when
        ``with_own_head`` (the person's eyes are inside it, so it is left out of the person's own
        view), the robot's head only when ``with_robot_head`` (its cameras are inside it). Every
        other acting person (``state.persons``) with their true head and hands."""
        out = [
            (name, "object", self._moved((name, k), m, state.T_world_objects[name]))
            for name, parts in self.object_meshes.items()
            for k, m in enumerate(parts)
        ]
        out += self.fixed
        if with_robot_head:
            out.append((f"{self.knowledge.robot.name}.head", "robot", self._robot_head(pan_rad, tilt_rad)))
        for p in self.knowledge.persons:
            head = f"{p.name}.head"
            if p.name == state.person:
                out += self._moving_body(p, state.posture)
                if with_own_head:
                    out.append((head, "person", self._moved(head, self._head_unit[p.name], state.T_world_head)))
                continue
            ps = state.persons.get(p.name)
            if ps is None or not ps.acting:
                out += self.idle[p.name]
                continue
            out += self._moving_body(p, ps.posture)
            out.append((head, "person", self._moved(head, self._head_unit[p.name], ps.T_world_head)))
        return out


#: The eye camera's cut of boxes that reach behind the eye (m, along the line of sight), and how near
#: the eye may come to a box before its rays are all cast against it (a hit closer than
#: ``NEAR_M / cos(half the field of view)`` to the eye would be missed otherwise).
NEAR_M = 1e-6
EYE_MARGIN_M = 1e-3
_CORNER_PICK = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])  # (8, 3): lo/hi per axis
_EDGES = np.array([(i, i ^ bit) for i in range(8) for bit in (1, 2, 4) if i < i ^ bit])  # (12, 2)


@dataclass(frozen=True)
class EyeCamera:
    """A pinhole at the eyes: ``fov_deg`` across ``width`` pixels, principal point at the image
    centre, optical frame X right, Y down, Z along the line of sight (the head's X axis)."""

    T_world_optical: np.ndarray
    width: int
    height: int
    f_px: float

    @classmethod
    def at_eyes(
        cls, T_world_head: np.ndarray, p_head_eyes: np.ndarray, fov_deg: float, width: int, height: int
    ) -> EyeCamera:
        if not 1.0 <= fov_deg < 179.0:
            raise ValueError(f"field of view {fov_deg} deg is outside [1, 179)")
        f = (width / 2.0) / np.tan(np.radians(fov_deg) / 2.0)
        T = T_world_head @ make_T(R_BODY_OPTICAL, np.asarray(p_head_eyes, dtype=float))
        return cls(T, int(width), int(height), float(f))

    @property
    def p_eye(self) -> np.ndarray:
        return self.T_world_optical[:3, 3]

    @property
    def line_of_sight(self) -> np.ndarray:
        return self.T_world_optical[:3, 2]

    def rect(self, bounds: np.ndarray) -> tuple[int, int, int, int] | None:
        """Pixel columns and rows ``(u0, u1, v0, v1)`` (end exclusive) whose centres may see a world
        box ``bounds`` (2, 3); None when none (``rects`` for many)."""
        r = self.rects(np.asarray(bounds)[None])[0]
        return None if r[0] < 0 else (int(r[0]), int(r[1]), int(r[2]), int(r[3]))

    def rects(self, bounds: np.ndarray) -> np.ndarray:
        """``rect`` of many world boxes ``bounds`` (B, 2, 3) at once, ``(B, 4)`` int, ``-1`` rows for
        none. A box that reaches behind the eye is cut at the image plane's side first (its corners in
        front and its edges' crossings of ``z = NEAR_M``): the floor, the table and the person's own
        arms would otherwise take the whole image, and every ray with them. The whole image only
        when the eye is within ``EYE_MARGIN_M`` of the box."""
        bounds = np.asarray(bounds, dtype=float).reshape(-1, 2, 3)
        out = np.full((len(bounds), 4), -1, dtype=int)
        if not len(bounds):
            return out
        corners = bounds[:, _CORNER_PICK, [0, 1, 2]]  # (B, 8, 3)
        R, t = self.T_world_optical[:3, :3], self.T_world_optical[:3, 3]
        p = (corners - t) @ R  # optical frame
        a, b = p[:, _EDGES[:, 0]], p[:, _EDGES[:, 1]]  # (B, 12, 3): the box's edges
        za, zb = a[:, :, 2] - NEAR_M, b[:, :, 2] - NEAR_M
        crosses = za * zb < 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(crosses, za / (za - zb), 0.0)
        cut = a + w[:, :, None] * (b - a)
        pts = np.concatenate([p, cut], axis=1)  # (B, 20, 3)
        keep = np.concatenate([p[:, :, 2] >= NEAR_M, crosses], axis=1)
        z = np.where(keep, np.maximum(pts[:, :, 2], NEAR_M), 1.0)
        lim = 4.0 * (self.width + self.height)  # beyond the image either way: clipped below
        u = np.clip(self.f_px * pts[:, :, 0] / z + self.width / 2.0, -lim, lim)
        v = np.clip(self.f_px * pts[:, :, 1] / z + self.height / 2.0, -lim, lim)
        seen = keep.any(axis=1)
        u_lo = np.where(seen, np.where(keep, u, np.inf).min(axis=1), 0.0)
        u_hi = np.where(seen, np.where(keep, u, -np.inf).max(axis=1), 0.0)
        v_lo = np.where(seen, np.where(keep, v, np.inf).min(axis=1), 0.0)
        v_hi = np.where(seen, np.where(keep, v, -np.inf).max(axis=1), 0.0)
        u0 = np.maximum(0, np.ceil(u_lo - 0.5)).astype(int)
        u1 = np.minimum(self.width, np.floor(u_hi - 0.5).astype(int) + 1)
        v0 = np.maximum(0, np.ceil(v_lo - 0.5)).astype(int)
        v1 = np.minimum(self.height, np.floor(v_hi - 0.5).astype(int) + 1)
        seen &= (u0 < u1) & (v0 < v1)
        out[seen] = np.stack([u0, u1, v0, v1], axis=1)[seen]
        eye = self.T_world_optical[:3, 3]
        around = np.all((bounds[:, 0] - EYE_MARGIN_M <= eye) & (eye <= bounds[:, 1] + EYE_MARGIN_M), axis=1)
        out[around] = (0, self.width, 0, self.height)
        return out

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """World unit directions through the centres of ``pixels`` (N, 2) as (column, row)."""
        x = (pixels[:, 0] + 0.5 - self.width / 2.0) / self.f_px
        y = (pixels[:, 1] + 0.5 - self.height / 2.0) / self.f_px
        d = np.stack([x, y, np.ones_like(x)], axis=1) @ self.T_world_optical[:3, :3].T
        return d / np.linalg.norm(d, axis=1, keepdims=True)


@dataclass(frozen=True)
class Element:
    """One element of the true scene: its parts' meshes, whether it can hold attention, its
    centre of gravity (world)."""

    name: str
    kind: str  # object, person, robot, obstacle
    parts: tuple[RayMesh, ...]
    target: bool
    p_cog: np.ndarray

    @property
    def bounds(self) -> np.ndarray:
        b = np.array([m.bounds for m in self.parts])
        return np.array([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])


@dataclass(frozen=True)
class ElementWatch:
    name: str
    kind: str
    watch: float
    pr_visible: int
    pr_desired: int
    angle_rad: float  # from the line of sight to the centre of gravity


def angle_to(cam: EyeCamera, p_world: np.ndarray) -> float:
    """Angle (rad) from the line of sight to the direction of ``p_world`` from the eye."""
    d = np.asarray(p_world, dtype=float) - cam.p_eye
    cos = float(np.dot(d, cam.line_of_sight) / max(float(np.linalg.norm(d)), 1e-12))
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def angles_to(cam: EyeCamera, p_world: np.ndarray) -> np.ndarray:
    """``angle_to`` of many points ``p_world`` (K, 3) at once, the same values to the bit: the dot
    product and the norm summed in the same order (x, y, z), as BLAS sums three terms."""
    d = np.asarray(p_world, dtype=float).reshape(-1, 3) - cam.p_eye
    los = cam.line_of_sight
    dot = d[:, 0] * los[0] + d[:, 1] * los[1] + d[:, 2] * los[2]
    norm = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    return np.arccos(np.clip(dot / np.maximum(norm, 1e-12), -1.0, 1.0))


def element_watches(
    cam: EyeCamera, elements: list[Element], max_angle_rad: float = np.pi, also: frozenset[str] = frozenset()
) -> list[ElementWatch]:
    """Watch of every target element whose box reaches the image, by one ray per pixel centre.

    ``max_angle_rad`` leaves out elements whose centre of gravity is farther than that from the
    line of sight (they cannot be candidates; the live truth weighs only the cone and its margin),
    except those named in ``also``.

    The rays are the pixel centres of the weighed elements' screen rectangles. Each weighed
    element's parts are cast against the rays of their own rectangles: ``desired`` counts the rays
    it meets. Only the rays that meet a weighed element can make it visible or hide it, so every
    other part is cast against those rays only, and only where its box can be nearer than the
    nearest weighed element on the ray: ``visible`` counts the rays whose first hit is the element.
    """
    targets = [i for i, el in enumerate(elements) if el.target]
    if not targets:
        return []
    angles = dict(zip(targets, angles_to(cam, np.array([elements[i].p_cog for i in targets])).tolist(), strict=True))
    cands = [i for i in targets if elements[i].name in also or angles[i] <= max_angle_rad]
    if not cands:
        return []
    # every part's and every candidate's screen rectangle, in one pass
    n_parts = sum(len(el.parts) for el in elements)
    boxes = [m.bounds for el in elements for m in el.parts] + [elements[i].bounds for i in cands]
    rects = cam.rects(np.array(boxes))
    part_rects = rects[:n_parts]
    first_part = np.cumsum([0] + [len(el.parts) for el in elements])
    weighed = {i: r for i, r in zip(cands, rects[n_parts:], strict=True) if r[0] >= 0}
    if not weighed:
        return []
    # the rays: the pixel centres of the weighed rectangles, numbered in row-major order within the
    # rectangle that holds them all (as in the whole image: the same rays in the same order)
    w_rects = np.array(list(weighed.values()))
    U0, V0 = int(w_rects[:, 0].min()), int(w_rects[:, 2].min())
    U1, V1 = int(w_rects[:, 1].max()), int(w_rects[:, 3].max())
    ray_at = np.full((V1 - V0, U1 - U0), -1)
    for u0, u1, v0, v1 in w_rects:
        ray_at[v0 - V0 : v1 - V0, u0 - U0 : u1 - U0] = 0
    rows, cols = np.nonzero(ray_at == 0)
    ray_at[rows, cols] = np.arange(len(rows))
    dirs = cam.rays(np.stack([cols + U0, rows + V0], axis=1))
    eye = cam.p_eye
    # the weighed elements on the rays of their parts' rectangles
    order = list(weighed)
    t_el = np.full((len(order), len(dirs)), np.inf)
    for row, i in enumerate(order):
        parts = elements[i].parts
        for m, r in zip(parts, part_rects[first_part[i] : first_part[i + 1]], strict=True):
            ray = _rays_in(ray_at, r, U0, V0)
            if len(ray):
                t_el[row, ray] = np.minimum(t_el[row, ray], _distances(eye, dirs[ray], m))
    desired = np.isfinite(t_el).sum(axis=1)
    nearest = t_el.argmin(axis=0)
    t_near = t_el[nearest, np.arange(len(dirs))]
    # every other part, where it can be in front of a weighed element: only parts whose rectangle
    # meets a weighed one and whose box comes nearer than the farthest first hit can hide a ray
    hidden = np.zeros(len(dirs), dtype=bool)
    met = np.isfinite(t_near)
    others = np.array(
        [k for i, el in enumerate(elements) if i not in weighed for k in range(first_part[i], first_part[i + 1])],
        dtype=int,
    )
    if len(others) and met.any():
        ray_met = np.full(ray_at.shape, -1)
        ray_met[rows[met], cols[met]] = np.flatnonzero(met)
        meshes = [m for el in elements for m in el.parts]
        bounds = np.array([meshes[k].bounds for k in others])
        d_min = np.linalg.norm(np.maximum(0.0, np.maximum(bounds[:, 0] - eye, eye - bounds[:, 1])), axis=1)
        r = part_rects[others]
        meets = (
            (r[:, None, 0] < w_rects[None, :, 1])
            & (w_rects[None, :, 0] < r[:, None, 1])
            & (r[:, None, 2] < w_rects[None, :, 3])
            & (w_rects[None, :, 2] < r[:, None, 3])
        ).any(axis=1)
        near = meets & (r[:, 0] >= 0) & (d_min < t_near[met].max())
        for k, d in zip(others[near].tolist(), d_min[near].tolist(), strict=True):
            ray = _rays_in(ray_met, part_rects[k], U0, V0)
            ray = ray[~hidden[ray] & (t_near[ray] > d)]
            if len(ray):
                hidden[ray] = _distances(eye, dirs[ray], meshes[k]) < t_near[ray]
    visible = np.bincount(nearest[met & ~hidden], minlength=len(order))
    out = []
    for row, i in enumerate(order):
        el, d, v = elements[i], int(desired[row]), int(visible[row])
        out.append(ElementWatch(el.name, el.kind, v / d if d else 0.0, v, d, angles[i]))
    return out


def _rays_in(ray_at: np.ndarray, rect: np.ndarray, u_origin: int = 0, v_origin: int = 0) -> np.ndarray:
    """The ray indices of the pixels of ``rect`` (-1 rows: none) in an image of ray indices (-1: none)
    whose pixel (0, 0) is the image's (``u_origin``, ``v_origin``)."""
    if rect[0] < 0:
        return np.zeros(0, dtype=int)
    h, w = ray_at.shape
    u0, u1 = min(max(rect[0] - u_origin, 0), w), min(max(rect[1] - u_origin, 0), w)
    v0, v1 = min(max(rect[2] - v_origin, 0), h), min(max(rect[3] - v_origin, 0), h)
    ray = ray_at[v0:v1, u0:u1].ravel()
    return ray[ray >= 0]


def _distances(eye: np.ndarray, dirs: np.ndarray, m: RayMesh) -> np.ndarray:
    """Distance along each ray from ``eye`` to mesh ``m``, inf where it misses: a convex mesh clipped
    against its planes, any other by its triangles."""
    if m.planes is None:
        return ray_triangles(np.broadcast_to(eye, dirs.shape), dirs, m.triangles)
    return convex_distances(eye, dirs, m.planes)


@dataclass(frozen=True)
class TruthTick:
    """The truth at one tick: ``instant`` (no dwell) and ``attended`` (after the dwell), "" = none."""

    t_s: float
    instant: str
    attended: str
    watches: tuple[ElementWatch, ...]
    looking_at: str
    phase: int
    person: str = ""
    robot_watch: float = -1.0  # the attended element's Watch from the robot's cameras, if it looks at it
    robot_hidden: bool = False  # the robot looks at it and sees it with Watch < mu
    attended_between: tuple[str, ...] = ()  # what the steps since the last tick attended, before this one


#: The dwell rules' step between two ray casts (s): angles are exact at every step, Watch is the
#: next ray cast's.
SUBSTEP_S = 1.0 / 30.0


class TruthOracle:
    """Decides the true attention of a person (``state.person``; each has their own dwell), tick
    after tick (``tick``; ``ticks`` for every acting person at once), or sees one instant
    (``see``). ``width`` x ``height``: the eye camera's pixels (GEO's 320 x 240 by default)."""

    def __init__(
        self,
        knowledge: Knowledge,
        mu: float = 0.5,
        width: int = 320,
        height: int = 240,
        dwell_s: float = 0.4,
        rules: DwellRules | None = None,
    ):
        self.knowledge, self.mu, self.width, self.height = knowledge, mu, width, height
        self._meshes = SceneMeshes(knowledge)
        self.rules = rules or DwellRules(mu=mu, cone_deg=knowledge.persons[0].cone_deg, dwell_s=dwell_s)
        self.attention: dict[str, DwellAttention] = {}
        self._robot_cache: dict[tuple, float] = {}
        self._last_t_s: dict[str, float] = {}

    def elements(self, state: WorldState, pan_rad: float, tilt_rad: float, robot_view: bool = False) -> list[Element]:
        """The true scene as elements: parts grouped by owner (a person, the robot, an object);
        ``robot_view``: as the robot's cameras see it (the person's head in, the robot's out)."""
        groups: dict[str, tuple[str, list[RayMesh]]] = {}
        heads: dict[str, RayMesh] = {}
        meshes = self._meshes.elements(
            state, pan_rad, tilt_rad, with_own_head=robot_view, with_robot_head=not robot_view
        )
        for name, kind, mesh in meshes:
            owner = name if kind in ("object", "obstacle") else name.split(".", 1)[0]
            if kind == "robot":
                owner = "robot"  # the robot as a target is 'robot', whatever its model's name
            groups.setdefault(owner, (kind, []))[1].append(mesh)
            if kind in ("person", "robot") and name.endswith(".head"):
                heads[owner] = mesh
        out = []
        for owner, (kind, parts) in groups.items():
            if kind == "object":
                p_cog = state.T_world_objects[owner][:3, 3].copy()
            elif owner in heads:  # a person or the robot is looked at in the face: its head's centre
                b = heads[owner].bounds
                p_cog = (b[0] + b[1]) / 2.0
            else:
                b = np.array([m.bounds for m in parts])
                p_cog = (b[:, 0].min(axis=0) + b[:, 1].max(axis=0)) / 2.0
            target = (
                kind == "object"
                or (kind == "person" and (owner != state.person or robot_view))
                or (kind == "robot" and not robot_view)
            )
            out.append(Element(owner, kind, tuple(parts), target, p_cog))
        return out

    def camera(self, state: WorldState) -> EyeCamera:
        p = self.knowledge.person(state.person)
        return EyeCamera.at_eyes(state.T_world_head, p.p_head_eyes, p.fov_deg, self.width, self.height)

    def see(
        self, state: WorldState, pan_rad: float = 0.0, tilt_rad: float = 0.0, max_angle_rad: float = np.pi
    ) -> list[ElementWatch]:
        """Watch and angle of every element that could hold attention and reaches the view (within
        ``max_angle_rad`` of the line of sight)."""
        return element_watches(self.camera(state), self.elements(state, pan_rad, tilt_rad), max_angle_rad)

    @property
    def weighed_angle_rad(self) -> float:
        """The farthest a candidate can be from the line of sight: half the cone and its margin."""
        return self.rules.half_cone_rad + self.rules.cone_margin_rad + 1e-6

    def robot_watch(self, state: WorldState, pan_rad: float, tilt_rad: float, name: str) -> float:
        """Element ``name``'s Watch from the robot's cameras (the smaller), where the robot's view axis
        points at it (centre of gravity within half the cone); -1 where it looks elsewhere."""
        robot = self.knowledge.robot
        key = (name, round(pan_rad, 3), round(tilt_rad, 3), state.person, _pose_key(state))
        if key in self._robot_cache:
            return self._robot_cache[key]
        elements = self.elements(state, pan_rad, tilt_rad, robot_view=True)
        el = next((e for e in elements if e.name == name), None)
        view = robot.T_world_view(pan_rad, tilt_rad)
        watch = -1.0
        if el is not None:
            d = el.p_cog - view[:3, 3]
            cos = float(view[:3, 2] @ d / max(float(np.linalg.norm(d)), 1e-12))
            if np.arccos(np.clip(cos, -1.0, 1.0)) <= self.rules.half_cone_rad:
                only = [replace(e, target=e.name == name) for e in elements]
                watches = []
                for cam_name, cam in robot.cameras.items():
                    eye = EyeCamera(
                        robot.T_world_camera(cam_name, pan_rad, tilt_rad),
                        cam.width // 2,
                        cam.height // 2,
                        cam.K[0, 0] / 2,
                    )
                    w = element_watches(eye, only)
                    watches.append(w[0].watch if w else 0.0)
                watch = float(min(watches))
        if len(self._robot_cache) > 256:
            self._robot_cache.clear()
        self._robot_cache[key] = watch
        return watch

    def tick(
        self,
        state: WorldState,
        pan_rad: float = 0.0,
        tilt_rad: float = 0.0,
        state_at: Callable[[float], WorldState] | None = None,
    ) -> TruthTick:
        """One tick of the truth's clock at ``state.t_s``: see, then the cone, mu, ties and dwell,
        and, where something is attended, how the robot sees it. ``state_at`` (the true world at a
        time, e.g. ``WorldPlayer.state``): the dwell rules also step every ``SUBSTEP_S`` since the
        last tick, with the angles of those instants."""
        elements = self.elements(state, pan_rad, tilt_rad)
        att = self.attention.setdefault(state.person, DwellAttention(self.rules))
        last = self._last_t_s.get(state.person)
        self._last_t_s[state.person] = state.t_s
        # the instants between the last tick and this one, and every target's angle at each: an element
        # that is in the cone at one of them is weighed (its Watch from this cast) though this tick's
        # gaze has left it (a sweep past a neighbour)
        subs: list[tuple[float, dict[str, float]]] = []
        if state_at is not None and last is not None and state.t_s > last:
            n = min(int(np.ceil((state.t_s - last) / SUBSTEP_S - 1e-9)), 30)  # a starved tick: 30 at most
            names = [e.name for e in elements if e.target]
            for k in range(1, n):
                sub = state_at(last + k * (state.t_s - last) / n)
                at = [
                    sub.T_world_objects[e.name][:3, 3] if e.name in sub.T_world_objects else e.p_cog
                    for e in elements
                    if e.target
                ]
                angles = angles_to(self.camera(sub), np.array(at)).tolist() if at else []
                subs.append((sub.t_s, dict(zip(names, angles, strict=True))))
        weighed = self.weighed_angle_rad
        also = frozenset(name for _, angles in subs for name, a in angles.items() if a <= weighed)
        watches = element_watches(self.camera(state), elements, weighed, also)
        seen = {w.name: (w.watch, w.angle_rad) for w in watches}
        between: list[str] = []
        for t_s, angles in subs:
            between.append(att.update(t_s, {name: (w, angles[name]) for name, (w, _) in seen.items()}))
        attended = att.update(state.t_s, seen)
        rw = self.robot_watch(state, pan_rad, tilt_rad, attended) if attended else -1.0
        return TruthTick(
            state.t_s,
            instant_choice(seen, self.rules),
            attended,
            tuple(watches),
            state.looking_at,
            state.phase,
            state.person,
            rw,
            0.0 <= rw < self.rules.mu,
            tuple(sorted({b for b in between if b})),
        )

    def ticks(
        self,
        state: WorldState,
        pan_rad: float = 0.0,
        tilt_rad: float = 0.0,
        state_at: Callable[[float], WorldState] | None = None,
    ) -> dict[str, TruthTick]:
        """One tick for every acting person of ``state`` (each seen with the others' true heads);
        ``state_at`` as for ``tick``, the whole world's."""
        return {
            name: self.tick(state.of(name), pan_rad, tilt_rad, None if state_at is None else _of(state_at, name))
            for name in state.acting
        }


def _of(state_at: Callable[[float], WorldState], person: str) -> Callable[[float], WorldState]:
    """The true world at a time as ``person`` acts in it."""
    return lambda t_s: state_at(t_s).of(person)


def _pose_key(state: WorldState) -> bytes:
    """What the robot's view of the scene depends on besides the neck: objects and hands (to 1 mm),
    the person's head (to 1 cm: it moves all the time, and only its place can hide anything)."""
    parts = [np.round(state.T_world_objects[n], 3) for n in sorted(state.T_world_objects)]
    parts += [np.round(np.asarray(state.posture.left_hand_m, dtype=float), 3)]
    parts += [np.round(np.asarray(state.posture.right_hand_m, dtype=float), 3)]
    parts += [np.round(state.T_world_head[:3, 3], 2)]
    return b"".join(np.asarray(x, dtype=float).tobytes() for x in parts)


def truth_timeline(
    oracle: TruthOracle,
    player,
    period_s: float = 0.1,
    pan_rad: float | None = None,
    tilt_rad: float | None = None,
    person: str | None = None,
) -> list[TruthTick]:
    """The truth over a whole scenario, offline, the robot's neck held at its initial angles:
    ``person``'s (the scenario's acting person by default)."""
    w = player.world
    pan = w.pan_rad if pan_rad is None else pan_rad
    tilt = w.tilt_rad if tilt_rad is None else tilt_rad
    n = int(np.floor(w.duration_s / period_s + 1e-9)) + 1
    who = person or w.person
    return [oracle.tick(player.state(k * period_s).of(who), pan, tilt, _of(player.state, who)) for k in range(n)]
