"""REP-155 and REP-103 frames from our messages: plain functions over numpy arrays.

- ``face_<person>``: the head frame, X forward, Y left, Z up (our ``T_world_head``).
- ``gaze_<person>``: at the eyes, Z along the gaze, X right, Y down (an optical frame), child of
  ``face_<person>``.
- ``head``: the robot's head (neck kinematics of scene/robot.py); ``<camera>_camera_optical_frame``
  children of ``head`` (X right, Y down, Z forward).
- ``object_<name>``: an object's frame as ViMan tracks it.
All roots are ``world`` (Z up).
"""

from __future__ import annotations

import numpy as np
from shared_attention.scene.transforms import invert, make_T

WORLD = "world"
ROBOT_HEAD = "head"


def face_frame(person: str) -> str:
    return f"face_{person}"


def gaze_frame(person: str) -> str:
    return f"gaze_{person}"


def object_frame(name: str) -> str:
    return f"object_{name}"


def camera_frame(camera: str) -> str:
    return f"{camera}_camera_optical_frame"


def T_world_gaze(T_world_head: np.ndarray, gaze_origin_m: np.ndarray, gaze_dir: np.ndarray) -> np.ndarray:
    """The gaze frame: Z along ``gaze_dir``, X to the head's right (orthogonal to Z), Y = Z x X (down)."""
    z = np.asarray(gaze_dir, dtype=float)
    n = np.linalg.norm(z)
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"gaze direction {tuple(z)} has no length")
    z = z / n
    left = T_world_head[:3, 1]
    x = -(left - np.dot(left, z) * z)
    n = np.linalg.norm(x)
    if n < 1e-9:  # gazing along the head's Y axis: take the head's up axis to define "down"
        up = T_world_head[:3, 2]
        y = -(up - np.dot(up, z) * z)
        y /= np.linalg.norm(y)
        x = np.cross(y, z)
    else:
        x /= n
    y = np.cross(z, x)
    return make_T(np.column_stack([x, y, z]), np.asarray(gaze_origin_m, dtype=float))


def T_face_gaze(T_world_head: np.ndarray, gaze_origin_m: np.ndarray, gaze_dir: np.ndarray) -> np.ndarray:
    return invert(T_world_head) @ T_world_gaze(T_world_head, gaze_origin_m, gaze_dir)
