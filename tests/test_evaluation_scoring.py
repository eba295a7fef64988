"""evaluation.scoring.score and the eval thresholds on constructed recordings (no Zenoh)."""

from __future__ import annotations

import pytest
from shared_attention.evaluation.monitor import Recorder, Sample
from shared_attention.evaluation.run import format_table, judge, plan
from shared_attention.evaluation.scoring import score
from shared_attention.evaluation.thresholds import PAPER, failures
from shared_attention.interfaces.messages import Attention, AttentionEvent, GroundTruth, HeadTarget, Pose

S = 1_000_000_000
T0 = 5 * S
DT = S // 30  # 30 Hz, as GEO's assess task (the truth ticks at 10 Hz: every third)


def _truth(
    t_ns: int,
    attended: str,
    phase: int,
    looking_at: str,
    instant: str | None = None,
    expect: str = "?",
    robot_hidden: bool = False,
) -> GroundTruth:
    return GroundTruth(
        stamp_ns=t_ns,
        person="alice",
        T_world_head=Pose([0.0, 0.0, 1.2], [0.0, 0.0, 0.0, 1.0]),
        objects=[],
        attended=attended,
        phase=phase,
        looking_at=looking_at,
        instant=attended if instant is None else instant,
        t_s=(t_ns - T0) / S,
        expect=expect,
        robot_hidden=robot_hidden,
    )


def _att(t_ns: int, name: str, shared: bool) -> Attention:
    return Attention(
        stamp_ns=t_ns, person="alice", element_id=3 if name else -1, name=name, candidates=[], shared=shared
    )


# The script: 0-2 s looking at the robot (nothing attended), 2-6 s at the cup, 6-9 s at the robot again.
SCRIPT = ((0.0, 2.0, "", 0, "robot"), (2.0, 6.0, "cup", 1, "cup"), (6.0, 9.0, "", 2, "robot"))


def _truth_at(t_s: float) -> tuple[str, int, str]:
    for a, b, attended, phase, looking in SCRIPT:
        if a <= t_s < b:
            return attended, phase, looking
    return SCRIPT[-1][2:]


def recording(
    geo_delay_s: float = 0.5,
    wrong: tuple[float, float] | None = None,
    unshared: tuple[float, float] | None = None,
    latency_ms: list[float] | None = None,
    expect: str | None = None,
    robot_hidden: bool = False,
) -> Recorder:
    """A session where GEO follows the truth ``geo_delay_s`` late; ``wrong`` names a window where GEO
    says "bowl", ``unshared`` one where the right attention lacks the shared flag; ``expect``: the
    author's statement over 3-5 s; ``robot_hidden``: the truth says the robot, looking at what is
    attended, cannot see it."""
    rec = Recorder()
    n = int(9.0 * 30)
    for i in range(n):
        t = T0 + i * DT
        t_s = i * DT / S
        attended, phase, looking = _truth_at(t_s)
        if i % 3 == 0:
            stated = expect if expect is not None and 3.0 <= t_s <= 5.0 else "?"
            hidden = robot_hidden and bool(attended)
            rec.truth.append(Sample(t, _truth(t, attended, phase, looking, expect=stated, robot_hidden=hidden)))
        geo_name = _truth_at(max(0.0, t_s - geo_delay_s))[0]
        shared = bool(geo_name)
        if wrong and wrong[0] <= t_s < wrong[1]:
            geo_name = "bowl"
        if unshared and unshared[0] <= t_s < unshared[1]:
            shared = False
        rec.attention.append(Sample(t + 20_000_000, _att(t, geo_name, shared)))
    for k, ms in enumerate(latency_ms or []):
        stamp = T0 + k * DT
        rec.head_targets.append(
            Sample(
                stamp,
                HeadTarget(
                    stamp_ns=stamp,
                    sent_ns=stamp + int(ms * 1e6),
                    person="alice",
                    element_id=3,
                    name="cup",
                    p_world=[1.0, 0.0, 0.8],
                ),
            )
        )
    return rec


def test_a_faithful_geo_scores_full_marks():
    s = score(recording(geo_delay_s=0.5))
    assert s["phases"] == 3
    assert s["phase_accuracy"] == 1.0
    assert s["frame_agreement"] == pytest.approx(1.0)
    # a reaction is due at every change of the truth: robot -> cup and cup -> none; GEO is 0.5 s late
    assert s["reactions"] == s["reactions_due"] == 2 and s["reactions_missed"] == 0
    assert s["reaction_median_s"] == pytest.approx(0.5, abs=0.1 + 1e-9)  # within one truth tick
    assert s["spurious_events"] == 0 and s["expect_agreement"] is None


