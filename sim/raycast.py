"""First hits of rays against a list of triangle meshes, in numpy (no embree, no rtree needed).

Each mesh is first culled by its axis-aligned bounding box (slab test), then the surviving rays
are tested against its triangles (Moller-Trumbore). Good for a few thousand rays against a few
dozen small meshes, which is what the ground truth casts. Meshes are ``RayMesh`` (triangles and
bounds only, cheap to move) or anything with ``triangles`` and ``bounds``, like ``trimesh.Trimesh``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import trimesh


class HasTriangles(Protocol):
    triangles: np.ndarray
    bounds: np.ndarray


@dataclass(frozen=True)
class RayMesh:
    """What a ray cast needs of a mesh: its triangles ``(M, 3, 3)`` and bounds ``(2, 3)``, world m;
    for a convex mesh also its face planes ``(P, 4)`` (outward unit normal, offset: n.x <= d
    inside), which a ray meets by clipping against them (exact, P planes instead of M triangles).
    A mesh from trimesh also keeps its ``vertices`` (V, 3) and ``faces`` (M, 3): moving V vertices
    instead of 3 M corners gives the same triangles and bounds, to the bit, for a fraction of the cost."""

    triangles: np.ndarray
    bounds: np.ndarray
    planes: np.ndarray | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    @classmethod
    def from_trimesh(cls, m: trimesh.Trimesh) -> RayMesh:
        mesh = cls.from_triangles(np.asarray(m.triangles, dtype=float))
        vertices, faces = np.asarray(m.vertices, dtype=float), np.asarray(m.faces)
        if len(np.unique(faces)) != len(vertices):
            return mesh  # a vertex on no face would widen the bounds
        return cls(mesh.triangles, mesh.bounds, mesh.planes, vertices, faces)

    @classmethod
    def from_triangles(cls, triangles: np.ndarray) -> RayMesh:
        flat = triangles.reshape(-1, 3)
        return cls(triangles, np.array([flat.min(axis=0), flat.max(axis=0)]), convex_planes(triangles))

    def transformed(self, T: np.ndarray) -> RayMesh:
        """The mesh moved by a rigid transform ``T``."""
        R, t = T[:3, :3], T[:3, 3]
        vertices = None
        if self.vertices is not None:
            vertices = self.vertices @ R.T + t
            tris, flat = vertices[self.faces], vertices
        else:
            tris = self.triangles @ R.T + t
            flat = tris.reshape(-1, 3)
        planes = None
        if self.planes is not None:
            n = self.planes[:, :3] @ R.T
            planes = np.hstack([n, (self.planes[:, 3] + n @ t)[:, None]])
        return RayMesh(tris, np.array([flat.min(axis=0), flat.max(axis=0)]), planes, vertices, self.faces)


def convex_planes(triangles: np.ndarray, tol_m: float = 1e-7) -> np.ndarray | None:
    """The distinct face planes of a closed convex mesh, outward; None when it is not convex."""
    v0, v1, v2 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    n = np.cross(v1 - v0, v2 - v0)
    length = np.linalg.norm(n, axis=1)
    ok = length > 1e-12
    if not np.any(ok):
        return None
    n = n[ok] / length[ok, None]
    flat = triangles.reshape(-1, 3)
    centre = flat.mean(axis=0)
    d = np.einsum("ij,ij->i", n, v0[ok])
    flip = (n @ centre - d) > 0.0  # the centre must lie inside: normals point away from it
    n[flip], d[flip] = -n[flip], -d[flip]
    planes = np.unique(np.round(np.hstack([n, d[:, None]]), 9), axis=0)
    if np.any(flat @ planes[:, :3].T - planes[:, 3] > tol_m):
        return None  # a vertex outside one face's plane: not convex
    return planes


def convex_distances(origin: np.ndarray, dirs: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Distance along each ray (one origin) to a convex polytope's surface; inf where it misses.
    The products are (P, N), faces by rays: numpy reduces over a leading axis with whole-row
    operations, over a short trailing one slowly."""
    num = (planes[:, 3] - planes[:, :3] @ origin)[:, None]  # >= 0: the origin is inside that face's half-space
    den = planes[:, :3] @ dirs.T  # (P, N)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    t_near = np.where(den < 0.0, t, -np.inf).max(axis=0)
    t_far = np.where(den > 0.0, t, np.inf).min(axis=0)
    parallel_out = np.any((den == 0.0) & (num < 0.0), axis=0)
    hit = (t_near <= t_far) & (t_far > 1e-9) & ~parallel_out
    return np.where(hit, np.maximum(t_near, 0.0), np.inf)


