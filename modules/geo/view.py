"""A virtual pinhole camera for mental rotation: an agent's eyes or one of the robot's cameras.

Pixel convention (the one of pyrender's ``IntrinsicsCamera`` and of the GL rasteriser): a point
``p_cam`` (optical frame: X right, Y down, Z forward) lands at ``u = fx X/Z + cx``,
``v = fy Y/Z + cy``, and pixel (row r, column c) is covered when its centre ``(c + 0.5, r + 0.5)``
is inside the projected shape. The analytic silhouettes (``silhouette.py``) use the same rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from shared_attention.scene.transforms import R_BODY_OPTICAL, invert, make_T

ZNEAR_M, ZFAR_M = 0.02, 50.0


@dataclass(frozen=True)
class View:
    """Intrinsics ``K`` (pixels, no skew), image size and the optical frame's pose in the world."""

    name: str
    K: np.ndarray
    width: int
    height: int
    T_world_optical: np.ndarray
    znear_m: float = ZNEAR_M
    zfar_m: float = ZFAR_M

    @cached_property
    def T_optical_world(self) -> np.ndarray:
        return invert(self.T_world_optical)

    @property
    def axis_world(self) -> np.ndarray:
        """The line of sight (optical Z) in the world."""
        return self.T_world_optical[:3, 2].copy()

    @property
    def origin_world(self) -> np.ndarray:
        return self.T_world_optical[:3, 3].copy()

    def crop(self, r0: int, r1: int, c0: int, c1: int) -> View:
        """The same camera seeing only rows r0..r1-1 and columns c0..c1-1 (an off-axis crop)."""
        K = self.K.copy()
        K[0, 2] -= c0
        K[1, 2] -= r0
        return View(
            f"{self.name}[{r0}:{r1},{c0}:{c1}]",
            K,
            c1 - c0,
            r1 - r0,
            self.T_world_optical,
            self.znear_m,
            self.zfar_m,
        )


def eye_view(
    name: str, T_world_head: np.ndarray, p_head_eyes: np.ndarray, fov_deg: float, width: int, height: int
) -> View:
    """A person's view: at the eyes, looking along the head's X axis, ``fov_deg`` across the width."""
    if not 1.0 <= fov_deg < 179.0:
        raise ValueError(f"field of view {fov_deg} deg is outside [1, 179)")
    f = (width / 2.0) / np.tan(np.radians(fov_deg) / 2.0)
    K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
    T_world_eyes = T_world_head @ make_T(p=np.asarray(p_head_eyes, dtype=float))
    return View(name, K, width, height, T_world_eyes @ make_T(R_BODY_OPTICAL))


def camera_view(
    name: str,
    K_cam: np.ndarray,
    cam_width: int,
    cam_height: int,
    T_world_camera: np.ndarray,
    width: int,
    height: int,
) -> View:
    """A robot camera (OpenCV intrinsics, pixel centres at integers) rendered at width x height."""
    sx, sy = width / cam_width, height / cam_height
    K = np.array(
        [
            [K_cam[0, 0] * sx, 0.0, (K_cam[0, 2] + 0.5) * sx],
            [0.0, K_cam[1, 1] * sy, (K_cam[1, 2] + 0.5) * sy],
            [0.0, 0.0, 1.0],
        ]
    )
    return View(name, K, width, height, np.asarray(T_world_camera, dtype=float))
