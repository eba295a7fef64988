"""GEO's persons and the robot as attention targets, and the social relations: mutual gaze, people
gazing at each other, joint attention."""

from __future__ import annotations

import numpy as np
from shared_attention.bench.geo_inputs import head_looking_at
from shared_attention.interfaces.messages import HeadPose, JointState
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.social import Relation, SocialState, relations_now
from shared_attention.scene.scenario import load_knowledge

from tests.test_geo_engine import OBJECTS, _cycle, _objects

K = load_knowledge("face_to_face")


def _head_at(person: str, p_world: np.ndarray, stamp: int, k=K) -> HeadPose:
    return head_looking_at(k, person, p_world, stamp)


def _neck_looking_at(p_world: np.ndarray) -> tuple[float, float]:
    """The neck angles whose view axis is closest to ``p_world`` (a grid search, from the model)."""
    r = K.robot
    best = (np.inf, 0.0, 0.0)
    for pan in np.radians(np.arange(-45, 45.1, 0.5)):
        for tilt in np.radians(np.arange(-30, 45.1, 0.5)):
            T = r.T_world_view(pan, tilt)
            d = p_world - T[:3, 3]
            a = np.arccos(np.clip(T[:3, 2] @ d / np.linalg.norm(d), -1, 1))
            if a < best[0]:
                best = (a, pan, tilt)
    return best[1], best[2]


def test_a_person_looking_at_the_robots_head_attends_robot_then_mutual_gaze():
    eng = GeoEngine(K)
    eng.on_objects(_objects(K, 1))
    eng.on_joint_state(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0]))
    robot_head = K.robot.head_box(0.0, 0.55)[1][:3, 3]
    cycles, events, social = [], [], []
    for i in range(90):  # 3 s at 30 Hz
        t = 10**9 + i * 33_333_333
        eng.on_head_pose(_head_at("alice", robot_head, t), t)
        cycles = _cycle(eng, t)
        events += [e for c in cycles for e in c.events]
        social += eng.interactions(cycles, t)
    att = cycles[-1].attention
    assert (att.name, att.target_kind) == ("robot", "robot")
    assert cycles[-1].head_target is not None and not cycles[-1].head_target.valid  # not its own head
    assert [(e.kind, e.name, e.target_kind) for e in events] == [("start", "robot", "robot")]
    assert social == []  # the robot looks down at the table, not at alice's face
    face = eng.world.cog_world(eng.world.person_ids["alice"])
    pan, tilt = _neck_looking_at(face)
    t += 33_333_333
    eng.on_joint_state(JointState(stamp_ns=t, names=["pan", "tilt"], position_rad=[pan, tilt], velocity_rad_s=[0, 0]))
    eng.on_head_pose(_head_at("alice", K.robot.head_box(pan, tilt)[1][:3, 3], t), t)
    cycles = _cycle(eng, t)
    ev = eng.interactions(cycles, t)
    assert [(e.relation, e.kind, e.persons, e.since_ns) for e in ev] == [("mutual_gaze", "start", ["alice"], t)]


def test_an_object_target_keeps_its_kind_and_head_target():
    eng = GeoEngine(K)
    eng.on_objects(_objects(K, 1))
    cup = np.array([0.80, -0.30, 0.795])
    for i in range(30):
        t = 10**9 + i * 33_333_333
        eng.on_head_pose(_head_at("alice", cup, t), t)
        cycles = _cycle(eng, t)
    c = cycles[-1]
    assert (c.attention.name, c.attention.target_kind) == ("cup", "object")
    assert c.head_target.valid and c.head_target.name == "cup"


def test_relations_from_attention():
    att = {
        "alice": ("cup", "object"),
        "bob": ("cup", "object"),
        "carol": ("alice", "person"),
        "dan": ("robot", "robot"),
    }
    assert relations_now(att, "dan") == {
        Relation("joint_attention", ("alice", "bob"), "cup"),
        Relation("people_gazing", ("carol", "alice"), "alice"),
        Relation("mutual_gaze", ("dan",), "robot"),
    }
    assert relations_now(att, "alice") == {
        Relation("joint_attention", ("alice", "bob"), "cup"),
        Relation("people_gazing", ("carol", "alice"), "alice"),
    }


