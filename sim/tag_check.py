"""Can the robot's cameras see each AprilTag? For checking scenarios, not used while running.

A tag counts as seen by a camera when its four corners project inside the image with a margin,
it faces the camera (the tag's Z axis, into the tag, points away from the camera) and the rays
from the camera to its corners and centre meet nothing before the tag (sim/raycast.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shared_attention.scene.objects import tag_corners_tag
from shared_attention.scene.transforms import invert, transform_points
from shared_attention.sim.player import WorldState
from shared_attention.sim.raycast import first_hits
from shared_attention.sim.truth import SceneMeshes


@dataclass(frozen=True)
class TagView:
    object_name: str
    tag_id: int
    camera: str
    in_image: bool
    facing: bool
    unoccluded: bool
    side_px: float  # mean edge length in the image
    min_side_px: float = 0.0  # shortest edge: small when the tag is seen at a grazing angle

    @property
    def seen(self) -> bool:
        return self.in_image and self.facing and self.unoccluded


def tag_views(
    meshes: SceneMeshes, state: WorldState, pan_rad: float, tilt_rad: float, margin_px: float = 4.0
) -> list[TagView]:
    knowledge = meshes.knowledge
    robot = knowledge.robot
    elements = [m for _, _, m in meshes.elements(state, pan_rad, tilt_rad, with_own_head=True, with_robot_head=False)]
    out = []
    for cam_name, cam in robot.cameras.items():
        T_world_cam = robot.T_world_camera(cam_name, pan_rad, tilt_rad)
        T_cam_world = invert(T_world_cam)
        eye = T_world_cam[:3, 3]
        for obj in knowledge.objects:
            for tag in obj.tags:
                T_world_tag = state.T_world_objects[obj.name] @ tag.T_object_tag
                corners = transform_points(T_world_tag, np.vstack([tag_corners_tag(tag.size_m), [[0, 0, 0]]]))
                p_cam = transform_points(T_cam_world, corners)
                in_front = bool(np.all(p_cam[:, 2] > 0.05))
                uv = cam.project(p_cam) if in_front else np.zeros((5, 2))
                in_image = in_front and bool(
                    np.all(
                        (uv[:, 0] >= margin_px)
                        & (uv[:, 0] <= cam.width - 1 - margin_px)
                        & (uv[:, 1] >= margin_px)
                        & (uv[:, 1] <= cam.height - 1 - margin_px)
                    )
                )
                facing = float(np.dot(T_world_tag[:3, 2], T_world_tag[:3, 3] - eye)) > 0.0
                d = corners - eye
                dist = np.linalg.norm(d, axis=1)
                _, t = first_hits(eye, d / dist[:, None], elements)
                unoccluded = bool(np.all(t >= dist - 1e-3))
                edges = np.linalg.norm(uv[:4] - np.roll(uv[:4], 1, axis=0), axis=1)
                out.append(
                    TagView(
                        obj.name,
                        tag.tag_id,
                        cam_name,
                        in_image,
                        facing,
                        unoccluded,
                        float(np.mean(edges)),
                        float(np.min(edges)),
                    )
                )
    return out
