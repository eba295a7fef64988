"""head_ctrl's target selector without Zenoh: GEO's target of the followed person under follow,
the behaviour's point otherwise, GEO's latest without a fresh selector, never the robot itself."""

from __future__ import annotations

from shared_attention.interfaces.messages import BehaviourState, HeadTarget
from shared_attention.modules.head_ctrl.selector import TargetSelector

S = 1_000_000_000


def geo(person: str, name: str, seq: int, p=(0.8, 0.1, 0.8), valid: bool = True) -> HeadTarget:
    return HeadTarget(
        stamp_ns=seq, seq=seq, source="geo", person=person, element_id=1, name=name, p_world=p, valid=valid
    )


def state(behaviour: str, person: str = "", seq: int = 1, p=None, target: str = "") -> BehaviourState:
    return BehaviourState(
        seq=seq,
        source="attention_behaviour",
        behaviour=behaviour,
        reason="test",
        person=person,
        target=target,
        p_world=p or (0.0, 0.0, 0.0),
        aim=p is not None,
    )


def test_without_a_selector_it_follows_geo_latest_of_anyone():
    s = TargetSelector()
    assert s.pick(0) is None
    s.on_geo(geo("alice", "cup", 1))
    s.on_geo(geo("bob", "box", 2, p=(0.7, -0.2, 0.8)))
    p = s.pick(0)
    assert p.source == "geo" and p.name == "box" and p.p_world == (0.7, -0.2, 0.8)
    assert s.follows_geo(geo("alice", "cup", 3), 0)


def test_follow_takes_only_the_followed_person_straight_from_geo():
    s = TargetSelector()
    s.on_behaviour(state("follow", "alice"), 0)
    s.on_geo(geo("alice", "cup", 1))
    s.on_geo(geo("bob", "box", 2))
    p = s.pick(S // 10)
    assert p.source == "geo" and p.name == "cup" and p.key == ("geo", "geo", 1, 1)
    assert s.follows_geo(geo("alice", "cup", 3), 0) and not s.follows_geo(geo("bob", "box", 4), 0)
    s.on_geo(geo("alice", "cup", 5))  # a new target of alice is a new pick at once: no hop through the behaviour
    assert s.pick(S // 10).key == ("geo", "geo", 5, 5)


def test_other_behaviours_give_their_point_or_hold():
    s = TargetSelector()
    s.on_geo(geo("alice", "cup", 1))
    s.on_behaviour(state("direct", "alice", 7, p=(1.6, 0.0, 1.2), target="alice"), 0)
    p = s.pick(0)
    assert p.source == "attention_behaviour" and p.p_world == (1.6, 0.0, 1.2) and p.name == "alice"
    assert not s.follows_geo(geo("alice", "cup", 2), 0)
    s.on_behaviour(state("rest", seq=8), 0)  # rest without a rest point: hold the head
    assert s.pick(0).p_world is None


def test_a_stale_selector_falls_back_to_geo():
    s = TargetSelector(stale_s=0.5)
    s.on_geo(geo("alice", "cup", 1))
    s.on_behaviour(state("direct", "alice", p=(1.6, 0.0, 1.2)), 0)
    assert s.pick(S // 4).source == "attention_behaviour"
    assert s.pick(S).source == "geo"  # attention_behaviour silent for 1 s: dead or gone


def test_geo_invalid_or_robot_targets_hold_the_head():
    s = TargetSelector()
    s.on_behaviour(state("follow", "alice"), 0)
    s.on_geo(geo("alice", "", 1, valid=False))
    assert s.pick(0).p_world is None
    s.on_geo(geo("alice", "robot", 2))
    assert s.pick(0).p_world is None and not s.follows_geo(geo("alice", "robot", 3), 0)


def test_each_geo_target_is_timed_once_when_it_becomes_followable():
    s = TargetSelector()
    assert s.on_geo(geo("alice", "cup", 1), 0).seq == 1  # no selector: followed at once
    s.on_behaviour(state("eye_contact", "alice", p=(1.6, 0.0, 1.2)), 0)
    assert s.on_geo(geo("alice", "box", 2), 0) is None  # not followed under eye contact
    got = s.on_behaviour(state("follow", "alice", seq=2), 0)  # the switch makes it followable
    assert got is not None and got.seq == 2
    assert s.on_behaviour(state("follow", "alice", seq=3), 0) is None  # once
    assert s.on_geo(geo("alice", "box", 3), 0).seq == 3


def test_only_the_picked_persons_geo_target_can_change_the_pick():
    s = TargetSelector(fallback_person="alice")
    assert s.picks_geo_of("alice", 0) and not s.picks_geo_of("bob", 0)  # no selector: the fallback
    s.on_behaviour(state("follow", "bob"), 0)
    assert s.picks_geo_of("bob", S // 10) and not s.picks_geo_of("alice", S // 10)
    s.on_geo(geo("bob", "robot", 1))  # the robot as bob's target: still bob's pick (to hold the head)
    assert s.picks_geo_of("bob", S // 10) and not s.follows_geo(geo("bob", "robot", 2), S // 10)
    s.on_behaviour(state("eye_contact", "bob", p=(1.6, 0.0, 1.2)), 0)
    assert not s.picks_geo_of("bob", S // 10)  # the behaviour's own point: no GEO target is picked
    pick = s.pick(S // 10)
    s.on_geo(geo("alice", "cup", 3))
    assert s.pick(S // 10) == pick
    assert s.picks_geo_of("alice", S)  # the selector gone stale: the fallback again
