"""REP-155 and REP-103 frames from our messages: plain functions over numpy arrays.

- ``face_<faceID>``: the head pose with its origin at the sellion (approximated, as REP-155
  allows, by the midpoint of the eyes: our ``gaze_origin_m``), X forward, Z up (the rotation of
  our ``T_world_head``). Its parent is ``world``: the motion capture is the sensor.
- ``gaze_<faceID>``: collocated with ``face_<faceID>`` (its child, zero translation), Z along the
  gaze, X right, Y down (an optical frame).
- ``person_<personID>``: collocated with the person's face (REP-155, a tracked person with a face).
- ``head``: the robot's head (neck kinematics of scene/robot.py); ``<camera>_camera_optical_frame``
  children of ``head`` (X right, Y down, Z forward), constant.
- ``object_<name>``: an object's frame as ViMan tracks it.
All roots are ``world`` (Z up).
"""

from __future__ import annotations

import re

import numpy as np
from shared_attention.scene.transforms import make_T

WORLD = "world"
ROBOT_HEAD = "head"
#: REP-155 ids end up in topic names (``/humans/persons/<id>/face_id``): a ROS name token
ID_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
#: a face id names where the face comes from: the motion capture's head rigid body of a person
FACE_ID_PREFIX = "mocap_"


def check_id(id_: str) -> str:
    """``id_`` if it can be a REP-155 id inside ROS names, else ``ValueError`` saying why."""
    if not ID_PATTERN.fullmatch(id_):
        raise ValueError(f"{id_!r} cannot be a ROS 2 id (a letter, then letters, digits or '_')")
    return id_


def face_id(person: str) -> str:
    """The face id of a person tracked by the motion capture: one per head rigid body, reused while
    the same person is tracked (REP-155 allows a tracker confident of the identity to reuse it)."""
    return FACE_ID_PREFIX + check_id(person)


def face_frame(face: str) -> str:
    return f"face_{face}"


def gaze_frame(face: str) -> str:
    return f"gaze_{face}"


def person_frame(person: str) -> str:
    return f"person_{person}"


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


def T_world_face(T_world_head: np.ndarray, gaze_origin_m: np.ndarray) -> np.ndarray:
    """REP-155's face frame: the head's rotation, its origin moved to the sellion (the eyes' midpoint)."""
    T = np.array(T_world_head, dtype=float)
    T[:3, 3] = np.asarray(gaze_origin_m, dtype=float)
    return T


def T_face_gaze(T_world_head: np.ndarray, gaze_dir: np.ndarray) -> np.ndarray:
    """The gaze frame in the face frame: no translation (collocated), the optical rotation."""
    R_world_gaze = T_world_gaze(T_world_head, np.zeros(3), gaze_dir)[:3, :3]
    return make_T(T_world_head[:3, :3].T @ R_world_gaze, np.zeros(3))
