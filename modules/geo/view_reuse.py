"""A view's last assessment, reused while nothing it draws has moved by a pixel's fraction.

Mocap's head poses are never the same twice, but most of a fixating person's consecutive poses
differ by less than a pixel of GEO's 320x240 view (its pixel angle at the centre, 120 deg across,
is 0.6 deg; the head's jitter and the fit's noise are a few tenths of a degree a frame). ``ViewReuse`` keeps,
per view name, the assessment last rendered with what it was drawn from: the view's pose and the
world vertices of every part drawn. A new view of the same name takes that assessment's pixel
counts when every point of every part inside the view frustum moved, as seen from the eyes, by less
than ``tolerance_px`` pixels at the view's centre since that render:

    camera rotation + (eye translation + the part's largest vertex displacement) / its distance

(the part's distance from the eyes is to its world bounding box, which holds it; a part's points
move at most as far as its farthest vertex: it is the hull of them). The comparison is always with
the rendered pose, so drift never accumulates past the tolerance. The angles of the elements to
the line of sight are computed anew (the cone's test is exact in every cycle); only the pixel
counts, the id image and the masks are the render's (the naive method's masks, kept by the render
that asks for them, are rendered when asked).

Given what the decision reads (``cone_rad``, ``current``: the elements within the attentional cone
and the attended one, fixed obstacles left out), the render also stands when the parts that moved
by more belong to none of them and their image rectangles, at the render and now, lie
``APART_PX`` clear of those elements' rectangles: nothing that moved covered or uncovered a pixel
of theirs (another person's trembling head at the edge of the view). The other elements' counts
are then the render's. A part across the near plane (the floor, the viewer's own arm, both
reaching behind the eyes) has the rectangle of what the rasteriser draws of it: clipped there.
A part counts as moved only while in view, now or in the render (one that left the view renders).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.perspective import (
    Assessment,
    _side_normals,
    assess_items,
    element_angles,
    scene_items,
)
from shared_attention.modules.geo.view import View
from shared_attention.modules.geo.world_model import WorldModel

#: The largest displacement (pixels at the view's centre) of anything drawn for which a view's
#: last render still stands: under a pixel, every edge crosses at most one pixel centre a row.
REUSE_PX = 1.0
#: How far apart (pixels) the image rectangles of what moved and of the decision's elements must be
#: for a render to stand beside a larger motion: the tolerance's sub-pixel motion of the rest, and
#: one pixel of the rasteriser's edge rule, on each side.
APART_PX = 2.0

# the corners of a unit box, for the parts' world bounding boxes
_CORNERS = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=float)


@dataclass
class _Drawn:
    """What one view's last render was drawn from."""

    key: tuple  # the view's intrinsics and size, the method, the viewer, the parts drawn
    R_world_optical: np.ndarray
    p_world_eyes: np.ndarray
    vertices: np.ndarray  # every drawn part's world vertices, in the key's order
    poses: list[bytes]
    assessment: Assessment
    # of the render alone, computed at its first reuse test and kept: each part's world box
    # corners, whether that box reached into the view frustum, the part's image rectangle
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    in_view: np.ndarray | None = None
    rects: np.ndarray | None = None


