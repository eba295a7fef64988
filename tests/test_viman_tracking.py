"""ViMan's joint history (neck angles at an image's time), tag-pose codels and the tracker."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.modules.viman.joint_history import JointHistory
from shared_attention.modules.viman.tag_pose import (
    Observation,
    mono_tag_pose,
    refine_pose,
    rotation_angle_rad,
    stereo_tag_pose,
)
from shared_attention.modules.viman.tracker import Tracker, TrackerSettings
from shared_attention.scene.objects import tag_corners_tag
from shared_attention.scene.transforms import invert, make_T, rot_x, rot_y, rot_z, transform_points

MS = 1_000_000


def test_joint_history_interpolates_and_refuses_gaps() -> None:
    h = JointHistory(max_gap_s=0.05)
    with pytest.raises(LookupError, match="no joint state"):
        h.at(0)
    for i in range(11):  # pan ramps 0.1 rad per 10 ms, tilt constant
        h.add(i * 10 * MS, ["tilt", "pan"], [0.3, 0.1 * i])
    assert np.allclose(h.at(35 * MS), [0.35, 0.3])
    assert np.allclose(h.at(120 * MS), [1.2, 0.3])  # extrapolated 20 ms
    with pytest.raises(LookupError, match="older than the image"):
        h.at(200 * MS)
    with pytest.raises(ValueError, match="lacks joint"):
        h.add(300 * MS, ["pan"], [0.0])
    h.add(25 * MS, ["pan", "tilt"], [9.0, 0.3])  # late sample goes in its place
    assert np.isclose(h.at(25 * MS)[0], 9.0)


def _project(T_cam_tag: np.ndarray, size: float) -> np.ndarray:
    p = transform_points(T_cam_tag, tag_corners_tag(size))
    return p[:, :2] / p[:, 2:]


def test_mono_is_exact_and_prior_keeps_the_choice() -> None:
    T = make_T(rot_y(0.4) @ rot_x(0.2), [0.05, -0.02, 0.8])
    uv = _project(T, 0.06)
    m = mono_tag_pose(uv, 0.06, 500.0)
    assert np.allclose(m.T_cam_tag, T, atol=1e-6) and m.error_px < 1e-3
    # nearly face-on and noisy: the two solutions are close; the prior decides, both ways
    T_far = make_T(rot_y(0.05), [0.0, 0.0, 2.0])
    uv = _project(T_far, 0.05) + np.random.default_rng(3).normal(0, 0.3 / 500, (4, 2))
    m = mono_tag_pose(uv, 0.05, 500.0)
    if m.ambiguous:
        for prior in (m.T_cam_tag, m.T_cam_tag_alt):
            chosen = mono_tag_pose(uv, 0.05, 500.0, prior_R_cam_tag=prior[:3, :3])
            assert rotation_angle_rad(chosen.T_cam_tag[:3, :3], prior[:3, :3]) < 1e-6


def test_stereo_beats_mono_in_depth() -> None:
    rng = np.random.default_rng(7)
    T_left_right = make_T(p=[0.12, 0.0, 0.0])
    T = make_T(rot_y(0.5) @ rot_z(0.1), [0.1, 0.05, 1.5])
    err_mono, err_stereo = [], []
    for _ in range(20):
        uv_l = _project(T, 0.06) + rng.normal(0, 0.3 / 500, (4, 2))
        uv_r = _project(invert(T_left_right) @ T, 0.06) + rng.normal(0, 0.3 / 500, (4, 2))
        err_mono.append(abs(mono_tag_pose(uv_l, 0.06, 500.0).T_cam_tag[2, 3] - 1.5))
        Ts, rms = stereo_tag_pose(uv_l, uv_r, T_left_right, 0.06, 500.0, 500.0)
        err_stereo.append(abs(Ts[2, 3] - 1.5))
        assert rms < 1.0
    assert np.mean(err_stereo) < 0.5 * np.mean(err_mono)


def test_refine_converges_from_afar() -> None:
    T = make_T(rot_z(0.3) @ rot_x(0.4), [0.2, -0.1, 1.2])
    pts = np.random.default_rng(0).uniform(-0.1, 0.1, (8, 3))
    p = transform_points(T, pts)
    T0 = make_T(rot_z(0.2) @ rot_x(0.3), [0.15, -0.05, 1.0])
    Tr, rms = refine_pose(T0, [Observation(np.eye(4), pts, p[:, :2] / p[:, 2:], 500.0)])
    assert np.allclose(Tr, T, atol=1e-6) and rms < 1e-4


def test_tracker_smooths_follows_and_decays() -> None:
    tr = Tracker(TrackerSettings(alpha_min=0.3, gate_m=0.02, gate_deg=6.0, tau_s=2.0))
    rng = np.random.default_rng(0)
    truth = np.array([0.8, 0.1, 0.8])
    raw, filt = [], []
    for i in range(60):
        z = truth + rng.normal(0, 0.002, 3)
        t = tr.update(i * 66 * MS, 1, "cup", make_T(p=z), 0.9, 1)
        raw.append(np.linalg.norm(z - truth))
        filt.append(np.linalg.norm(t.T_world_object[:3, 3] - truth))
    assert np.mean(filt[10:]) < 0.7 * np.mean(raw[10:])  # noise is smoothed
    moved = truth + np.array([0.1, 0.0, 0.0])
    t = tr.update(61 * 66 * MS, 1, "cup", make_T(rot_z(0.5), moved), 0.9, 1)
    assert np.allclose(t.T_world_object[:3, 3], moved) and np.isclose(
        rotation_angle_rad(t.T_world_object[:3, :3], rot_z(0.5)), 0.0, atol=1e-9
    )  # a move is followed at once
    seen = t.last_seen_ns
    ((track, c_now),) = tr.snapshot(seen)
    ((_, c_later),) = tr.snapshot(seen + 2_000 * MS)
    assert c_now > 0.8 and np.isclose(c_later, c_now * np.exp(-1.0))
    assert np.allclose(track.T_world_object[:3, 3], moved)  # unseen: keeps its last pose
