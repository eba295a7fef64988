"""Perspective taking: Pr_visible, Pr_desired, Pr_hidden and Watch for every element in a view.

``Pr_visible(El)`` counts El's pixels in the id image of the whole world model (occluders
drawn); ``Pr_desired(El)`` counts the pixels El would cover with nothing in front of it (the same
view, El alone); ``Pr_hidden = Pr_desired - Pr_visible`` and ``Watch = Pr_visible / Pr_desired``
(0 when El is out of view).

Two methods, exact and equal up to the rasteriser's sub-pixel precision on silhouette edges:

- ``naive`` (the paper's): one render of everything, then one render of each element alone.
- ``fast`` (ours): ONE render of everything gives Pr_visible for all; Pr_desired of every element
  comes from its exact silhouette (``silhouette.py``: a convex part's image is the hull of its
  projected vertices, filled at the rasteriser's pixel centres), a few tens of microseconds per
  part instead of a render call; elements out of the view frustum are culled by their bounding
  spheres first. A part that is not convex (a generic mesh), or reaches past the far plane, is
  rendered alone through an off-axis crop to its screen rectangle. An element's desired pixels
  include its visible ones (a multi-part element's mask is united with them, a single part's
  count is at least its visible count), so Watch never exceeds 1 on an edge tie. No approximation:
  every element in view gets its exact Pr_desired, inside the cone or not.
"""

from __future__ import annotations

import functools
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import cv2
import numpy as np
from shared_attention.interfaces.components import GEO_METHODS
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.silhouette import Spans, clipped_segments, convex_spans, edge_spans
from shared_attention.modules.geo.view import View
from shared_attention.modules.geo.world_model import WorldModel

METHODS = GEO_METHODS  # declared in GEO's contract (its --method parameter)


@dataclass
class ElementAssessment:
    element_id: int
    name: str
    kind: str
    pr_visible: int
    pr_desired: int
    angle_rad: float
    fixed: bool = False
    rect: tuple[int, int, int, int] = (0, 0, 0, 0)  # desired mask's rectangle (r0, r1, c0, c1)
    desired_mask: np.ndarray | None = field(default=None, repr=False)
    # one convex part's first and last covered column per image row: its mask drawn when asked
    # (``Assessment.desired``), not in every cycle
    spans: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @property
    def pr_hidden(self) -> int:
        return self.pr_desired - self.pr_visible

    @property
    def watch(self) -> float:
        return self.pr_visible / self.pr_desired if self.pr_desired > 0 else 0.0


@dataclass
class Assessment:
    """One view assessed: the id image and every element that is in the view."""

    view: View
    ids: np.ndarray
    elements: list[ElementAssessment]
    renders: int

    def get(self, element_id: int) -> ElementAssessment | None:
        for e in self.elements:
            if e.element_id == element_id:
                return e
        return None

    def desired(self, e: ElementAssessment) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
        """``(rect, mask)``: the pixels ``e`` would cover alone, united with its visible ones, over
        the rectangle ``rect`` (r0, r1, c0, c1); None when it covers none. A single convex part's
        mask is drawn here from its spans, on the first ask (kept in ``e``): a display or a
        service asks for a few elements' masks, a cycle needs none."""
        if e.desired_mask is not None:
            return e.rect, e.desired_mask
        if e.spans is None:
            return None
        spans = Spans(0, *e.spans)  # every image row
        r0, r1, c0, c1 = rect = spans.rect()
        if r1 <= r0:
            return None
        mask = spans.mask(rect) | (self.ids[r0:r1, c0:c1] == e.element_id)
        e.rect, e.desired_mask = rect, mask
        return rect, mask


def sync_scene(world: WorldModel, mr: MentalRotation) -> set[tuple[int, str]]:
    """Place the moving nodes from the world model; returns the part groups not placed yet."""
    unplaced: set[tuple[int, str]] = set()
    for eid, e in world.elements.items():
        for part in e.parts:
            if not part.moving:
                continue
            T = world.part_pose(eid, part)
            if T is None:
                unplaced.add((eid, part.group))
            else:
                mr.set_pose(eid, part.group, T)
    return unplaced


