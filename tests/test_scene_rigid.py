"""scene.rigid: the Kabsch fit, alone and batched, against a known rigid motion."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.scene import rigid
from shared_attention.scene.rigid import degenerate, kabsch, kabsch_many, kabsch_residuals


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q * np.sign(np.linalg.det(q))


def test_kabsch_recovers_a_rigid_motion_with_3_points_and_a_flat_set():
    rng = np.random.default_rng(0)
    for n, flat in ((3, False), (5, False), (6, True)):
        a = rng.normal(0, 0.05, (n, 3))
        if flat:
            a[:, 2] = 0.0  # a flat cap: the cross-covariance is singular
        R, t = _rotation(rng), rng.normal(size=3)
        R_fit, t_fit = kabsch(a, a @ R.T + t)
        np.testing.assert_allclose(R_fit, R, atol=1e-9)
        np.testing.assert_allclose(t_fit, t, atol=1e-9)
        assert np.linalg.det(R_fit) == pytest.approx(1.0)


@pytest.mark.parametrize("one_by_one", [0, rigid.SVD_ONE_BY_ONE])
@pytest.mark.parametrize("problems", [1, 4, 16])
def test_the_batched_fit_is_each_fit_alone(monkeypatch, one_by_one, problems):
    """Both SVD paths of ``kabsch_many`` (OpenCV one by one, numpy's batch) give each weighted
    problem's own ``kabsch`` of the points it weighs."""
    monkeypatch.setattr(rigid, "SVD_ONE_BY_ONE", one_by_one)
    rng = np.random.default_rng(problems)
    a = rng.normal(0, 0.05, (problems, 5, 3))
    b = np.stack([a[s] @ _rotation(rng).T for s in range(problems)]) + rng.normal(0, 0.002, a.shape)
    w = (rng.random((problems, 5)) > 0.3).astype(float)
    w[:, :3] = 1.0
    R, t = kabsch_many(a, b, w)
    for s in range(problems):
        used = w[s] > 0
        R1, t1 = kabsch(a[s][used], b[s][used])
        np.testing.assert_allclose(R[s], R1, atol=1e-9)
        np.testing.assert_allclose(t[s], t1, atol=1e-9)


def test_collinear_points_are_degenerate():
    line = np.outer(np.linspace(0, 0.1, 4), [1.0, 0.5, 0.2])
    assert degenerate(line) and degenerate(line[:2])
    assert not degenerate(np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]]))


def test_the_fit_with_residuals_is_kabsch_and_each_points_distance():
    rng = np.random.default_rng(5)
    a = rng.normal(0, 0.05, (5, 3))
    b = a @ _rotation(rng).T + rng.normal(size=3) + rng.normal(0, 0.003, (5, 3))
    R, t, res = kabsch_residuals(a, b)
    R1, t1 = kabsch(a, b)
    np.testing.assert_allclose(R, R1, atol=1e-12)
    np.testing.assert_allclose(t, t1, atol=1e-12)
    np.testing.assert_allclose(res, np.linalg.norm(a @ R1.T + t1 - b, axis=1), atol=1e-12)
