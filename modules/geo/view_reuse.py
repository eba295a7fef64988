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


class ViewReuse:
    """Per view name, the last rendered assessment and when it still stands (module docstring)."""

    def __init__(self, tolerance_px: float = REUSE_PX) -> None:
        self.tolerance_px = tolerance_px
        self._drawn: dict[str, _Drawn] = {}
        self._verts: dict[int, tuple[bytes, np.ndarray]] = {}  # id(part) -> (pose, world vertices)
        self._parts: dict[int, object] = {}  # id(part) -> part (kept alive: ids stay theirs)
        self._starts_of: dict[tuple, np.ndarray] = {}
        self.reused = 0
        self.rendered = 0

    def assess(
        self,
        world: WorldModel,
        mr: MentalRotation,
        view: View,
        viewer: int | None,
        method: str = "fast",
        masks: bool = False,
    ) -> Assessment:
        """``perspective.assess`` of ``view``, or its last render's pixels when they still stand."""
        unplaced, include, items = scene_items(world, mr, viewer)
        drawn = []  # every part drawn: the viewer's body too (it occludes), not its head
        for eid in sorted(include):
            for p, T in world.part_poses(eid):
                if (eid, p.group) not in unplaced:
                    drawn.append((p, T))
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
        if not fresh and last is not None and last.key == key and self._stands(last, view, verts, poses):
            self.reused += 1
            a = last.assessment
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

    def _stands(self, last: _Drawn, view: View, verts: np.ndarray, poses: list[bytes]) -> bool:
        T = view.T_world_optical
        R, eyes = T[:3, :3], T[:3, 3]
        c = (float(np.trace(last.R_world_optical.T @ R)) - 1.0) / 2.0
        rotation_rad = math.acos(max(-1.0, min(1.0, c)))
        budget_rad = self.tolerance_px / float(max(view.K[0, 0], view.K[1, 1])) - rotation_rad
        if budget_rad < 0.0:
            return False
        eyes_m = float(np.linalg.norm(eyes - last.p_world_eyes))
        starts = self._starts(last.key)
        if poses == last.poses:
            moved_m = 0.0
        else:  # each part's largest vertex displacement
            moved_m = np.sqrt(np.maximum.reduceat(((verts - last.vertices) ** 2).sum(axis=1), starts))
        lo, hi = np.minimum.reduceat(verts, starts), np.maximum.reduceat(verts, starts)
        gap = np.maximum(np.maximum(lo - eyes, eyes - hi), 0.0)  # eyes to each part's box, per axis
        dist_m = np.sqrt((gap**2).sum(axis=1)) - eyes_m
        far = (eyes_m + moved_m) <= budget_rad * np.maximum(dist_m, 0.0)
        if np.all(far):
            return True
        return not _boxes_in_frustum(view, lo[~far], hi[~far]).any()  # only the parts in view count

    def _starts(self, key: tuple) -> np.ndarray:
        """Where each drawn part's vertices start in the concatenated array."""
        got = self._starts_of.get(key)
        if got is None:
            n = np.array([len(self._parts[i].vertices) for i in key[-1]])
            if len(self._starts_of) > 64:
                self._starts_of.clear()
            got = self._starts_of[key] = np.cumsum(n) - n
        return got


def _boxes_in_frustum(view: View, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Which world boxes (N, 3) corners ``lo``, ``hi`` may reach into the view frustum: those not
    wholly behind the near plane or outside one of its sides."""
    corners = lo[:, None, :] + _CORNERS[None, :, :] * (hi - lo)[:, None, :]  # (N, 8, 3)
    T = view.T_optical_world
    c = corners @ T[:3, :3].T + T[:3, 3]
    behind = np.all(c[:, :, 2] < view.znear_m, axis=1)
    outside = np.any(np.all(c @ _side_normals(view).T > 0.0, axis=1), axis=1)  # (N, 4) -> (N,)
    return ~(behind | outside)
