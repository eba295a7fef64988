"""The head pose errors against the true head (evaluation/head_errors.py), on constructed poses and
records: each check fails on a sign flip or a swapped axis of the estimate or of the reference."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.evaluation.head_errors import (
    histogram,
    interpolate_heads,
    pooled,
    pooled_quantile,
    rotation_error_deg,
    score_heads,
    yaw_bins,
    yaw_to_camera_deg,
)
from shared_attention.evaluation.monitor import Recorder, Sample
from shared_attention.evaluation.run import format_head_yaw, format_table, person_rows
from shared_attention.evaluation.scoring import score
from shared_attention.interfaces.messages import GroundTruth, HeadPose, JointState, Pose
from shared_attention.scene.transforms import make_T, pose_from_T, rot_x, rot_y, rot_z

S = 1_000_000_000
D = np.radians


def _head(yaw_deg: float, pitch_deg: float = 0.0, p=(1.5, 0.0, 1.2)) -> np.ndarray:
    return make_T(rot_z(D(yaw_deg)) @ rot_y(D(pitch_deg)), np.array(p, dtype=float))


def test_rotation_error_is_the_angle_between_the_rotations():
    R = _head(170.0, 10.0)[:3, :3]
    assert rotation_error_deg(R[None], R[None]) == pytest.approx([0.0], abs=1e-6)
    assert rotation_error_deg(R[None], (R @ rot_z(D(5.0)))[None]) == pytest.approx([5.0])
    assert rotation_error_deg(R[None], (rot_x(D(-3.0)) @ R)[None]) == pytest.approx([3.0])


def test_a_flipped_yaw_is_twice_the_yaw():
    truth, est = rot_z(D(10.0)), rot_z(D(-10.0))
    assert rotation_error_deg(truth[None], est[None]) == pytest.approx([20.0])


def test_swapped_axes_are_an_error_of_90_degrees():
    R = rot_z(D(180.0))
    swapped = R[:, [1, 0, 2]] * np.array([1.0, 1.0, -1.0])  # X and Y swapped, Z flipped: still a rotation
    assert np.linalg.det(swapped) == pytest.approx(1.0)
    assert rotation_error_deg(R[None], swapped[None])[0] > 89.0


def test_rotation_error_refuses_wrong_shapes():
    with pytest.raises(ValueError, match=r"\(n, 3, 3\)"):
        rotation_error_deg(np.eye(3)[None], np.eye(4)[None])


def test_yaw_to_camera_is_zero_facing_it_and_positive_to_the_left():
    cam = np.array([0.0, 0.0, 1.4])  # the robot's head camera; the person at x = 1.5 faces -x
    heads = np.array([_head(180.0), _head(210.0), _head(150.0), _head(180.0, pitch_deg=20.0)])
    assert yaw_to_camera_deg(heads, cam) == pytest.approx([0.0, 30.0, -30.0, 0.0], abs=1e-9)


def test_yaw_to_camera_follows_the_seat_not_the_world():
    """A person at the robot's side (bob's seat: facing -y) looking straight ahead is turned away from
    the camera: the yaw is the angle to the line to the camera, not the head's world yaw."""
    head = _head(-90.0, p=(0.0, 1.0, 1.2))
    assert yaw_to_camera_deg(head[None], np.array([-1.0, 0.0, 1.4])) == pytest.approx([45.0])
    assert yaw_to_camera_deg(head[None], np.array([1.0, 0.0, 1.4])) == pytest.approx([-45.0])


