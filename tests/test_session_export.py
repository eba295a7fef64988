"""A recorded face_to_face session: its ``.rrd`` opens ready (blueprint, Z up, segmentation
labels, ns stamps), and ``export --mcap`` writes ROS 2 messages that independent readers read
back: the ``mcap`` package with ``mcap-ros2-support``'s CDR decoder, and rosbags' own MCAP reader
with the types it builds from the file's schemas (not this package's type store).

One short launch (``--record``), shared with the playback tests (``recorded_session`` in
conftest.py); the head poses and GEO's events it checks against are collected live from our own
ports while the session runs, not from the recording. A run directory holding only a scoring
record (written by the evaluation's own ``save_record``) stands for a session launched without
``--record``, as ``make demo`` does.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from shared_attention.evaluation import scoring_record
from shared_attention.evaluation.monitor import Recorder, Sample
from shared_attention.interfaces.codec import decode
from shared_attention.interfaces.messages import HeadPose
from shared_attention.modules.ros2 import export
from shared_attention.modules.ros2.convert import T_of_transform, pose_T
from shared_attention.modules.ros2.export import export_mcap

DURATION_S = 11.0  # face_to_face: toolbox from ~3 s to ~8.5 s, the small box from ~10 s
COLLOCATED_M = 1e-6
LATCHED = {"/tf_static", "/humans/persons/alice/face_id"}
EXPECTED_TYPES = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/humans/faces/tracked": "hri_msgs/msg/IdsList",
    "/humans/persons/tracked": "hri_msgs/msg/IdsList",
    "/humans/persons/alice/face_id": "std_msgs/msg/String",
    "/humans/interactions/gazing": "hri_msgs/msg/Gaze",
    "/shared_attention/attention": "shared_attention_msgs/msg/Attention",
    "/shared_attention/events": "shared_attention_msgs/msg/AttentionEvent",
    "/shared_attention/markers": "visualization_msgs/msg/MarkerArray",
    "/robot/left/image_raw": "sensor_msgs/msg/Image",
    "/robot/left/camera_info": "sensor_msgs/msg/CameraInfo",
    "/robot/right/image_raw": "sensor_msgs/msg/Image",
    "/robot/right/camera_info": "sensor_msgs/msg/CameraInfo",
}


@pytest.fixture(scope="module")
def session(recorded_session):
    """The suite's recorded face_to_face session (conftest.py), ``DURATION_S`` of its timeline."""
    assert recorded_session["duration_s"] >= DURATION_S
    return recorded_session


@pytest.fixture(scope="module")
def exported(session):
    out = session["dir"] / "session.mcap"
    summary = export_mcap(session["rrd"], out, images_every=3)
    return out, summary


def read_mcap(path, topics=None):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            (ch.topic, schema.name, m.log_time, dec)
            for schema, ch, m, dec in reader.iter_decoded_messages(topics=topics)
        ]


