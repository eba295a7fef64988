"""scene/transforms.py's float conversions against scipy's Rotation (the reference), near the
branch points of Shepperd's method too, and their refusal of a quaternion with no rotation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from shared_attention.scene.transforms import R_from_quat, T_from_pose, look_rotation, pose_from_T, quat_from_R


def _rotations() -> list[np.ndarray]:
    out = list(Rotation.random(2000, random_state=7).as_matrix())
    for axis in np.eye(3):  # half turns and identity: each branch of Shepperd's method
        out.append(Rotation.from_rotvec(np.pi * axis).as_matrix())
        out.append(Rotation.from_rotvec((np.pi - 1e-9) * axis).as_matrix())
    out.append(np.eye(3))
    return out


def test_quat_from_R_matches_scipy_with_w_non_negative():
    for R in _rotations():
        q = np.array(quat_from_R(R))
        ref = Rotation.from_matrix(R).as_quat()
        assert q[3] >= 0.0 and abs(np.linalg.norm(q) - 1.0) < 1e-12
        assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-9  # q and -q: one rotation
        assert np.abs(Rotation.from_quat(q).as_matrix() - R).max() < 1e-9


def test_R_from_quat_normalises_like_scipy_and_refuses_zero_or_nan():
    for q in Rotation.random(500, random_state=3).as_quat():
        assert np.abs(R_from_quat(2.5 * q) - Rotation.from_quat(q).as_matrix()).max() < 1e-12
    for bad in ((0, 0, 0, 0), (np.nan, 0, 0, 1), (np.inf, 0, 0, 1)):
        with pytest.raises(ValueError, match="norm"):
            R_from_quat(bad)


def test_pose_round_trip_and_look_rotation_is_a_rotation_along_forward():
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = look_rotation(np.array([1.0, 0.3, -0.2])), [0.5, -1.0, 1.2]
    pos, q = pose_from_T(T)
    assert np.abs(T_from_pose(pos, q) - T).max() < 1e-12
    R = T[:3, :3]
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-12 and np.linalg.det(R) == pytest.approx(1.0)
    assert R[:, 0] == pytest.approx(np.array([1.0, 0.3, -0.2]) / np.linalg.norm([1.0, 0.3, -0.2]))
    assert look_rotation(np.array([0.0, 0.0, 1.0]))[:, 0] == pytest.approx([0.0, 0.0, 1.0])  # up: no NaN
