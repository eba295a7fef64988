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
  rendered alone through an off-axis crop to its screen rectangle. The desired mask is united
  with the element's visible pixels, so Watch never exceeds 1 on an edge tie. No approximation:
  every element in view gets its exact Pr_desired, inside the cone or not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from interfaces.components import GEO_METHODS
from modules.geo.mental_rotation import MentalRotation
from modules.geo.silhouette import Spans, batch_edge_spans, convex_spans, spans_from_rows
from modules.geo.view import View
from modules.geo.world_model import WorldModel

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


def _in_frustum_all(view: View, centres_world: np.ndarray, radii_m: np.ndarray) -> np.ndarray:
    """Which bounding spheres (N, 3), (N,) can touch the view frustum."""
    T = view.T_optical_world
    c = centres_world @ T[:3, :3].T + T[:3, 3]
    ok = (c[:, 2] >= view.znear_m - radii_m) & (c[:, 2] <= view.zfar_m + radii_m)
    K = view.K
    for axis, f, cc, size in ((0, K[0, 0], K[0, 2], view.width), (1, K[1, 1], K[1, 2], view.height)):
        for edge in (-cc, size - cc):
            n = np.zeros(3)
            n[axis], n[2] = (1.0, -edge / f) if edge > 0 else (-1.0, edge / f)
            ok &= (c @ n) / np.linalg.norm(n) <= radii_m
    return ok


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
    each element's desired mask (for display).
    """
    if method not in METHODS:
        raise ValueError(f"method {method!r} is not one of {', '.join(METHODS)}")
    unplaced = sync_scene(world, mr) | set(hide)
    if viewer is not None:
        unplaced |= {k for k in mr.node_keys(viewer) if k[1] == "head"}
    include = {eid for eid in world.elements if world.present(eid)}
    renders0 = mr.renders
    ids = mr.render_ids(view, include, unplaced)
    counts = np.bincount(ids.ravel(), minlength=max(world.elements) + 1)
    items = []
    for eid in sorted(include):
        if eid == viewer:
            continue
        parts = [(p, T) for p, T in world.part_poses(eid) if (eid, p.group) not in unplaced]
        if parts:
            items.append((eid, parts))
    if method == "naive":
        desired = {}
        for eid, _ in items:
            alone = mr.render_ids(view, {eid}, unplaced) == eid
            desired[eid] = (
                int(np.count_nonzero(alone)),
                (0, view.height, 0, view.width),
                alone if masks else None,
            )
    else:
        desired = _desired_fast(mr, view, items, ids, counts, unplaced, masks)
    out: list[ElementAssessment] = []
    for eid, _ in items:
        vis = int(counts[eid])
        d, rect, mask = desired.get(eid, (0, (0, 0, 0, 0), None))
        if d == 0 and vis == 0:
            continue
        e = world.elements[eid]
        angle = angle_to_axis(view, world.cog_world(eid))
        out.append(ElementAssessment(eid, e.name, e.kind, vis, max(d, vis), angle, e.fixed, rect, mask))
    return Assessment(view, ids, out, mr.renders - renders0)


def _desired_fast(
    mr: MentalRotation,
    view: View,
    items: list,
    ids: np.ndarray,
    counts: np.ndarray,
    unplaced: set[tuple[int, str]],
    want_masks: bool,
) -> dict[int, tuple[int, tuple[int, int, int, int], np.ndarray | None]]:
    """Pr_desired of every element from exact silhouettes (see the module's docstring)."""
    T_cam = view.T_optical_world
    K = view.K
    batch_uv: list[np.ndarray] = []
    batch_edges: list[np.ndarray] = []
    owner: list[int] = []  # element id of each batched part
    other: dict[int, list[Spans]] = {}  # near-plane crossing parts: hull spans
    render: set[int] = set()  # elements with a part that must be rendered alone
    flat = [(eid, part, T) for eid, parts in items for part, T in parts]
    if not flat:
        return {}
    centres = np.array([T[:3, :3] @ part.centre_m + T[:3, 3] for _, part, T in flat])
    radii = np.array([part.radius_m for _, part, _ in flat])
    keep = _in_frustum_all(view, centres, radii)
    for (eid, part, T), inside in zip(flat, keep, strict=True):
        if inside:
            M = T_cam @ T
            p_cam = part.vertices @ M[:3, :3].T + M[:3, 3]
            z = p_cam[:, 2]
            if not part.convex or z.max() > view.zfar_m:
                render.add(eid)
                pw = part.vertices @ T[:3, :3].T + T[:3, 3]
                other.setdefault(eid, []).append(convex_spans(pw, part.mesh.edges_unique, view))
            elif z.min() < view.znear_m:
                pw = part.vertices @ T[:3, :3].T + T[:3, 3]
                other.setdefault(eid, []).append(convex_spans(pw, part.edges, view))
            else:
                batch_uv.append(
                    np.column_stack([K[0, 0] * p_cam[:, 0] / z + K[0, 2], K[1, 1] * p_cam[:, 1] / z + K[1, 2]])
                )
                batch_edges.append(part.edges)
                owner.append(eid)
    lo, hi = batch_edge_spans(batch_uv, batch_edges, view.width, view.height)
    part_counts = np.maximum(hi - lo + 1, 0).sum(axis=1)
    spans: dict[int, list[tuple[int, Spans | None]]] = {}
    for i, eid in enumerate(owner):
        spans.setdefault(eid, []).append((i, None))
    for eid, ss in other.items():
        spans.setdefault(eid, []).extend((-1, s) for s in ss)
    out: dict[int, tuple[int, tuple[int, int, int, int], np.ndarray | None]] = {}
    for eid, entries in spans.items():
        vis = int(counts[eid])
        if len(entries) == 1 and entries[0][0] >= 0 and not want_masks and eid not in render:
            out[eid] = (int(part_counts[entries[0][0]]), (0, 0, 0, 0), None)  # exact up to edge ties
            continue
        ss = [s if i < 0 else spans_from_rows(lo[i], hi[i]) for i, s in entries]
        ss = [s for s in ss if not s.empty]
        if not ss:
            out[eid] = (vis, (0, 0, 0, 0), None)
            continue
        rects = np.array([s.rect() for s in ss])
        rect = (
            int(rects[:, 0].min()),
            int(rects[:, 1].max()),
            int(rects[:, 2].min()),
            int(rects[:, 3].max()),
        )
        r0, r1, c0, c1 = rect
        if eid in render:
            mask = mr.render_ids(view.crop(r0, r1, c0, c1), {eid}, unplaced) == eid
        else:
            mask = ss[0].mask(rect)
            for s in ss[1:]:
                mask |= s.mask(rect)
        sub = ids[r0:r1, c0:c1] == eid
        mask |= sub
        out[eid] = (int(np.count_nonzero(mask)) + vis - int(np.count_nonzero(sub)), rect, mask)
    return out
