"""``shared-attention export RUN_DIR|SESSION.rrd --mcap OUT.mcap``: a session as ROS 2 messages.

Works on every session ``launch`` writes. The messages come, per stream, from the session's
recording when it was launched with ``--record`` (the simulator's raw inputs ``inputs/<port>``
and every component's published ``ports/<component>/<port>``, the exact encoded payloads), else
from the run directory's scoring record, which every launch keeps (GEO's attention and events,
the head poses, the robot's joint states at 20 Hz). ViMan's objects and the stereo images exist
only in a ``--record`` session; without them the export says so in one line and writes the rest.
Messages are converted in stamp order with the live component's ``RosBridge`` and written as an
MCAP file: ``ros2`` profile, ``ros2msg`` schemas, CDR messages (rosbags), log time = the data's
``stamp_ns``, rosbag2's channel metadata (``offered_qos_profiles``, ``topic_type_hash``), so that
rosbag2's MCAP storage (``ros2 bag info/play OUT.mcap``) and Foxglove open it.
"""

from __future__ import annotations

import json
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path

import msgspec
from shared_attention.interfaces.codec import DecodeError, decode
from shared_attention.interfaces.components import ALL_COMPONENTS, SIM
from shared_attention.interfaces.messages import Attention, AttentionEvent, HeadPose, JointState
from shared_attention.modules.ros2.convert import DEPTH, LATCHED_DEPTH, RosBridge
from shared_attention.modules.ros2.types import msgdef, serialize, type_hash
from shared_attention.scene.scenario import load_knowledge

#: what the export reads: recorded entity -> (component, port)
SOURCES: dict[str, tuple[str, str]] = {
    "inputs/joint_state": ("sim", "joint_state"),
    "inputs/stereo": ("sim", "stereo"),
    "ports/mocap_client/head_pose": ("mocap_client", "head_pose"),
    "ports/viman/objects": ("viman", "objects"),
    "ports/geo/attention": ("geo", "attention"),
    "ports/geo/events": ("geo", "events"),
}
#: the scoring record's streams (evaluation/scoring_record.py) that stand in for a recorded entity
FROM_SCORING_RECORD: dict[str, str] = {
    "inputs/joint_state": "joints",
    "ports/mocap_client/head_pose": "head_poses",
    "ports/geo/attention": "attention",
    "ports/geo/events": "events",
}
#: what the MCAP lacks without an entity, for the one line that says so
LOST_WITHOUT: dict[str, str] = {
    "inputs/joint_state": "the robot's head and camera frames",
    "inputs/stereo": "the stereo images (/robot/<camera>/image_raw, camera_info)",
    "ports/mocap_client/head_pose": "the persons' face, gaze and person frames and tracked lists",
    "ports/viman/objects": "ViMan's objects (object_<name> frames, their marker boxes)",
    "ports/geo/attention": "GEO's attention, gazing and markers",
    "ports/geo/events": "GEO's attention events",
}

#: rosbag2's metadata.yaml numbers (rmw enums): history 1 keep last, reliability 1 reliable,
#: durability 1 transient local / 2 volatile, liveliness 1 automatic; "infinite" durations
_INF = "\n    sec: 9223372036\n    nsec: 854775807"


def offered_qos(durability: int, depth: int) -> str:
    """rosbag2's ``offered_qos_profiles`` channel metadata of one reliable, keep-last publisher."""
    return (
        f"- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  deadline:"
        + _INF
        + "\n  lifespan:"
        + _INF
        + "\n  liveliness: 1\n  liveliness_lease_duration:"
        + _INF
        + "\n  avoid_ros_namespace_conventions: false"
    )


#: our publishers' QoS: reliable, volatile, keep last 10; the latched topics' (transient local, 1)
OFFERED_QOS = offered_qos(2, DEPTH)
LATCHED_QOS = offered_qos(1, LATCHED_DEPTH)


@dataclass(frozen=True)
class Recorded:
    """One message of the session: its encoded ``payload`` (a recording) or the decoded ``msg``
    (the scoring record)."""

    stamp_ns: int
    sent_ns: int
    entity: str
    payload: bytes | None = None
    msg: object | None = None


