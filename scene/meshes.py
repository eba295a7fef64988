"""Triangle meshes of the scene's bodies in the world frame, for every renderer (sim and GEO).

Each function returns ``{part_name: trimesh.Trimesh}`` with vertices in the world frame.
"""

from __future__ import annotations

import numpy as np
import trimesh
from shared_attention.scene.objects import ObjectModel, Obstacle
from shared_attention.scene.person import PersonModel, Posture
from shared_attention.scene.robot import RobotModel


def box(extents_m: np.ndarray, T_world_part: np.ndarray) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents_m, transform=T_world_part)


def person_body_meshes(person: PersonModel, posture: Posture | None = None) -> dict[str, trimesh.Trimesh]:
    """Torso, arms and hands (not the head, which moves with the mocap pose)."""
    return {name: box(ext, T) for name, ext, T in person.body_boxes(posture)}


def person_head_mesh(person: PersonModel, T_world_head: np.ndarray) -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    m.apply_scale(person.head_extents_m() / 2.0)
    m.apply_transform(T_world_head)
    return m


def robot_meshes(robot: RobotModel, pan_rad: float, tilt_rad: float) -> dict[str, trimesh.Trimesh]:
    parts = {name: box(ext, T) for name, ext, T in robot.body_boxes()}
    ext, T = robot.head_box(pan_rad, tilt_rad)
    parts["head"] = box(ext, T)
    return parts


def object_mesh(obj: ObjectModel, T_world_object: np.ndarray) -> trimesh.Trimesh:
    m = obj.mesh()
    m.apply_transform(T_world_object)
    return m


def obstacle_mesh(obstacle: Obstacle) -> trimesh.Trimesh:
    return obstacle.mesh()
