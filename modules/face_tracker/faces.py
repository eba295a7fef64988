"""Faces of one image: detect (whole image and overlapping tiles, so that small faces and several
faces are found), mesh, and head pose in the camera. Plain functions on arrays, no I/O."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shared_attention.modules.face_tracker.head_pose import (
    FaceModel,
    FacePose,
    mono_pose,
    stale_reason,
    yaw_pitch_roll_deg,
)
from shared_attention.modules.face_tracker.networks import FaceBox, FaceNetworks, Mesh, iou

#: detections of the same face in the whole image and in tiles merge above this overlap
MERGE_IOU = 0.4
#: tiles are squares of the image's short side, overlapping by half
TILE_OVERLAP = 0.5


@dataclass(frozen=True)
class Face:
    """One face in an image: its detection, mesh (None: the mesh network saw no face), pose in the
    camera (None: no mesh or no fit), yaw/pitch/roll (deg) and, when unusable, why."""

    box: FaceBox
    mesh: Mesh | None
    pose: FacePose | None
    ypr_deg: tuple[float, float, float] | None
    reason: str


def tiles(width: int, height: int) -> list[tuple[float, float, float]]:
    """Square tiles ``(cx, cy, side)`` px covering a non-square image, overlapping by half."""
    side = float(min(width, height))
    long, n_axis = max(width, height), 0 if width >= height else 1
    if long <= side * 1.05:
        return []
    step = side * (1 - TILE_OVERLAP)
    starts = list(np.arange(0.0, long - side, step)) + [long - side]
    out = []
    for s in starts:
        c_long = s + side / 2 - 0.5
        c_short = side / 2 - 0.5
        out.append((c_long, c_short, side) if n_axis == 0 else (c_short, c_long, side))
    return out


def merge(boxes: list[FaceBox]) -> list[FaceBox]:
    """One box per face: the best-scored of boxes that overlap by more than ``MERGE_IOU``."""
    out: list[FaceBox] = []
    for b in sorted(boxes, key=lambda b: -b.score):
        if all(iou(b.box_px, o.box_px) <= MERGE_IOU for o in out):
            out.append(b)
    return out


def detect_faces(nets: FaceNetworks, image: np.ndarray) -> list[FaceBox]:
    """Faces of a whole RGB image: the whole image letterboxed, plus square tiles along its long
    side (a letterboxed wide image leaves small faces under the detector's resolution)."""
    h, w = image.shape[:2]
    boxes = list(nets.detect(image))
    for cx, cy, side in tiles(w, h):
        boxes += nets.detect_in(image, np.array([cx, cy]), side)
    return sorted(merge(boxes), key=lambda b: b.box_px[0])


def estimate(nets: FaceNetworks, image: np.ndarray, box: FaceBox, model: FaceModel, K, D=None) -> Face:
    """Mesh and head pose of one detected face, with the reason when it is not usable."""
    if box.size_px < 1.0:
        return Face(box, None, None, None, "too small: empty box")
    mesh = nets.mesh_refined(image, box)
    if mesh is None:
        return Face(box, None, None, None, "no face mesh: the mesh network sees no face in the box")
    try:
        pose = mono_pose(mesh.points_px, model, K, D)
    except ValueError as e:
        return Face(box, mesh, None, None, f"no pose: {e}")
    ypr = yaw_pitch_roll_deg(pose.T_camera_head)
    return Face(box, mesh, pose, ypr, stale_reason(box.size_px, ypr[0], pose.err_deg))


def faces_in_image(nets: FaceNetworks, image: np.ndarray, model: FaceModel, K, D=None) -> list[Face]:
    """Every face of an RGB image, left to right, with its pose in the camera ``K``."""
    return [estimate(nets, image, b, model, K, D) for b in detect_faces(nets, image)]