def id_counts(ids: np.ndarray, n: int) -> np.ndarray:
    """The pixels of each id ``0..n-1`` in an id image (uint16): ``np.bincount``'s counts, by
    OpenCV's histogram (exact below 2**24 pixels a bin), which reads the uint16 pixels as they are
    where ``bincount`` first widens them all to 64 bits (40 against 95 us at 320x240)."""
    return cv2.calcHist([ids], [0], None, [n], [0, n]).ravel().astype(np.int64)


def _in_frustum_all(view: View, centres_world: np.ndarray, radii_m: np.ndarray) -> np.ndarray:
    """Which bounding spheres (N, 3), (N,) can touch the view frustum."""
    T = view.T_optical_world
    c = centres_world @ T[:3, :3].T + T[:3, 3]
    ok = (c[:, 2] >= view.znear_m - radii_m) & (c[:, 2] <= view.zfar_m + radii_m)
    return ok & np.all(c @ _side_normals(view).T <= radii_m[:, None], axis=1)


def _side_normals(view: View) -> np.ndarray:
    """The outward unit normals (4, 3), optical frame, of the frustum's left, right, top and
    bottom planes (through the optical centre)."""
    K = view.K
    return _side_normals_of(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), view.width, view.height)


@functools.lru_cache(maxsize=32)
def _side_normals_of(fx: float, fy: float, cx: float, cy: float, width: int, height: int) -> np.ndarray:
    """``_side_normals`` of one set of intrinsics, kept (read-only): a few per process."""
    n = np.array(
        [
            [-1.0, 0.0, -cx / fx],
            [1.0, 0.0, -(width - cx) / fx],
            [0.0, -1.0, -cy / fy],
            [0.0, 1.0, -(height - cy) / fy],
        ]
    )
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n.flags.writeable = False
    return n


def angle_to_axis(view: View, p_world: np.ndarray) -> float:
    d = np.asarray(p_world, dtype=float) - view.origin_world
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        return 0.0
    return float(np.arccos(np.clip(view.axis_world @ d / n, -1.0, 1.0)))


def assess(
    world: WorldModel,
    mr: MentalRotation,
    view: View,
    viewer: int | None = None,
    method: str = "fast",
    hide: set[tuple[int, str]] = frozenset(),
    masks: bool = False,
) -> Assessment:
    """Perspective taking in ``view`` for every element placed in the world model.

    ``viewer``: the element whose eyes these are (its head is left out of the render, its body
    occludes, and it is not assessed); ``hide``: more part groups to leave out; ``masks``: keep
    each element's desired mask (the naive method: the fast one draws them when asked,
    ``Assessment.desired``).
    """
    if method not in METHODS:
        raise ValueError(f"method {method!r} is not one of {', '.join(METHODS)}")
    return assess_items(world, mr, view, viewer, method, masks, *scene_items(world, mr, viewer, hide))


def scene_items(
    world: WorldModel, mr: MentalRotation, viewer: int | None = None, hide: set[tuple[int, str]] = frozenset()
) -> tuple[set[tuple[int, str]], set[int], list]:
    """What a view of the world model draws now (the scene's moving nodes placed): the part groups
    left out (unplaced, hidden, the viewer's head), the elements present, and the assessed ones as
    ``(element id, [(part, T_world_part)], poses' key)`` (every present element but the viewer)."""
    unplaced = sync_scene(world, mr) | set(hide)
    if viewer is not None:
        unplaced |= {k for k in mr.node_keys(viewer) if k[1] == "head"}
    include = {eid for eid in world.elements if world.present(eid)}
    items = []
    for eid in sorted(include):
        if eid == viewer:
            continue
        parts = [(p, T) for p, T in world.part_poses(eid) if (eid, p.group) not in unplaced]
        if parts:
            items.append((eid, parts, tuple((id(p), T.tobytes()) for p, T in parts)))  # the poses' key
    return unplaced, include, items


