"""Several acting persons: each on a timeline of their own, every cap in one cloud over
Zenoh and NatNet (a Motive rigid body per cap), the truth per person, the scenario errors."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.evaluation.monitor import Recorder, Sample
from shared_attention.evaluation.scoring import score_interactions, truth_relations
from shared_attention.interfaces.messages import GroundTruth, InteractionEvent, Pose
from shared_attention.scene.scenario import BUILTIN_DIR
from shared_attention.sim import markers as sim_markers
from shared_attention.sim.core import SimCore
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import ScenarioError, load_scenario, parse_scenario

MULTI = ("two_people", "look_at_each_other", "three_people")


@pytest.mark.parametrize("name", MULTI)
def test_every_person_of_a_multi_person_scenario_acts(name):
    sc = load_scenario(name)
    player = WorldPlayer(sc.knowledge, sc.world)
    assert player.acting == tuple(p.name for p in sc.knowledge.persons)
    assert len(player.acting) == (3 if name == "three_people" else 2)
    # every acting person's head turns on their own timeline: each looks somewhere else at some time
    for who in player.acting:
        looks = {player.state(t).of(who).looking_at for t in np.arange(0.0, sc.world.duration_s, 0.5)}
        assert len(looks) >= 2, (who, looks)


def test_two_persons_look_where_their_own_timelines_say():
    sc = load_scenario("look_at_each_other")
    player = WorldPlayer(sc.knowledge, sc.world)
    st = player.state(5.0)
    alice, bob = st.of("alice"), st.of("bob")
    assert (alice.looking_at, bob.looking_at) == ("bob", "alice")
    # each one's line of sight passes within 5 cm of the other's head centre (the face they look at)
    for me, other in ((alice, bob), (bob, alice)):
        p = sc.knowledge.person(me.person)
        eyes = p.eyes_world(me.T_world_head)
        d = other.T_world_head[:3, 3] - eyes
        miss = np.linalg.norm(d - (d @ me.T_world_head[:3, 0]) * me.T_world_head[:3, 0])
        assert miss < 0.05, (me.person, miss)
    assert player.state(11.0).of("alice").looking_at == "robot"
    assert player.state(12.0).of("bob").looking_at == "toolbox"


def test_all_caps_stream_in_one_cloud_and_as_one_rigid_body_each():
    sc = load_scenario("three_people")
    core = SimCore(sc, start_ns=0, marker_noise_mm=0.0, natnet_cap="rigid-body")
    msg, packet = core.mocap(5 * 10**9)
    n_markers = sum(len(p.marker_labels) for p in sc.knowledge.persons)
    assert len(msg.positions_m) == n_markers
    st = core.player.state(5.0)
    cloud = np.array(msg.positions_m)
    for p in sc.knowledge.persons:  # each cap's markers are in the cloud, on that person's true head
        want = p.markers_world(st.persons[p.name].T_world_head)
        assert np.max(np.min(np.linalg.norm(want[:, None] - cloud[None], axis=2), axis=1)) < 1e-6
    model = core.natnet_model()
    for p in sc.knowledge.persons:
        assert f"cap_{p.name}".encode() in model
    frame = sim_markers.natnet_frame_persons(
        1,
        [
            (p, core.synths[p.name].frame(st.persons[p.name].T_world_head), st.persons[p.name].T_world_head)
            for p in sc.knowledge.persons
        ],
        0,
        5.0,
    )
    assert [b.id_num for b in frame.rigid_bodies] == [1, 2, 3]
    assert [name for name, _ in frame.marker_sets] == [f"cap_{p.name}" for p in sc.knowledge.persons]
    assert len(packet) > 0


def test_the_truth_is_computed_for_every_acting_person():
    sc = load_scenario("two_people")
    core = SimCore(sc, start_ns=0)
    out = core.truths(5 * 10**9)  # alice and bob both on the toolbox since ~3.5 s
    assert [m.person for m, _, _ in out] == ["alice", "bob"]
    assert {m.person: m.looking_at for m, _, _ in out} == {"alice": "toolbox", "bob": "toolbox"}
    assert all(m.stamp_ns == 5 * 10**9 for m, _, _ in out)


def _text(timeline: str) -> str:
    base = (BUILTIN_DIR / "two_people.yaml").read_text()
    head = base[: base.index("  timeline:")]
    return head + "  timeline:\n" + timeline


def test_timeline_persons_are_checked_with_file_and_line():
    with pytest.raises(ScenarioError, match=r"carol.*alice, bob|alice, bob.*carol"):
        parse_scenario(_text("    - {person: carol, at_s: 1.0, look_at: cup, hold_s: 1.0}\n"), "x.yaml")
    with pytest.raises(ScenarioError, match=r"x.yaml:\d+: .*bob's look_at: at_s 0.5 must come after"):
        parse_scenario(
            _text(
                "    - {person: bob, at_s: 1.0, look_at: cup, hold_s: 3.0}\n"
                "    - {person: bob, at_s: 0.5, look_at: toolbox, hold_s: 1.0}\n"
            ),
            "x.yaml",
        )
    # two persons' entries may come in any order: each has a timeline of their own
    sc = parse_scenario(
        _text(
            "    - {at_s: 1.0, look_at: cup, hold_s: 3.0}\n"
            "    - {person: bob, at_s: 0.5, look_at: toolbox, hold_s: 1.0}\n"
        ),
        "x.yaml",
    )
    assert sc.world.actors == ("alice", "bob")
    assert [g.person for g in sc.world.gazes] == ["alice", "bob"]


def _truth(stamp_s: float, person: str, attended: str) -> Sample:
    ns = int(stamp_s * 1e9)
    head = Pose((0.0, 0.0, 1.2), (0.0, 0.0, 0.0, 1.0))
    return Sample(
        ns,
        GroundTruth(
            stamp_ns=ns, person=person, T_world_head=head, objects=[], attended=attended, phase=-1, t_s=stamp_s
        ),
    )


def test_joint_attention_and_gazing_are_checked_against_the_truth():
    rec = Recorder()
    for k in range(60):  # 6 s at 10 Hz: both on the cup from 1 to 4 s, alice on bob after 4.5 s
        t = k / 10
        rec.truth.append(_truth(t, "alice", "cup" if 1.0 <= t < 4.0 else ("bob" if t >= 4.5 else "")))
        rec.truth.append(_truth(t, "bob", "cup" if 1.0 <= t < 4.0 else ""))
    rel = truth_relations(rec, 1.0)
    assert [(r["relation"], r["persons"], r["target"]) for r in rel] == [
        ("joint_attention", ["alice", "bob"], "cup"),
        ("people_gazing", ["alice", "bob"], "bob"),
    ]
    ev = InteractionEvent(
        stamp_ns=int(1.3e9), relation="joint_attention", kind="start", persons=["bob", "alice"], target="cup"
    )
    rec.interactions.append(Sample(ev.stamp_ns, ev))
    got = score_interactions(rec)
    assert (got["joint_attention_due"], got["joint_attention_found"]) == (1, 1)
    assert (got["people_gazing_due"], got["people_gazing_found"]) == (1, 0)  # GEO never said it
    assert got["interaction_spurious"] == 0
    wrong = InteractionEvent(stamp_ns=int(2e9), relation="mutual_gaze", kind="start", persons=["alice"])
    rec.interactions.append(Sample(wrong.stamp_ns, wrong))
    assert score_interactions(rec)["interaction_spurious"] == 1  # alice never attended the robot


def test_eval_writes_a_row_per_person_and_random_specs_take_persons():
    from shared_attention.evaluation.run import person_rows, plan
    from shared_attention.sim.scenario_spec import parse_random, scenario_name

    s = {
        "scenario": "two_people",
        "seed": 0,
        "phase_accuracy": 1.0,
        "latency_p95_ms": 20.0,
        "follow_person": "alice",
        "interactions": {"joint_attention_due": 2, "joint_attention_found": 2},
        "persons": {
            "alice": {"phase_accuracy": 1.0, "phases": 4, "latency_p95_ms": 20.0},
            "bob": {"phase_accuracy": 0.5, "phases": 2, "latency_p95_ms": 25.0},
        },
    }
    rows = person_rows(s)
    assert [(r["person"], r["phase_accuracy"], r["follows"]) for r in rows] == [
        ("alice", 1.0, True),
        ("bob", 0.5, False),
    ]
    assert all(r["interactions"]["joint_attention_found"] == 2 for r in rows)
    assert person_rows({"scenario": "face_to_face", "phase_accuracy": 1.0}) == [
        {"scenario": "face_to_face", "phase_accuracy": 1.0}
    ]
    assert plan([], 1, 2, None, 2) == [("random:0::2", 0), ("random:1::2", 0)]
    assert parse_random("random:3::2") == (3, 4, 2) and scenario_name("random:3:5:2") == "random-3-5-p2"
    assert parse_random("random:3:5") == (3, 5)
    with pytest.raises(ValueError, match="PERSONS 1-3"):
        parse_random("random:3:5:4")
