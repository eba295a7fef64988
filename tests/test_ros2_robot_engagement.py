"""Engagement (modules/ros2/engagement.py): the visual social engagement score, the five levels with
hri_engagement's hysteresis, and /humans/persons/<id>/engagement_status from the bridge."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.interfaces.messages import Attention, HeadPose, JointState, Pose
from shared_attention.modules.ros2 import engagement as eng
from shared_attention.modules.ros2.convert import RosBridge, engagement_topic
from shared_attention.modules.ros2.types import typestore
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import make_T, rot_z

#: the robot's head at the origin looking along +X
HEAD = make_T()


def test_face_to_face_at_one_metre_scores_high_and_looking_away_scores_zero():
    face = np.array([1.0, 0.0, 0.0])
    s = eng.social_engagement(HEAD, face, np.array([-1.0, 0.0, 0.0]), attends_robot=False)
    assert s == pytest.approx(eng.distance_factor(1.0)) and s > eng.ENGAGEMENT_THRESHOLD
    assert eng.social_engagement(HEAD, face, np.array([0.0, 1.0, 0.0]), attends_robot=False) == 0.0
    # our attention on the robot stands for the person's gaze term
    assert eng.social_engagement(HEAD, face, np.array([0.0, 1.0, 0.0]), attends_robot=True) == pytest.approx(s)
    behind = np.array([-1.0, 0.0, 0.0])
    assert eng.social_engagement(HEAD, behind, np.array([1.0, 0.0, 0.0]), attends_robot=True) == 0.0
    assert eng.social_engagement(HEAD, np.array([5.0, 0, 0]), np.array([-1.0, 0, 0]), attends_robot=True) == -1.0


def test_gaze_score_falls_to_zero_at_the_field_of_view():
    fov = 60.0
    edge = np.array([1.0, np.tan(np.radians(fov)), 0.0])
    assert eng.gaze_score(HEAD, edge, fov) == pytest.approx(0.0, abs=1e-12)
    assert eng.gaze_score(HEAD, np.array([1.0, 0.5 * np.tan(np.radians(fov)), 0.0]), fov) == pytest.approx(0.5)
    assert eng.gaze_score(make_T(rot_z(np.pi / 2)), np.array([0.0, 2.0, 0.0])) == pytest.approx(1.0)
    assert eng.distance_factor(0.0) == pytest.approx(1.0) and eng.distance_factor(4.0) == 0.0


def test_the_five_levels_follow_hri_engagements_hysteresis():
    n = eng.next_level
    assert n(eng.UNKNOWN, 1.0) == eng.DISENGAGED
    assert n(eng.DISENGAGED, -0.5) == eng.DISENGAGED and n(eng.DISENGAGED, -0.3) == eng.ENGAGING
    assert n(eng.ENGAGING, -0.7) == eng.DISENGAGED and n(eng.ENGAGING, 0.6) == eng.ENGAGED
    assert n(eng.ENGAGING, 0.0) == eng.ENGAGING
    assert n(eng.ENGAGED, 0.45) == eng.ENGAGED and n(eng.ENGAGED, 0.3) == eng.DISENGAGING
    assert n(eng.DISENGAGING, 0.7) == eng.ENGAGED and n(eng.DISENGAGING, -0.6) == eng.DISENGAGED
    with pytest.raises(ValueError, match="not one of"):
        n(7, 0.0)


def test_a_person_engages_then_disengages_and_is_forgotten_when_unseen():
    p = eng.PersonEngagement(eng.EngagementConfig(window_s=1.0, rate_hz=10.0, unknown_after_s=2.0))
    t, step = 0, 100_000_000
    levels = []
    for _ in range(30):  # 3 s engaged
        levels.append(p.assess(t, 0.9))
        t += step
    assert levels[:4] == [eng.UNKNOWN] * 4  # half a window of votes first
    assert eng.ENGAGING in levels and levels[-1] == eng.ENGAGED
    assert p.assess(t - step // 2, 0.9) is None  # too soon: no vote
    for _ in range(30):  # 3 s looking away
        levels.append(p.assess(t, 0.1))
        t += step
    assert levels[-1] == eng.DISENGAGED and eng.DISENGAGING in levels[30:]
    assert not p.expire(t) and p.expire(t + 2 * 10**9) and p.level == eng.UNKNOWN and not p.votes


def test_bad_configs_are_refused():
    with pytest.raises(ValueError, match="window_s"):
        eng.EngagementConfig(window_s=0.0)
    with pytest.raises(ValueError, match="threshold"):
        eng.EngagementConfig(threshold=1.5)


def test_engagement_level_is_hri_msgs_type_and_the_bridge_publishes_it():
    consts = {name: value for name, _t, value in typestore().fielddefs["hri_msgs/msg/EngagementLevel"][0]}
    assert consts == {eng.LEVEL_NAMES[v].upper(): v for v in range(5)}  # the .msg's levels are the codel's
    k = load_knowledge("face_to_face")
    bridge = RosBridge(k)
    person = k.persons[0].name
    assert bridge.topics()[engagement_topic(person)] == "hri_msgs/msg/EngagementLevel"
    bridge.convert(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.0], velocity_rad_s=[0.0, 0.0]))
    robot_m = bridge.T_world_robot_head[:3, 3]
    face = robot_m + bridge.T_world_robot_head[:3, 0] * 1.2  # 1.2 m in front, looking back
    hp = HeadPose(
        stamp_ns=1,
        person=person,
        T_world_head=Pose(position_m=tuple(face), quat_xyzw=(0.0, 0.0, 0.0, 1.0)),
        gaze_origin_m=tuple(face),
        gaze_dir=tuple(-bridge.T_world_robot_head[:3, 0]),
        rms_mm=1.0,
        markers_used=4,
    )
    got = []
    for i in range(80):
        stamp = 1 + i * 100_000_000
        bridge.convert(msgspec_replace(hp, stamp))
        a = Attention(stamp_ns=stamp, person=person, element_id=-1, name="", candidates=[])
        got += [m for m in bridge.convert(a) if m.topic == engagement_topic(person)]
    assert [m.msg.level for m in got][-1] == eng.ENGAGED and got[0].msg.header.stamp.nanosec == 1


def msgspec_replace(hp: HeadPose, stamp_ns: int) -> HeadPose:
    import msgspec

    return msgspec.structs.replace(hp, stamp_ns=stamp_ns)
