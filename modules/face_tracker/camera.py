"""A camera for the face tracker: ROS ``camera_info`` YAML (the keys ``camera_calibration`` writes,
plus the optional ``T_head_camera`` mount), or a ``CameraInfo`` message. Errors name file, line, key."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shared_attention.interfaces.messages import CameraInfo
from shared_attention.scene.transforms import T_from_pose
from shared_attention.scene.yamlread import Node, ScenarioError, load_yaml

CameraError = ScenarioError
KEYS = {
    "image_width",
    "image_height",
    "camera_name",
    "camera_matrix",
    "distortion_model",
    "distortion_coefficients",
    "rectification_matrix",
    "projection_matrix",
    "T_head_camera",
}


@dataclass(frozen=True)
class Camera:
    """Pinhole ``K`` (3, 3), distortion ``D`` (OpenCV order), image size, and the optical frame in
    the mount's frame (``T_mount_camera``, None when not given)."""

    name: str
    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    T_mount_camera: np.ndarray | None = None


def _matrix(node: Node, key: str, rows: int, cols: int | None) -> np.ndarray:
    m = node.mapping(key)
    r, c = m.int("rows", lo=1, hi=16), m.int("cols", lo=1, hi=16)
    if r != rows or (cols is not None and c != cols):
        raise m.error(f"expected {rows}x{cols or c}, got {r}x{c}")
    return np.array(m.vec("data", r * c)).reshape(r, c)


def parse_camera(root: Node) -> Camera:
    if not isinstance(root.value, dict):
        raise root.error("expected a mapping of camera_info keys")
    root.check_keys(KEYS)
    width, height = root.int("image_width", lo=1, hi=65536), root.int("image_height", lo=1, hi=65536)
    K = _matrix(root, "camera_matrix", 3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]):
        raise root.error(f"not a pinhole camera matrix: {K.ravel().tolist()}", "camera_matrix")
    D = _matrix(root, "distortion_coefficients", 1, None).ravel() if root.has("distortion_coefficients") else None
    if root.str("distortion_model", "plumb_bob") != "plumb_bob":
        raise root.error("only plumb_bob distortion is supported", "distortion_model")
    T = None
    if root.has("T_head_camera"):
        m = root.mapping("T_head_camera")
        q = np.array(m.vec("quat_xyzw", 4))
        if not 0.9 < np.linalg.norm(q) < 1.1:
            raise m.error(f"not a unit quaternion (norm {np.linalg.norm(q):.3f})", "quat_xyzw")
        T = T_from_pose(m.vec("position_m", 3), q / np.linalg.norm(q))
    return Camera(root.str("camera_name", "camera"), width, height, K, np.zeros(5) if D is None else D, T)


def load_camera(path: str | Path) -> Camera:
    """A ROS camera_info YAML file; ``CameraError`` names the file, line and key."""
    return parse_camera(load_yaml(path))


def from_camera_info(info: CameraInfo) -> Camera:
    """A camera from a message (the simulator's), checked: ``ValueError`` on a bad matrix or size."""
    K = np.array(info.K, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or info.width <= 0 or info.height <= 0:
        raise ValueError(f"camera_info of {info.camera!r}: not a pinhole camera {K.ravel().tolist()}")
    D = np.array(info.D, dtype=float) if info.D else np.zeros(5)
    T = T_from_pose(info.T_head_camera.position_m, info.T_head_camera.quat_xyzw)
    return Camera(info.camera, info.width, info.height, K, D, T)