def assess_items(
    world: WorldModel,
    mr: MentalRotation,
    view: View,
    viewer: int | None,
    method: str,
    masks: bool,
    unplaced: set[tuple[int, str]],
    include: set[int],
    items: list,
) -> Assessment:
    """``assess`` on the scene items that ``scene_items`` gave."""
    renders0 = mr.renders
    if method == "naive":
        ids = mr.render_ids(view, include, unplaced)
        counts = id_counts(ids, max(world.elements) + 1)
        desired = {}
        for eid, *_ in items:
            alone = mr.render_ids(view, {eid}, unplaced) == eid
            desired[eid] = (
                int(np.count_nonzero(alone)),
                (0, view.height, 0, view.width),
                alone if masks else None,
                None,
            )
    else:
        cached, silhouettes, todo = _cached_silhouettes(mr, view, items)
        ids = mr.render_ids(view, include, unplaced)
        counts = id_counts(ids, max(world.elements) + 1)
        if todo:
            silhouettes.update(_projected(mr, view, todo, unplaced, cached))
        desired = _desired_fast(silhouettes, ids, counts)
    seen = []
    for eid, *_ in items:
        vis = int(counts[eid])
        d, rect, mask, spans = desired.get(eid, (0, (0, 0, 0, 0), None, None))
        if d or vis:
            seen.append((eid, vis, max(d, vis), rect, mask, spans))
    angles = element_angles(world, mr, view, [eid for eid, *_ in seen], items, unplaced)
    out: list[ElementAssessment] = []
    for (eid, vis, d, rect, mask, spans), angle in zip(seen, angles, strict=True):
        e = world.elements[eid]
        out.append(ElementAssessment(eid, e.name, e.kind, vis, d, angle, e.fixed, rect, mask, spans))
    return Assessment(view, ids, out, mr.renders - renders0)


def element_angles(
    world: WorldModel, mr: MentalRotation, view: View, eids: list[int], items: list, unplaced: set[tuple[int, str]]
) -> list[float]:
    """Each element's angle (rad) between the view's line of sight and its centre of gravity."""
    return _angles_to_axis(view, _cogs(world, mr, eids, items, unplaced))


def _cogs(
    world: WorldModel, mr: MentalRotation, eids: list[int], items: list, unplaced: set[tuple[int, str]]
) -> list[np.ndarray]:
    """``world.cog_world`` of each element, remembered with its part poses (every part of it is in
    ``items`` unless a group is hidden; then it is asked again)."""
    cogs = _cache_of(mr).cogs
    key_of = {eid: key for eid, _, key in items}
    hidden = {k[0] for k in unplaced}
    out = []
    for eid in eids:
        key = key_of.get(eid)
        if key is None or eid in hidden:
            out.append(world.cog_world(eid))
            continue
        hit = cogs.get(eid)
        if hit is None or hit[0] != key:
            hit = cogs[eid] = (key, world.cog_world(eid))
        out.append(hit[1])
    return out


def _angles_to_axis(view: View, p_world: list[np.ndarray]) -> list[float]:
    """``angle_to_axis`` of many points (a few tens a view: on Python floats, where numpy's calls
    would cost more than the arithmetic)."""
    ox, oy, oz = view.origin_world.tolist()
    ax, ay, az = view.axis_world.tolist()
    out = []
    for p in p_world:
        x, y, z = p.tolist()
        dx, dy, dz = x - ox, y - oy, z - oz
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        out.append(0.0 if n < 1e-9 else math.acos(max(-1.0, min(1.0, (dx * ax + dy * ay + dz * az) / n))))
    return out


