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

# the conventions every component shares live in runtime/ros2_wire.py; here: the keys and tokens
# of this module's types (its type store adds hri_msgs and shared_attention_msgs to Jazzy's)
from shared_attention.modules.ros2.types import dds_type_name, type_hash
from shared_attention.runtime.ros2_wire import (  # noqa: F401  (the names this module has always offered)
    ATTACHMENT,
    DEFAULT_DEPTH,
    DEFAULT_DURABILITY,
    DEFAULT_QOS,
    DEFAULT_RELIABILITY,
    DURABILITY_TRANSIENT_LOCAL,
    DURABILITY_VOLATILE,
    ENTITY_KINDS,
    GID_LEN,
    LATCHED_QOS,
    LIVELINESS_PREFIX,
    RELIABILITY_BEST_EFFORT,
    RELIABILITY_RELIABLE,
    Attachment,
    check_domain,
    data_key,
    decode_attachment,
    encode_attachment,
    entity_token_for,
    gid_for,
    mangle,
    node_token,
    qos_part,
)


def topic_key(domain_id: int, topic: str, typename: str) -> str:
    """The data key of ``topic`` (``/humans/persons/tracked``) of ROS 2 type ``typename``."""
    check_domain(domain_id)
    if not topic.strip("/"):
        raise ValueError(f"empty topic name {topic!r}")
    return data_key(domain_id, topic, dds_type_name(typename), type_hash(typename))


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
    return entity_token_for(
        domain_id,
        session_id,
        node_id,
        entity_id,
        kind,
        node,
        topic,
        dds_type_name(typename),
        type_hash(typename),
        namespace=namespace,
        enclave=enclave,
        qos=qos,
    )
