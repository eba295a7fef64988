"""evaluation.scoring.score and the eval thresholds on constructed recordings (no Zenoh)."""

from __future__ import annotations

import pytest

from evaluation.monitor import Recorder, Sample
from evaluation.run import format_table, judge, plan
from evaluation.scoring import score
from evaluation.thresholds import PAPER, failures
from interfaces.messages import Attention, GroundTruth, HeadTarget, Pose

S = 1_000_000_000
T0 = 5 * S
DT = S // 30  # 30 Hz, as the simulator's truth and GEO's assess task


def _truth(t_ns: int, attended: str, phase: int, looking_at: str) -> GroundTruth:
    return GroundTruth(stamp_ns=t_ns, person="alice", T_world_head=Pose([0.0, 0.0, 1.2], [0.0, 0.0, 0.0, 1.0]),
                       objects=[], attended=attended, phase=phase, looking_at=looking_at)


def _att(t_ns: int, name: str, shared: bool) -> Attention:
    return Attention(stamp_ns=t_ns, person="alice", element_id=3 if name else -1, name=name, candidates=[],
                     shared=shared)


# The script: 0-2 s looking at the robot (nothing attended), 2-6 s at the cup, 6-9 s at the robot again.
SCRIPT = ((0.0, 2.0, "", 0, "robot"), (2.0, 6.0, "cup", 1, "cup"), (6.0, 9.0, "", 2, "robot"))


def _truth_at(t_s: float) -> tuple[str, int, str]:
    for a, b, attended, phase, looking in SCRIPT:
        if a <= t_s < b:
            return attended, phase, looking
    return SCRIPT[-1][2:]


def recording(geo_delay_s: float = 0.5, wrong: tuple[float, float] | None = None,
              unshared: tuple[float, float] | None = None, latency_ms: list[float] | None = None) -> Recorder:
    """A session where GEO follows the truth ``geo_delay_s`` late; ``wrong`` names a window where GEO
    says "bowl", ``unshared`` one where the right attention lacks the shared flag."""
    rec = Recorder()
    n = int(9.0 * 30)
    for i in range(n):
        t = T0 + i * DT
        t_s = i * DT / S
        attended, phase, looking = _truth_at(t_s)
        rec.truth.append(Sample(t, _truth(t, attended, phase, looking)))
        geo_name = _truth_at(max(0.0, t_s - geo_delay_s))[0]
        shared = bool(geo_name)
        if wrong and wrong[0] <= t_s < wrong[1]:
            geo_name = "bowl"
        if unshared and unshared[0] <= t_s < unshared[1]:
            shared = False
        rec.attention.append(Sample(t + 20_000_000, _att(t, geo_name, shared)))
    for k, ms in enumerate(latency_ms or []):
        stamp = T0 + k * DT
        rec.head_targets.append(Sample(stamp, HeadTarget(stamp_ns=stamp, sent_ns=stamp + int(ms * 1e6),
                                                         person="alice", element_id=3, name="cup",
                                                         p_world=[1.0, 0.0, 0.8])))
    return rec


def test_a_faithful_geo_scores_full_marks():
    s = score(recording(geo_delay_s=0.5))
    assert s["phases"] == 3
    assert s["phase_accuracy"] == 1.0
    assert s["frame_agreement"] == pytest.approx(1.0)
    # one gaze shift onto an attended object (robot -> cup); GEO sees it 0.5 s late
    assert s["reactions"] == 1
    assert s["reaction_median_s"] == pytest.approx(0.5, abs=DT / S + 1e-9)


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
    assert s["reactions"] == 0 and "reaction_p95_s" not in s


def test_latency_is_sent_minus_stamp_of_valid_head_targets():
    lat = [10.0] * 18 + [100.0, 200.0]
    rec = recording(latency_ms=lat)
    rec.head_targets.append(Sample(0, HeadTarget(stamp_ns=0, sent_ns=10**12, person="alice", element_id=-1,
                                                 name="", p_world=[0.0, 0.0, 0.0], valid=False)))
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
        "reaction_p95_s missing > 1.4"]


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


def test_stage_latencies_split_the_marker_path():
    from evaluation.latency import stage_latencies_ms
    from interfaces.messages import HeadPose

    rec = recording(latency_ms=[40.0] * 10)
    for k in range(10):
        stamp = T0 + k * DT
        hp = HeadPose(stamp_ns=stamp, sent_ns=stamp + 5_000_000, person="alice",
                      T_world_head=Pose([0.0, 0.0, 1.2], [0.0, 0.0, 0.0, 1.0]), gaze_origin_m=[0.0, 0.0, 1.2],
                      gaze_dir=[1.0, 0.0, 0.0], rms_mm=0.5, markers_used=4)
        rec.head_poses.append(Sample(stamp, hp))
    lat = stage_latencies_ms(rec)
    assert lat["head_pose_latency_median_ms"] == pytest.approx(5.0)
    assert lat["head_target_latency_p95_ms"] == pytest.approx(40.0)
