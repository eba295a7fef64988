"""Head-pose geometry on synthetic landmarks (the face model projected through known poses): one
camera and stereo recover the pose, the conventions (yaw to the person's left +, roll with the
left side up +) hold, the error estimate grows with noise, and the stale reasons."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shared_attention.modules.face_tracker.head_pose import (
    MIRROR_INDEX,
    R_CAMERA_FRONTAL,
    SHAPE_M,
    FaceModel,
    mono_pose,
    stale_reason,
    stereo_pose,
    yaw_pitch_roll_deg,
)
from shared_attention.scene.transforms import make_T, rot_x, rot_y, rot_z

K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])


def head_in_camera(yaw_deg: float, pitch_deg: float, roll_deg: float, p_m=(0.0, 0.0, 1.5)) -> np.ndarray:
    """A head at ``p_m`` on the optical axis turned by yaw (about its Z), pitch (its Y), roll (its X)."""
    R = rot_z(math.radians(yaw_deg)) @ rot_y(math.radians(pitch_deg)) @ rot_x(math.radians(roll_deg))
    return make_T(R_CAMERA_FRONTAL @ R, np.array(p_m))


def project(T: np.ndarray, pts: np.ndarray, K=K) -> np.ndarray:
    pc = pts @ T[:3, :3].T + T[:3, 3]
    uv = pc @ K.T
    return uv[:, :2] / uv[:, 2:]


def angle_deg(R1: np.ndarray, R2: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R1.T @ R2) - 1) / 2))))


def test_model_is_symmetric_and_in_head_axes() -> None:
    mirrored = SHAPE_M * np.array([1, -1, 1])
    np.testing.assert_allclose(mirrored[MIRROR_INDEX], SHAPE_M, atol=1e-4)
    nose, chin, forehead = SHAPE_M[1], SHAPE_M[152], SHAPE_M[10]
    assert nose[0] > 0.02  # the nose tip is in front of the eyes (X out of the face)
    assert chin[2] < -0.08 < 0.03 < forehead[2]  # Z up
    assert SHAPE_M[263, 1] > 0 > SHAPE_M[33, 1]  # the left eye (263) on +Y


@pytest.mark.parametrize("ypr", [(0, 0, 0), (30, 0, 0), (-45, 10, 0), (10, -15, 20)])
def test_mono_recovers_the_pose_and_its_angles(ypr) -> None:
    model = FaceModel.for_person()
    T = head_in_camera(*ypr, p_m=(0.1, -0.05, 1.6))
    est = mono_pose(project(T, model.points_head_m), model, K)
    assert angle_deg(est.T_camera_head[:3, :3], T[:3, :3]) < 0.1
    assert np.linalg.norm(est.T_camera_head[:3, 3] - T[:3, 3]) < 1e-3
    on_axis = yaw_pitch_roll_deg(head_in_camera(*ypr))
    np.testing.assert_allclose(on_axis, ypr, atol=1e-6)


def test_conventions_yaw_left_positive_roll_left_up_positive() -> None:
    model = FaceModel.for_person()
    left_eye, right_eye = 263, 33
    uv = project(head_in_camera(30, 0, 0), model.points_head_m)
    # turned to its left, the person's left eye (image right) is nearer the face's centre: foreshortened
    assert uv[left_eye, 0] - uv[1, 0] < uv[1, 0] - uv[right_eye, 0]
    uv = project(head_in_camera(0, 0, 20), model.points_head_m)
    assert uv[left_eye, 1] < uv[right_eye, 1]  # the left eye higher in the image (smaller v)


def test_stereo_recovers_the_pose_and_the_error_grows_with_noise() -> None:
    model = FaceModel.for_person()
    T_left_right = make_T(p=np.array([0.12, 0.0, 0.0]))
    T = head_in_camera(25, 5, -5, p_m=(0.05, 0.0, 1.4))
    left = project(T, model.points_head_m)
    right = project(np.linalg.inv(T_left_right) @ T, model.points_head_m)
    est = stereo_pose(left, right, model, K, K, T_left_right)
    assert angle_deg(est.T_camera_head[:3, :3], T[:3, :3]) < 0.05
    assert np.linalg.norm(est.T_camera_head[:3, 3] - T[:3, 3]) < 1e-3
    rng = np.random.default_rng(1)
    noisy = [
        stereo_pose(
            left + rng.normal(0, s, left.shape), right + rng.normal(0, s, right.shape), model, K, K, T_left_right
        )
        for s in (0.3, 1.5)
    ]
    assert noisy[0].err_deg < noisy[1].err_deg and noisy[0].err_m < noisy[1].err_m
    assert angle_deg(noisy[1].T_camera_head[:3, :3], T[:3, :3]) < 4 * noisy[1].err_deg + 0.5
    mono = [mono_pose(left + rng.normal(0, s, left.shape), model, K) for s in (0.3, 1.5)]
    assert mono[0].err_deg < mono[1].err_deg
    assert angle_deg(mono[1].T_camera_head[:3, :3], T[:3, :3]) < 4 * mono[1].err_deg + 0.5


def test_face_size_scales_the_distance() -> None:
    small, adult = FaceModel.for_person(eye_span_m=0.075), FaceModel.for_person()
    T = head_in_camera(0, 0, 0, p_m=(0, 0, 1.5))
    uv = project(T, small.points_head_m)
    z_adult = mono_pose(uv, adult, K).T_camera_head[2, 3]
    assert z_adult == pytest.approx(1.5 * 0.09 / 0.075, rel=0.03)  # the wrong face size, the wrong distance
    with pytest.raises(ValueError, match="eye span"):
        FaceModel.for_person(eye_span_m=0.3)


def test_stale_reasons() -> None:
    assert stale_reason(50, 10.0, 1.0) == ""
    assert stale_reason(12, 0.0, 1.0).startswith("too small")
    assert stale_reason(50, -75.0, 1.0).startswith("turned away")
    assert stale_reason(50, 0.0, 45.0).startswith("uncertain")