def read_with_rosbags(path):
    """(topic, type, log time, message) with rosbags' MCAP reader and the types it builds from the
    file's own ``ros2msg`` schemas, and {topic: the RIHS01 hash rosbags computes for its type}."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        hashes = {c.topic: reader.typestore.hash_rihs01(c.msgtype) for c in reader.connections}
        rows = [(c.topic, c.msgtype, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    return rows, hashes


def stamp(hdr) -> int:
    return hdr.stamp.sec * 1_000_000_000 + hdr.stamp.nanosec


def tf_by_stamp(rows, child: str) -> dict[int, tuple[str, np.ndarray]]:
    return {
        stamp(t.header): (t.header.frame_id, T_of_transform(t.transform))
        for topic, _, _, m in rows
        if topic == "/tf"
        for t in m.transforms
        if t.child_frame_id == child
    }


# --- MCAP --------------------------------------------------------------------------------------


@pytest.mark.system
def test_mcap_has_the_documented_topics_and_types(exported):
    from mcap.reader import make_reader

    out, summary = exported
    with open(out, "rb") as f:
        s = make_reader(f).get_summary()
    channels = {c.topic: (c.message_encoding, s.schemas[c.schema_id]) for c in s.channels.values()}
    for c in s.channels.values():  # rosbag2's channel metadata: the QoS profile and the type hash
        qos = yaml.safe_load(c.metadata["offered_qos_profiles"])
        latched = c.topic in LATCHED  # transient local, keep last 1; the rest volatile, keep last 10
        assert qos[0]["reliability"] == 1 and qos[0]["durability"] == (1 if latched else 2)
        assert qos[0]["depth"] == (1 if latched else 10)
        assert set(c.metadata) == {"offered_qos_profiles", "topic_type_hash"}  # rosbag2_storage_mcap's keys
        assert c.metadata["topic_type_hash"].startswith("RIHS01_")
    for topic, typename in EXPECTED_TYPES.items():
        enc, schema = channels[topic]
        assert enc == "cdr" and schema.encoding == "ros2msg" and schema.name == typename, (topic, schema.name)
        assert s.statistics.channel_message_counts[next(i for i, c in s.channels.items() if c.topic == topic)] > 0, (
            f"no message on {topic}"
        )
    assert summary["rejected"] == 0


def face_matches_head(T_face: np.ndarray, hp: HeadPose) -> None:
    """REP-155: the head's rotation, the origin at the sellion (the eyes' midpoint)."""
    np.testing.assert_allclose(T_face[:3, :3], pose_T(hp.T_world_head)[:3, :3], atol=1e-6)
    assert np.linalg.norm(T_face[:3, 3] - np.asarray(hp.gaze_origin_m)) < COLLOCATED_M


@pytest.mark.system
def test_face_frame_equals_the_published_head_pose(exported, session):
    out, _ = exported
    heads = {h.stamp_ns: h for h in session["heads"] if h.person == "alice"}
    assert len(heads) > 300
    faces = {}
    for _, _, log_time, msg in read_mcap(out, ["/tf"]):
        for t in msg.transforms:
            if t.child_frame_id == "face_mocap_alice":
                assert t.header.frame_id == "world" and stamp(t.header) == log_time
                faces[log_time] = t.transform
    common = sorted(set(faces) & set(heads))
    assert len(common) > 0.9 * len(heads)
    for t in [common[len(common) // 2], *common[:: max(1, len(common) // 50)]]:  # the middle, then spread
        face_matches_head(T_of_transform(faces[t]), heads[t])


@pytest.mark.system
def test_rosbags_reads_every_message_with_the_hashes_we_declare(exported, session):
    from mcap.reader import make_reader

    out, summary = exported
    rows, hashes = read_with_rosbags(out)
    assert len(rows) == sum(summary["messages"].values())
    with open(out, "rb") as f:
        declared = {c.topic: c.metadata["topic_type_hash"] for c in make_reader(f).get_summary().channels.values()}
    assert declared == hashes  # the hash rosbags derives from each schema in the file
    # REP-155, read back by rosbags: face_, gaze_ and person_ collocated, every stamp
    faces = tf_by_stamp(rows, "face_mocap_alice")
    gazes = tf_by_stamp(rows, "gaze_mocap_alice")
    persons = tf_by_stamp(rows, "person_alice")
    assert len(faces) > 300 and set(faces) == set(gazes) == set(persons)
    for t, (parent, T_world_face) in faces.items():
        assert parent == "world" and gazes[t][0] == "face_mocap_alice" and persons[t][0] == "world"
        assert np.linalg.norm(gazes[t][1][:3, 3]) < COLLOCATED_M
        assert np.linalg.norm(persons[t][1][:3, 3] - T_world_face[:3, 3]) < COLLOCATED_M
    heads = {h.stamp_ns: h for h in session["heads"] if h.person == "alice"}
    common = sorted(set(faces) & set(heads))
    assert len(common) > 0.9 * len(heads)
    for t in common[:: max(1, len(common) // 50)]:
        face_matches_head(faces[t][1], heads[t])
    ids = {topic: m for topic, _, _, m in rows if topic in ("/humans/persons/alice/face_id",)}
    assert ids["/humans/persons/alice/face_id"].data == "mocap_alice"
    tracked = [list(m.ids) for topic, _, _, m in rows if topic == "/humans/faces/tracked"]
    assert ["mocap_alice"] in tracked
    gazing = [m for topic, _, _, m in rows if topic == "/humans/interactions/gazing"]
    assert gazing and {(g.sender, g.receiver) for g in gazing} == {("alice", "")}  # only the robot is a receiver


@pytest.mark.system
def test_attention_matches_geo_events(exported, session):
    out, _ = exported
    events = [(e.stamp_ns, e.kind, e.name) for e in session["events"]]
    # alice may rest on the robot first (a GEO target): the gaze plan's objects follow
    objects = [(k, n) for _, k, n in events if n != "robot"]
    assert objects[:3] == [("start", "toolbox"), ("end", "toolbox"), ("start", "small_box")]
    rows = read_mcap(out, ["/shared_attention/attention", "/shared_attention/events"])
    exported_events = [
        (stamp(m.header), m.kind, m.target) for topic, _, _, m in rows if topic == "/shared_attention/events"
    ]
    # the export may hold events from before the test's collector joined (alice on the robot at the start)
    assert exported_events[len(exported_events) - len(events) :] == events
    attention = [(stamp(m.header), m) for topic, _, _, m in rows if topic == "/shared_attention/attention"]
    assert len(attention) > 100  # GEO at 30 Hz for ~11 s; a loaded 2-core machine halves it
    # every change of the exported target is one of GEO's events, at its stamp
    changes, prev = [], ""
    for t, m in attention:
        assert m.person == "alice"
        if m.target != prev:
            changes.append((t, "start" if m.target else "end", m.target or prev))
            prev = m.target
    assert changes[len(changes) - len(events) :] == events
    for _, m in attention:
        if m.target:
            assert m.target_kind in ("object", "robot") and m.target_id >= 0
            assert m.target_kind == "robot" or 0.5 <= m.watch <= 1.0
        else:
            assert m.target_kind == "" and m.target_id == -1


@pytest.mark.system
def test_images_and_camera_frames(exported):
    out, _ = exported
    rows = read_mcap(out, ["/robot/left/image_raw", "/robot/left/camera_info", "/tf"])
    img = next(m for topic, _, _, m in rows if topic == "/robot/left/image_raw")
    info = next(m for topic, _, _, m in rows if topic == "/robot/left/camera_info")
    assert img.header.frame_id == info.header.frame_id == "left_camera_optical_frame"
    assert len(img.data) == img.step * img.height and img.encoding in ("rgb8", "mono8")
    assert info.k[0] > 0 and info.k[8] == 1.0
    children = {t.child_frame_id for topic, _, _, m in rows if topic == "/tf" for t in m.transforms}
    assert {
        "head",
        "face_mocap_alice",
        "gaze_mocap_alice",
        "person_alice",
        "object_toolbox",
        "object_cup",
        "object_small_box",
    } <= children
    static = [m for _, _, _, m in read_mcap(out, ["/tf_static"])]
    assert len(static) == 1  # the constant camera frames, once
    assert {(t.header.frame_id, t.child_frame_id) for t in static[0].transforms} == {
        ("head", "left_camera_optical_frame"),
        ("head", "right_camera_optical_frame"),
    }
    assert not children & {"left_camera_optical_frame", "right_camera_optical_frame"}


@pytest.mark.system
def test_a_session_without_record_exports_from_its_scoring_record(exported, session, tmp_path, capsys):
    """What ``make demo`` writes: no recorded ports, only the scoring record beside the recording.
    The record holds the recording's own messages, so both exports must agree."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    shutil.copy(session["dir"] / "launch.json", run_dir / "launch.json")
    streams = {v: k for k, v in export.FROM_SCORING_RECORD.items()}
    rec = Recorder()
    for r in export.read_recorded(session["rrd"], tuple(streams.values())):
        msg = decode(r.payload, export.message_type(r.entity))
        getattr(rec, next(k for k, v in streams.items() if v == r.entity)).append(Sample(r.sent_ns, msg))
    scoring_record.save_record(rec, run_dir)  # the evaluation's writer, as launch uses it
    out = tmp_path / "demo.mcap"
    assert export.main([str(run_dir), "--mcap", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stereo images" in err[0] and "ViMan's objects" in err[0] and "--record" in err[0]
    rows = read_mcap(out)
    topics = {topic for topic, _, _, _ in rows}
    assert {"/tf", "/tf_static", "/humans/persons/tracked", "/shared_attention/attention"} <= topics
    assert not any(t.startswith("/robot/") for t in topics)
    full = read_mcap(exported[0], ["/shared_attention/events"])
    demo = [(stamp(m.header), m.kind, m.target) for topic, _, _, m in rows if topic == "/shared_attention/events"]
    assert demo and demo == [(stamp(m.header), m.kind, m.target) for _, _, _, m in full]  # the same events


def test_the_scoring_record_format_is_the_evaluations(tmp_path):
    assert (export.SCORING_RECORD_FILE, export.SCORING_RECORD_SCHEMA, export.SCORING_RECORD_VERSION) == (
        scoring_record.RECORD_FILE,
        scoring_record.RECORD_SCHEMA,
        scoring_record.RECORD_VERSION,
    )
    bad = tmp_path / scoring_record.RECORD_FILE
    bad.write_bytes(b"not gzip")
    with pytest.raises(ValueError, match="not a readable scoring record"):
        export.read_scoring_streams(bad)


def test_export_of_a_recording_without_outputs_says_so(tmp_path):
    import rerun as rr

    rrd = tmp_path / "empty.rrd"
    stream = rr.RecordingStream("shared_attention")
    stream.save(str(rrd))
    stream.log("x", rr.Scalars(1.0))
    stream.flush()
    stream.disconnect()
    (tmp_path / "launch.json").write_text('{"scenario": "face_to_face"}')
    with pytest.raises(ValueError, match="no messages to export"):
        export_mcap(rrd, tmp_path / "out.mcap")


# --- the .rrd opens ready -------------------------------------------------------------------------


@pytest.mark.system
def test_rrd_carries_the_blueprint(session):
    import rerun as rr

    reader = rr.chunk.RrdReader(str(session["rrd"]))
    blueprints = reader.blueprints()
    assert len(blueprints) == 1
    views = {}
    for chunk in reader.stream(store=blueprints[0]).to_chunks():
        rb = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in rb.schema.names:
            views[rb.column("ViewBlueprint:space_origin").to_pylist()[0][0]] = rb.column(
                "ViewBlueprint:class_identifier"
            ).to_pylist()[0][0]
    assert views == {
        "world": "3D",
        "viman/left": "2D",
        "geo/alice/human_view": "2D",
        "geo/alice/watch": "TimeSeries",
        "attention/alice": "StateTimeline",
        "events": "TextLog",
    }


@pytest.mark.system
def test_rrd_world_is_z_up_segmentation_is_labelled_and_stamps_are_ns(session):
    import rerun as rr

    t = rr.chunk.RrdReader(str(session["rrd"])).stream().collect().reader(index="time").to_arrow_table()
    xyz = [v for v in t.column("/world:ViewCoordinates:xyz").to_pylist() if v]
    assert xyz and xyz[0][0] == [3, 5, 1]  # X right, Y forward, Z up: rerun's RIGHT_HAND_Z_UP
    contexts = [v for v in t.column("/geo:AnnotationContext:context").to_pylist() if v]
    labels = {c["class_id"]: c["class_description"]["info"]["label"] for c in contexts[0][0]}
    assert {labels[1], labels[2], labels[3]} == {"toolbox (object)", "small_box (object)", "cup (object)"}
    assert any(v.endswith("(person)") for v in labels.values())
    assert any(c.startswith("/geo/alice/human_view/cone:") for c in t.column_names)  # the cone in the view
    assert any(c.startswith("/geo/alice/masks/") for c in t.column_names)  # the candidates' masks, drawn when logged
    assert any(c.startswith("/world/mocap/markers:Points3D:positions") for c in t.column_names)  # the cloud
    assert any(c.startswith("/world/alice/head:") for c in t.column_names)  # mocap_client's head pose
    assert str(t.schema.field("time").type) == "timestamp[ns]"
    times = t.column("time").cast("int64").to_pylist()
    stamps = t.column("/ports/mocap_client/head_pose:stamp_ns").to_pylist()
    pairs = [(tm, s[0]) for tm, s in zip(times, stamps, strict=True) if s]
    assert len(pairs) > 300 and all(tm == s for tm, s in pairs)  # ns-exact, not float seconds
    assert any(s % 1000 for _, s in pairs)  # stamps with sub-microsecond digits survive
