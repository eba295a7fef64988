"""Eye contact scored against the truth, without processes: a phase on the robot is due a
mutual_gaze start of that person within it; short phases are not due."""

from __future__ import annotations

from dataclasses import dataclass, field

from shared_attention.evaluation.eye_contact import robot_phases, score_mutual_gaze
from shared_attention.evaluation.monitor import Sample
from shared_attention.interfaces.messages import BehaviourState, GroundTruth, InteractionEvent, Pose

S = 1_000_000_000


def truth(t_s: float, attended: str) -> Sample:
    msg = GroundTruth(
        stamp_ns=int(t_s * S),
        person="alice",
        T_world_head=Pose((1.5, 0, 1.2), (0, 0, 0, 1)),
        objects=[],
        attended=attended,
        phase="hold",
        looking_at=attended,
        instant=attended,
        t_s=t_s,
    )
    return Sample(msg.stamp_ns, msg)


def mutual(t_s: float, kind: str = "start", person: str = "alice") -> Sample:
    msg = InteractionEvent(stamp_ns=int(t_s * S), relation="mutual_gaze", kind=kind, persons=[person], target="robot")
    return Sample(msg.stamp_ns, msg)


@dataclass
class Rec:
    truth: list = field(default_factory=list)
    interactions: list = field(default_factory=list)


def _rec(events) -> Rec:
    # toolbox 0-3 s, robot 3-8 s, a glance at the robot 9-9.5 s, toolbox after
    ts = [truth(i / 10, "toolbox" if i < 30 else "robot" if i < 80 else "toolbox") for i in range(90)]
    ts += [truth(9 + i / 10, "robot") for i in range(5)] + [truth(9.5 + i / 10, "toolbox") for i in range(10)]
    return Rec(ts, events)


def test_robot_phases_are_the_runs_on_the_robot():
    ph = robot_phases([s.msg for s in _rec([]).truth])
    assert [(p, round(a / S, 1), round(b / S, 1)) for p, a, b in ph] == [("alice", 3.0, 8.0), ("alice", 9.0, 9.5)]


def test_mutual_gaze_in_the_phase_is_scored_with_its_delay():
    out = score_mutual_gaze(_rec([mutual(4.2), mutual(7.9, "end")]))
    assert out["mutual_gaze_due"] == 1 and out["mutual_gaze_missed"] == 0
    assert abs(out["mutual_gaze_max_s"] - 1.2) < 1e-6


def test_no_mutual_gaze_is_a_miss_and_another_persons_does_not_count():
    out = score_mutual_gaze(_rec([mutual(4.2, person="bob"), mutual(8.5)]))
    assert out["mutual_gaze_due"] == 1 and out["mutual_gaze_missed"] == 1 and out["mutual_gaze_max_s"] is None


def test_a_mutual_gaze_begun_before_the_phase_and_not_ended_counts_one_that_ended_does_not():
    """A deployment holds the timeline while GEO sees the person at rest look at the robot: the
    mutual gaze can begin seconds before the truth's first phase, and is still on in it."""
    phase = [truth(t / 10, "robot") for t in range(5, 31)] + [truth(3.2, "cup")]
    on = score_mutual_gaze(Rec(truth=phase, interactions=[mutual(-3.0)]))
    assert on["mutual_gaze_missed"] == 0 and on["mutual_gaze_detail"][0]["mutual_gaze_after_s"] == 0.0
    off = score_mutual_gaze(Rec(truth=phase, interactions=[mutual(-3.0), mutual(-2.0, "end")]))
    assert off["mutual_gaze_missed"] == 1


def behaviour(t_s: float, name: str, person: str = "alice", phase: str = "") -> Sample:
    msg = BehaviourState(stamp_ns=int(t_s * S), behaviour=name, reason="test", person=person, phase=phase)
    return Sample(msg.stamp_ns, msg)


@dataclass
class RecB(Rec):
    behaviour: list = field(default_factory=list)


def test_a_mutual_gaze_is_due_only_where_the_robot_seeks_the_persons_eyes_for_a_second():
    """Two persons at the robot: it can look at one face. Following alice to the toolbox at the end
    of her phase, or turning to her face for half a second, is no eye contact to be scored."""
    base = _rec([mutual(4.2), mutual(7.9, "end")])
    follow = RecB(base.truth, base.interactions, [behaviour(0.0, "follow"), behaviour(7.9, "follow")])
    assert score_mutual_gaze(follow)["mutual_gaze_due"] == 0
    glance = RecB(base.truth, [], [behaviour(3.0, "eye_contact"), behaviour(3.5, "eye_contact", "bob")])
    assert score_mutual_gaze(glance)["mutual_gaze_due"] == 0
    late = RecB(base.truth, base.interactions, [behaviour(3.0, "eye_contact", "bob"), behaviour(4.0, "eye_contact")])
    out = score_mutual_gaze(late)
    assert out["mutual_gaze_due"] == 1 and out["mutual_gaze_missed"] == 0
    d = out["mutual_gaze_detail"][0]
    assert d["eye_contact_from_s"] == 1.0 and abs(d["mutual_gaze_after_s"] - 0.2) < 1e-6  # from the eye contact
    direct = RecB(
        base.truth, [], [behaviour(2.0, "direct", phase="eye_contact"), behaviour(6.0, "direct", phase="object")]
    )
    assert score_mutual_gaze(direct)["mutual_gaze_missed"] == 1  # a referential gaze's eye contact is due one