def test_joint_attention_group_changes_end_and_start_with_since():
    s = SocialState()
    assert s.update(1, {"a": ("cup", "object"), "b": ("box", "object")}, "") == []
    ev = s.update(2, {"a": ("cup", "object"), "b": ("cup", "object")}, "")
    assert [(e.relation.relation, e.kind, e.relation.persons, e.since_ns) for e in ev] == [
        ("joint_attention", "start", ("a", "b"), 2)
    ]
    ev = s.update(5, {"a": ("cup", "object"), "b": ("cup", "object"), "c": ("cup", "object")}, "")
    assert [(e.kind, e.relation.persons, e.since_ns) for e in ev] == [
        ("end", ("a", "b"), 2),
        ("start", ("a", "b", "c"), 5),
    ]
    ev = s.update(9, {"a": ("", ""), "b": ("cup", "object"), "c": ("box", "object")}, "")
    assert [(e.kind, e.relation.persons, e.stamp_ns, e.since_ns) for e in ev] == [("end", ("a", "b", "c"), 9, 5)]
    assert s.active == {}


def test_two_persons_on_the_same_object_is_joint_attention_and_each_is_named():
    import rerun as rr
    from shared_attention.bench.geo_persons import seated
    from shared_attention.modules.geo.rerun_log import log_joint_attention

    k2 = seated(K, 2)
    eng = GeoEngine(k2)
    eng.on_objects(_objects(k2, 1))
    eng.on_joint_state(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0]))
    cup = np.array([0.80, -0.30, 0.795])
    social = []
    for i in range(30):
        t = 10**9 + i * 33_333_333
        for person in ("alice", "bob"):
            eng.on_head_pose(_head_at(person, cup, t, k2), t)
        cycles = _cycle(eng, t)
        social += eng.interactions(cycles, t)
    assert {(c.attention.person, c.attention.name, c.attention.target_kind) for c in cycles} == {
        ("alice", "cup", "object"),
        ("bob", "cup", "object"),
    }
    assert [(e.relation, e.kind, e.persons, e.target) for e in social] == [
        ("joint_attention", "start", ["alice", "bob"], "cup")
    ]
    rec = rr.RecordingStream("test_joint_attention")
    rec.memory_recording()
    log_joint_attention(rec, rr, eng)  # lines from both heads to the cup


def test_interleaved_cycles_one_person_each_still_see_joint_attention():
    """With several persons, GEO's cycles interleave (one person each, modules/geo/pose_slots.py):
    the social relations weigh every person's latest decision, not only this cycle's; and each
    person's cycle goes out (``decided``) in the order asked, as soon as it is decided."""
    from shared_attention.bench.geo_persons import seated

    k2 = seated(K, 2)
    eng = GeoEngine(k2)
    eng.on_objects(_objects(k2, 1))
    eng.on_joint_state(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0]))
    cup = np.array([0.80, -0.30, 0.795])
    social, order = [], []
    for i in range(60):  # each person every other cycle, 60 cycles a second
        t = 10**9 + i * 16_666_666
        person = ("alice", "bob")[i % 2]
        eng.on_head_pose(_head_at(person, cup, t, k2), t)
        cycles = eng.decide(t, persons=[person], decided=lambda c: order.append(c.person))
        assert [c.person for c in cycles] == [person]
        social += eng.interactions(cycles, t)
    assert order == ["alice", "bob"] * 30
    assert [(e.relation, e.kind, e.persons, e.target) for e in social] == [
        ("joint_attention", "start", ["alice", "bob"], "cup")
    ]
    both = eng.decide(t, persons=["bob", "alice"], decided=lambda c: order.append(c.person))
    assert [c.person for c in both] == ["bob", "alice"] == order[-2:]  # the order asked


