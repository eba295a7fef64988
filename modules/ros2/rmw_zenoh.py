"""rmw_zenoh's wire conventions, as plain functions (no I/O).

From rmw_zenoh's ``docs/design.md`` (github.com/ros2/rmw_zenoh, the format of rmw_zenoh 0.2.4 and
later: ROS 2 Jazzy, Kilted, Rolling; read at commit 2feea92b):

- data key ``<domain_id>/<fully qualified name>/<DDS type name>/<RIHS01 type hash>``, e.g.
  ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...1a18``;
- payload: CDR with its 4-byte encapsulation header;
- attachment of every put: int64 sequence number (little-endian), int64 source timestamp (ns
  since the epoch, little-endian), one byte for the GID length (16), the 16-byte GID;
- liveliness tokens ``@ros2_lv/<domain>/<session id>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>``
  for a node and ``@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<MP|MS|SS|SC>/<enclave>/
  <namespace>/<node>/<topic>/<type>/<hash>/<qos>`` for its entities, names mangled (``/`` -> ``%``,
  ``%`` for an empty one); ``::,10:,:,:,,`` is the default QoS (reliable, volatile, keep last 10).
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

from shared_attention.modules.ros2.types import dds_type_name, type_hash

LIVELINESS_PREFIX = "@ros2_lv"
ATTACHMENT = struct.Struct("<qqB16s")
GID_LEN = 16
#: reliability : durability : history,depth : deadline : lifespan : liveliness (empty = default)
DEFAULT_QOS = "::,10:,:,:,,"
ENTITY_KINDS = ("NN", "MP", "MS", "SS", "SC")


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


def gid_for(session_id: str, entity_id: int) -> bytes:
    """A 16-byte GID, unique per session and entity."""
    return hashlib.sha256(f"{session_id}/{entity_id}".encode()).digest()[:GID_LEN]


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
