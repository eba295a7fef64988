"""The neck's joints read from a ``JointState``, by name: the one parser of joint messages."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from shared_attention.interfaces.messages import JointState
from shared_attention.scene.robot import JOINT_NAMES


def joint_positions(names: Sequence[str], values: Sequence[float], wanted: Sequence[str] = JOINT_NAMES) -> np.ndarray:
    """``values`` of the joints ``wanted``, in that order; ValueError when one is absent or the
    lengths differ."""
    if len(names) != len(values):
        raise ValueError(f"joint state has {len(names)} names and {len(values)} values")
    index = {n: i for i, n in enumerate(names)}
    missing = [n for n in wanted if n not in index]
    if missing:
        raise ValueError(f"joint state lacks joint(s) {', '.join(missing)} (has {', '.join(names) or 'none'})")
    return np.array([values[index[n]] for n in wanted], dtype=float)


def neck_joints(msg: JointState) -> tuple[np.ndarray, np.ndarray]:
    """(pan, tilt) positions (rad) and velocities (rad/s, zeros when the message has none)."""
    q = joint_positions(msg.names, msg.position_rad)
    if len(msg.velocity_rad_s) not in (0, len(msg.names)):
        raise ValueError(f"joint state has {len(msg.names)} names and {len(msg.velocity_rad_s)} velocities")
    v = joint_positions(msg.names, msg.velocity_rad_s) if msg.velocity_rad_s else np.zeros(len(JOINT_NAMES))
    return q, v