def _two_persons_robot_between_cup_and_box():
    """Two seated persons; the robot looks between the cup and the small box (both in its cone)."""
    from shared_attention.bench.geo_persons import seated

    k2 = seated(K, 2)
    eng = GeoEngine(k2)
    eng.on_objects(_objects(k2, 1))
    cup, box = np.array(OBJECTS["cup"]), np.array(OBJECTS["small_box"])
    pan, tilt = _neck_looking_at((cup + box) / 2)
    eng.on_joint_state(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[pan, tilt], velocity_rad_s=[0, 0]))
    return k2, eng, cup, box


def test_two_persons_on_two_objects_render_the_robots_cameras_once_a_cycle():
    """The robot's views are the same for every person of a cycle: its cameras render once, and
    each person's element is checked in them (the robot looks between the two, both in its cone)."""
    k2, eng, cup, box = _two_persons_robot_between_cup_and_box()
    for i in range(30):
        t = 10**9 + i * 33_333_333
        for person, target in (("alice", box), ("bob", cup)):
            eng.on_head_pose(_head_at(person, target, t, k2), t)
        eng._shared_cache = {}  # no reuse across cycles: every cycle checks again
        eng.views.forget()  # and render the views again (the poses repeat exactly)
        cycles = eng.decide(t)
        before = eng.mr.renders
        for c in cycles:
            eng.share(c)
    assert {(c.attention.person, c.attention.name) for c in cycles} == {("alice", "small_box"), ("bob", "cup")}
    assert eng.mr.renders - before == len(k2.robot.cameras)  # once for both persons
    assert {c.attention.person: c.attention.shared for c in cycles} == {"alice": True, "bob": True}
    assert sum(len(c.robot_views) for c in cycles) == len(k2.robot.cameras)  # published once


def test_interleaved_persons_share_the_robots_views_within_one_robot_frame():
    """Two persons' cycles 16.7 ms apart (interleaved): the second's shared check reuses the robot's
    camera views of the first (one robot frame, 33 ms, of stamps); a cycle a frame later renders."""
    k2, eng, cup, box = _two_persons_robot_between_cup_and_box()
    renders = []
    for i in range(80):  # past the dwell
        t = 10**9 + i * 16_666_666
        person, target = (("alice", box), ("bob", cup))[i % 2]
        eng.on_head_pose(_head_at(person, target, t, k2), t)
        eng._shared_cache = {}  # no reuse of a positive answer: every cycle checks
        eng.views.forget()  # and render the views again (the poses repeat exactly)
        (c,) = eng.decide(t, persons=[person])
        before = eng.mr.renders
        eng.share(c)
        renders.append(eng.mr.renders - before)
    cams = len(k2.robot.cameras)
    assert set(renders[-24:]) == {0, cams}
    at = [i for i, n in enumerate(renders[-24:]) if n]
    gaps = {b - a for a, b in zip(at, at[1:], strict=False)}
    assert gaps <= {2, 3}  # never two cycles in a row (16.7 ms): once per 33 ms robot frame, at most


def test_the_relations_are_updated_only_when_what_they_read_changed():
    """``interactions`` asks the social state again only when a person's attended target or the
    face the robot looks at changed: the same inputs give the same relations, no event."""
    eng = GeoEngine(K)
    eng.on_objects(_objects(K, 1))
    cup = np.array([0.80, -0.30, 0.795])
    updates = []
    update = eng.social.update
    eng.social.update = lambda *a: updates.append(a[1:]) or update(*a)
    for i in range(30):
        t = 10**9 + i * 33_333_333
        eng.on_head_pose(_head_at("alice", cup, t), t)
        assert eng.interactions(_cycle(eng, t), t) == []
    assert 1 <= len(updates) <= 3  # nothing, then the cup: never once a cycle
    assert updates[-1] == ({"alice": ("cup", "object")}, "")