@dataclass
class _Silhouette:
    """One element's desired silhouette in one view, before the union with its visible pixels:
    ``count`` with its rows' spans ``lo``, ``hi`` (one batched convex part: a mask is drawn from
    them when asked) or with ``mask`` over ``rect``."""

    count: int
    rect: tuple[int, int, int, int] = (0, 0, 0, 0)
    mask: np.ndarray | None = None
    lo: np.ndarray | None = None  # (height,) first covered column per image row
    hi: np.ndarray | None = None  # (height,) last one (< lo: none)


_NOTHING = _Silhouette(0)


class SilhouetteCache:
    """The silhouettes of the last ``size`` views (by their exact key: name, intrinsics, pose),
    each element's with the part poses it was computed from: an element whose poses and view did
    not change is not projected again (the table and the floor in a robot camera while the neck
    holds still; every element in a person view that did not move)."""

    def __init__(self, size: int = 8) -> None:
        self.size = size
        self._views: OrderedDict[bytes, dict[int, tuple[tuple, _Silhouette]]] = OrderedDict()
        self.cogs: dict[int, tuple[tuple, np.ndarray]] = {}  # element -> (part poses, centre of gravity)
        self.world: dict[int, tuple] = {}  # element -> (poses, vertices, centres, world-to-part)
        self.parts: dict[int, tuple] = {}  # id(part) -> (part, pose, vertices, centre, world-to-part)
        self._lock = threading.Lock()

    def for_view(self, view: View) -> dict[int, tuple[tuple, _Silhouette]]:
        key = b"".join(
            (
                view.name.encode(),
                np.array([view.width, view.height, view.znear_m, view.zfar_m]).tobytes(),
                view.K.tobytes(),
                np.asarray(view.T_world_optical, dtype=float).tobytes(),
            )
        )
        with self._lock:  # GEO's task and its what_does_agent_see service may assess at once
            got = self._views.get(key)
            if got is None:
                got = self._views[key] = {}
                while len(self._views) > self.size:
                    self._views.popitem(last=False)
            else:
                self._views.move_to_end(key)
            return got


def _cache_of(mr: MentalRotation) -> SilhouetteCache:
    """The renderer's silhouette cache (``MentalRotation.silhouette_cache``; None: a fresh one)."""
    cache = getattr(mr, "silhouette_cache", None)
    if cache is None:
        cache = mr.silhouette_cache = SilhouetteCache()
    return cache


def _cached_silhouettes(mr: MentalRotation, view: View, items: list) -> tuple[dict, dict[int, _Silhouette], list]:
    """The view's cache, the silhouettes of the elements of ``items`` ((eid, parts, key) each)
    whose part poses and view did not change, and the items whose silhouettes must be projected."""
    cached = _cache_of(mr).for_view(view)
    sil: dict[int, _Silhouette] = {}
    todo = []
    for eid, parts, key in items:
        hit = cached.get(eid)
        if hit is not None and hit[0] == key:
            sil[eid] = hit[1]
        else:
            todo.append((eid, parts, key))
    return cached, sil, todo


def _projected(
    mr: MentalRotation, view: View, todo: list, unplaced: set[tuple[int, str]], cached: dict
) -> dict[int, _Silhouette]:
    """The silhouettes of the items of ``todo`` in ``view``, kept in its cache: projected together
    (every vertex of every part in one matrix product, every (edge, row) crossing in one pass,
    ``edge_spans``)."""
    fresh = _silhouettes(mr, view, todo, unplaced)
    out = {}
    for eid, _, key in todo:
        out[eid] = fresh.get(eid, _NOTHING)  # out of the view frustum: nothing
        cached[eid] = (key, out[eid])
    return out