def test_a_none_phase_fails_when_the_head_turns_to_an_object():
    rec = recording()
    stamp = T0 + int(8.0 * S)  # in the last phase (none since 6 s)
    rec.head_targets.append(
        Sample(
            stamp,
            HeadTarget(
                stamp_ns=stamp, sent_ns=stamp, person="alice", element_id=3, name="cup", p_world=[1.0, 0.0, 0.8]
            ),
        )
    )
    s = score(rec)
    last = s["phase_detail"][-1]
    assert last["attended"] == "none" and not last["correct"] and last["head_turned_to"] == ["cup"]
    assert s["phase_accuracy"] == pytest.approx(2 / 3)


def test_a_glance_that_geo_reports_is_a_spurious_event():
    rec = recording()
    for t_s, kind, name in ((1.0, "start", "bowl"), (1.2, "end", "bowl"), (2.6, "start", "cup")):
        t = T0 + int(t_s * S)
        rec.events.append(Sample(t, AttentionEvent(stamp_ns=t, person="alice", kind=kind, element_id=3, name=name)))
    s = score(rec)
    assert s["spurious_events"] == 1 and s["spurious_detail"][0]["name"] == "bowl"


def test_a_gap_in_a_starved_truth_is_bridged_by_the_tick_beyond_it():
    """A truth task starved on a loaded machine skips instants: GEO's start of the cup just after
    the gaze got there is judged by the truth's first tick after the gap, not called spurious;
    a start of something the truth never attends still is."""
    rec = recording()
    rec.truth = [s for s in rec.truth if not (T0 + int(1.4 * S) < s.msg.stamp_ns < T0 + int(3.3 * S))]
    for t_s, kind, name in ((2.1, "start", "cup"), (2.2, "start", "bowl")):
        t = T0 + int(t_s * S)
        rec.events.append(Sample(t, AttentionEvent(stamp_ns=t, person="alice", kind=kind, element_id=3, name=name)))
    s = score(rec)
    assert [d["name"] for d in s["spurious_detail"]] == ["bowl"]
    assert s["truth_max_gap_s"] > 1.5


def test_the_authors_expect_is_checked_against_the_truth():
    assert score(recording(expect="cup"))["expect_agreement"] == 1.0
    s = score(recording(expect="bowl"))
    assert s["expect_agreement"] == 0.0 and s["expect_ticks"] in (20, 21)
    assert "expect_agreement 0 < 1" in failures(
        dict(s, phase_accuracy=1.0, frame_agreement=1.0, reaction_p95_s=1.0, latency_p95_ms=10.0), PAPER
    )


def test_a_truth_that_never_changes_needs_no_reaction():
    rec = recording()
    rec.truth = [Sample(x.recv_ns, _truth(x.msg.stamp_ns, "", 0, "point")) for x in rec.truth]
    rec.attention = [Sample(x.recv_ns, _att(x.msg.stamp_ns, "", False)) for x in rec.attention]
    s = score(rec)
    assert s["phases"] == 1 and s["phase_accuracy"] == 1.0 and s["reactions_due"] == 0
    row = dict(s, latency_p95_ms=10.0)
    assert failures(row, PAPER) == []  # no reaction was due: none missing


def test_a_due_reaction_that_never_comes_fails():
    rec = recording()
    rec.attention = [Sample(x.recv_ns, _att(x.msg.stamp_ns, "", False)) for x in rec.attention]
    s = score(rec)
    assert s["reactions_missed"] == 1 and s["reactions_due"] == 2  # the cup never; none comes at once
    assert any(f.startswith("reactions_missed") for f in failures(dict(s, latency_p95_ms=10.0), PAPER))


def test_the_reaction_is_timed_from_the_start_of_the_instant_streak():
    rec = recording(geo_delay_s=0.5)
    # the truth's instant saw the cup 0.4 s before its attended did (the dwell)
    rec.truth = [
        Sample(
            x.recv_ns,
            _truth(
                x.msg.stamp_ns,
                x.msg.attended,
                x.msg.phase,
                x.msg.looking_at,
                instant=_truth_at((x.msg.stamp_ns - T0) / S + 0.4)[0],
            ),
        )
        for x in rec.truth
    ]
    s = score(rec)
    cup = next(d for d in s["reaction_detail"] if d["target"] == "cup")
    assert cup["cause_s"] == pytest.approx(1.6, abs=0.11) and cup["reaction_s"] == pytest.approx(0.9, abs=0.12)


