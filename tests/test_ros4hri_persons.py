"""Persons from ROS4HRI faces: REP-155's face frame and our head frame both ways (against the ros2
component's frames), faces to persons by seat and track, the jump reject, the stale reasons, the
launch plumbing of ``--persons-from ros4hri``. No processes."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from shared_attention.modules.ros2 import frames
from shared_attention.modules.ros2.types import type_hash as ros2_type_hash
from shared_attention.modules.ros4hri_persons.faces import Face, FaceMatcher
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros2_wire as wire
from shared_attention.runtime import ros4hri_codec as hri
from shared_attention.runtime.session import add_launch_arguments, launched_components
from shared_attention.scene.rep155 import T_FACE_GAZE_FORWARD, face_from_head, head_from_face
from shared_attention.scene.transforms import make_T, rot_y, rot_z

EYES = np.array([0.085, 0.0, 0.02])
ALICE = make_T(rot_z(np.pi), [1.55, 0.0, 1.2])  # across the table, facing the robot
BOB = make_T(rot_z(-np.pi / 2), [0.90, 0.95, 1.2])  # at its side
S = 1_000_000_000


def matcher(**kw) -> FaceMatcher:
    return FaceMatcher({"alice": (ALICE, EYES), "bob": (BOB, EYES)}, **kw)


def face(face_id: str, T_world_head: np.ndarray, stamp_ns: int, dp=(0.0, 0.0, 0.0)) -> Face:
    T = face_from_head(T_world_head, EYES)
    T[:3, 3] += dp
    return Face(face_id, stamp_ns, T, T @ T_FACE_GAZE_FORWARD)


# --- frames ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("yaw, pitch", [(np.pi, 0.0), (2.0, 0.3), (-0.7, -0.4)])
def test_face_frame_is_the_ros2_components_and_converts_back(yaw, pitch):
    T_world_head = make_T(rot_z(yaw) @ rot_y(pitch), [1.2, -0.3, 1.15])
    eyes_world = T_world_head[:3, :3] @ EYES + T_world_head[:3, 3]
    gaze_dir = T_world_head[:3, 0]
    # ours -> REP-155 equals the ros2 component's frames
    T_world_face = face_from_head(T_world_head, EYES)
    assert np.allclose(T_world_face, frames.T_world_face(T_world_head, eyes_world))
    assert np.allclose(T_FACE_GAZE_FORWARD, frames.T_face_gaze(T_world_head, gaze_dir))
    # the ros2 component's frames -> ours gives the head pose and gaze back
    T_face = frames.T_world_face(T_world_head, eyes_world)
    T_gaze = T_face @ frames.T_face_gaze(T_world_head, gaze_dir)
    T_back, origin, direction = head_from_face(T_face, EYES, T_gaze)
    assert np.allclose(T_back, T_world_head) and np.allclose(origin, eyes_world) and np.allclose(direction, gaze_dir)
    # without a gaze frame the gaze is the face's X axis
    assert np.allclose(head_from_face(T_face, EYES)[2], gaze_dir)


def test_a_gaze_frame_off_the_face_axis_gives_its_own_direction():
    T_world_head = make_T(rot_z(0.4), [1.0, 0.2, 1.2])
    gaze_dir = np.array([0.8, 0.1, -0.59])
    gaze_dir /= np.linalg.norm(gaze_dir)
    eyes_world = T_world_head[:3, :3] @ EYES + T_world_head[:3, 3]
    T_face = frames.T_world_face(T_world_head, eyes_world)
    T_gaze = T_face @ frames.T_face_gaze(T_world_head, gaze_dir)
    assert np.allclose(T_gaze[:3, 3], T_face[:3, 3], atol=1e-12)  # collocated
    assert np.allclose(head_from_face(T_face, EYES, T_gaze)[2], gaze_dir)


def test_ids_list_type_is_upstreams_and_decodes():
    assert wire.type_hash(hri.IDS_LIST) == ros2_type_hash(hri.IDS_LIST)
    msg = wire.deserialize(wire.serialize(hri.ids_list_to_ros(5 * S, ["f0001", "f0002"]), hri.IDS_LIST), hri.IDS_LIST)
    assert hri.ids_from_ros(msg) == (5 * S, ["f0001", "f0002"])
    with pytest.raises(ValueError, match="repeats"):
        hri.ids_from_ros(wire.make(hri.IDS_LIST, header=wire.header(0), ids=["a1", "a1"]))
    with pytest.raises(ValueError, match="ROS name token"):
        hri.ids_from_ros(wire.make(hri.IDS_LIST, header=wire.header(0), ids=["1x"]))


# --- faces to persons --------------------------------------------------------------------------------


def test_faces_map_to_persons_by_seat_whatever_their_order_and_ids():
    for ids in (("f1", "f2"), ("f2", "f1")):
        for order in (0, 1):
            m = matcher()
            listed = [face(ids[0], ALICE, S, (0.03, 0.0, 0.0)), face(ids[1], BOB, S, (0.0, -0.04, 0.0))]
            up = m.update(S, listed[::-1] if order else listed)
            got = {o.person: o.face_id for o in up.outputs}
            assert got == {"alice": ids[0], "bob": ids[1]}
            assert up.changed and all(not o.stale for o in up.outputs)
            by = {o.person: o for o in up.outputs}
            assert np.allclose(by["alice"].T_world_head[:3, 3], ALICE[:3, 3] + [0.03, 0.0, 0.0])
            assert np.allclose(by["bob"].gaze_dir, BOB[:3, 0])


def test_a_listed_id_stays_its_persons_and_a_face_near_no_seat_is_unknown():
    m = matcher()
    m.update(S, [face("f1", ALICE, S)])
    # alice leans over towards bob's seat in 0.1 m steps: her track follows her id, not the nearest seat
    for k, u in enumerate(np.linspace(0.0, 1.0, 9)[1:], start=1):
        lean = make_T(rot_z(np.pi), (1 - u) * ALICE[:3, 3] + u * np.array([1.0, 0.6, 1.2]))
        up = m.update(S + k * 30_000_000, [face("f1", lean, S + k * 30_000_000)])
        assert not up.rejects and {o.person: o.face_id for o in up.outputs if not o.stale} == {"alice": "f1"}
    up = m.update(2 * S, [face("f1", lean, 2 * S), face("f9", make_T(p=[3.0, 3.0, 1.0]), 2 * S)])
    assert up.unknown_faces == 1 and "bob" not in {o.person for o in up.outputs}


def test_a_face_that_jumps_2_m_in_one_frame_is_a_counted_reject_and_updates_nobody():
    m = matcher()
    m.update(S, [face("f1", ALICE, S)])
    up = m.update(S + 33_000_000, [face("f1", ALICE, S + 33_000_000, (-2.0, 0.0, 0.0))])
    assert [r.kind for r in up.rejects] == ["face_jump"]
    assert "face_f1 jumped 2.00 m in one frame (33 ms; limit 0.5 m)" in up.rejects[0].detail
    (alice,) = up.outputs
    assert alice.stale and alice.reason.startswith("rejected: face_f1 jumped 2.00 m")
    assert np.allclose(alice.T_world_head, ALICE)  # the last good pose, not the jump
    # the next good sample is taken again
    up = m.update(S + 66_000_000, [face("f1", ALICE, S + 66_000_000, (0.01, 0.0, 0.0))])
    assert not up.rejects and not up.outputs[0].stale


def test_stale_reasons_not_listed_old_unresolved_and_then_lost():
    m = matcher(lost_after_s=0.5, max_age_s=0.25)
    m.update(S, [face("f1", ALICE, S), face("f2", BOB, S)])
    # f2 no longer listed; f1 listed but its frame is 0.3 s old
    up = m.update(S + 300_000_000, [face("f1", ALICE, S)])
    by = {o.person: o for o in up.outputs}
    assert by["bob"].stale and by["bob"].reason == "lost: face_f2 no longer in the tracked list"
    assert by["alice"].stale and by["alice"].reason.startswith("stale: face_f1 on /tf is 0.30 s older than its list")
    assert not up.changed  # both still present: seen 0.3 s ago
    up = m.update(S + 400_000_000, [Face("f1", S + 400_000_000, None, reason="stale: frame 'face_f1' is unknown")])
    assert {o.person: o.reason for o in up.outputs}["alice"] == "stale: frame 'face_f1' is unknown"
    up = m.update(S + 600_000_000, [])
    assert up.changed and not any(t.tracked for t in m.tracks.values())
    up = m.idle(S + 2 * S, "lost: no /humans/faces/tracked for 1.4 s")
    assert {o.reason for o in up.outputs} == {"lost: no /humans/faces/tracked for 1.4 s"}
    # a new id near bob's seat is bob's again
    up = m.update(3 * S, [face("f7", BOB, 3 * S)])
    assert {o.person: o.face_id for o in up.outputs if not o.stale} == {"bob": "f7"}


# --- launch ------------------------------------------------------------------------------------------


def _parse(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_launch_arguments(p)
    return p.parse_args(list(argv))


def test_persons_from_ros4hri_replaces_mocap_client_and_needs_a_ros2_robot():
    names, extra = launched_components(_parse("two_people", "--robot", "ros2", "--persons-from", "ros4hri"))
    assert "ros4hri_persons" in names.split(",") and "mocap_client" not in names.split(",")
    assert "--hri-faces" in extra["sim"] and extra["sim"][extra["sim"].index("--as") + 1] == "ros2-robot"
    names, extra = launched_components(
        _parse("two_people", "--robot", "ros2", "--persons-from", "ros4hri", "--ros-domain", "7")
    )
    assert extra["ros4hri_persons"] == ["--ros-domain", "7"]
    with pytest.raises(ValueError, match="add --robot ros2"):
        launched_components(_parse("two_people", "--persons-from", "ros4hri"))
    names, extra = launched_components(_parse("face_to_face"))  # the default path is unchanged
    assert "mocap_client" in names.split(",") and "--hri-faces" not in extra.get("sim", [])


def test_bad_transforms_are_left_out_with_their_reason():
    good = (make_T(rot_z(0.3), [0.1, 0.2, 1.5]), "left_camera_optical_frame", "face_f1")
    msg = codec_tf([good, (np.eye(4), "left_camera_optical_frame", "face_f2"), (np.eye(4), "", "face_f3")])
    msg.transforms[1].transform.translation.x = float("nan")
    msg.transforms[2].header.frame_id = ""
    kept, bad = hri.tf_from_ros(msg)
    assert [(p, c) for p, c, _, _ in kept] == [("left_camera_optical_frame", "face_f1")]
    assert np.allclose(kept[0][2], good[0]) and kept[0][3] == 5 * S
    assert "face_f2: non-finite value" in bad[0] and "empty frame name" in bad[1]
    msg = codec_tf([good])
    q = msg.transforms[0].transform.rotation
    q.x = q.y = q.z = q.w = 0.0
    assert hri.tf_from_ros(msg) == ([], ["transform left_camera_optical_frame -> face_f1: zero quaternion"])


def codec_tf(entries):
    """A TFMessage at 5 s of (T_parent_child, parent, child) entries (an empty parent as "x", blanked after)."""
    return codec.tf_to_ros(5 * S, [(parent or "x", child, T) for T, parent, child in entries])


def test_the_doctests_of_the_shared_codels_pass():
    import doctest

    from shared_attention.scene import rep155, seat_match

    for module in (rep155, seat_match):
        result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert result.attempted >= 1 and result.failed == 0, module.__name__
