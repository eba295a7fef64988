"""The one frame type every source produces, and the axis mapping of foreign coordinate systems."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Rotation from a Y-up world (X, Y up, Z toward the viewer: Motive's default, many C3D files) to ours
#: (Z up): x' = x, y' = -z, z' = y. Right-handed both ways.
R_ZUP_FROM_YUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


#: X up: x' = -z, y' = y, z' = x.
R_ZUP_FROM_XUP = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def axis_rotation(up_axis: str) -> np.ndarray:
    """Rotation taking a source's coordinates into ours (Z up), for ``up_axis`` "z" (none), "y" or "x",
    or one of them negated ("-y": a half turn about X after the "y" mapping)."""
    a = up_axis.strip().lower()
    neg = a.startswith("-")
    up = a.lstrip("+-")
    R = {"z": np.eye(3), "y": R_ZUP_FROM_YUP, "x": R_ZUP_FROM_XUP}.get(up)
    if R is None or len(a) - len(up) > 1:
        raise ValueError(f"up axis must be x, y or z, optionally signed (+y, -z), got {up_axis!r}")
    return np.diag([1.0, -1.0, -1.0]) @ R if neg else R


def canonical_axis(up_axis: str) -> str:
    """``"+Y"`` -> ``"y"``, ``"-z"`` -> ``"-z"``."""
    a = up_axis.strip().lower()
    axis_rotation(a)
    return a.lstrip("+") if not a.startswith("-") else a


@dataclass
class SourceFrame:
    """Markers (M, 3) in our world frame (m): an array, or a list of (x, y, z) tuples (a decoded
    ``MarkerFrame``'s), labels (or None), rigid bodies name -> T_world_body (and their ids ->
    names, where the source numbers them)."""

    stamp_ns: int
    frame_number: int
    positions_m: np.ndarray | list[tuple[float, float, float]]
    labels: list[str] | None = None
    rigid_bodies: dict[str, np.ndarray] = field(default_factory=dict)
    rigid_body_errors_m: dict[str, float] = field(default_factory=dict)
    rigid_body_ids: dict[int, str] = field(default_factory=dict)
