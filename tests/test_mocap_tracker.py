"""mocap_client codels: identification, rigid fit, filter, tracker (stale, no jump, bad input)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shared_attention.modules.mocap_client.cap_model import CapModel, calibrate_looking_at, from_person
from shared_attention.modules.mocap_client.identify import by_distances
from shared_attention.modules.mocap_client.pose_filter import rot_exp, rot_log
from shared_attention.modules.mocap_client.rigid_fit import fit_rigid
from shared_attention.modules.mocap_client.tracker import MultiTracker, PersonTracker, TrackerConfig
from shared_attention.scene.scenario import load_knowledge

KNOW = load_knowledge("face_to_face")
PERSON = KNOW.persons[0]
CAP = from_person(PERSON)
T0 = PERSON.T_world_head_nominal()


def angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(rot_log(Ra.T @ Rb))))


def pose(t: float) -> np.ndarray:
    T = T0.copy()
    w = np.array([0.05 * np.sin(0.7 * t), 0.2 * np.sin(0.5 * t), 0.5 * np.sin(0.3 * t)])
    T[:3, :3] = T0[:3, :3] @ rot_exp(w)
    T[:3, 3] += [0.02 * np.sin(0.4 * t), 0.01 * np.cos(0.3 * t), 0.0]
    return T


def markers(T: np.ndarray, cap: CapModel = CAP) -> np.ndarray:
    return cap.p_head_markers @ T[:3, :3].T + T[:3, 3]


def test_identify_shuffled_with_strays():
    rng = np.random.default_rng(1)
    m = markers(pose(1.0))
    perm = rng.permutation(5)
    pts = np.vstack([m[perm], rng.uniform(-1, 2, (6, 3))])
    sols = by_distances(CAP.distances(), pts, 0.004)
    assert sols, "no assignment found"
    fits = [fit_rigid(CAP.p_head_markers, pts[s[s >= 0]], np.flatnonzero(s >= 0)) for s in sols]
    score = [(-len(f.used), f.rms_m) if f else (0, 1.0) for f in fits]
    best = sols[min(range(len(sols)), key=score.__getitem__)]
    np.testing.assert_array_equal(best, np.argsort(perm))


def test_fit_rejects_outlier():
    T = pose(2.0)
    obs = markers(T)
    obs[2] += [0.03, 0.0, 0.0]
    fit = fit_rigid(CAP.p_head_markers, obs, np.arange(5))
    assert fit is not None and 2 in fit.rejected and 2 not in fit.used
    assert angle_deg(fit.T[:3, :3], T[:3, :3]) < 1e-6


def test_tracker_unlabelled_accuracy_and_stale():
    rng = np.random.default_rng(2)
    tr = PersonTracker(CAP)
    errs = []
    for i in range(600):
        t = i / 120
        T = pose(t)
        m = markers(T) + rng.normal(0, 0.0005, (5, 3))
        if 300 <= i < 330:  # occluded cap: 2 markers only
            m = m[:2]
        m = np.vstack([m[rng.permutation(len(m))], rng.uniform(-1, 1, (2, 3))])
        out = tr.step(int(t * 1e9), m)
        assert out is not None
        if 300 <= i < 330:
            assert out.stale and out.age_s == pytest.approx((i - 299) / 120, abs=1e-6)
        else:
            assert not out.stale and out.markers_used == 5
            if i > 30:
                errs.append(angle_deg(out.T_world_head[:3, :3], T[:3, :3]))
    assert np.sqrt(np.mean(np.square(errs))) < 0.5
    assert np.allclose(out.gaze_dir, out.T_world_head[:3, 0])


def test_no_jump_when_a_marker_drops_and_returns():
    """A cap model 3 mm off on one marker: the subset fit differs; the output must not step."""
    wrong = CAP.p_head_markers.copy()
    wrong[0] += [0.0, 0.003, 0.003]
    model = CapModel("alice", CAP.labels, wrong, CAP.p_head_eyes)
    T = pose(0.0)
    truth = markers(T)  # the real cap (the model is wrong)
    cfg = TrackerConfig(min_cutoff_hz=1000.0)  # no filter smoothing: the correction alone
    uncorrected = PersonTracker(model, cfg)
    uncorrected._learn_layout_rows = lambda R, t, p_obs: None  # subsets fitted onto the model as it is
    for tracker, limit in ((PersonTracker(model, cfg), 0.05), (uncorrected, None)):
        prev, steps = None, []
        for i in range(120):
            m = truth if not (40 <= i < 80) else truth[1:]  # marker C1 drops out, then comes back
            out = tracker.step(i * 8_333_333, m)
            if prev is not None:
                steps.append(angle_deg(prev[:3, :3], out.T_world_head[:3, :3]))
            prev = out.T_world_head
        if limit is None:
            assert max(steps) > 0.5  # without the correction the pose jumps
        else:
            assert max(steps) < limit


def test_no_jump_whichever_subset_each_frame_sees():
    """A cap model off by 3 mm on two markers, the head still, every frame a random subset of 3 or 4
    of the 5 markers after a few full ones (all 15 subsets that fix a pose come and go, as at 20 %
    dropout): the output never steps (a memory of 6 subsets' offsets evicted them: steps of up to 5 deg)."""
    import itertools

    wrong = CAP.p_head_markers.copy()
    wrong[0] += [0.0, 0.003, 0.003]
    wrong[3] += [0.003, -0.002, 0.0]
    model = CapModel("alice", CAP.labels, wrong, CAP.p_head_eyes)
    truth = markers(pose(0.0))
    subsets = [list(c) for k in (3, 4) for c in itertools.combinations(range(5), k)]
    rng = np.random.default_rng(2)
    tracker = PersonTracker(model, TrackerConfig(min_cutoff_hz=1000.0))
    outs = [tracker.step(i * 8_333_333, truth) for i in range(5)]
    for i in range(5, 400):
        sub = subsets[int(rng.integers(len(subsets)))]
        outs.append(tracker.step(i * 8_333_333, truth[sub]))
    posed = [o.T_world_head for o in outs if not o.stale]
    assert len(posed) > 390
    steps = [angle_deg(a[:3, :3], b[:3, :3]) for a, b in zip(posed, posed[1:], strict=False)]
    assert max(steps) < 0.05
    assert angle_deg(posed[4][:3, :3], posed[-1][:3, :3]) < 0.05  # the full frames' pose, held


def test_bad_input_never_raises():
    tr = PersonTracker(CAP)
    m = markers(pose(0.0))
    assert tr.step(0, []) is None
    out = tr.step(1_000_000, m)
    assert out is not None and not out.stale
    for bad in (
        [],
        np.full((5, 3), np.nan),
        np.vstack([m, m]),
        "junk",
        [[1, 2]],
        np.zeros((0, 3)),
        [[np.inf, 0, 0]] * 5,
        m[:2],
        [None, None],
    ):
        out = tr.step(out.stamp_ns + 8_000_000, bad)
        assert out is not None
    assert tr.step(out.stamp_ns + 8_000_000, np.vstack([m, m])).stale is False  # duplicated markers: fits
    assert tr.step(out.stamp_ns + 16_000_000, np.full((5, 3), np.nan)).stale is True


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n_points=st.integers(0, 14), nan_rate=st.floats(0, 1))
def test_fuzz_10000_random_frames(seed, n_points, nan_rate):
    """100 examples x 100 frames: random clouds mixed with real caps, NaN, duplicates, odd stamps."""
    rng = np.random.default_rng(seed)
    tr = MultiTracker([CAP])
    stamp = int(rng.integers(0, 10**12))
    for _ in range(100):
        kind = rng.integers(0, 4)
        if kind == 0:
            pts = rng.uniform(-3, 3, (n_points, 3))
        elif kind == 1:
            pts = markers(pose(rng.uniform(0, 10))) + rng.normal(0, 0.002, (5, 3))
            pts = np.vstack([pts, rng.uniform(-1, 1, (n_points % 4, 3))])
        elif kind == 2:
            pts = np.repeat(rng.uniform(-1, 1, (1, 3)), n_points, axis=0)
        else:
            pts = rng.normal(0, 1e3, (n_points, 3))
        pts[rng.random(len(pts)) < nan_rate] = np.nan
        stamp += int(rng.choice([8_333_333, 0, -5_000_000, 10**9]))
        outs = tr.step(stamp, pts)
        for o in outs:
            assert np.all(np.isfinite(o.T_world_head)) and abs(np.linalg.norm(o.gaze_dir) - 1) < 1e-6
            assert o.stale == (o.markers_used < 3 or o.age_s > 0) or not o.stale


