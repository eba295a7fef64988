"""The one frame type every source produces, and the axis mapping of foreign coordinate systems."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Rotation from a Y-up world (X, Y up, Z toward the viewer: Motive's default, many C3D files) to ours
#: (Z up): x' = x, y' = -z, z' = y. Right-handed both ways.
R_ZUP_FROM_YUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def axis_rotation(up_axis: str) -> np.ndarray:
    """Rotation taking a source's coordinates into ours, for ``up_axis`` "z" (none) or "y"."""
    up = up_axis.lower().lstrip("+")
    if up == "z":
        return np.eye(3)
    if up == "y":
        return R_ZUP_FROM_YUP
    raise ValueError(f"up axis must be 'y' or 'z', got {up_axis!r}")


@dataclass
class SourceFrame:
    """Markers (M, 3) in our world frame (m), labels (or None), rigid bodies name -> T_world_body."""

    stamp_ns: int
    frame_number: int
    positions_m: np.ndarray
    labels: list[str] | None = None
    rigid_bodies: dict[str, np.ndarray] = field(default_factory=dict)
    rigid_body_errors_m: dict[str, float] = field(default_factory=dict)