def test_a_wrong_attention_fails_its_phase_and_lowers_frame_agreement():
    s = score(recording(wrong=(5.5, 6.0)))  # the end of the cup phase: "bowl" instead of "cup"
    detail = {d["attended"]: d for d in s["phase_detail"]}
    assert not detail["cup"]["correct"] and detail["cup"]["geo"] == "bowl"
    assert s["phase_accuracy"] == pytest.approx(2 / 3)
    assert s["frame_agreement"] < 0.95


def test_a_missing_shared_flag_fails_the_phase_but_not_frame_agreement():
    s = score(recording(unshared=(5.0, 6.0)))
    assert s["phase_accuracy"] == pytest.approx(2 / 3)
    assert s["frame_agreement"] == pytest.approx(1.0)  # the name is right, frame agreement ignores sharing


def test_a_missing_shared_flag_for_the_whole_phase_gives_no_reaction():
    s = score(recording(unshared=(0.0, 9.0)))
    assert s["reactions_missed"] == 1 and s["reaction_detail"][0]["reaction_s"] is None  # the cup's
    assert s["reactions"] == 1  # the return to none needs no sharing


def test_where_the_true_world_hides_the_object_from_the_robot_sharing_is_not_asked():
    """The truth says the robot looks at the cup and sees it with Watch < mu: GEO's right attention
    counts without the shared flag (no GEO could share there); a wrong one still fails."""
    s = score(recording(unshared=(0.0, 9.0), robot_hidden=True))
    assert s["phase_accuracy"] == 1.0 and s["reactions_missed"] == 0 and s["phases_robot_hidden"] == 1
    s = score(recording(unshared=(0.0, 9.0), wrong=(5.0, 6.0), robot_hidden=True))
    assert s["phase_accuracy"] == pytest.approx(2 / 3)
    assert score(recording())["phases_robot_hidden"] == 0


def test_latency_is_sent_minus_stamp_of_valid_head_targets():
    lat = [10.0] * 18 + [100.0, 200.0]
    rec = recording(latency_ms=lat)
    rec.head_targets.append(
        Sample(
            0,
            HeadTarget(
                stamp_ns=0, sent_ns=10**12, person="alice", element_id=-1, name="", p_world=[0.0, 0.0, 0.0], valid=False
            ),
        )
    )
    s = score(rec)
    assert s["latency_median_ms"] == pytest.approx(10.0)
    assert s["latency_p95_ms"] == pytest.approx(105.0)  # numpy's linear p95 of 18x10, 100, 200


def test_no_attention_at_all_scores_zero():
    rec = recording()
    rec.attention.clear()
    s = score(rec)
    assert s["phase_accuracy"] == 0.0 and s["frame_agreement"] == 0.0


def test_thresholds_name_what_fails():
    good = {"phase_accuracy": 1.0, "frame_agreement": 0.99, "reaction_p95_s": 1.0, "latency_p95_ms": 20.0}
    assert failures(good, PAPER) == []
    bad = dict(good, latency_p95_ms=80.0)
    assert failures(bad, PAPER) == ["latency_p95_ms 80 > 50"]
    assert failures({k: v for k, v in good.items() if k != "reaction_p95_s"}, PAPER) == [
        "reaction_p95_s missing > 1.4"
    ]  # reactions_due unknown: taken as due


def test_random_scenes_are_judged_pooled():
    runs = plan(["face_to_face"], 2, 3, None)
    assert runs == [("face_to_face", 0), ("face_to_face", 1), ("random:0", 0), ("random:1", 0), ("random:2", 0)]
    base = {"frame_agreement": 0.99, "reaction_p95_s": 1.0, "latency_p95_ms": 20.0}
    rows = [dict(base, scenario=f"random-{i}-4", seed=0, phases=10, phase_accuracy=1.0) for i in range(19)]
    rows.append(dict(base, scenario="random-19-4", seed=0, phases=10, phase_accuracy=0.9))
    pooled = judge(rows)
    assert all(r["passed"] for r in rows)  # one phase wrong in one scene: not a per-run failure
    assert pooled[0]["passed"] and pooled[0]["phase_accuracy"] == pytest.approx(199 / 200)
    rows[0]["phase_accuracy"] = 0.0
    pooled = judge(rows)
    assert not pooled[0]["passed"]
    assert "FAIL: pooled phase_accuracy" in format_table(rows + pooled)