def _desired_fast(
    sil: dict[int, _Silhouette], ids: np.ndarray, counts: np.ndarray
) -> dict[int, tuple[int, tuple[int, int, int, int], np.ndarray | None, tuple | None]]:
    """Pr_desired of every element from its exact silhouette (see the module's docstring): a
    multi-part element's mask united with its visible pixels, the one step that needs ``ids``."""
    out: dict[int, tuple[int, tuple[int, int, int, int], np.ndarray | None, tuple | None]] = {}
    for eid, sl in sil.items():
        if sl.mask is None:
            out[eid] = (sl.count, sl.rect, None, None if sl.lo is None else (sl.lo, sl.hi))
            continue
        r0, r1, c0, c1 = sl.rect
        sub = ids[r0:r1, c0:c1] == eid
        mask = sl.mask | sub
        d = int(np.count_nonzero(mask)) + int(counts[eid]) - int(np.count_nonzero(sub))
        out[eid] = (d, sl.rect, mask, None)
    return out


@dataclass
class _Layout:
    """The parts of a set of elements laid out for one vectorised pass, built once per set (the
    same parts come back every cycle): every vertex, every feature edge (offset into the
    vertices), which part each belongs to."""

    parts: list
    V: np.ndarray  # (n_vertices, 3) in the part frames
    nv: np.ndarray
    starts: np.ndarray
    edges: np.ndarray  # (n_edges, 2) into V
    edge_part: np.ndarray
    centres: np.ndarray  # (n_parts, 3) bounding-sphere centres in the part frames
    radii: np.ndarray
    convex: np.ndarray
    planes: np.ndarray  # (n_edges, 2, 4) each edge's two face planes, part frames (``edge_planes``)

    @classmethod
    def of(cls, parts: list) -> _Layout:
        nv = np.array([len(p.vertices) for p in parts])
        starts = np.cumsum(nv) - nv
        ne = [len(p.edges) for p in parts]
        edges = np.vstack([p.edges for p in parts]) + np.repeat(starts, ne)[:, None]
        return cls(
            parts,
            np.vstack([p.vertices for p in parts]),
            nv,
            starts,
            edges,
            np.repeat(np.arange(len(parts)), ne),
            np.stack([p.centre_m for p in parts]),
            np.array([p.radius_m for p in parts]),
            np.array([p.convex for p in parts]),
            np.concatenate([p.edge_planes for p in parts]),
        )


_LAYOUTS: dict[tuple[int, ...], _Layout] = {}


def _layout(parts: list) -> _Layout:
    key = tuple(id(p) for p in parts)
    got = _LAYOUTS.get(key)
    if got is None or any(a is not b for a, b in zip(got.parts, parts, strict=True)):
        if len(_LAYOUTS) > 64:
            _LAYOUTS.clear()
        got = _LAYOUTS[key] = _Layout.of(parts)
    return got


