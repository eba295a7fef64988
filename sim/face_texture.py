"""A photographic face on the simulated person's head, so that the robot's cameras see a face that
a face detector finds and whose pose follows the head as a real one does.

The face is the face model's 468 landmarks (scene/face_shape.py: a real face's shape, in the head
frame, eyes at the person's ``p_head_eyes``) as a triangle mesh, textured with the photograph the
model was built from (scikit-image's ``astronaut.png``: Eileen Collins, NASA, public domain) at the
landmarks' own pixels. The head's ellipsoid is pushed back behind the face where they overlap, so
the face stands out of the head with its relief (a turned head foreshortens, its nose occludes).
Each person gets a variant: the photograph (even index) or its mirror image (odd index).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import trimesh
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import Delaunay
from shared_attention.scene.face_shape import EYE_SPAN_MM, MIRROR, PHOTO_SIZE_PX, PHOTO_UV_PX, SHAPE_MM

#: the head's surface sits this far behind the face where both are (m): no z-fighting
BEHIND_FACE_M = 0.004


def photo_rgb() -> np.ndarray:
    """The photograph as RGB uint8, from the installed scikit-image wheel (no download)."""
    try:
        import skimage
    except ImportError:
        raise RuntimeError(
            "scikit-image is not installed: it ships the face photograph (pip install scikit-image)"
        ) from None
    path = Path(skimage.__file__).parent / "data" / "astronaut.png"
    bgr = cv2.imread(str(path))
    if bgr is None or (bgr.shape[1], bgr.shape[0]) != tuple(PHOTO_SIZE_PX):
        raise RuntimeError(f"{path}: missing or not the photograph the face model was built from")
    return np.ascontiguousarray(bgr[:, :, ::-1])


def face_mesh(p_head_eyes_m, eye_span_m: float = EYE_SPAN_MM / 1e3, variant: int = 0) -> trimesh.Trimesh:
    """The face as a mesh in the head frame with texture coordinates ``visual.uv`` into ``photo``
    (the photograph, mirrored for an odd ``variant``); normals out of the face (+X)."""
    pts = np.asarray(SHAPE_MM, float) / 1e3 * (eye_span_m / (EYE_SPAN_MM / 1e3)) + np.asarray(p_head_eyes_m, float)
    uv_px = np.asarray(PHOTO_UV_PX, float)
    w, h = PHOTO_SIZE_PX
    if variant % 2:
        uv_px = uv_px[np.asarray(MIRROR)] * np.array([-1.0, 1.0]) + np.array([w - 1.0, 0.0])
    tri = Delaunay(pts[:, 1:3]).simplices
    n = np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]])
    tri[n[:, 0] < 0] = tri[n[:, 0] < 0][:, [0, 2, 1]]
    uv = np.column_stack([(uv_px[:, 0] + 0.5) / w, 1.0 - (uv_px[:, 1] + 0.5) / h])
    visual = trimesh.visual.TextureVisuals(uv=uv)
    return trimesh.Trimesh(pts, tri, visual=visual, process=False)


def head_behind_face(head: trimesh.Trimesh, face: trimesh.Trimesh) -> trimesh.Trimesh:
    """The head's mesh with its vertices in front of the face moved back behind it (same topology)."""
    v = head.vertices.copy()
    depth = LinearNDInterpolator(face.vertices[:, 1:3], face.vertices[:, 0])
    x_face = depth(v[:, 1:3])
    front = np.isfinite(x_face) & (v[:, 0] > x_face - BEHIND_FACE_M) & (v[:, 0] > 0)
    v[front, 0] = x_face[front] - BEHIND_FACE_M
    return trimesh.Trimesh(v, head.faces, process=False)


def textured_photo(variant: int = 0) -> np.ndarray:
    img = photo_rgb()
    return np.ascontiguousarray(img[:, ::-1]) if variant % 2 else img