def test_calibrate_looking_at_fixes_a_tilted_cap():
    T_true = T0.copy()
    target = np.array([0.7, 0.0, 0.8])
    eyes = T0[:3, :3] @ CAP.p_head_eyes + T0[:3, 3]
    from shared_attention.scene.transforms import look_rotation

    T_true[:3, :3] = look_rotation(target - eyes)
    for _ in range(3):  # fixed point: eyes move with the rotation
        eyes = T_true[:3, :3] @ CAP.p_head_eyes + T_true[:3, 3]
        T_true[:3, :3] = look_rotation(target - eyes)
    tilt = rot_exp(np.array([0.0, 0.15, 0.1]))  # the cap sits 10 deg askew on the head
    real_cap = CapModel("alice", CAP.labels, CAP.p_head_markers @ tilt.T, CAP.p_head_eyes)
    obs = markers(T_true, real_cap)
    fit = fit_rigid(CAP.p_head_markers, obs, np.arange(5))
    assert angle_deg(fit.T[:3, :3], T_true[:3, :3]) > 5.0
    cal, T_cal = calibrate_looking_at(CAP, fit.T, obs, target)
    fit2 = fit_rigid(cal.p_head_markers, obs, np.arange(5))
    eyes2 = fit2.T[:3, :3] @ cal.p_head_eyes + fit2.T[:3, 3]
    d = (target - eyes2) / np.linalg.norm(target - eyes2)
    assert np.degrees(np.arccos(np.clip(d @ fit2.T[:3, 0], -1, 1))) < 0.01