def read_recorded(rrd: Path, entities=tuple(SOURCES)) -> list[Recorded]:
    """Every recorded payload of ``entities`` in ``rrd``, in (stamp, sent) order."""
    from shared_attention.runtime.recording import read_payloads

    out = [Recorded(stamp, sent, entity, data) for entity, stamp, sent, data in read_payloads(rrd, entities)]
    out.sort(key=lambda r: (r.stamp_ns, r.sent_ns))
    return out


#: the scoring record's file, schema and version (evaluation/scoring_record.py, a layer a module
#: may not import; tests/test_session_export.py holds these to it)
SCORING_RECORD_FILE = "scoring_record.msgpack.gz"
SCORING_RECORD_SCHEMA = "shared-attention/scoring-record"
SCORING_RECORD_VERSION = 1
#: decompressed bytes read at most
MAX_RECORD_BYTES = 1 << 30


class ScoringStreams(msgspec.Struct):
    """The streams of a scoring record the export reads, as (receive time ns, message) pairs;
    the record's other streams are skipped."""

    schema: str
    version: int
    attention: list[tuple[int, Attention]] = []
    events: list[tuple[int, AttentionEvent]] = []
    head_poses: list[tuple[int, HeadPose]] = []
    joints: list[tuple[int, JointState]] = []


def read_scoring_streams(path: Path) -> ScoringStreams:
    """``path``'s streams; ``ValueError`` naming it for a file that is not a scoring record of
    this version. MessagePack of tagged messages: decoding it runs no code."""
    d = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
    try:
        raw = d.decompress(Path(path).read_bytes(), MAX_RECORD_BYTES)
        if d.unconsumed_tail or not d.eof:
            raise ValueError("truncated, or larger than the export reads")
        rec = msgspec.msgpack.decode(raw, type=ScoringStreams)
    except (OSError, zlib.error, ValueError, msgspec.DecodeError) as e:
        raise ValueError(f"{path}: not a readable scoring record ({e})") from None
    if (rec.schema, rec.version) != (SCORING_RECORD_SCHEMA, SCORING_RECORD_VERSION):
        raise ValueError(
            f"{path}: scoring record {rec.schema!r} version {rec.version}, "
            f"the export reads {SCORING_RECORD_SCHEMA!r} version {SCORING_RECORD_VERSION}"
        )
    return rec


def from_scoring_record(run_dir: Path, entities) -> list[Recorded]:
    """The scoring record's messages standing in for ``entities`` ([] without a record)."""
    path = Path(run_dir) / SCORING_RECORD_FILE
    if not path.is_file():
        return []
    rec = read_scoring_streams(path)
    return [
        Recorded(msg.stamp_ns, msg.sent_ns, entity, msg=msg)
        for entity in entities
        if entity in FROM_SCORING_RECORD
        for _, msg in getattr(rec, FROM_SCORING_RECORD[entity])
    ]


def session_messages(session: Path) -> tuple[list[Recorded], list[str]]:
    """Every message the export can find for ``session`` (a run directory or its ``session.rrd``),
    in (stamp, sent) order, and the entities found nowhere."""
    rrd = session / "session.rrd" if session.is_dir() else session
    recorded = read_recorded(rrd) if rrd.is_file() else []
    have = {r.entity for r in recorded}
    recorded += from_scoring_record(rrd.parent, [e for e in SOURCES if e not in have])
    recorded.sort(key=lambda r: (r.stamp_ns, r.sent_ns))
    have = {r.entity for r in recorded}
    if not have:
        raise ValueError(
            f"{session}: no messages to export (no recorded ports/... in {rrd.name}, no scoring record beside it)"
        )
    return recorded, [e for e in SOURCES if e not in have]


def missing_line(session: Path, missing: list[str]) -> str:
    """The one line that says what this session lacks and how to keep it."""
    lost = "; ".join(LOST_WITHOUT[e] for e in missing)
    return f"{session}: not in this session: {lost} (launch it with --record to keep them); exporting the rest"