class ViewReuse:
    """Per view name, the last rendered assessment and when it still stands (module docstring)."""

    def __init__(self, tolerance_px: float = REUSE_PX) -> None:
        self.tolerance_px = tolerance_px
        self._drawn: dict[str, _Drawn] = {}
        self._verts: dict[int, tuple[bytes, np.ndarray]] = {}  # id(part) -> (pose, world vertices)
        self._parts: dict[int, object] = {}  # id(part) -> part (kept alive: ids stay theirs)
        self._starts_of: dict[tuple, np.ndarray] = {}
        self._edge_of: dict[int, np.ndarray] = {}  # id(part) -> its mesh's edges
        self.reused = 0
        self.reused_apart = 0  # of them, beside a larger motion away from the decision's elements
        self.rendered = 0

    def assess(
        self,
        world: WorldModel,
        mr: MentalRotation,
        view: View,
        viewer: int | None,
        method: str = "fast",
        masks: bool = False,
        cone_rad: float | None = None,
        current: int = -1,
    ) -> Assessment:
        """``perspective.assess`` of ``view``, or its last render's pixels when they still stand.

        ``cone_rad`` (the attentional cone's half angle with its margin) and ``current`` (the
        attended element) name what the decision reads: the elements within the cone and the
        current one. Given them, a render also stands when what moved by more than the tolerance
        is none of those and its image, before and after, lies apart from theirs (module docstring)."""
        unplaced, include, items = scene_items(world, mr, viewer)
        drawn = []  # every part drawn: the viewer's body too (it occludes), not its head
        owners = []
        for eid in sorted(include):
            for p, T in world.part_poses(eid):
                if (eid, p.group) not in unplaced:
                    drawn.append((p, T))
                    owners.append(eid)
        key = (
            view.K.tobytes(),
            view.width,
            view.height,
            view.znear_m,
            view.zfar_m,
            method,
            viewer,
            tuple(id(p) for p, _ in drawn),
        )
        poses = [T.tobytes() for _, T in drawn]
        verts = np.concatenate([self._world_vertices(p, T, b) for (p, T), b in zip(drawn, poses, strict=True)])
        last = self._drawn.get(view.name)
        fresh = masks and method == "naive"  # the fast method's masks are drawn from the render's spans
        moved = None if fresh or last is None or last.key != key else self._moved(last, view, verts, poses)
        angles = None
        if moved is not None and moved.any() and cone_rad is not None:
            a = last.assessment
            ids = [e.element_id for e in a.elements]
            movers = sorted({owners[i] for i in np.nonzero(moved)[0]})
            extra = [m for m in movers if m not in ids]
            angles = element_angles(world, mr, view, ids + extra, items, unplaced)
            near = {eid for eid, ang in zip(ids + extra, angles, strict=True) if ang <= cone_rad} | {current}
            near = {e for e in near if e in world.elements and e != viewer and not world.elements[e].fixed}
            if self._apart(last, view, verts, moved, owners, near):
                self.reused_apart += 1
                moved = moved & False
            angles = angles[: len(ids)]
        if moved is not None and not moved.any():
            self.reused += 1
            a = last.assessment
            if angles is None:
                angles = element_angles(world, mr, view, [e.element_id for e in a.elements], items, unplaced)
            elements = [
                dataclasses.replace(e, angle_rad=ang, fixed=world.elements[e.element_id].fixed)
                for e, ang in zip(a.elements, angles, strict=True)
            ]
            return Assessment(view, a.ids, elements, 0)
        self.rendered += 1
        a = assess_items(world, mr, view, viewer, method, masks, unplaced, include, items)
        T = view.T_world_optical
        self._drawn[view.name] = _Drawn(key, T[:3, :3].copy(), T[:3, 3].copy(), verts, poses, a)
        return a

    def forget(self) -> None:
        """Render every view next time (the scene changed in a way the poses do not show)."""
        self._drawn.clear()

    def _world_vertices(self, part, T: np.ndarray, pose: bytes) -> np.ndarray:
        got = self._verts.get(id(part))
        if got is None or got[0] != pose:
            got = self._verts[id(part)] = (pose, part.vertices @ T[:3, :3].T + T[:3, 3])
            self._parts[id(part)] = part
        return got[1]

    def _moved(self, last: _Drawn, view: View, verts: np.ndarray, poses: list[bytes]) -> np.ndarray | None:
        """Which drawn parts inside the view frustum moved, as seen from the eyes, by more than
        the tolerance since the render (None: the camera alone turned by more)."""
        T = view.T_world_optical
        R, eyes = T[:3, :3], T[:3, 3]
        c = (float(np.trace(last.R_world_optical.T @ R)) - 1.0) / 2.0
        rotation_rad = math.acos(max(-1.0, min(1.0, c)))
        budget_rad = self.tolerance_px / float(max(view.K[0, 0], view.K[1, 1])) - rotation_rad
        if budget_rad < 0.0:
            return None
        eyes_m = float(np.linalg.norm(eyes - last.p_world_eyes))
        starts = self._starts(last.key)
        if poses == last.poses:
            moved_m = 0.0
        else:  # each part's largest vertex displacement
            moved_m = np.sqrt(np.maximum.reduceat(((verts - last.vertices) ** 2).sum(axis=1), starts))
        lo, hi = np.minimum.reduceat(verts, starts), np.maximum.reduceat(verts, starts)
        gap = np.maximum(np.maximum(lo - eyes, eyes - hi), 0.0)  # eyes to each part's box, per axis
        dist_m = np.sqrt((gap**2).sum(axis=1)) - eyes_m
        moved = ~((eyes_m + moved_m) <= budget_rad * np.maximum(dist_m, 0.0))
        if moved.any():  # only the parts in view count: now, or in the render (one that left the view)
            moved[moved] = _boxes_in_frustum(view, lo[moved], hi[moved]) | self._in_view_then(last, view)[moved]
        return moved

    def _in_view_then(self, last: _Drawn, view: View) -> np.ndarray:
        """Which drawn parts' world boxes reached into the frustum of ``last``'s render (kept)."""
        if last.in_view is None:
            starts = self._starts(last.key)
            last.lo, last.hi = np.minimum.reduceat(last.vertices, starts), np.maximum.reduceat(last.vertices, starts)
            then = dataclasses.replace(view, T_world_optical=_pose(last.R_world_optical, last.p_world_eyes))
            last.in_view = _boxes_in_frustum(then, last.lo, last.hi)
        return last.in_view

    def _apart(
        self, last: _Drawn, view: View, verts: np.ndarray, moved: np.ndarray, owners: list[int], near: set[int]
    ) -> bool:
        """Do the moved parts' images, at the render and now, lie ``APART_PX`` clear of the
        images of the elements ``near`` (the decision's), none of which moved? Then those
        elements' pixels are the render's: nothing that moved covered or uncovered any of them."""
        owner = np.asarray(owners)
        if np.isin(owner[moved], list(near)).any():
            return False
        starts = self._starts(last.key)
        part_near = np.isin(owner, list(near))
        if not part_near.any():
            return True  # the decision reads no pixel of this view (nothing in the cone)
        n = np.diff(np.append(starts, len(verts)))
        edges = [self._edges(i) for i in last.key[-1]]
        K, zn = view.K, view.znear_m
        if last.rects is None:  # the render's rectangles: the same at every reuse test of it
            last.rects = _image_rects(K, last.R_world_optical, last.p_world_eyes, zn, last.vertices, starts, n, edges)
        was = last.rects
        T = view.T_world_optical
        now = _image_rects(K, T[:3, :3], T[:3, 3], zn, verts, starts, n, edges)
        m = np.concatenate([was[moved], now[moved]])
        if np.isnan(m).any():
            return False
        r = now[part_near]
        r[np.isnan(r).any(axis=1)] = (-np.inf, -np.inf, np.inf, np.inf)  # (no vertices: never here)
        m = m[:, None, :]
        overlap = (
            (m[..., 0] - APART_PX <= r[None, :, 2])
            & (r[None, :, 0] <= m[..., 2] + APART_PX)
            & (m[..., 1] - APART_PX <= r[None, :, 3])
            & (r[None, :, 1] <= m[..., 3] + APART_PX)
        )
        return not overlap.any()

    def _edges(self, part_id: int) -> np.ndarray:
        """Every edge (n, 2) of a drawn part's mesh, into its vertices: where a part across the
        near plane is clipped."""
        got = self._edge_of.get(part_id)
        if got is None:
            got = self._edge_of[part_id] = np.asarray(self._parts[part_id].mesh.edges_unique, dtype=np.int64)
        return got

    def _starts(self, key: tuple) -> np.ndarray:
        """Where each drawn part's vertices start in the concatenated array."""
        got = self._starts_of.get(key)
        if got is None:
            n = np.array([len(self._parts[i].vertices) for i in key[-1]])
            if len(self._starts_of) > 64:
                self._starts_of.clear()
            got = self._starts_of[key] = np.cumsum(n) - n
        return got


