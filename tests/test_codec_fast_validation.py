"""The codec's fast finite check (sums per float sequence) agrees with the exact one."""

from __future__ import annotations

import pytest
from shared_attention.interfaces.codec import DecodeError, _finite_fast, decode, encode
from shared_attention.interfaces.messages import HeadPose, JointState, MarkerFrame, Pose


def test_huge_but_finite_floats_are_accepted_though_their_sum_overflows() -> None:
    msg = JointState(names=["a", "b"], position_rad=[1e308, 1e308], velocity_rad_s=[0.0, 0.0])
    assert not _finite_fast(msg)  # the sum overflows: the exact check decides
    assert decode(encode(msg), JointState).position_rad == [1e308, 1e308]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_float_is_reported_with_its_path(bad: float) -> None:
    msg = MarkerFrame(frame_number=1, positions_m=[(0.0, 0.0, 0.0), (1.0, bad, 2.0)])
    with pytest.raises(DecodeError) as e:
        decode(encode(msg), MarkerFrame)
    assert e.value.kind == "not_finite" and "$.positions_m[1][1]" in str(e.value)


def test_inf_minus_inf_in_one_sequence_is_caught() -> None:
    msg = JointState(names=["a", "b"], position_rad=[float("inf"), -float("inf")], velocity_rad_s=[0.0, 0.0])
    with pytest.raises(DecodeError) as e:
        decode(encode(msg), JointState)
    assert e.value.kind == "not_finite" and "$.position_rad[0]" in str(e.value)


def test_a_nested_pose_quaternion_is_still_checked() -> None:
    msg = HeadPose(
        person="alice",
        T_world_head=Pose((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 2.0)),
        gaze_origin_m=(0.0, 0.0, 1.0),
        gaze_dir=(1.0, 0.0, 0.0),
        rms_mm=0.1,
        markers_used=4,
    )
    with pytest.raises(DecodeError) as e:
        decode(encode(msg), HeadPose)
    assert e.value.kind == "invalid" and "quat_xyzw" in str(e.value)
