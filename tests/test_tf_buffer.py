"""The tf buffer: chain composition, interpolation, bounded history, named lookup errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shared_attention.scene.tf_buffer import TfBuffer, TfExtrapolationError, TfLookupError, slerp
from shared_attention.scene.transforms import invert, make_T, quat_from_R, rot_x, rot_z


def _robot() -> TfBuffer:
    tf = TfBuffer(history_s=1.0, max_samples=50)
    tf.add("world", "base_link", make_T(rot_z(0.5), [1.0, 2.0, 0.0]), 0, static=True)
    tf.add("base_link", "head", make_T(rot_x(0.2), [0.0, 0.0, 1.2]), 0, static=True)
    tf.add("head", "camera", make_T(None, [0.1, 0.0, 0.0]), 0, static=True)
    tf.add("world", "cup", make_T(None, [3.0, 0.0, 0.8]), 0, static=True)
    return tf


def test_chain_composes_through_the_common_ancestor():
    tf = _robot()
    T_world_camera = make_T(rot_z(0.5), [1.0, 2.0, 0.0]) @ make_T(rot_x(0.2), [0, 0, 1.2]) @ make_T(None, [0.1, 0, 0])
    assert np.allclose(tf.lookup("world", "camera", 123), T_world_camera)
    T_world_cup = make_T(None, [3.0, 0.0, 0.8])
    assert np.allclose(tf.lookup("camera", "cup", 5), invert(T_world_camera) @ T_world_cup)
    assert np.allclose(tf.lookup("cup", "camera", 5), invert(T_world_cup) @ T_world_camera)
    assert np.allclose(tf.lookup("/camera", "camera", None), np.eye(4))


def test_interpolates_translation_and_rotation_between_the_bracketing_stamps():
    tf = _robot()
    tf.add("camera", "face_1", make_T(rot_z(0.0), [1.0, 0.0, 0.0]), 1_000_000, static=False)
    tf.add("camera", "face_1", make_T(rot_z(1.0), [2.0, 0.0, 0.0]), 2_000_000, static=False)
    tf.add("camera", "face_1", make_T(rot_z(1.0), [9.0, 0.0, 0.0]), 3_000_000, static=False)
    T = tf.lookup("camera", "face_1", 1_250_000)
    assert np.allclose(T[:3, 3], [1.25, 0.0, 0.0])
    assert np.allclose(T[:3, :3], rot_z(0.25))
    assert np.allclose(tf.lookup("camera", "face_1", 2_000_000)[:3, 3], [2.0, 0.0, 0.0])
    # None: the newest stamp of the chain's dynamic edges
    assert np.allclose(tf.lookup("camera", "face_1", None)[:3, 3], [9.0, 0.0, 0.0])


def test_missing_edge_and_unknown_frame_are_named():
    tf = _robot()
    tf.add("map", "odom", make_T(), 0, static=True)
    with pytest.raises(TfLookupError, match="'world'.*'odom'") as info:
        tf.lookup("camera", "odom", 0)
    assert set(info.value.edge) == {"world", "map"}
    with pytest.raises(TfLookupError, match="face_9") as info:
        tf.lookup("camera", "face_9", 0)
    assert info.value.edge == ("face_9", None)
    assert not tf.can_transform("camera", "face_9")
    assert issubclass(TfLookupError, LookupError)


def test_stamp_outside_history_names_the_edge_and_never_extrapolates():
    tf = _robot()
    tf.add("camera", "face_1", make_T(), 1_000, static=False)
    tf.add("camera", "face_1", make_T(), 2_000, static=False)
    for stamp_ns in (999, 2_001):
        with pytest.raises(TfExtrapolationError, match=r"camera -> face_1.*\[1000, 2000\]") as info:
            tf.lookup("world", "face_1", stamp_ns)
        assert info.value.edge == ("camera", "face_1")


def test_history_is_bounded_by_duration_and_count():
    tf = TfBuffer(history_s=1.0, max_samples=5)
    for k in range(20):
        tf.add("a", "b", make_T(None, [float(k), 0, 0]), k * 100_000_000)
    assert len(tf._edges["b"].stamps_ns) == 5
    assert tf._edges["b"].stamps_ns[0] == 15 * 100_000_000
    tf = TfBuffer(history_s=1.0, max_samples=1000)
    for k in range(40):
        tf.add("a", "b", make_T(), k * 100_000_000)
    stamps = tf._edges["b"].stamps_ns
    assert stamps[-1] - stamps[0] <= 1_000_000_000
    assert len(stamps) == 11
    tf.add("a", "b", make_T(), 0)  # older than the history: dropped
    assert tf._edges["b"].stamps_ns[0] == stamps[0]


def test_out_of_order_samples_sort_and_repeated_stamps_replace():
    tf = TfBuffer()
    tf.add("a", "b", make_T(None, [2.0, 0, 0]), 200)
    tf.add("a", "b", make_T(None, [0.0, 0, 0]), 0)
    tf.add("a", "b", make_T(None, [5.0, 0, 0]), 200)
    assert np.allclose(tf.lookup("a", "b", 100)[:3, 3], [2.5, 0, 0])


def test_reparenting_replaces_the_edge_and_loops_are_refused():
    tf = TfBuffer()
    tf.add("a", "b", make_T(None, [1.0, 0, 0]), 0, static=True)
    tf.add("c", "b", make_T(None, [0, 1.0, 0]), 0, static=True)
    assert tf.parent("b") == "c"
    assert not tf.can_transform("a", "b", 0)
    tf.add("b", "d", make_T(), 0, static=True)
    with pytest.raises(ValueError, match="loop"):
        tf.add("d", "c", make_T(), 0, static=True)
    with pytest.raises(ValueError, match="own parent"):
        tf.add("d", "d", make_T(), 0)
    with pytest.raises(ValueError, match="not a rotation"):
        tf.add("d", "e", np.diag([2.0, 1.0, 1.0, 1.0]), 0)


def test_slerp_takes_the_shorter_arc_and_stays_unit():
    q0 = np.array(quat_from_R(rot_z(0.1)))
    q1 = -np.array(quat_from_R(rot_z(0.7)))  # same rotation, other hemisphere
    for u in (0.0, 0.3, 1.0):
        q = slerp(q0, q1, u)
        assert math.isclose(float(np.linalg.norm(q)), 1.0)
        angle = 2.0 * math.atan2(q[2], q[3])
        assert math.isclose(abs(angle), 0.1 + 0.6 * u, abs_tol=1e-9)


def test_the_doctests_pass():
    import doctest

    from shared_attention.scene import tf_buffer

    result = doctest.testmod(tf_buffer, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 5 and result.failed == 0