def test_interpolated_truth_between_ticks_and_gaps_left_out():
    ts = np.array([0, S // 10, 2 * S // 10, 10 * S // 10], dtype=np.int64)
    T = np.array([_head(0.0, p=(0, 0, 1)), _head(20.0, p=(0.1, 0, 1)), _head(20.0, p=(0.1, 0, 1)), _head(20.0)])
    q = np.array([S // 20, S // 10, 5 * S // 10, -1, 11 * S // 10], dtype=np.int64)
    out, ok = interpolate_heads(ts, T, q)
    assert ok.tolist() == [True, True, False, False, False]
    assert rotation_error_deg(out[:1, :3, :3], rot_z(D(10.0))[None]) == pytest.approx([0.0], abs=1e-6)
    assert out[0, :3, 3] == pytest.approx([0.05, 0.0, 1.0])
    assert out[1] == pytest.approx(T[1])
    assert np.isnan(out[2]).all()
    with pytest.raises(ValueError, match="increase"):
        interpolate_heads(ts[::-1], T, q)


def test_yaw_bins_are_15_degrees_wide_and_signed():
    bins = yaw_bins(np.array([-20.0, -1.0, 1.0, 14.9, 31.0]), np.array([5.0, 1.0, 2.0, 4.0, 9.0]))
    assert bins == {"-30..-15": (1, 5.0), "-15..0": (1, 1.0), "0..15": (2, 3.0), "30..45": (1, 9.0)}


def _pose_msg(stamp_ns: int, person: str, T: np.ndarray, stale: bool = False) -> HeadPose:
    pos, q = pose_from_T(T)
    return HeadPose(
        stamp_ns=stamp_ns,
        person=person,
        T_world_head=Pose(pos, q),
        gaze_origin_m=pos,
        gaze_dir=tuple(T[:3, 0]),
        rms_mm=0.5,
        markers_used=4,
        stale=stale,
    )


def _truth_msg(stamp_ns: int, person: str, T: np.ndarray) -> GroundTruth:
    pos, q = pose_from_T(T)
    return GroundTruth(stamp_ns=stamp_ns, person=person, T_world_head=Pose(pos, q), objects=[], attended="", phase=0)


def _record(est_offset: np.ndarray, persons=("alice",), stale_every: int = 0) -> Recorder:
    """2 s of truth at 12 Hz, the head turning from 170 to 200 deg of world yaw; estimates at 60 Hz
    offset by ``est_offset`` (4x4, in the head frame) and every ``stale_every``-th one stale."""
    rec = Recorder()
    truth_T = lambda t_s: _head(170.0 + 15.0 * t_s, p=(1.5, 0.0, 1.2))  # noqa: E731
    for person in persons:
        for k in range(25):
            t_ns = k * S // 12
            rec.truth.append(Sample(t_ns, _truth_msg(t_ns, person, truth_T(t_ns / S))))
        for k in range(1, 119):
            t_ns = k * S // 60
            est = truth_T(t_ns / S) @ est_offset
            rec.head_poses.append(
                Sample(t_ns, _pose_msg(t_ns, person, est, bool(stale_every and k % stale_every == 0)))
            )
    rec.joints.append(
        Sample(0, JointState(stamp_ns=0, names=["pan", "tilt"], position_rad=[0.0, 0.0], velocity_rad_s=[0, 0]))
    )
    return rec


def _view_point(pan_rad: float, tilt_rad: float) -> np.ndarray:
    return np.array([0.0, 0.0, 1.4])


def test_a_recorded_run_scores_its_offset_and_leaves_stale_poses_out():
    offset = make_T(rot_z(D(3.0)), np.array([0.02, 0.0, 0.0]))
    out = score_heads(_record(offset, stale_every=4), "alice", _view_point)
    assert out["head_err_median_deg"] == pytest.approx(3.0, abs=0.01)
    assert out["head_err_p95_deg"] == pytest.approx(3.0, abs=0.01)
    assert out["head_pos_err_median_m"] == pytest.approx(0.02, abs=1e-6)
    assert out["head_poses_scored"] == 118 - 29 and out["head_stale_share"] == pytest.approx(29 / 118, abs=1e-4)
    # the true head turns from -10 to +20 deg of yaw to the camera: three bins, left and right
    assert set(out["head_err_by_yaw_deg"]) == {"-15..0", "0..15", "15..30"}
    assert sum(out["head_err_by_yaw_n"].values()) == out["head_poses_scored"]


def test_a_perfect_estimate_scores_zero_and_a_mirrored_one_does_not():
    assert score_heads(_record(np.eye(4)), "alice", _view_point)["head_err_p95_deg"] == pytest.approx(0.0, abs=1e-4)
    mirrored = make_T(rot_z(D(180.0)) @ rot_x(D(180.0)))  # X and Y flipped: a head looking backwards
    assert score_heads(_record(mirrored), "alice", _view_point)["head_err_median_deg"] == pytest.approx(180.0)


def test_without_a_view_point_no_yaw_bins_and_without_poses_nothing():
    out = score_heads(_record(np.eye(4)), "alice")
    assert "head_err_median_deg" in out and "head_err_by_yaw_deg" not in out
    assert score_heads(_record(np.eye(4)), "bob", _view_point) == {}


def test_score_gives_every_person_their_head_errors_and_eval_shows_them():
    rec = _record(make_T(rot_z(D(2.0))), persons=("alice", "bob"))
    s = score(rec, follow="alice", view_point=_view_point)
    assert s["persons"]["bob"]["head_err_median_deg"] == pytest.approx(2.0, abs=0.01)
    rows = person_rows({**s, "scenario": "two", "seed": 0})
    assert [r["person"] for r in rows] == ["alice", "bob"]
    assert all(r["head_err_median_deg"] == pytest.approx(2.0, abs=0.01) and "head_err_by_yaw_deg" in r for r in rows)
    table = format_table(rows)
    assert "hd med deg" in table.splitlines()[0] and "2.00" in table.splitlines()[2]
    yaw = format_head_yaw(rows).splitlines()
    assert len(yaw) == 3 and yaw[1].startswith("[eval] head error by yaw, two seed 0 bob: ") and "(" in yaw[1]
    assert yaw[2].startswith("[eval] head error over 2 person-runs (236 poses, to 0.1 deg): median ")
    assert float(yaw[2].split("median ")[1].split(" deg")[0]) == pytest.approx(2.0, abs=0.1)


def test_histograms_pool_runs_to_one_bin():
    rng = np.random.default_rng(3)
    a, b = rng.gamma(2.0, 1.5, 400), rng.gamma(2.0, 4.0, 900)
    ha, hb = histogram(a, 0.1, 45.0), histogram(b, 0.1, 45.0)
    assert sum(ha) == 400 and ha[-1] > 0  # trailing empty bins left out
    both = np.concatenate([a, b])
    for q in (0.5, 0.95):
        assert pooled_quantile([ha, hb], q, 0.1) == pytest.approx(np.quantile(both, q), abs=0.1)
    assert histogram(np.array([50.0, 0.05]), 0.1, 45.0)[450] == 1  # beyond the top: the last bin
    assert pooled_quantile([[], []], 0.5, 0.1) is None


def test_pooled_rows_are_the_poses_of_all_runs_not_a_median_of_medians():
    few_bad = {"head_err_hist_deg": histogram(np.full(10, 9.0), 0.1, 45.0), "head_pos_err_hist_mm": [0, 10]}
    many_good = {"head_err_hist_deg": histogram(np.full(90, 1.0), 0.1, 45.0), "head_pos_err_hist_mm": [0, 0, 90]}
    p = pooled([few_bad, many_good, {"scenario": "no poses"}])
    assert p["person_runs"] == 2 and p["head_poses_scored"] == 100
    assert p["head_err_median_deg"] == pytest.approx(1.0 + 0.1 * 50 / 90) and p["head_err_p95_deg"] == pytest.approx(
        9.05
    )
    assert p["head_pos_err_median_m"] == pytest.approx((2.0 + 40 / 90) / 1000.0)
    assert pooled([{"scenario": "no poses"}]) == {}
