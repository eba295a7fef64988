"""``shared-attention export SESSION.rrd --mcap OUT.mcap``: a recorded session as ROS 2 messages.

Reads the messages a ``launch --record`` keeps in its recording (the simulator's raw inputs
``inputs/<port>`` and every component's published ``ports/<component>/<port>``, the exact encoded
payloads), converts them in stamp order with the live component's ``RosBridge`` and writes an
MCAP file: ``ros2`` profile, ``ros2msg`` schemas, CDR messages (rosbags), log time = the data's
``stamp_ns``. rosbag2's MCAP storage (``ros2 bag info/play OUT.mcap``) and Foxglove open it.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from shared_attention.interfaces.codec import DecodeError, decode
from shared_attention.interfaces.components import ALL_COMPONENTS, SIM
from shared_attention.modules.ros2.convert import RosBridge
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


#: rosbag2's channel metadata for our publishers' QoS (reliable, volatile, keep last 10), in the
#: numeric form of rosbag2's metadata.yaml (rmw enums: history 1 keep last, reliability 1 reliable,
#: durability 2 volatile, liveliness 1 automatic; "infinite" durations)
_INF = "\n    sec: 9223372036\n    nsec: 854775807"
OFFERED_QOS = (
    "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:"
    + _INF
    + "\n  lifespan:"
    + _INF
    + "\n  liveliness: 1\n  liveliness_lease_duration:"
    + _INF
    + "\n  avoid_ros_namespace_conventions: false"
)


@dataclass(frozen=True)
class Recorded:
    stamp_ns: int
    sent_ns: int
    entity: str
    payload: bytes


def read_recorded(rrd: Path, entities=tuple(SOURCES)) -> list[Recorded]:
    """Every recorded payload of ``entities`` in ``rrd``, in (stamp, sent) order."""
    from shared_attention.runtime.recording import read_payloads

    out = [Recorded(stamp, sent, entity, data) for entity, stamp, sent, data in read_payloads(rrd, entities)]
    out.sort(key=lambda r: (r.stamp_ns, r.sent_ns))
    return out


def message_type(entity: str):
    comp, port = SOURCES[entity]
    return (SIM if comp == "sim" else ALL_COMPONENTS[comp]).output(port).type


def session_knowledge(rrd: Path):
    """The knowledge of the session's scenario (``launch.json`` next to the recording)."""
    info_path = Path(rrd).parent / "launch.json"
    try:
        info = json.loads(info_path.read_text())
        return load_knowledge(info["scenario"])
    except (OSError, ValueError, KeyError) as e:
        raise ValueError(f"{info_path}: cannot read the session's scenario ({e})") from None


def export_mcap(rrd: Path, out: Path, knowledge=None, images_every: int = 1) -> dict:
    """Write ``out``; returns per-topic message counts and what was skipped."""
    from mcap.writer import CompressionType, Writer

    knowledge = knowledge or session_knowledge(rrd)
    recorded = read_recorded(rrd)
    if not any(r.entity.startswith("ports/") for r in recorded):
        raise ValueError(f"{rrd}: no recorded component outputs (ports/...): launch it with --record")
    bridge = RosBridge(knowledge)
    counts: dict[str, int] = {}
    rejected = 0
    stereo_seen = 0
    with open(out, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="shared-attention (rosbags CDR)")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for topic, typename in bridge.topics().items():
            if typename not in schemas:
                schemas[typename] = w.register_schema(name=typename, encoding="ros2msg", data=msgdef(typename).encode())
            channels[topic] = w.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=schemas[typename],
                metadata={"offered_qos_profiles": OFFERED_QOS, "type_description_hash": type_hash(typename)},
            )
        for r in recorded:
            if r.entity == "inputs/stereo":
                stereo_seen += 1
                if (stereo_seen - 1) % images_every:
                    continue
            try:
                converted = bridge.convert(decode(r.payload, message_type(r.entity)))
            except (DecodeError, ValueError):  # DecodeError is a ValueError; so are unconvertible messages
                rejected += 1
                continue
            for m in converted:
                n = counts.get(m.topic, 0)
                w.add_message(
                    channel_id=channels[m.topic],
                    log_time=m.stamp_ns,
                    publish_time=m.stamp_ns,
                    data=serialize(m.msg, m.typename),
                    sequence=n,
                )
                counts[m.topic] = n + 1
        w.finish()
    return {"mcap": str(out), "messages": counts, "rejected": rejected, "recorded": len(recorded)}


def main(argv: list[str] | None = None) -> int:
    from shared_attention.runtime.cli_args import CommandParser

    p = CommandParser(
        prog="shared-attention export", description="Write a recorded session as ROS 2 messages to an MCAP file."
    )
    p.add_argument("rrd", type=Path, metavar="SESSION.rrd", help="a session.rrd of a launch --record")
    p.add_argument("--mcap", type=Path, required=True, help="the MCAP file to write")
    p.add_argument("--images-every", type=int, default=1, help="keep one stereo pair in N (default: all)")
    args = p.parse_args(argv)
    if args.images_every < 1:
        print(f"error: --images-every must be >= 1, got {args.images_every}", file=sys.stderr)
        return 2
    try:
        r = export_mcap(args.rrd, args.mcap, images_every=args.images_every)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"[export] {args.mcap}: {sum(r['messages'].values())} messages ({r['rejected']} recorded payloads rejected)")
    for topic, n in sorted(r["messages"].items()):
        print(f"  {topic:<40} {n}")
    return 0