def _image_rects(
    K: np.ndarray, R_world_optical: np.ndarray, p_world_eyes: np.ndarray, znear_m: float, verts, starts, n, edges
) -> np.ndarray:
    """Each part's image rectangle (u0, v0, u1, v1) in pixels, from its world vertices seen by a
    camera at ``R_world_optical``, ``p_world_eyes``. A part across the near plane is clipped there
    as the rasteriser clips it: its rectangle bounds the vertices in front and the crossings of its
    edges (``edges``: each part's (n, 2) vertex pairs, every edge of its mesh) with the plane; one
    wholly behind covers nothing (an empty rectangle: +inf, +inf, -inf, -inf); NaN for no vertices."""
    p = (verts - p_world_eyes) @ R_world_optical  # optical frame
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K[0, 0] * p[:, 0] / z + K[0, 2]
        v = K[1, 1] * p[:, 1] / z + K[1, 2]
    rect = np.column_stack(
        [
            np.minimum.reduceat(u, starts),
            np.minimum.reduceat(v, starts),
            np.maximum.reduceat(u, starts),
            np.maximum.reduceat(v, starts),
        ]
    )
    for i in np.nonzero(np.minimum.reduceat(z, starts) < znear_m)[0]:
        s = slice(starts[i], starts[i] + n[i])
        q, front = p[s], z[s] >= znear_m
        a, b = edges[i][:, 0], edges[i][:, 1]
        cross = front[a] != front[b]
        qa, qb = q[a[cross]], q[b[cross]]
        t = (znear_m - qa[:, 2]) / (qb[:, 2] - qa[:, 2])
        on = qa + t[:, None] * (qb - qa)  # on the near plane
        us = np.concatenate([u[s][front], K[0, 0] * on[:, 0] / znear_m + K[0, 2]])
        vs = np.concatenate([v[s][front], K[1, 1] * on[:, 1] / znear_m + K[1, 2]])
        rect[i] = (us.min(), vs.min(), us.max(), vs.max()) if len(us) else (np.inf, np.inf, -np.inf, -np.inf)
    rect[n == 0] = np.nan
    return rect


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _boxes_in_frustum(view: View, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Which world boxes (N, 3) corners ``lo``, ``hi`` may reach into the view frustum: those not
    wholly behind the near plane or outside one of its sides."""
    corners = lo[:, None, :] + _CORNERS[None, :, :] * (hi - lo)[:, None, :]  # (N, 8, 3)
    T = view.T_optical_world
    c = corners @ T[:3, :3].T + T[:3, 3]
    behind = np.all(c[:, :, 2] < view.znear_m, axis=1)
    outside = np.any(np.all(c @ _side_normals(view).T > 0.0, axis=1), axis=1)  # (N, 4) -> (N,)
    return ~(behind | outside)
