"""rmw_zenoh's keys and tokens for this module's types (hri_msgs and shared_attention_msgs beside
Jazzy's). The wire conventions themselves (keys, attachments, liveliness tokens, GIDs) are stated and
implemented once, in ``runtime/ros2_wire.py``; rmw_zenoh rebuilds a remote entity's key from its parsed
token, so the token must be in that canonical form for the GID it computes to match our attachments.
"""

from __future__ import annotations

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