def test_a_rows_goal_is_its_verdict_and_the_camera_source_has_its_own_latency_limit():
    """A run's goal is that it passes (latency is reported beside it, never a goal of its own); a run
    with the persons from the robot's cameras is held to three camera frame periods instead of 50 ms."""
    fast = {"scenario": "face_to_face", "seed": 0, "phases": 4, "phase_accuracy": 1.0, "frame_agreement": 1.0}
    rows = [
        dict(fast, latency_median_ms=5.5, latency_p95_ms=9.0, reaction_p95_s=0.5),
        dict(fast, seed=1, latency_median_ms=30.0, latency_p95_ms=120.0, reaction_p95_s=0.5),
        dict(fast, seed=2, latency_median_ms=30.0, latency_p95_ms=120.0, reaction_p95_s=0.5, persons_from="camera"),
        dict(fast, seed=3, latency_median_ms=90.0, latency_p95_ms=250.0, reaction_p95_s=0.5, persons_from="camera"),
    ]
    judge(rows)
    assert [r["meets_goal"] for r in rows] == [True, False, True, False]
    assert [r["passed"] for r in rows] == [r["meets_goal"] for r in rows]
    assert rows[1]["failures"] == ["latency_p95_ms 120 > 50"] and rows[3]["failures"] == ["latency_p95_ms 250 > 200"]
    assert "lat goal" not in format_table(rows).splitlines()[0]


def test_stage_latencies_split_the_marker_path():
    from shared_attention.evaluation.latency import stage_latencies_ms
    from shared_attention.interfaces.messages import HeadPose

    rec = recording(latency_ms=[40.0] * 10)
    for k in range(10):
        stamp = T0 + k * DT
        hp = HeadPose(
            stamp_ns=stamp,
            sent_ns=stamp + 5_000_000,
            person="alice",
            T_world_head=Pose([0.0, 0.0, 1.2], [0.0, 0.0, 0.0, 1.0]),
            gaze_origin_m=[0.0, 0.0, 1.2],
            gaze_dir=[1.0, 0.0, 0.0],
            rms_mm=0.5,
            markers_used=4,
        )
        rec.head_poses.append(Sample(stamp, hp))
    lat = stage_latencies_ms(rec)
    assert lat["head_pose_latency_median_ms"] == pytest.approx(5.0)
    assert lat["head_target_latency_p95_ms"] == pytest.approx(40.0)


def test_a_run_with_nothing_attended_times_the_no_target_head_targets():
    rec = recording()
    rec.head_targets = [
        Sample(
            T0 + k * DT,
            HeadTarget(
                stamp_ns=T0 + k * DT,
                sent_ns=T0 + k * DT + 12_000_000,
                person="alice",
                element_id=-1,
                name="",
                p_world=[0.0, 0.0, 0.0],
                valid=False,
            ),
        )
        for k in range(10)
    ]
    assert score(rec)["latency_p95_ms"] == pytest.approx(12.0)


def _switch(t_ns: int, behaviour: str, person: str = "alice") -> Sample:
    from shared_attention.interfaces.messages import BehaviourState

    return Sample(t_ns, BehaviourState(stamp_ns=t_ns, behaviour=behaviour, reason="test", person=person, switched=True))


@pytest.mark.parametrize(
    ("behaviour", "person", "correct"),
    [("follow", "alice", False), ("follow", "bob", True), ("direct", "alice", True), ("eye_contact", "bob", True)],
)
def test_sharing_is_asked_only_while_the_robot_follows_this_person(behaviour, person, correct):
    """The robot follows bob (``latest``), leads alice's gaze (direct) or looks at a face: alice's
    unshared cup is right then; while it follows alice, it is not."""
    rec = recording(unshared=(5.0, 6.0))
    rec.behaviour.append(_switch(T0 - S, behaviour, person))
    s = score(rec)
    assert s["phase_accuracy"] == pytest.approx(1.0 if correct else 2 / 3)


@pytest.mark.parametrize(("before_end_s", "correct"), [(0.5, True), (1.5, False)])
def test_a_switch_to_following_this_person_gives_the_head_time_to_get_there(before_end_s, correct):
    """The robot led (eye contact with bob) and switches back to following alice shortly before her
    cup phase ends, unshared over its last second: within dwell + grace of the switch the head is
    still on its way (excused); a switch longer ago than that is not."""
    rec = recording(unshared=(5.0, 6.0))
    rec.behaviour.append(_switch(T0 + 3 * S, "eye_contact", "bob"))
    rec.behaviour.append(_switch(T0 + int((6.0 - before_end_s) * S), "follow", "alice"))
    assert score(rec)["phase_accuracy"] == pytest.approx(1.0 if correct else 2 / 3)


def _as_person(rec: Recorder, person: str) -> Recorder:
    import msgspec

    out = Recorder()
    for kind in ("truth", "attention"):
        getattr(out, kind).extend(
            Sample(s.recv_ns, msgspec.structs.replace(s.msg, person=person)) for s in getattr(rec, kind)
        )
    return out