def _world_geometry(cache: SilhouetteCache, todo: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every vertex and bounding-sphere centre of the parts of ``todo`` ((eid, parts, key) each)
    in the world frame, in their order, and each part's world-to-part transform (n_parts, 3, 4).
    An element's are kept with its part poses (``key``), each part's with its own pose: a head
    that turns sees the same world, only projected anew, and moves its head alone."""
    verts, centres, inverses = [], [], []
    for eid, parts, key in todo:
        hit = cache.world.get(eid)
        if hit is None or hit[0] != key:
            got = [_part_world(cache.parts, p, T) for p, T in parts]
            hit = cache.world[eid] = (
                key,
                np.concatenate([g[1] for g in got]),
                np.stack([g[2] for g in got]),
                np.stack([g[3] for g in got]),
            )
        verts.append(hit[1])
        centres.append(hit[2])
        inverses.append(hit[3])
    return np.concatenate(verts), np.concatenate(centres), np.concatenate(inverses)


def _part_world(cache: dict, part, T: np.ndarray) -> tuple:
    """``(part, pose, world vertices, world centre, world-to-part (3, 4))`` of one part, kept
    with its pose."""
    pose = T.tobytes()
    hit = cache.get(id(part))
    if hit is None or hit[0] is not part or hit[1] != pose:
        hit = cache[id(part)] = (
            part,
            pose,
            part.vertices @ T[:3, :3].T + T[:3, 3],
            T[:3, :3] @ part.centre_m + T[:3, 3],
            _inverse_affine(T),
        )
    return hit[1:]


def _inverse_affine(T: np.ndarray) -> np.ndarray:
    """The inverse (3, 4) of the affine transform ``T`` (4, 4; its 3x3 block may scale: a posed
    arm's box), by the adjugate on Python floats: a few microseconds where ``np.linalg.inv`` of one
    3x3 matrix costs tens."""
    (a, b, c, x), (d, e, f, y), (g, h, i, z) = T[:3].tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    k = 1.0 / (a * A + b * B + c * C)
    r0 = (A * k, (c * h - b * i) * k, (b * f - c * e) * k)
    r1 = (B * k, (a * i - c * g) * k, (c * d - a * f) * k)
    r2 = (C * k, (b * g - a * h) * k, (a * e - b * d) * k)
    return np.array(
        [[*r, -(r[0] * x + r[1] * y + r[2] * z)] for r in (r0, r1, r2)],
        dtype=float,
    )


def _outline_edges(planes: np.ndarray, p_part_eyes: np.ndarray) -> np.ndarray:
    """Which edges (their two face planes ``edge_planes``, (n, 2, 4)) can lie on the outline of a
    convex part's image seen from ``p_part_eyes`` (n, 3; each edge's part frame) in front of it:
    one face turned to the eyes, the other away (an edge beside a face seen edge-on, or open,
    counts too). The outline of a convex polytope's image is the image of those edges, so each
    row's extreme crossings are theirs alone."""
    side = np.einsum("ekj,ej->ek", planes[..., :3], p_part_eyes) - planes[..., 3]  # > 0: the face sees the eyes
    front, back = side > OUTLINE_TOL_M, side < -OUTLINE_TOL_M
    return ~((front[:, 0] & front[:, 1]) | (back[:, 0] & back[:, 1]))  # NaN planes: neither, kept


#: Faces this close to the eyes' plane (the part frame's units, unit normals) count as seen
#: edge-on: their edges are kept (more edges only add crossings inside the outline).
OUTLINE_TOL_M = 1e-9


def _silhouettes(mr: MentalRotation, view: View, todo: list, unplaced: set[tuple[int, str]]) -> dict[int, _Silhouette]:
    """The silhouettes of the elements in ``todo`` ((eid, parts, key) each), those in view only."""
    H, W = view.height, view.width
    flat = [(eid, part, T) for eid, parts, _ in todo for part, T in parts]
    if not flat:
        return {}
    L = _layout([part for _, part, _ in flat])
    p_world, centres_world, T_part_world = _world_geometry(_cache_of(mr), todo)
    inside = _in_frustum_all(view, centres_world, L.radii)
    if not inside.any():
        return {}
    T_ow = view.T_optical_world  # every vertex of every part, in the optical frame, at once
    p_cam = p_world @ T_ow[:3, :3].T + T_ow[:3, 3]
    zmax = np.maximum.reduceat(p_cam[:, 2], L.starts)
    batched = inside & L.convex & (zmax <= view.zfar_m)  # those across the near plane clipped there
    # a part wholly in front of the near plane is bounded by its outline's edges alone; one
    # across it keeps every edge (its clipped solid's new face is made of their crossings)
    front = batched & (np.minimum.reduceat(p_cam[:, 2], L.starts) >= view.znear_m)
    on_edge = batched[L.edge_part]
    ahead = front[L.edge_part]
    if ahead.any():
        eyes = T_part_world[:, :, :3] @ view.T_world_optical[:3, 3] + T_part_world[:, :, 3]  # (n_parts, 3)
        on_edge[ahead] = _outline_edges(L.planes[ahead], eyes[L.edge_part[ahead]])
    rows_lo: list[np.ndarray] = []  # per part not batched: (H,) first and last covered column
    rows_hi: list[np.ndarray] = []
    part_rows: dict[int, list[int]] = {}  # element id -> its rows in LO, HI below
    render: set[int] = set()  # elements with a part that must be rendered alone
    for i in np.nonzero(inside & ~batched)[0]:  # not convex, or past the far plane: rendered alone
        eid, part, T = flat[i]
        render.add(eid)
        sp = convex_spans(part.vertices @ T[:3, :3].T + T[:3, 3], part.mesh.edges_unique, view)
        lo, hi = np.ones(H, dtype=np.int64), np.zeros(H, dtype=np.int64)
        lo[sp.r0 : sp.r0 + len(sp.lo)], hi[sp.r0 : sp.r0 + len(sp.hi)] = sp.lo, sp.hi
        part_rows.setdefault(eid, []).append(len(rows_lo))
        rows_lo.append(lo)
        rows_hi.append(hi)
    b_parts = np.nonzero(batched)[0]
    pts, segments, segment_part = clipped_segments(
        p_cam, np.compress(on_edge, L.edges, axis=0), np.compress(on_edge, L.edge_part), view.znear_m
    )
    K = view.K
    with np.errstate(divide="ignore", invalid="ignore"):  # a vertex behind the camera: on no segment
        uv = np.column_stack([K[0, 0] * pts[:, 0] / pts[:, 2] + K[0, 2], K[1, 1] * pts[:, 1] / pts[:, 2] + K[1, 2]])
    blo, bhi = edge_spans(uv, segments, segment_part, len(flat), W, H)
    base = len(rows_lo)
    for k, i in enumerate(b_parts):
        part_rows.setdefault(flat[i][0], []).append(base + k)
    blo, bhi = blo[b_parts], bhi[b_parts]
    LO = np.concatenate([np.array(rows_lo).reshape(-1, H), blo]) if rows_lo else blo
    HI = np.concatenate([np.array(rows_hi).reshape(-1, H), bhi]) if rows_hi else bhi
    covered = HI >= LO
    part_counts = np.where(covered, HI - LO + 1, 0).sum(axis=1)
    out: dict[int, _Silhouette] = {}
    for eid, rows in part_rows.items():
        if len(rows) == 1 and eid not in render:  # one convex part: exact up to edge ties
            r = rows[0]
            out[eid] = _Silhouette(int(part_counts[r]), lo=LO[r], hi=HI[r])
            continue
        any_row = covered[rows].any(axis=0)
        if not any_row.any():
            out[eid] = _Silhouette(0)
            continue
        rr = np.nonzero(any_row)[0]
        r0, r1 = int(rr[0]), int(rr[-1]) + 1
        lo, hi = LO[rows, r0:r1], HI[rows, r0:r1]
        ok = hi >= lo
        c0, c1 = int(lo[ok].min()), int(hi[ok].max()) + 1
        rect = (r0, r1, c0, c1)
        if eid in render:
            mask = mr.render_ids(view.crop(r0, r1, c0, c1), {eid}, unplaced) == eid
        else:
            mask = _spans_union(lo, hi, ok, c0, c1)
        out[eid] = _Silhouette(int(np.count_nonzero(mask)), rect, mask)
    return out


def _spans_union(lo: np.ndarray, hi: np.ndarray, ok: np.ndarray, c0: int, c1: int) -> np.ndarray:
    """The union (rows, c1 - c0) bool of several parts' row spans (parts, rows): columns ``lo``
    to ``hi`` of each row where ``ok``, by the running sum of +1 at each span's start and -1 past
    its end (a few hundred spans, where comparing every pixel with every span costs a part's area
    each)."""
    n_rows, width = lo.shape[1], c1 - c0 + 1
    rows = np.nonzero(ok)[1] * width
    starts = np.bincount(rows + (lo[ok] - c0), minlength=n_rows * width)
    ends = np.bincount(rows + (hi[ok] - c0 + 1), minlength=n_rows * width)
    return np.cumsum((starts - ends).reshape(n_rows, width)[:, :-1], axis=1) > 0
