"""Camera calibration in the ROS ``camera_info`` YAML format, plus each camera's mount on the head.

The file is what ROS's ``camera_calibration`` writes (``image_width``, ``image_height``,
``camera_name``, ``camera_matrix``, ``distortion_model``, ``distortion_coefficients``,
``rectification_matrix``, ``projection_matrix``), with one key of ours that ROS does not have:
``T_head_camera: {position_m: [x, y, z], quat_xyzw: [x, y, z, w]}``, the camera's optical frame
(X right, Y down, Z forward) in the robot's head frame. Every error names the file, line and key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from shared_attention.interfaces.messages import CameraInfo, Pose
from shared_attention.scene.transforms import T_from_pose, pose_from_T
from shared_attention.scene.yamlread import Node, ScenarioError, load_yaml, parse_yaml

CalibrationError = ScenarioError
DISTORTION_MODELS = {"plumb_bob": (4, 5, 8, 12, 14), "rational_polynomial": (8, 12, 14), "equidistant": (4,)}
ROS_KEYS = {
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
class Calibration:
    """A pinhole camera with distortion, and where it sits on the head (None when not given)."""

    camera: str
    width: int
    height: int
    K: np.ndarray
    D: np.ndarray = field(default_factory=lambda: np.zeros(5))
    distortion_model: str = "plumb_bob"
    T_head_camera: np.ndarray | None = None

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.D != 0.0))

    def to_camera_info(self) -> CameraInfo:
        T = np.eye(4) if self.T_head_camera is None else self.T_head_camera
        p, q = pose_from_T(T)
        return CameraInfo(
            camera=self.camera,
            width=self.width,
            height=self.height,
            K=tuple(float(x) for x in self.K.ravel()),
            D=[float(x) for x in self.D],
            distortion_model=self.distortion_model,
            T_head_camera=Pose(p, q),
        )


def from_camera_info(info: CameraInfo) -> Calibration:
    """A calibration from a message, checked (a bad K or distortion raises ``ValueError``)."""
    K = np.array(info.K, dtype=float).reshape(3, 3)
    where = f"camera_info of {info.camera!r}"
    _check_K(K, lambda msg: ValueError(f"{where}: K: {msg}"))
    if info.width <= 0 or info.height <= 0:
        raise ValueError(f"{where}: size {info.width}x{info.height} is not positive")
    D = np.array(info.D, dtype=float) if info.D else np.zeros(5)
    _check_D(info.distortion_model, len(D), lambda msg: ValueError(f"{where}: D: {msg}"))
    T = T_from_pose(info.T_head_camera.position_m, info.T_head_camera.quat_xyzw)
    return Calibration(info.camera, info.width, info.height, K, D, info.distortion_model, T)


def _check_K(K: np.ndarray, err) -> None:
    if not np.all(np.isfinite(K)):
        raise err("not finite")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise err(f"focal lengths must be positive, got fx={K[0, 0]:g} fy={K[1, 1]:g}")
    if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0:
        raise err(f"not a camera matrix (last row must be 0 0 1): {K.ravel().tolist()}")


def _check_D(model: str, n: int, err) -> None:
    if model not in DISTORTION_MODELS:
        raise err(f"unknown distortion model {model!r} (known: {', '.join(DISTORTION_MODELS)})")
    if n not in DISTORTION_MODELS[model]:
        raise err(f"{model} needs {' or '.join(map(str, DISTORTION_MODELS[model]))} coefficients, got {n}")


def _matrix(node: Node, key: str, rows: int | None, cols: int | None) -> np.ndarray:
    m = node.mapping(key)
    m.check_keys({"rows", "cols", "data"})
    r, c = m.int("rows", lo=1, hi=16), m.int("cols", lo=1, hi=16)
    if (rows is not None and r != rows) or (cols is not None and c != cols):
        raise m.error(f"expected {rows or r}x{cols or c}, got {r}x{c}")
    data = m.vec("data", r * c)
    return np.array(data).reshape(r, c)


def parse_calibration(root: Node, require_mount: bool = False) -> Calibration:
    """A calibration from a parsed YAML document; ``require_mount`` makes ``T_head_camera`` required."""
    if not isinstance(root.value, dict):
        raise root.error("expected a mapping of camera_info keys")
    root.check_keys(ROS_KEYS)
    width, height = root.int("image_width", lo=1, hi=65536), root.int("image_height", lo=1, hi=65536)
    K = _matrix(root, "camera_matrix", 3, 3)
    _check_K(K, lambda msg: root.error(msg, "camera_matrix"))
    model = root.str("distortion_model", "plumb_bob")
    D = (
        _matrix(root, "distortion_coefficients", 1, None).ravel()
        if root.has("distortion_coefficients")
        else np.zeros(5)
    )
    _check_D(model, len(D), lambda msg: root.error(msg, "distortion_coefficients"))
    if root.has("rectification_matrix"):
        R = _matrix(root, "rectification_matrix", 3, 3)
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-4):
            raise root.error("not a rotation matrix", "rectification_matrix")
    if root.has("projection_matrix"):
        _matrix(root, "projection_matrix", 3, 4)
    T = None
    if root.has("T_head_camera"):
        m = root.mapping("T_head_camera")
        m.check_keys({"position_m", "quat_xyzw"})
        p, q = m.vec("position_m", 3), np.array(m.vec("quat_xyzw", 4))
        if not 0.9 < np.linalg.norm(q) < 1.1:
            raise m.error(f"not a unit quaternion (norm {np.linalg.norm(q):.3f})", "quat_xyzw")
        T = T_from_pose(p, q / np.linalg.norm(q))
    elif require_mount:
        raise root.error("missing (the camera's pose in the head frame)", "T_head_camera")
    name = root.str("camera_name", "camera")
    return Calibration(name, width, height, K, D, model, T)


def load_calibration(path: str | Path, require_mount: bool = False) -> Calibration:
    """Read a ROS camera_info YAML file; raises ``CalibrationError`` naming file, line and key."""
    return parse_calibration(load_yaml(path), require_mount)


def loads_calibration(text: str, file: str = "<string>", require_mount: bool = False) -> Calibration:
    return parse_calibration(parse_yaml(text, file), require_mount)


def dumps_calibration(cal: Calibration) -> str:
    """The calibration as ROS camera_info YAML (what ``camera_calibration`` writes), plus the mount."""
    P = np.hstack([cal.K, np.zeros((3, 1))])
    doc: dict = {
        "image_width": cal.width,
        "image_height": cal.height,
        "camera_name": cal.camera,
        "camera_matrix": {"rows": 3, "cols": 3, "data": [float(x) for x in cal.K.ravel()]},
        "distortion_model": cal.distortion_model,
        "distortion_coefficients": {"rows": 1, "cols": len(cal.D), "data": [float(x) for x in cal.D]},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(x) for x in np.eye(3).ravel()]},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [float(x) for x in P.ravel()]},
    }
    if cal.T_head_camera is not None:
        p, q = pose_from_T(cal.T_head_camera)
        doc["T_head_camera"] = {"position_m": list(p), "quat_xyzw": list(q)}
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def save_calibration(cal: Calibration, path: str | Path) -> None:
    Path(path).write_text(dumps_calibration(cal))
