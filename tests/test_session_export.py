"""A recorded face_to_face session: its ``.rrd`` opens ready (blueprint, Z up, segmentation
labels, ns stamps), and ``export --mcap`` writes ROS 2 messages that an independent reader reads
back (the ``mcap`` package and ``mcap-ros2-support``'s CDR decoder, not rosbags, which wrote it).

One short launch (``--record``) for the whole file; the head poses and GEO's events it checks
against are collected live from our own ports while the session runs, not from the recording.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
import yaml
from shared_attention.interfaces.messages import AttentionEvent, HeadPose
from shared_attention.modules.ros2.convert import T_of_transform, pose_T
from shared_attention.modules.ros2.export import export_mcap
from shared_attention.runtime.session import LiveSession
from shared_attention.scene.scenario import resolve

DURATION_S = 11.0  # face_to_face: toolbox from ~3 s to ~8.5 s, the small box from ~10 s
EXPECTED_TYPES = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/humans/persons/tracked": "hri_msgs/msg/IdsList",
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
def session(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("export")
    stop = threading.Event()
    with LiveSession(str(resolve("face_to_face")), run_dir, record=True, startup_timeout_s=120) as s:
        heads = s.client.collect("mocap_client", "head_pose", HeadPose)
        events = s.client.collect("geo", "events", AttentionEvent)
        while s.elapsed_s() < DURATION_S and not stop.wait(0.1):
            pass
        heads, events = list(heads), list(events)
    r = s.result()
    assert r["reaped"] and r["rrd"], r
    return {"rrd": r["rrd"], "heads": heads, "events": events, "dir": run_dir}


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


def stamp(hdr) -> int:
    return hdr.stamp.sec * 1_000_000_000 + hdr.stamp.nanosec


# --- MCAP --------------------------------------------------------------------------------------


def test_mcap_has_the_documented_topics_and_types(exported):
    from mcap.reader import make_reader

    out, summary = exported
    with open(out, "rb") as f:
        s = make_reader(f).get_summary()
    channels = {c.topic: (c.message_encoding, s.schemas[c.schema_id]) for c in s.channels.values()}
    for c in s.channels.values():  # rosbag2's channel metadata: the QoS profile and the type hash
        qos = yaml.safe_load(c.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == 1 and qos[0]["depth"] == 10
        assert c.metadata["type_description_hash"].startswith("RIHS01_")
    for topic, typename in EXPECTED_TYPES.items():
        enc, schema = channels[topic]
        assert enc == "cdr" and schema.encoding == "ros2msg" and schema.name == typename, (topic, schema.name)
        assert s.statistics.channel_message_counts[next(i for i, c in s.channels.items() if c.topic == topic)] > 0, (
            f"no message on {topic}"
        )
    assert summary["rejected"] == 0


def test_face_frame_equals_the_published_head_pose(exported, session):
    out, _ = exported
    heads = {h.stamp_ns: h for h in session["heads"] if h.person == "alice"}
    assert len(heads) > 300
    faces = {}
    for _, _, log_time, msg in read_mcap(out, ["/tf"]):
        for t in msg.transforms:
            if t.child_frame_id == "face_alice":
                assert t.header.frame_id == "world" and stamp(t.header) == log_time
                faces[log_time] = t.transform
    common = sorted(set(faces) & set(heads))
    assert len(common) > 0.9 * len(heads)
    chosen = common[len(common) // 2]  # a stamp in the middle of the session
    np.testing.assert_allclose(T_of_transform(faces[chosen]), pose_T(heads[chosen].T_world_head), atol=1e-6)
    for t in common[:: max(1, len(common) // 50)]:
        np.testing.assert_allclose(T_of_transform(faces[t]), pose_T(heads[t].T_world_head), atol=1e-6)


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
        "left_camera_optical_frame",
        "right_camera_optical_frame",
        "face_alice",
        "gaze_alice",
        "object_toolbox",
        "object_cup",
        "object_small_box",
    } <= children


def test_export_of_a_recording_without_outputs_says_so(tmp_path):
    import rerun as rr

    rrd = tmp_path / "empty.rrd"
    stream = rr.RecordingStream("shared_attention")
    stream.save(str(rrd))
    stream.log("x", rr.Scalars(1.0))
    stream.flush()
    stream.disconnect()
    (tmp_path / "launch.json").write_text('{"scenario": "face_to_face"}')
    with pytest.raises(ValueError, match="launch it with --record"):
        export_mcap(rrd, tmp_path / "out.mcap")


# --- the .rrd opens ready -------------------------------------------------------------------------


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