def message_type(entity: str):
    comp, port = SOURCES[entity]
    return (SIM if comp == "sim" else ALL_COMPONENTS[comp]).output(port).type


def session_knowledge(session: Path):
    """The knowledge of the session's scenario (``launch.json`` of the run directory)."""
    info_path = (session if session.is_dir() else session.parent) / "launch.json"
    try:
        info = json.loads(info_path.read_text())
        return load_knowledge(info["scenario"])
    except (OSError, ValueError, KeyError) as e:
        raise ValueError(f"{info_path}: cannot read the session's scenario ({e})") from None


def export_mcap(session: Path, out: Path, knowledge=None, images_every: int = 1) -> dict:
    """Write ``out`` from ``session`` (a run directory or its ``session.rrd``); returns per-topic
    message counts, the rejected payloads and the entities the session lacks."""
    from mcap.writer import CompressionType, Writer

    session = Path(session)
    if not session.exists():
        raise ValueError(f"{session}: no such run directory or session.rrd")
    knowledge = knowledge or session_knowledge(session)
    recorded, missing = session_messages(session)
    bridge = RosBridge(knowledge)
    topics, latched = bridge.topics(), bridge.latched()
    counts: dict[str, int] = {}
    rejected = 0
    stereo_seen = 0
    with open(out, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="shared-attention (rosbags CDR)")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}

        def channel(topic: str) -> int:
            """The topic's channel, registered with its first message (no empty channels)."""
            if topic not in channels:
                typename = topics[topic]
                if typename not in schemas:
                    schemas[typename] = w.register_schema(
                        name=typename, encoding="ros2msg", data=msgdef(typename).encode()
                    )
                channels[topic] = w.register_channel(
                    topic=topic,
                    message_encoding="cdr",
                    schema_id=schemas[typename],
                    metadata={
                        "offered_qos_profiles": LATCHED_QOS if topic in latched else OFFERED_QOS,
                        "topic_type_hash": type_hash(typename),
                    },
                )
            return channels[topic]

        for r in recorded:
            if r.entity == "inputs/stereo":
                stereo_seen += 1
                if (stereo_seen - 1) % images_every:
                    continue
            try:
                msg = r.msg if r.msg is not None else decode(r.payload, message_type(r.entity))
                converted = bridge.convert(msg)
            except (DecodeError, ValueError):  # DecodeError is a ValueError; so are unconvertible messages
                rejected += 1
                continue
            for m in converted:
                n = counts.get(m.topic, 0)
                w.add_message(
                    channel_id=channel(m.topic),
                    log_time=m.stamp_ns,
                    publish_time=m.stamp_ns,
                    data=serialize(m.msg, m.typename),
                    sequence=n,
                )
                counts[m.topic] = n + 1
        w.finish()
    return {"mcap": str(out), "messages": counts, "rejected": rejected, "recorded": len(recorded), "missing": missing}


def main(argv: list[str] | None = None) -> int:
    from shared_attention.runtime.cli_args import CommandParser

    p = CommandParser(
        prog="shared-attention export", description="Write a recorded session as ROS 2 messages to an MCAP file."
    )
    p.add_argument(
        "session", type=Path, metavar="RUN_DIR|SESSION.rrd", help="a launch's run directory or its session.rrd"
    )
    p.add_argument("--mcap", type=Path, required=True, help="the MCAP file to write")
    p.add_argument("--images-every", type=int, default=1, help="keep one stereo pair in N (default: all)")
    args = p.parse_args(argv)
    if args.images_every < 1:
        print(f"error: --images-every must be >= 1, got {args.images_every}", file=sys.stderr)
        return 2
    try:
        r = export_mcap(args.session, args.mcap, images_every=args.images_every)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if r["missing"]:
        print(f"warning: {missing_line(args.session, r['missing'])}", file=sys.stderr)
    print(f"[export] {args.mcap}: {sum(r['messages'].values())} messages ({r['rejected']} recorded payloads rejected)")
    for topic, n in sorted(r["messages"].items()):
        print(f"  {topic:<40} {n}")
    return 0
