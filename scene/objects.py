"""Objects and fixed obstacles: shapes, colours, and the AprilTags on objects.

An object's frame sits at the centre of its bounding box (X forward, Y left, Z up), which is also
its centre of gravity. A tag's frame is the AprilTag libraries' one: X right, Y down, Z into the
tag, origin at the tag's centre; ``size_m`` is the edge of the black square.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from shared_attention.scene.transforms import make_T

if TYPE_CHECKING:  # imported where a mesh is built: ~46 MB that the components without meshes never load
    import trimesh

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
#: the sections of a cylinder part's mesh
CYLINDER_SECTIONS = 32


@dataclass(frozen=True)
class Part:
    """A primitive: ``box`` (size x y z) or ``cylinder`` (size: diameter, diameter, height)."""

    shape: str
    size_m: np.ndarray
    T_object_part: np.ndarray = field(default_factory=lambda: np.eye(4))

    def vertices(self) -> np.ndarray:
        """(n, 3) float: the vertices of ``mesh()`` in the object's frame, without building it: a
        box's corners; a cylinder's rims at ``CYLINDER_SECTIONS`` angles and its caps' centres."""
        if self.shape == "box":
            half = np.asarray(self.size_m, dtype=float) / 2.0
            signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
            local = signs * half
        elif self.shape == "cylinder":
            r, h = self.size_m[0] / 2.0, self.size_m[2] / 2.0
            a = 2.0 * np.pi * np.arange(CYLINDER_SECTIONS) / CYLINDER_SECTIONS
            rim = np.column_stack([r * np.cos(a), r * np.sin(a)])
            local = np.vstack([np.column_stack([rim, np.full(len(a), z)]) for z in (-h, h)] + [[0, 0, -h], [0, 0, h]])
        else:
            raise ValueError(f"unknown part shape {self.shape!r} (box, cylinder)")
        T = np.asarray(self.T_object_part, dtype=float)
        return local @ T[:3, :3].T + T[:3, 3]

    def mesh(self) -> trimesh.Trimesh:
        import trimesh

        if self.shape == "box":
            m = trimesh.creation.box(extents=self.size_m)
        elif self.shape == "cylinder":
            r, h = self.size_m[0] / 2.0, self.size_m[2]
            m = trimesh.creation.cylinder(radius=r, height=h, sections=CYLINDER_SECTIONS)
        else:
            raise ValueError(f"unknown shape {self.shape!r}")
        m.apply_transform(self.T_object_part)
        return m


@dataclass(frozen=True)
class TagModel:
    family: str
    tag_id: int
    size_m: float
    face: str
    offset_m: tuple[float, float]  # along the face's right and up directions, from its centre
    T_object_tag: np.ndarray


@dataclass(frozen=True)
class ObjectModel:
    object_id: int
    name: str
    parts: tuple[Part, ...]
    colour: tuple[float, float, float]
    tags: tuple[TagModel, ...] = ()
    movable: bool = True

    @property
    def extents_m(self) -> np.ndarray:
        """(3,) float: the edges of the axis-aligned box around every part's mesh vertices, from
        the vertices alone (``Part.vertices``), as the mesh's bounding box gives them."""
        v = np.vstack([p.vertices() for p in self.parts])
        return v.max(axis=0) - v.min(axis=0)

    def mesh(self) -> trimesh.Trimesh:
        import trimesh

        meshes = [p.mesh() for p in self.parts]
        return meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)

    @property
    def p_object_cog(self) -> np.ndarray:
        """The centre of gravity in the object frame: the frame's origin by construction."""
        return np.zeros(3)


def tag_pose_on_face(
    extents_m: np.ndarray, face: str, offset_m: tuple[float, float], standoff_m: float = 0.0005
) -> np.ndarray:
    """``T_object_tag`` for a tag lying on a face of a box of ``extents_m`` centred at the origin.

    Seen from outside the face, the tag's X points right and Y down, with "up" being +Z for side
    faces and +X for the top and bottom faces.
    """
    if face not in FACES:
        raise ValueError(f"face {face!r} is not one of {', '.join(FACES)}")
    axis = "xyz".index(face[1])
    n = np.zeros(3)
    n[axis] = 1.0 if face[0] == "+" else -1.0
    up = np.array([0.0, 0.0, 1.0]) if axis != 2 else np.array([1.0, 0.0, 0.0])
    right = np.cross(-n, up)
    x, y, z = right, -up, -n
    centre = n * (extents_m[axis] / 2.0 + standoff_m) + offset_m[0] * right + offset_m[1] * up
    return make_T(np.column_stack([x, y, z]), centre)


def tag_corners_tag(size_m: float) -> np.ndarray:
    """The tag's corners in its frame, in the AprilTag 3 library's order (counter-clockwise in the
    image, starting bottom-left): (-s,+s), (+s,+s), (+s,-s), (-s,-s) with s = size/2."""
    s = size_m / 2.0
    return np.array([[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]])


@dataclass(frozen=True)
class Obstacle:
    """A fixed part of the environment: occludes, is never an attention target."""

    name: str
    parts: tuple[Part, ...]
    T_world_obstacle: np.ndarray
    colour: tuple[float, float, float]

    def mesh(self) -> trimesh.Trimesh:
        import trimesh

        meshes = [p.mesh() for p in self.parts]
        m = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
        m.apply_transform(self.T_world_obstacle)
        return m