@pytest.mark.parametrize(("followed", "alice_ok", "bob_ok"), [("bob", True, False), ("alice", False, True)])
def test_whoever_the_behaviour_follows_must_share_not_only_the_first_person(followed, alice_ok, bob_ok):
    """Two persons with the same unshared end of their cup phase; the behaviour follows one of them
    (``latest`` chose): that one's phase is wrong, the other's is excused, bob's as well as alice's."""
    rec = recording(unshared=(5.0, 6.0))
    bob = _as_person(rec, "bob")
    rec.truth += bob.truth
    rec.attention += bob.attention
    rec.behaviour.append(_switch(T0 - S, "follow", followed))
    persons = score(rec, follow="alice")["persons"]
    assert persons["alice"]["phase_accuracy"] == pytest.approx(1.0 if alice_ok else 2 / 3)
    assert persons["bob"]["phase_accuracy"] == pytest.approx(1.0 if bob_ok else 2 / 3)


def test_the_progress_line_shows_each_persons_truth_beside_the_same_persons_geo():
    from types import SimpleNamespace as NS

    from shared_attention.evaluation.monitor import Monitor
    from shared_attention.evaluation.session import progress_line

    mon = Monitor.__new__(Monitor)  # no Zenoh: only its records
    mon.rec = Recorder()
    for person, truth, geo in (("alice", "cup", "cup"), ("bob", "", "laptop")):
        mon.rec.truth.append(Sample(0, NS(person=person, attended=truth)))
        mon.rec.attention.append(Sample(0, NS(person=person, name=geo, shared=person == "alice")))
    mon.rec.truth.append(Sample(1, NS(person="alice", attended="cup")))  # the latest is bob's no more
    line = progress_line(3.0, mon)
    assert "alice: truth: cup" in line and "geo: cup" in line and "shared" in line
    assert "bob: truth: none       geo: laptop" in line


def test_a_kept_scoring_record_scores_again_the_same(tmp_path, capsys):
    """eval keeps what it scored; ``evaluation.rescore`` scores it again (same rows, today's rules);
    a file that is not such a record is refused, naming it."""
    import shutil

    from shared_attention.evaluation.rescore import main as rescore_main
    from shared_attention.evaluation.rescore import rescore
    from shared_attention.evaluation.scoring_record import RECORD_FILE, load_record, save_record
    from shared_attention.scene.scenario import BUILTIN_DIR

    rec = recording(unshared=(5.0, 6.0))
    save_record(rec, tmp_path)
    shutil.copy(BUILTIN_DIR / "face_to_face.yaml", tmp_path / "scenario.yaml")
    assert score(load_record(tmp_path)) == score(rec)
    (row,) = rescore(tmp_path)
    assert row["phase_accuracy"] == pytest.approx(2 / 3)
    assert rescore_main([str(tmp_path)]) == 0
    assert "pooled: 2/3" in capsys.readouterr().out
    import gzip

    (tmp_path / "scenario.yaml").unlink()  # a built-in scenario: its name in the launch's file
    (tmp_path / "launch.json").write_text('{"scenario": "face_to_face", "seed": 0}')
    assert rescore(tmp_path) == [row]
    (tmp_path / "launch.json").unlink()
    with pytest.raises(ValueError, match="no scenario"):
        rescore(tmp_path)
    (tmp_path / RECORD_FILE).write_bytes(gzip.compress(b"\x01"))  # MessagePack's 1: not a record
    with pytest.raises(ValueError, match="not a scoring record"):
        load_record(tmp_path)
    (tmp_path / RECORD_FILE).write_bytes(b"not gzip at all")
    with pytest.raises(ValueError, match="not a scoring record"):
        load_record(tmp_path)


def test_a_run_whose_truth_starved_gets_a_note_once():
    from shared_attention.evaluation.run import starved_truth_notes

    rows = [
        {"spec": "three_people", "seed": 0, "person": p, "truth_rate_hz": 4.9, "truth_max_gap_s": 1.33}
        for p in ("alice", "bob")
    ]
    rows += [{"spec": "face_to_face", "seed": 0, "person": "alice", "truth_rate_hz": 12.0, "truth_max_gap_s": 0.08}]
    rows += [{"spec": "bare_table", "seed": 1, "person": "alice", "truth_rate_hz": None}]
    (note,) = starved_truth_notes(rows)
    assert "three_people seed 0" in note and "4.9 Hz of its 12" in note and "1.33 s" in note