def test_head_pose_message_round_trips_through_the_codec():
    from shared_attention.interfaces.codec import decode, encode
    from shared_attention.interfaces.messages import HeadPose
    from shared_attention.modules.mocap_client.head_pose import head_pose_message

    tr = PersonTracker(CAP)
    T = pose(1.0)
    out = tr.step(123, markers(T))
    msg = decode(encode(head_pose_message(out)), HeadPose)
    assert msg.stamp_ns == 123 and msg.person == "alice" and msg.markers_used == 5 and not msg.stale
    np.testing.assert_allclose(msg.gaze_origin_m, T[:3, :3] @ CAP.p_head_eyes + T[:3, 3], atol=1e-9)
    stale = decode(encode(head_pose_message(tr.step(8_000_123, []))), HeadPose)
    assert stale.stale and stale.age_s == pytest.approx(0.008) and stale.markers_used == 0


def test_rot_log_is_exact_up_to_pi():
    """Near pi the rotation's symmetric part loses the axis' sign: the log must not."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    for k in range(500):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.pi - 10 ** rng.uniform(-7, -1) if k % 2 else rng.uniform(0, np.pi)
        w = rot_log(Rotation.from_rotvec(axis * angle).as_matrix())
        assert np.linalg.norm(w - axis * angle) < 1e-9


def test_the_rotation_maps_match_scipy_and_invert_each_other():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    axes = rng.normal(size=(200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([[0.0, 1e-9, 1e-7, 1e-3, np.pi - 1e-4, np.pi - 2e-3, np.pi], rng.uniform(0, np.pi, 193)])
    w = axes * angles[:, None]
    for i in range(len(w)):
        R = rot_exp(w[i])
        np.testing.assert_allclose(R, Rotation.from_rotvec(w[i]).as_matrix(), atol=1e-12)
        if angles[i] < np.pi - 1e-6:  # at pi the axis' sign is either
            np.testing.assert_allclose(rot_log(R), w[i], atol=1e-9)
        else:
            np.testing.assert_allclose(rot_exp(rot_log(R)), R, atol=1e-9)


def test_the_filter_of_several_persons_is_each_persons_filter_and_stays_a_rotation():
    """``filter_many`` steps each person's filter as if alone; 5000 noisy steps leave R orthonormal."""
    from shared_attention.modules.mocap_client.pose_filter import OneEuroPose, filter_many

    rng = np.random.default_rng(3)
    together, alone = [OneEuroPose() for _ in range(3)], [OneEuroPose() for _ in range(3)]
    for i in range(5000):
        T = np.stack([pose(0.8 * np.sin(i / 90.0 + k)) for k in range(3)])
        T[:, :3, :3] = T[:, :3, :3] @ np.stack([rot_exp(rng.normal(0, 0.01, 3)) for _ in range(3)])
        dt = np.full(3, 1 / 120) if i % 50 else np.array([1 / 120, 0.0, 1 / 120])  # dt 0: a restart
        out = filter_many(together, T, dt)
        if i % 1000 == 0:
            for k in range(3):
                np.testing.assert_array_equal(out[k], alone[k](T[k], float(dt[k])))
        else:
            for k in range(3):
                alone[k](T[k], float(dt[k]))
    R = out[:, :3, :3]
    np.testing.assert_allclose(R @ np.transpose(R, (0, 2, 1)), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
