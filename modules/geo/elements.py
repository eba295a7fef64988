"""The elements of GEO's world model: objects, persons, robots and obstacles, with stable ids.

Ids: objects keep their catalogue id (1..99), obstacles 100 + index (100..199), persons
200 + index (200..299), robots 300. A person is one element (body and head); a robot is one
element (body and head). Each element is a list of ``ElementPart``: a mesh in its own frame that
the world model places in the world (static parts once, moving parts every update: a person's
head from the mocap pose, the robot's head from its joint state, an object from ViMan).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from shared_attention.scene.meshes import person_body_meshes
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import make_T

KINDS = ("object", "person", "robot", "obstacle")
OBSTACLE_BASE, PERSON_BASE, ROBOT_BASE = 100, 200, 300
#: The robot's name as an element and an attention target, whatever its model is called.
ROBOT_TARGET = "robot"


class DegenerateMeshError(ValueError):
    """A mesh that cannot be rendered or measured (no faces, NaN vertices, zero volume)."""


@dataclass
class ElementPart:
    """A mesh in the part's frame. ``moving``: ``head`` (person), ``neck`` (robot), ``pose``
    (an object from ViMan) or ``<side>_arm`` / ``<side>_hand`` (a person's hand that follows a
    wrist marker: a unit box posed and scaled by the posture); static parts carry their world
    transform in ``T_world_part``."""

    name: str
    mesh: trimesh.Trimesh
    convex: bool
    moving: str = ""
    T_world_part: np.ndarray = field(default_factory=lambda: np.eye(4))
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    radius_m: float = 0.0  # bounding sphere about ``centre_m`` (part frame), for frustum culling
    centre_m: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def group(self) -> str:
        """The render node this part is drawn in: all static parts of an element share one node,
        all parts moving together (an object's parts, a head) another."""
        return self.moving or "static"

    def __post_init__(self) -> None:
        if not len(self.edges):
            self.edges = feature_edges(self.mesh)
        self.edge_planes = edge_planes(self.mesh, self.edges)  # part frame
        self.vertices = np.array(self.mesh.vertices, dtype=float)  # plain array: faster than trimesh's
        lo, hi = self.mesh.bounds
        self.centre_m = (lo + hi) / 2.0
        self.radius_m = float(np.linalg.norm(self.mesh.vertices - self.centre_m, axis=1).max())


@dataclass
class Element:
    element_id: int
    name: str
    kind: str
    parts: list[ElementPart]
    fixed: bool = False  # a fixed obstacle: occludes, never a target
    p_local_cog: np.ndarray = field(default_factory=lambda: np.zeros(3))  # in the frame of moving "pose"


def checked_mesh(mesh: trimesh.Trimesh, what: str) -> trimesh.Trimesh:
    """The mesh if it can be rendered and measured, else a ``DegenerateMeshError`` naming it."""
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if len(f) == 0 or len(v) < 4:
        raise DegenerateMeshError(f"{what}: mesh has {len(v)} vertices and {len(f)} faces")
    if not np.all(np.isfinite(v)):
        raise DegenerateMeshError(f"{what}: mesh has non-finite vertices")
    ext = v.max(axis=0) - v.min(axis=0)
    if np.count_nonzero(ext > 1e-6) < 3:
        raise DegenerateMeshError(f"{what}: mesh is flat or a point (extents {ext.round(6).tolist()} m)")
    if float(np.max(ext)) > 100.0:
        raise DegenerateMeshError(f"{what}: mesh is {float(np.max(ext)):.0f} m across")
    return mesh


def edge_planes(mesh: trimesh.Trimesh, edges: np.ndarray) -> np.ndarray:
    """The planes (n_edges, 2, 4) of the two faces beside each edge, ``n . p = d`` as (n, d) with
    outward unit normals ``n`` in the mesh's frame; NaN for an edge with no two faces (open): it
    bounds a silhouette from any side. An edge lies on the outline of a convex mesh's image only
    when one of its faces turns to the eyes and the other away (``silhouette.outline_edges``)."""
    out = np.full((len(edges), 2, 4), np.nan)
    if not len(edges) or not len(mesh.faces):
        return out
    normals = np.asarray(mesh.face_normals, dtype=float)
    offsets = np.einsum("ij,ij->i", normals, np.asarray(mesh.vertices, dtype=float)[mesh.faces[:, 0]])
    planes = np.column_stack([normals, offsets])
    beside = {
        (int(a), int(b)): (int(f), int(g))
        for (a, b), (f, g) in zip(np.sort(mesh.face_adjacency_edges, axis=1), mesh.face_adjacency, strict=True)
    }
    for i, (a, b) in enumerate(np.sort(edges, axis=1)):
        got = beside.get((int(a), int(b)))
        if got is not None:
            out[i, 0], out[i, 1] = planes[got[0]], planes[got[1]]
    return out


def feature_edges(mesh: trimesh.Trimesh) -> np.ndarray:
    """The edges that can bound a silhouette: those between faces that are not coplanar (the
    diagonals of a box's sides or the spokes of a cylinder's caps never do), plus open edges."""
    adj_edges = mesh.face_adjacency_edges
    sharp = adj_edges[mesh.face_adjacency_angles > 1e-6]
    counts: dict[tuple[int, int], int] = {}
    for a, b in np.sort(mesh.edges, axis=1):
        counts[(int(a), int(b))] = counts.get((int(a), int(b)), 0) + 1
    open_edges = np.array([k for k, n in counts.items() if n == 1], dtype=np.int64).reshape(-1, 2)
    return np.vstack([sharp, open_edges]).astype(np.int64)


def _part(
    name: str, mesh: trimesh.Trimesh, what: str, moving: str = "", T_world_part: np.ndarray | None = None
) -> ElementPart:
    mesh = checked_mesh(mesh, what)
    return ElementPart(name, mesh, is_convex(mesh), moving, np.eye(4) if T_world_part is None else T_world_part)


def vertex_components(n_vertices: int, edges: np.ndarray) -> int:
    """How many connected groups of vertices the edges (M, 2) make (a vertex on no edge is a group
    of its own): labels propagated to their minimum along the edges, with pointer jumping."""
    labels = np.arange(n_vertices)
    if len(edges):
        a, b = edges[:, 0], edges[:, 1]
        while True:
            new = labels.copy()
            m = np.minimum(labels[a], labels[b])
            np.minimum.at(new, a, m)
            np.minimum.at(new, b, m)
            new = new[new]
            if np.array_equal(new, labels):
                break
            labels = new
    return len(np.unique(labels))


def is_convex(mesh: trimesh.Trimesh) -> bool:
    """``trimesh.Trimesh.is_convex``, with the body count computed here: trimesh's asks scipy's
    sparse graphs, and GEO's processes load no scipy (~35 MB of private memory with networkx)."""
    if mesh.is_empty or not mesh.is_watertight or vertex_components(len(mesh.vertices), mesh.edges_unique) != 1:
        return False
    nonzero = mesh.area_faces > trimesh.tol.zero
    adj_ok = nonzero[mesh.face_adjacency].all(axis=1)
    if not adj_ok.any():
        return False
    return bool(mesh.face_adjacency_projections[adj_ok].max() < trimesh.tol.planar * mesh.scale)


def head_mesh_local(extents_m: np.ndarray) -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    m.apply_scale(np.asarray(extents_m) / 2.0)
    return m


def build_elements(knowledge: Knowledge) -> list[Element]:
    """Every element of the knowledge, in id order; raises ``DegenerateMeshError`` on a bad mesh."""
    out: list[Element] = []
    for o in knowledge.objects:
        parts = [
            _part(f"{o.name}[{j}]", p.mesh(), f"object {o.name!r} part {j}", moving="pose")
            for j, p in enumerate(o.parts)
        ]
        out.append(Element(o.object_id, o.name, "object", parts, p_local_cog=np.asarray(o.p_object_cog)))
    for i, ob in enumerate(knowledge.obstacles):
        out.append(
            Element(
                OBSTACLE_BASE + i,
                ob.name,
                "obstacle",
                [_part(ob.name, ob.mesh(), f"obstacle {ob.name!r}")],
                fixed=True,
            )
        )
    for i, p in enumerate(knowledge.persons):
        # a hand with a wrist marker or a hand cluster follows it: its hand and arm are unit boxes posed (and
        # scaled) by the posture (WorldModel.part_pose); the rest of the body stays put
        follow = {f"{side}_{what}" for side in (*p.wrist_markers, *p.hand_clusters) for what in ("arm", "hand")}
        parts = [_part(n, m, f"person {p.name!r} {n}") for n, m in person_body_meshes(p).items() if n not in follow]
        parts += [
            _part(n, trimesh.creation.box(extents=(1.0, 1.0, 1.0)), f"person {p.name!r} {n}", moving=n)
            for n in sorted(follow)
        ]
        parts.append(_part("head", head_mesh_local(p.head_extents_m()), f"person {p.name!r} head", moving="head"))
        out.append(Element(PERSON_BASE + i, p.name, "person", parts))
    r = knowledge.robot
    parts = [_part(n, trimesh.creation.box(extents=ext, transform=T), f"robot {n}") for n, ext, T in r.body_boxes()]
    ext, _ = r.head_box(0.0, 0.0)
    T_head_part = make_T(p=np.array([0.0, 0.0, 0.04]))  # as RobotModel.head_box
    parts.append(_part("head", trimesh.creation.box(extents=ext, transform=T_head_part), "robot head", moving="neck"))
    # The robot is a target (a person who looks at its head attends 'robot'); its own views leave
    # it out as the viewer, and GEO never makes it a head target (it cannot look at itself).
    out.append(Element(ROBOT_BASE, ROBOT_TARGET, "robot", parts))
    out.sort(key=lambda e: e.element_id)
    return out
