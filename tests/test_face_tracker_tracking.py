"""Faces to declared persons (modules/face_tracker/tracker.py): by position never by order, an
unknown face given to no one, a turned face stale with its reason, a lost person held then lost;
and the neck history that places the head cameras."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.modules.face_tracker.joints import NeckAt
from shared_attention.modules.face_tracker.tracker import FaceTracker, Observation, assign
from shared_attention.scene.transforms import make_T

ALICE, BOB = np.array([1.5, 0.0, 1.2]), np.array([1.2, 0.8, 1.2])


def obs(p, reason="") -> Observation:
    return Observation(make_T(p=np.asarray(p, float)), 1.0, 0.01, "mono", "left", reason)


def tracker() -> FaceTracker:
    return FaceTracker({"alice": make_T(p=ALICE), "bob": make_T(p=BOB)})


def test_assign_by_position_not_order() -> None:
    pred = np.array([ALICE, BOB])
    assert assign(pred, np.array([BOB + 0.05, ALICE - 0.05])) == {0: 1, 1: 0}
    assert assign(pred, np.array([[3.0, 3.0, 1.2]])) == {}  # beyond the gate: no one's


def test_update_gives_each_face_to_its_person_and_counts_the_unknown() -> None:
    t = tracker()
    outs, changed = t.update(1, [obs(BOB + 0.02), obs([0.0, -2.0, 1.2]), obs(ALICE + 0.01)])
    assert changed and t.unknown_faces == 1
    by = {o.person: o for o in outs}
    np.testing.assert_allclose(by["alice"].T_world_head[:3, 3], ALICE + 0.01)
    np.testing.assert_allclose(by["bob"].T_world_head[:3, 3], BOB + 0.02)
    assert not by["alice"].stale and by["alice"].reason == ""


def test_a_turned_face_holds_the_last_pose_stale_with_its_reason_then_the_person_is_lost() -> None:
    t = tracker()
    t.update(0, [obs(ALICE)])
    outs, _ = t.update(100_000_000, [obs(ALICE + 0.1, "turned away: yaw +70 deg beyond +-60 deg")])
    (a,) = outs
    assert a.stale and a.reason.startswith("turned away") and a.age_s == pytest.approx(0.1)
    np.testing.assert_allclose(a.T_world_head[:3, 3], ALICE)  # the last usable pose, held
    assert t.tracks["alice"].tracked
    outs, changed = t.update(700_000_000, [])
    assert changed and not t.tracks["alice"].tracked
    assert outs[0].reason == "lost: no face in view"
    assert t.tracks["bob"].reason == "never seen" and all(o.person != "bob" for o in outs)


def test_the_track_follows_a_moving_head() -> None:
    t = tracker()
    p = ALICE.copy()
    for k in range(10):  # 0.1 m per frame: each step within the gate of the last track, not of the seat
        p = p + np.array([0.0, -0.1, 0.0])
        outs, _ = t.update(k, [obs(p)])
        assert outs[0].person == "alice" and not outs[0].stale


def test_neck_at_the_image_stamp() -> None:
    n = NeckAt(max_gap_s=0.1)
    with pytest.raises(LookupError, match="no joint state"):
        n.at(0)
    n.add(0, np.array([0.0, 0.0]))
    n.add(100_000_000, np.array([0.2, -0.1]))
    np.testing.assert_allclose(n.at(50_000_000), [0.1, -0.05])
    np.testing.assert_allclose(n.at(150_000_000), [0.2, -0.1])
    with pytest.raises(LookupError, match="older than the image"):
        n.at(300_000_000)
    with pytest.raises(ValueError):
        n.add(200_000_000, np.array([np.nan, 0.0]))
