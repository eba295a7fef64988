"""rmw_zenoh's wire conventions, as plain functions (no I/O).

From rmw_zenoh's ``docs/design.md`` (github.com/ros2/rmw_zenoh, read at commit 2feea92b) and its
``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`` and ``qos.cpp`` (docs/ROS2.md says which
versions these match):

- data key ``<domain_id>/<fully qualified name>/<DDS type name>/<RIHS01 type hash>``, e.g.
  ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...1a18``;
- payload: CDR with its 4-byte encapsulation header;
- attachment of every put: int64 sequence number (little-endian), int64 source timestamp (ns
  since the epoch, little-endian), one byte for the GID length (16), the 16-byte GID;
- liveliness tokens ``@ros2_lv/<domain>/<session id>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>``
  for a node and ``@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<MP|MS|SS|SC>/<enclave>/
  <namespace>/<node>/<topic>/<type>/<hash>/<qos>`` for its entities, names mangled (``/`` -> ``%``,
  ``%`` for an empty one); the QoS part names only what differs from rmw_zenoh's defaults;
- an entity's GID: XXH3-128 of its whole liveliness key expression, low 64 bits then high 64,
  little-endian (``Entity::Entity`` in liveliness_utils.cpp). rmw_zenoh rebuilds the key of a
  remote entity from the parsed token, so the token must be in that canonical form for the GID
  it computes for us to be the one our attachments carry.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import xxhash
from shared_attention.modules.ros2.types import dds_type_name, type_hash

LIVELINESS_PREFIX = "@ros2_lv"
ATTACHMENT = struct.Struct("<qqB16s")
GID_LEN = 16
ENTITY_KINDS = ("NN", "MP", "MS", "SS", "SC")

#: rmw's enum values (rmw/types.h) and rmw_zenoh's defaults, against which the QoS part is written
RELIABILITY_RELIABLE, RELIABILITY_BEST_EFFORT = 1, 2
DURABILITY_TRANSIENT_LOCAL, DURABILITY_VOLATILE = 1, 2
DEFAULT_RELIABILITY = RELIABILITY_RELIABLE
DEFAULT_DURABILITY = DURABILITY_VOLATILE
#: keep last is the default history; depth 42 is rmw_zenoh's choice for depth 0
DEFAULT_DEPTH = 42


def qos_part(reliability: int = RELIABILITY_RELIABLE, durability: int = DURABILITY_VOLATILE, depth: int = 10) -> str:
    """The token's QoS chunk as rmw_zenoh's ``qos_to_keyexpr`` writes it for a keep-last profile
    with infinite deadline, lifespan and lease: ``reliability:durability:,depth:,:,:,,`` with
    each value left empty where it is the default."""
    if reliability not in (RELIABILITY_RELIABLE, RELIABILITY_BEST_EFFORT):
        raise ValueError(f"reliability must be 1 (reliable) or 2 (best effort), got {reliability!r}")
    if durability not in (DURABILITY_TRANSIENT_LOCAL, DURABILITY_VOLATILE):
        raise ValueError(f"durability must be 1 (transient local) or 2 (volatile), got {durability!r}")
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValueError(f"depth must be a whole number >= 1, got {depth!r}")

    def part(value: int, default: int) -> str:
        return "" if value == default else str(value)

    rel, dur = part(reliability, DEFAULT_RELIABILITY), part(durability, DEFAULT_DURABILITY)
    return f"{rel}:{dur}:,{part(depth, DEFAULT_DEPTH)}:,:,:,,"


#: reliable, volatile, keep last 10: the publishers' default (rclcpp's default profile)
DEFAULT_QOS = qos_part()
#: reliable, transient local, keep last 1: latched topics (tf2's static broadcaster profile)
LATCHED_QOS = qos_part(durability=DURABILITY_TRANSIENT_LOCAL, depth=1)


def mangle(name: str) -> str:
    """``/`` -> ``%``; an empty name is ``%``."""
    return name.replace("/", "%") if name else "%"


def topic_key(domain_id: int, topic: str, typename: str) -> str:
    """The data key of ``topic`` (``/humans/persons/tracked``) of ROS 2 type ``typename``."""
    check_domain(domain_id)
    name = topic.strip("/")
    if not name:
        raise ValueError(f"empty topic name {topic!r}")
    return f"{domain_id}/{name}/{dds_type_name(typename)}/{type_hash(typename)}"


def check_domain(domain_id: int) -> int:
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise ValueError(f"ROS domain id must be an integer in 0..232, got {domain_id!r}")
    return domain_id


def gid_for(token: str) -> bytes:
    """The 16-byte GID rmw_zenoh derives from an entity's liveliness token."""
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(GID_LEN, "little")


def encode_attachment(sequence: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    if len(gid) != GID_LEN:
        raise ValueError(f"GID must be {GID_LEN} bytes, got {len(gid)}")
    return ATTACHMENT.pack(sequence, source_timestamp_ns, GID_LEN, gid)


@dataclass(frozen=True)
class Attachment:
    sequence: int
    source_timestamp_ns: int
    gid: bytes


def decode_attachment(data: bytes) -> Attachment:
    if len(data) != ATTACHMENT.size:
        raise ValueError(f"attachment is {len(data)} bytes, expected {ATTACHMENT.size}")
    seq, stamp, n, gid = ATTACHMENT.unpack(data)
    if n != GID_LEN:
        raise ValueError(f"attachment GID length byte is {n}, expected {GID_LEN}")
    return Attachment(seq, stamp, gid)


def node_token(domain_id: int, session_id: str, node_id: int, node: str, namespace: str = "", enclave: str = "") -> str:
    return (
        f"{LIVELINESS_PREFIX}/{domain_id}/{session_id}/{node_id}/{node_id}/NN/"
        f"{mangle(enclave)}/{mangle(namespace)}/{node}"
    )


def entity_token(
    domain_id: int,
    session_id: str,
    node_id: int,
    entity_id: int,
    kind: str,
    node: str,
    topic: str,
    typename: str,
    namespace: str = "",
    enclave: str = "",
    qos: str = DEFAULT_QOS,
) -> str:
    if kind not in ENTITY_KINDS[1:]:
        raise ValueError(f"entity kind must be one of {ENTITY_KINDS[1:]}, got {kind!r}")
    return (
        f"{LIVELINESS_PREFIX}/{domain_id}/{session_id}/{node_id}/{entity_id}/{kind}/"
        f"{mangle(enclave)}/{mangle(namespace)}/{node}/{mangle(topic)}/{dds_type_name(typename)}/"
        f"{type_hash(typename)}/{qos}"
    )
