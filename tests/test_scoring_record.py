"""The scoring record (evaluation/scoring_record.py): data that round-trips, and refusals that name the file."""

from __future__ import annotations

import gzip
import re
import subprocess
from pathlib import Path

import msgspec
import pytest
from shared_attention.evaluation.monitor import Recorder, Sample
from shared_attention.evaluation.rescore import main as rescore_main
from shared_attention.evaluation.scoring import score
from shared_attention.evaluation.scoring_record import (
    RECORD_FILE,
    RECORD_SCHEMA,
    RECORD_VERSION,
    ScoringRecord,
    decode_record,
    encode_record,
    load_record,
    save_record,
)
from shared_attention.interfaces.messages import (
    Attention,
    AttentionEvent,
    BehaviourState,
    GroundTruth,
    HeadPose,
    HeadTarget,
    InteractionEvent,
    JointCommand,
    JointState,
    Pose,
)

REPO = Path(__file__).resolve().parents[1]
S = 1_000_000_000
POSE = Pose((0.0, 0.0, 1.2), (0.0, 0.0, 0.0, 1.0))


def full_record() -> Recorder:
    """A record with every stream filled, and a truth and attention that score one correct phase."""
    rec = Recorder()
    for i in range(40):
        t = 5 * S + i * S // 10
        rec.truth.append(
            Sample(
                t + 1, GroundTruth(stamp_ns=t, person="alice", T_world_head=POSE, objects=[], attended="cup", phase=1)
            )
        )
        rec.attention.append(
            Sample(t + 2, Attention(stamp_ns=t, person="alice", element_id=3, name="cup", candidates=[], shared=True))
        )
        rec.head_targets.append(
            Sample(
                t + 3,
                HeadTarget(
                    stamp_ns=t, sent_ns=t + 5_000_000, person="alice", element_id=3, name="cup", p_world=(1, 0, 0)
                ),
            )
        )
    rec.events.append(
        Sample(5 * S, AttentionEvent(stamp_ns=5 * S, person="alice", kind="start", element_id=3, name="cup"))
    )
    rec.interactions.append(
        Sample(5 * S, InteractionEvent(stamp_ns=5 * S, relation="mutual_gaze", kind="start", persons=["alice"]))
    )
    rec.head_poses.append(
        Sample(
            5 * S,
            HeadPose(
                person="alice",
                T_world_head=POSE,
                gaze_origin_m=(0, 0, 1.2),
                gaze_dir=(1, 0, 0),
                rms_mm=0.5,
                markers_used=4,
            ),
        )
    )
    rec.joints.append(Sample(5 * S, JointState(names=["pan", "tilt"], position_rad=[0.1, 0.2], velocity_rad_s=[0, 0])))
    rec.joint_commands.append(
        Sample(5 * S, JointCommand(names=["pan", "tilt"], position_rad=[0.1, 0.2], velocity_rad_s=[0, 0]))
    )
    rec.behaviour.append(
        Sample(5 * S, BehaviourState(behaviour="follow", reason="start", person="alice", switched=True))
    )
    return rec


def test_a_record_round_trips_every_stream_and_scores_the_same(tmp_path):
    rec = full_record()
    path = save_record(rec, tmp_path)
    assert path == tmp_path / RECORD_FILE
    back = load_record(tmp_path)
    assert back == rec
    assert all(getattr(back, name) for name in Recorder.__dataclass_fields__)
    assert score(back) == score(rec)
    assert score(back)["phases"] == 1 and score(back)["phase_accuracy"] == 1.0


def test_the_record_streams_are_the_recorders():
    assert set(ScoringRecord.__struct_fields__) - {"schema", "version"} == set(Recorder.__dataclass_fields__)


def _write(tmp_path: Path, payload: bytes) -> None:
    (tmp_path / RECORD_FILE).write_bytes(gzip.compress(payload))


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (b"\x01", "not a scoring record"),  # MessagePack's 1
        (msgspec.msgpack.encode({"a": 1}), "not a scoring record"),
        (msgspec.msgpack.encode({"schema": "someone/else", "version": 1}), "schema 'someone/else'"),
        (msgspec.msgpack.encode({"schema": RECORD_SCHEMA, "version": RECORD_VERSION + 1}), "version 2, this"),
        (msgspec.msgpack.encode({"schema": RECORD_SCHEMA, "version": 1, "truth": [[1, {"x": 1}]]}), "not a valid"),
        (msgspec.msgpack.encode({"schema": RECORD_SCHEMA, "version": 1, "code": "os.system"}), "not a valid"),
    ],
    ids=["scalar", "foreign_map", "other_schema", "other_version", "wrong_message", "unknown_field"],
)
def test_a_foreign_or_other_version_record_is_refused_naming_the_file(tmp_path, payload, match):
    _write(tmp_path, payload)
    with pytest.raises(ValueError, match=match) as e:
        load_record(tmp_path)
    assert str(tmp_path / RECORD_FILE) in str(e.value)


def test_a_corrupt_record_is_refused():
    data = encode_record(full_record())
    for bad in (b"not gzip at all", data[: len(data) // 2], data[:-9] + bytes(9), gzip.compress(b"\xc1")):
        with pytest.raises(ValueError, match="not a scoring record"):
            decode_record(bad, "the file")


def test_a_message_of_another_type_in_a_stream_is_refused():
    rec = full_record()
    rec.truth[0] = Sample(1, rec.attention[0].msg)  # an Attention where a GroundTruth belongs
    with pytest.raises(ValueError, match="not a valid scoring record"):
        decode_record(encode_record(rec))


def test_rescore_refuses_a_bad_record_in_one_line_with_exit_2(tmp_path, capsys):
    _write(tmp_path, msgspec.msgpack.encode({"schema": RECORD_SCHEMA, "version": 99}))
    assert rescore_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "version 99" in err and RECORD_FILE in err


def test_no_module_of_the_project_deserialises_code():
    files = subprocess.run(["git", "ls-files", "*.py"], cwd=REPO, capture_output=True, text=True)
    if files.returncode or not files.stdout:
        pytest.skip("not a git checkout")
    pattern = re.compile(r"^\s*(import|from)\s+(c?pickle|dill|shelve|marshal)\b", re.M)
    offenders = [f for f in files.stdout.split() if (REPO / f).is_file() and pattern.search((REPO / f).read_text())]
    assert offenders == []
