"""mocap_client's fit on floats against the project's Kabsch and a plain nearest-point search."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from shared_attention.modules.mocap_client.float_fit import (
    NEAREST_FLOATS_MAX,
    kabsch_floats,
    nearest,
    pose_matrix,
    quat_from_rows,
    transform,
)
from shared_attention.scene.rigid import kabsch_residuals
from shared_attention.scene.transforms import make_T, rot_y, rot_z


@pytest.mark.parametrize("n", [3, 4, 8])
def test_the_float_fit_is_the_projects_kabsch(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = rng.normal(scale=0.08, size=(n, 3))
        T = make_T(rot_z(rng.uniform(-3, 3)) @ rot_y(rng.uniform(-1.5, 1.5)), rng.normal(size=3))
        b = a @ T[:3, :3].T + T[:3, 3] + rng.normal(scale=0.002, size=(n, 3))
        R, t, res = kabsch_floats([tuple(p) for p in a], [tuple(p) for p in b])
        R_ref, t_ref, res_ref = kabsch_residuals(a, b)
        assert np.allclose(R, R_ref, atol=1e-12) and np.allclose(t, t_ref, atol=1e-12)
        assert np.allclose(res, res_ref, atol=1e-12)
        assert np.isclose(np.linalg.det(np.array(R)), 1.0)  # a proper rotation, never a mirror
        assert np.allclose(pose_matrix(R, t)[:3, :3], R_ref)
        assert np.allclose(transform(R, t, [tuple(p) for p in a]), a @ R_ref.T + t_ref)


def test_a_mirrored_set_still_gets_a_rotation():
    a = np.array([[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1], [0.05, 0.05, 0.0]])
    b = a * np.array([-1.0, 1.0, 1.0])  # the best orthogonal map is a reflection
    R, _, _ = kabsch_floats([tuple(p) for p in a], [tuple(p) for p in b])
    R_ref, _, _ = kabsch_residuals(a, b)
    assert np.isclose(np.linalg.det(np.array(R)), 1.0) and np.allclose(R, R_ref, atol=1e-12)


@pytest.mark.parametrize("m", [5, NEAREST_FLOATS_MAX])  # floats, then one numpy call (8 rows)
def test_nearest_is_a_brute_force_search(m):
    rng = np.random.default_rng(m)
    rows = rng.normal(size=(8, 3))
    points = rng.normal(size=(m, 3))
    near, d2 = nearest([tuple(r) for r in rows], points)
    full = ((rows[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
    assert near == full.argmin(axis=1).tolist()
    assert np.allclose(d2, full.min(axis=1), atol=1e-9)


def test_quat_from_rows_is_quat_from_R():
    """The head pose message's quaternion, on floats, is scene.transforms' to the last bit, near
    each of Shepperd's four cases (identity, half turns about x, y and z) included."""
    from shared_attention.scene.transforms import quat_from_R

    rng = np.random.default_rng(2)
    axes = [rng.normal(size=3) * s for s in (0.01, 1.0, 3.0) for _ in range(200)]
    axes += [np.array(a) * (np.pi - 1e-6) for a in ((1, 0, 0), (0, 1, 0), (0, 0, 1))] + [np.zeros(3)]
    for w in axes:
        R = cv2.Rodrigues(np.asarray(w, dtype=float))[0]
        assert quat_from_rows(tuple(tuple(r) for r in R.tolist())) == quat_from_R(R)