def _slab(origins: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t1, t2 = (lo - origins) * inv, (hi - origins) * inv
    t1 = np.nan_to_num(t1, nan=-np.inf)
    t2 = np.nan_to_num(t2, nan=np.inf)
    tmin = np.minimum(t1, t2).max(axis=1)
    tmax = np.maximum(t1, t2).min(axis=1)
    return tmax >= np.maximum(tmin, 0.0)


def ray_triangles(origins: np.ndarray, dirs: np.ndarray, tris: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Distance along each ray to its nearest triangle of ``tris`` (M, 3, 3); inf where none."""
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(dirs[:, None, :], e2[None, :, :])  # (N, M, 3)
    det = np.einsum("nmk,mk->nm", p, e1)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origins[:, None, :] - v0[None, :, :]
    u = np.einsum("nmk,nmk->nm", s, p) * inv
    q = np.cross(s, e1[None, :, :])
    v = np.einsum("nk,nmk->nm", dirs, q) * inv
    t = np.einsum("mk,nmk->nm", e2, q) * inv
    hit = ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 1e-9)
    return np.where(hit, t, np.inf).min(axis=1)


def convex_distances_many(origin: np.ndarray, dirs: np.ndarray, planes: Sequence[np.ndarray]) -> np.ndarray:
    """``convex_distances`` of every polytope at once, ``(len(planes), N)``: one product and one
    reduction per side for all their faces together (a few dozen small parts cost a handful of
    numpy calls, not a handful each: the truth's cost was numpy's per-call overhead)."""
    if not len(planes):
        return np.empty((0, len(dirs)))
    allp = np.vstack(planes)
    starts = np.cumsum([0] + [len(p) for p in planes[:-1]])
    num = allp[:, 3] - allp[:, :3] @ origin
    den = dirs @ allp[:, :3].T  # (N, sum P)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    t_near = np.maximum.reduceat(np.where(den < 0.0, t, -np.inf), starts, axis=1)
    t_far = np.minimum.reduceat(np.where(den > 0.0, t, np.inf), starts, axis=1)
    hit = (t_near <= t_far) & (t_far > 1e-9)
    out_side = (num < 0.0)[None, :] & (den == 0.0)
    if np.any(out_side):  # parallel to a face and outside it: a miss (rare: exact zeros only)
        hit &= ~np.logical_or.reduceat(out_side, starts, axis=1)
    return np.where(hit, np.maximum(t_near, 0.0), np.inf).T


def hit_distances(origins: np.ndarray, dirs: np.ndarray, meshes: Sequence[HasTriangles]) -> np.ndarray:
    """Distance along each ray to each mesh, ``(len(meshes), N)``, inf where it misses: the first
    hit is the argmin over meshes, and whether a ray meets one mesh alone is a finite entry."""
    one = np.asarray(origins, dtype=float).reshape(-1, 3)
    single = one[0] if len(one) == 1 else None
    origins = np.broadcast_to(np.asarray(origins, dtype=float), dirs.shape)
    out = np.full((len(meshes), len(dirs)), np.inf)
    convex = [i for i, m in enumerate(meshes) if getattr(m, "planes", None) is not None] if single is not None else []
    if convex:  # convex: the rays clipped against their planes, all of them in one pass
        out[convex] = convex_distances_many(single, dirs, [meshes[i].planes for i in convex])
    done = set(convex)
    for i, m in enumerate(meshes):
        if i in done:
            continue
        lo, hi = m.bounds
        sel = np.nonzero(_slab(origins, dirs, lo - 1e-9, hi + 1e-9))[0]
        if len(sel) == 0:
            continue
        tris = m.triangles
        for chunk in np.array_split(sel, max(1, len(sel) * len(tris) // 400_000 + 1)):
            out[i, chunk] = ray_triangles(origins[chunk], dirs[chunk], tris)
    return out


def first_hits(origins: np.ndarray, dirs: np.ndarray, meshes: Sequence[HasTriangles]) -> tuple[np.ndarray, np.ndarray]:
    """For each ray, the index of the first mesh it meets (-1: none) and the distance (inf: none)."""
    if not len(meshes):
        return np.full(len(dirs), -1), np.full(len(dirs), np.inf)
    d = hit_distances(origins, dirs, meshes)
    idx = np.argmin(d, axis=0)
    t = d[idx, np.arange(d.shape[1])]
    return np.where(np.isfinite(t), idx, -1), t
