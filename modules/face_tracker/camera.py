"""A camera for the face tracker, read through the project's one calibration parser
(``scene/calibration.py``: ROS ``camera_info`` YAML plus the optional ``T_head_camera`` mount, or a
``CameraInfo`` message). Errors name file, line and key."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shared_attention.interfaces.messages import CameraInfo
from shared_attention.scene import calibration
from shared_attention.scene.yamlread import ScenarioError

CameraError = ScenarioError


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


def _camera(cal: calibration.Calibration) -> Camera:
    return Camera(cal.camera, cal.width, cal.height, cal.K, cal.D, cal.T_head_camera)


def load_camera(path: str | Path) -> Camera:
    """A ROS camera_info YAML file; ``CameraError`` names the file, line and key."""
    return _camera(calibration.load_calibration(path))


def from_camera_info(info: CameraInfo) -> Camera:
    """A camera from a message (the simulator's), checked: ``ValueError`` on a bad matrix or size."""
    return _camera(calibration.from_camera_info(info))
