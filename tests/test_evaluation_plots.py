"""``eval --plots``: one PNG per run from a session's records (evaluation/plots.py)."""

from __future__ import annotations

import cv2
import pytest
from shared_attention.evaluation.monitor import Recorder, Sample
from shared_attention.evaluation.plots import plot_name, plot_run
from shared_attention.interfaces.messages import Attention, GroundTruth, HeadTarget, Pose

POSE = Pose(position_m=(0.0, 0.0, 1.2), quat_xyzw=(0.0, 0.0, 0.0, 1.0))


def _records() -> Recorder:
    rec = Recorder()
    for i in range(300):  # 10 s at 30 Hz: nothing, then the cup from 3 s, seen by GEO from 3.8 s
        t = 1_000_000_000_000 + i * 33_333_333
        attended = "cup" if i >= 90 else ""
        rec.truth.append(
            Sample(
                t,
                GroundTruth(
                    stamp_ns=t,
                    person="alice",
                    T_world_head=POSE,
                    objects=[],
                    attended=attended,
                    phase=int(i >= 90),
                    looking_at=attended,
                ),
            )
        )
        geo = "cup" if i >= 114 else ""
        rec.attention.append(
            Sample(
                t,
                Attention(
                    stamp_ns=t, person="alice", element_id=3 if geo else -1, name=geo, candidates=[], shared=i >= 120
                ),
            )
        )
        if geo:
            rec.head_targets.append(
                Sample(
                    t,
                    HeadTarget(
                        stamp_ns=t,
                        sent_ns=t + 12_000_000,
                        person="alice",
                        element_id=3,
                        name="cup",
                        p_world=(1.0, 0.0, 0.8),
                    ),
                )
            )
    return rec


def test_plot_run_writes_a_png(tmp_path):
    summary = {
        "scenario": "face_to_face",
        "seed": 0,
        "phase_accuracy": 1.0,
        "frame_agreement": 1.0,
        "reaction_median_s": 1.0,
        "latency_p95_ms": 12.0,
        "reaction_detail": [{"shift_s": 3.0, "target": "cup", "reaction_s": 1.0, "attention_s": 0.8}],
    }
    out = plot_run(_records(), summary, tmp_path / plot_name("random:3:4", 0))
    assert out.name == "random-3-4-seed0.png"
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 300 and img.shape[1] > 800
    assert img.std() > 10  # something was drawn


def test_plot_run_without_truth_says_so(tmp_path):
    with pytest.raises(ValueError, match="no ground truth"):
        plot_run(Recorder(), {}, tmp_path / "x.png")


def test_plot_gaze_draws_the_robot_line_of_sight_per_behaviour(tmp_path):
    from shared_attention.evaluation.plots import plot_gaze
    from shared_attention.interfaces.messages import BehaviourState, JointState
    from shared_attention.scene.robot import JOINT_NAMES
    from shared_attention.scene.scenario import load_knowledge

    k = load_knowledge("face_to_face")
    rec = _records()
    t0 = rec.truth[0].msg.stamp_ns
    for i, (beh, phase) in enumerate((("direct", "eye_contact"), ("direct", "object"), ("follow", ""))):
        m = BehaviourState(stamp_ns=t0 + i * 3_000_000_000, behaviour=beh, reason="test", phase=phase, switched=True)
        rec.behaviour.append(Sample(m.stamp_ns, m))
    for i in range(100):
        t = t0 + i * 100_000_000
        js = JointState(
            stamp_ns=t, names=list(JOINT_NAMES), position_rad=[0.01 * i - 0.5, 0.3], velocity_rad_s=[0.0, 0.0]
        )
        rec.joints.append(Sample(t, js))
    summary = {
        "scenario": "direct_visible",
        "requests": [
            {
                "request": "direct_attention alice cup",
                "outcome": "not_visible",
                "reason": "hidden_by: toolbox",
                "suggestion": {"p_world": [0.6, 0.2, 0.78]},
            }
        ],
    }
    out = plot_gaze(rec, summary, k, tmp_path / "g.png")
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 300 and img.shape[1] > 600
    with pytest.raises(ValueError):
        plot_gaze(Recorder(), summary, k, tmp_path / "none.png")
