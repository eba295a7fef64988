"""ROS 2 as rmw_zenoh puts it on Zenoh, for every component that talks to a ROS 2 robot or user.

The conventions are plain functions (no I/O); ``RosNode`` is the thin shell over a Zenoh session
(liveliness tokens, publishers with their attachments, subscriptions that check each key's type).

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
  little-endian (``Entity::Entity`` in liveliness_utils.cpp).

Types are rosbags' ROS 2 Jazzy store (its ``serialize_cdr``, ``deserialize_cdr``, ``hash_rihs01``).
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import xxhash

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
#: rmw_zenoh's sample-miss heartbeat of a reliable transient-local publisher (500 ms, sporadic)
LATCHED_HEARTBEAT_S = 0.5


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


def check_domain(domain_id: int) -> int:
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise ValueError(f"ROS domain id must be an integer in 0..232, got {domain_id!r}")
    return domain_id


def topic_name(topic: str) -> str:
    """``/head/left/image_raw`` -> ``head/left/image_raw`` (the key's chunks); ValueError if empty."""
    name = topic.strip("/")
    if not name or "//" in name or any(c in name for c in "*$?#"):
        raise ValueError(f"{topic!r} is not a ROS 2 topic name")
    return name


def dds_type_name(typename: str) -> str:
    """``geometry_msgs/msg/Pose`` -> ``geometry_msgs::msg::dds_::Pose_`` (rmw_zenoh's key chunk)."""
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


@lru_cache(maxsize=1)
def typestore():
    """rosbags' ROS 2 Jazzy store: sensor_msgs, trajectory_msgs, tf2_msgs and the rest of ROS 2's core."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def type_hash(typename: str) -> str:
    """The REP-2011 ``RIHS01_<sha256>`` hash of a Jazzy type, as rosidl computes it."""
    return typestore().hash_rihs01(typename)


def serialize(msg, typename: str) -> bytes:
    """CDR, little-endian, with its 4-byte encapsulation header (``00 01 00 00``)."""
    return bytes(typestore().serialize_cdr(msg, typename))


def deserialize(data: bytes, typename: str):
    return typestore().deserialize_cdr(data, typename)


def data_key(domain_id: int, topic: str, dds_name: str, rihs: str) -> str:
    """The data key of a topic whose type's DDS name and hash are given (any type store)."""
    return f"{check_domain(domain_id)}/{topic_name(topic)}/{dds_name}/{rihs}"


def topic_key(domain_id: int, topic: str, typename: str) -> str:
    """The data key of ``topic`` of Jazzy type ``typename``."""
    return data_key(domain_id, topic, dds_type_name(typename), type_hash(typename))


def key_problem(key: str, domain_id: int, topic: str, typename: str) -> str:
    """Why a sample on ``key`` is not ``topic`` of type ``typename`` ("" when it is): the key
    names the publisher's type and its hash, so a publisher of another type, or of another
    version of the type (a different RIHS01 hash), is told apart before its payload is read."""
    prefix = f"{domain_id}/{topic_name(topic)}/"
    if not key.startswith(prefix):
        return f"key {key!r} is not under {prefix!r}"
    rest = key[len(prefix) :].split("/")
    if len(rest) != 2:
        return f"key {key!r} has no '<type>/<hash>' after the topic"
    dds, rihs = rest
    if dds != dds_type_name(typename):
        return f"{topic} carries {dds}, expected {dds_type_name(typename)}"
    if rihs != type_hash(typename):
        return f"{topic}: type hash {rihs} is not {typename}'s {type_hash(typename)}"
    return ""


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


def entity_token_for(
    domain_id: int,
    session_id: str,
    node_id: int,
    entity_id: int,
    kind: str,
    node: str,
    topic: str,
    dds_name: str,
    rihs: str,
    namespace: str = "",
    enclave: str = "",
    qos: str = DEFAULT_QOS,
) -> str:
    """An entity's liveliness token, its type given by DDS name and hash (any type store)."""
    if kind not in ENTITY_KINDS[1:]:
        raise ValueError(f"entity kind must be one of {ENTITY_KINDS[1:]}, got {kind!r}")
    return (
        f"{LIVELINESS_PREFIX}/{domain_id}/{session_id}/{node_id}/{entity_id}/{kind}/"
        f"{mangle(enclave)}/{mangle(namespace)}/{node}/{mangle(topic)}/{dds_name}/{rihs}/{qos}"
    )


def entity_token(domain_id, session_id, node_id, entity_id, kind, node, topic, typename, **kw) -> str:
    """An entity's liveliness token for a Jazzy type."""
    return entity_token_for(
        domain_id, session_id, node_id, entity_id, kind, node, topic, dds_type_name(typename), type_hash(typename), **kw
    )


# --- messages --------------------------------------------------------------------------------

#: numpy dtypes of ROS 2's base types, for the zero value of an array field
_NP = {
    "float64": np.float64,
    "float32": np.float32,
    "uint8": np.uint8,
    "int8": np.int8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "octet": np.uint8,
}


def make(typename: str, **fields):
    """A rosbags message of Jazzy type ``typename``, every field not given at its zero value."""
    from rosbags.typesys.store import Nodetype

    store = typestore()

    def zero(kind, desc):
        if kind == Nodetype.BASE:
            t = desc[0]
            return "" if t == "string" else False if t == "bool" else 0.0 if t.startswith("float") else 0
        if kind == Nodetype.NAME:
            return make(desc)
        sub_kind, sub_desc = desc[0]
        n = desc[1] if kind == Nodetype.ARRAY else 0
        if sub_kind == Nodetype.BASE and sub_desc[0] != "string":
            return np.zeros(n, dtype=_NP.get(sub_desc[0], np.float64))
        return [zero(sub_kind, sub_desc) for _ in range(n)]

    out = {}
    for name, (kind, desc) in store.fielddefs[typename][1]:
        out[name] = fields.pop(name) if name in fields else zero(kind, desc)
    if fields:
        raise TypeError(f"{typename} has no field(s) {sorted(fields)}")
    return store.types[typename](**out)


def header(stamp_ns: int, frame_id: str = ""):
    """``std_msgs/Header`` at ``stamp_ns`` (ROS time: ns since the epoch, or the robot's clock)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return make(
        "std_msgs/msg/Header", stamp=make("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec), frame_id=frame_id
    )


def stamp_ns_of(hdr) -> int:
    return int(hdr.stamp.sec) * 1_000_000_000 + int(hdr.stamp.nanosec)


# --- ROS time: /clock and use_sim_time --------------------------------------------------------

CLOCK = "rosgraph_msgs/msg/Clock"
CLOCK_TOPIC = "/clock"


def clock_to_ros(clock_ns: int):
    """``rosgraph_msgs/Clock`` at ``clock_ns`` (the robot's time, ns)."""
    sec, nanosec = divmod(int(clock_ns), 1_000_000_000)
    return make(CLOCK, clock=make("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec))


def clock_from_ros(msg) -> int:
    """A ``rosgraph_msgs/Clock``'s time in ns; ValueError for a negative one."""
    ns = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)
    if ns < 0 or not 0 <= int(msg.clock.nanosec) < 1_000_000_000:
        raise ValueError(f"/clock {msg.clock.sec} s {msg.clock.nanosec} ns is not a time")
    return ns


class RosClock:
    """ROS time as a ROS 2 node keeps it, and the map between it and our clock. No I/O.

    Without ``use_sim_time`` ROS time is our clock and stamps pass unchanged. With it, ROS time is
    the latest ``/clock`` (zero before the first, as rclcpp's clock is), and a stamp of the robot
    maps to ours by the offset at the latest ``/clock``: ``ours = ros + (arrival - clock)``. The
    offset includes the transport of that one sample (well under a millisecond on one host); a
    robot's time that runs slower or faster than ours (a simulator's real-time factor) is followed
    from one ``/clock`` to the next. A ``/clock`` that goes back (a bag looping) resets the map."""

    def __init__(self, local_now_ns: Callable[[], int], use_sim_time: bool = False):
        self.local_now_ns, self.use_sim_time = local_now_ns, use_sim_time
        self._lock = threading.Lock()
        self._clock_ns: int | None = None
        self._offset_ns = 0
        self.ticks = 0
        self.jumps_back = 0

    def on_clock(self, clock_ns: int, arrival_ns: int) -> None:
        with self._lock:
            if self._clock_ns is not None and clock_ns < self._clock_ns:
                self.jumps_back += 1
            self._clock_ns, self._offset_ns = clock_ns, arrival_ns - clock_ns
            self.ticks += 1

    def now_ns(self) -> int:
        """ROS time now: our clock, or the latest /clock (0 before one came)."""
        if not self.use_sim_time:
            return self.local_now_ns()
        with self._lock:
            return self._clock_ns or 0

    def to_local(self, ros_ns: int) -> int:
        """A robot's stamp on our clock (unchanged without use_sim_time or before any /clock)."""
        with self._lock:
            if not self.use_sim_time or self._clock_ns is None:
                return ros_ns
            return ros_ns + self._offset_ns

    def to_ros(self, local_ns: int) -> int:
        """One of our stamps in the robot's time (the inverse of ``to_local``)."""
        with self._lock:
            if not self.use_sim_time or self._clock_ns is None:
                return local_ns
            return max(0, local_ns - self._offset_ns)


def restamp(msg, to_ros: Callable[[int], int]):
    """Every ``std_msgs/Header`` stamp in ``msg`` (nested messages and lists of them included)
    put through ``to_ros``, in place: our stamps in the robot's time before they go out. ``msg``."""
    kind = getattr(msg, "__msgtype__", "")
    if kind == "std_msgs/msg/Header":
        sec, nanosec = divmod(int(to_ros(stamp_ns_of(msg))), 1_000_000_000)
        msg.stamp.sec, msg.stamp.nanosec = sec, nanosec
        return msg
    if not kind or kind.startswith("builtin_interfaces/"):
        return msg
    for name, value in vars(msg).items():
        if isinstance(value, list):
            for item in value:
                restamp(item, to_ros)
        elif hasattr(value, "__msgtype__") and name != "__msgtype__":
            restamp(value, to_ros)
    return msg


# --- the shell: a ROS 2 node on a Zenoh session ----------------------------------------------

#: reject(kind, detail): a sample refused before or while decoding (kinds: type_hash, attachment, undecodable)
Reject = Callable[[str, str], None]


class RosNode:
    """A ROS 2 node as rmw_zenoh declares one: its liveliness token, publishers (token, GID, the
    attachment of each put) and subscriptions (token; each sample's key checked against the
    expected type and hash, its attachment and CDR decoded; a bad sample goes to ``reject``)."""

    def __init__(
        self,
        session,
        domain_id: int,
        node: str,
        now_ns: Callable[[], int],
        namespace: str = "",
        use_sim_time: bool = False,
        reject: Reject | None = None,
    ):
        self.session, self.domain, self.node, self.namespace = session, check_domain(domain_id), node, namespace
        self.now_ns = now_ns  # the attachments' source time: the system clock, as rmw_zenoh's
        self.zid = str(session.info.zid())
        self._lock = threading.Lock()
        self._entity = 0
        self._tokens = [session.liveliness().declare_token(node_token(self.domain, self.zid, 0, node, namespace))]
        self._closers: list = []
        self.tokens: dict[str, str] = {}  # topic/kind -> its liveliness token
        self.clock = RosClock(now_ns, use_sim_time)
        self._clock_reject = reject
        if use_sim_time:  # use_sim_time: ROS time from the robot's /clock
            self.subscribe(CLOCK_TOPIC, CLOCK, self._on_clock, reject or (lambda _k, _d: None))

    def _on_clock(self, msg, _source_ns: int) -> None:
        try:
            self.clock.on_clock(clock_from_ros(msg), self.now_ns())
        except ValueError as e:
            if self._clock_reject is not None:
                self._clock_reject("clock", str(e))

    def _next_entity(self) -> int:
        with self._lock:
            self._entity += 1
            return self._entity

    def _token(self, kind: str, topic: str, typename: str, qos: str) -> str:
        t = entity_token(
            self.domain,
            self.zid,
            0,
            self._next_entity(),
            kind,
            self.node,
            topic,
            typename,
            namespace=self.namespace,
            qos=qos,
        )
        self._tokens.append(self.session.liveliness().declare_token(t))
        self.tokens[f"{kind} {topic}"] = t
        return t

    def entity(self, kind: str, name: str, typename: str) -> str:
        """Declare one more entity's liveliness token (a service server SS or client SC); the token."""
        return self._token(kind, name, typename, DEFAULT_QOS)

    def publisher(self, topic: str, typename: str, latched: bool = False) -> RosPublisher:
        key = topic_key(self.domain, topic, typename)
        token = self._token("MP", topic, typename, LATCHED_QOS if latched else DEFAULT_QOS)
        if latched:
            import zenoh.ext

            pub = zenoh.ext.declare_advanced_publisher(
                self.session,
                key,
                cache=zenoh.ext.CacheConfig(1),
                sample_miss_detection=zenoh.ext.MissDetectionConfig(
                    heartbeat=None, sporadic_heartbeat=LATCHED_HEARTBEAT_S
                ),
                publisher_detection=True,
            )
        else:
            pub = self.session.declare_publisher(key)
        self._closers.append(pub.undeclare)
        return RosPublisher(pub, typename, gid_for(token), self.now_ns)

    def subscribe(
        self,
        topic: str,
        typename: str,
        on_message: Callable[[object, int], None],
        reject: Reject,
        latched: bool = False,
    ) -> None:
        """``on_message(msg, source_timestamp_ns)`` for each good sample of ``topic`` (Zenoh's
        thread); a sample of another type or hash, a bad attachment or undecodable CDR: ``reject``.
        ``latched``: transient local, as rmw_zenoh subscribes to ``/tf_static``: an advanced
        subscriber that also gets what the publishers' caches hold from before it started."""
        self._token("MS", topic, typename, LATCHED_QOS if latched else DEFAULT_QOS)

        def on_sample(sample) -> None:
            problem = key_problem(str(sample.key_expr), self.domain, topic, typename)
            if problem:
                reject("type_hash", problem)
                return
            source_ns = 0
            if sample.attachment is not None:
                try:
                    source_ns = decode_attachment(sample.attachment.to_bytes()).source_timestamp_ns
                except ValueError as e:
                    reject("attachment", f"{topic}: {e}")
                    return
            try:
                msg = deserialize(sample.payload.to_bytes(), typename)
            except Exception as e:  # a payload that does not decode is the sender's fault, never ours
                reject("undecodable", f"{topic}: does not decode as {typename}: {type(e).__name__}: {e}")
                return
            on_message(msg, source_ns)

        # every type on the topic: a wrong one is counted, not silently missed
        key = f"{self.domain}/{topic_name(topic)}/*/*"
        if latched:
            import zenoh.ext

            sub = zenoh.ext.declare_advanced_subscriber(
                self.session,
                key,
                on_sample,
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True),
                subscriber_detection=True,
            )
        else:
            sub = self.session.declare_subscriber(key, on_sample)
        self._closers.append(sub.undeclare)

    def close(self) -> None:
        for close in self._closers:
            close()
        for t in self._tokens:
            t.undeclare()
        self._closers, self._tokens = [], []


class RosPublisher:
    """One topic's publisher: CDR payload, rmw_zenoh's attachment (sequence, source time, GID)."""

    def __init__(self, pub, typename: str, gid: bytes, now_ns: Callable[[], int]):
        self.pub, self.typename, self.gid, self.now_ns = pub, typename, gid, now_ns
        self.sequence = 0

    def put(self, msg) -> None:
        self.sequence += 1
        self.pub.put(
            serialize(msg, self.typename), attachment=encode_attachment(self.sequence, self.now_ns(), self.gid)
        )


def domain_of(ros_domain: int | None, environ: dict | None = None) -> int:
    """``--ros-domain``, else ``$ROS_DOMAIN_ID``, else 0; ValueError for a bad one."""
    import os

    if ros_domain is None:
        text = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "0")
        try:
            ros_domain = int(text)
        except ValueError:
            raise ValueError(f"ROS_DOMAIN_ID={text!r} is not a whole number") from None
    return check_domain(ros_domain)
