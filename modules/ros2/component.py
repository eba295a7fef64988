"""The ``ros2`` component: the system's ports as ROS 2 topics, spoken the way rmw_zenoh does.

It is a client of the session's Zenoh router (or of whatever ``--zenoh-config`` names, a user's
``zenohd`` or ``rmw_zenohd``), so a ROS 2 node running with ``RMW_IMPLEMENTATION=rmw_zenoh_cpp`` on
the same Zenoh network sees node ``/shared_attention`` and its topics (docs/ROS2.md). The
conversion is ``RosBridge`` (convert.py), the wire format rmw_zenoh.py. Latched topics
(``/tf_static``, ``/humans/persons/<id>/face_id``) are transient local as rmw_zenoh makes them: an
advanced publisher whose cache answers late subscribers, with sporadic heartbeats for reliable
miss detection.

It subscribes to ``/shared_attention/direct_attention`` (shared_attention_msgs/DirectAttention): a
request is decoded and validated; with no behaviour component to serve it yet, it is counted and
answered with a log line saying so.
"""

from __future__ import annotations

import math
import os
import threading

import zenoh.ext
from shared_attention.interfaces.components import ROS2
from shared_attention.modules.ros2 import rmw_zenoh
from shared_attention.modules.ros2.convert import DIRECT_ATTENTION, LATCHED_DEPTH, SUBSCRIBED, RosBridge
from shared_attention.modules.ros2.types import deserialize, serialize
from shared_attention.runtime.component import ComponentShell
from shared_attention.runtime.config_error import ConfigError
from shared_attention.runtime.ros2_wire import restamp

NODE = "shared_attention"
#: rmw_zenoh's sample-miss heartbeat of a reliable transient-local publisher (500 ms, sporadic)
LATCHED_HEARTBEAT_S = 0.5


class Ros2(ComponentShell):
    declaration = ROS2

    def setup(self) -> None:
        domain = self.args.ros_domain
        if domain is None:
            env = os.environ.get("ROS_DOMAIN_ID", "0")
            try:
                domain = int(env)
            except ValueError:
                raise ConfigError(f"ROS_DOMAIN_ID={env!r} is not a whole number") from None
        try:
            self.domain = rmw_zenoh.check_domain(domain)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        try:
            self.bridge = RosBridge(self.knowledge)
        except ValueError as e:  # a person whose name cannot be a ROS 2 id
            raise ConfigError(f"the scenario's persons: {e}") from None
        self.zid = str(self.session.info.zid())
        self._lock = threading.Lock()
        self._stereo_n = 0
        self.requests = {"received": 0, "rejected": 0, "unserved": 0}
        self.last_request: dict = {}
        self._tokens = [self.session.liveliness().declare_token(rmw_zenoh.node_token(self.domain, self.zid, 0, NODE))]
        self._pubs: dict[str, list] = {}  # topic -> [publisher, gid, typename, sequence]
        latched = self.bridge.latched()
        entity = 10
        for topic, typename in self.bridge.topics().items():
            key = rmw_zenoh.topic_key(self.domain, topic, typename)
            qos = rmw_zenoh.LATCHED_QOS if topic in latched else rmw_zenoh.DEFAULT_QOS
            token = rmw_zenoh.entity_token(self.domain, self.zid, 0, entity, "MP", NODE, topic, typename, qos=qos)
            pub = self._latched_publisher(key) if topic in latched else self.session.declare_publisher(key)
            self._pubs[topic] = [pub, rmw_zenoh.gid_for(token), typename, 0]
            self._tokens.append(self.session.liveliness().declare_token(token))
            entity += 1
        typename = SUBSCRIBED[DIRECT_ATTENTION]
        self._sub = self.session.declare_subscriber(
            rmw_zenoh.topic_key(self.domain, DIRECT_ATTENTION, typename), self._on_direct_attention
        )
        self._tokens.append(
            self.session.liveliness().declare_token(
                rmw_zenoh.entity_token(self.domain, self.zid, 0, entity, "MS", NODE, DIRECT_ATTENTION, typename)
            )
        )
        self.ros_clock = self._sim_time(entity + 1) if self.args.use_sim_time else None
        self.info.update(ros_domain=str(self.domain), node=f"/{NODE}", session_id=self.zid)

    def _sim_time(self, entity: int):
        """``--use-sim-time``: ROS time from the robot's ``/clock``; our stamps go out in it."""
        from shared_attention.runtime import ros2_wire

        clock = ros2_wire.RosClock(self.clock.now_ns, use_sim_time=True)
        typename = ros2_wire.CLOCK

        def on_clock(sample) -> None:
            try:
                ns = ros2_wire.clock_from_ros(ros2_wire.deserialize(sample.payload.to_bytes(), typename))
            except Exception as e:  # the robot's fault: counted in the state, never fatal
                self.rlog.warning("clock:bad", f"/clock: {type(e).__name__}: {e}")
                return
            clock.on_clock(ns, self.clock.now_ns())

        key = rmw_zenoh.topic_key(self.domain, ros2_wire.CLOCK_TOPIC, typename)
        self._clock_sub = self.session.declare_subscriber(key, on_clock)
        self._tokens.append(
            self.session.liveliness().declare_token(
                rmw_zenoh.entity_token(self.domain, self.zid, 0, entity, "MS", NODE, ros2_wire.CLOCK_TOPIC, typename)
            )
        )
        return clock

    def _latched_publisher(self, key: str):
        """A transient-local publisher as rmw_zenoh declares one: its cache keeps the last message."""
        return zenoh.ext.declare_advanced_publisher(
            self.session,
            key,
            cache=zenoh.ext.CacheConfig(LATCHED_DEPTH),
            sample_miss_detection=zenoh.ext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=LATCHED_HEARTBEAT_S),
            publisher_detection=True,
        )

    def teardown(self) -> None:
        self._sub.undeclare()
        if self.ros_clock is not None:
            self._clock_sub.undeclare()
        for pub, *_ in self._pubs.values():
            pub.undeclare()
        for t in self._tokens:
            t.undeclare()

    # --- out: our ports -> ROS 2 --------------------------------------------------------------

    def task_bridge(self) -> None:
        for port in ("joint_state", "head_pose", "objects", "attention", "events"):
            for msg in self.drain(port):
                self._convert_and_put(port, msg)
        pairs = self.drain("stereo")
        every = self.args.image_every
        if pairs and every > 0:
            self._stereo_n += 1
            if (self._stereo_n - 1) % every == 0:
                self._convert_and_put("stereo", pairs[-1])  # the newest pair only: images are heavy

    def _convert_and_put(self, port: str, msg) -> None:
        try:
            out = self.bridge.convert(msg)
        except ValueError as e:  # e.g. a joint state without the neck's joints: counted, never fatal
            self.reject(port, f"cannot convert to ROS 2: {e}", "unconvertible")
            return
        self._put_all(out)

    def _put_all(self, messages) -> None:
        now = self.clock.now_ns()
        sim_time = self.ros_clock is not None and self.ros_clock.ticks > 0
        for m in messages:
            if sim_time:  # our stamps in the robot's /clock time
                restamp(m.msg, self.ros_clock.to_ros)
            entry = self._pubs[m.topic]
            pub, gid, typename, seq = entry
            entry[3] = seq = seq + 1
            pub.put(serialize(m.msg, typename), attachment=rmw_zenoh.encode_attachment(seq, now, gid))

    # --- in: ROS 2 -> us ----------------------------------------------------------------------

    def _on_direct_attention(self, sample) -> None:
        """A DirectAttention request from a ROS 2 node (Zenoh thread): decode, validate, report."""
        with self._lock:
            self.requests["received"] += 1
        try:
            req = deserialize(sample.payload.to_bytes(), SUBSCRIBED[DIRECT_ATTENTION])
            problem = self._check_request(req)
        except Exception as e:  # a payload that does not decode is the sender's fault, never ours
            problem = f"does not decode as shared_attention_msgs/DirectAttention: {type(e).__name__}: {e}"
            req = None
        with self._lock:
            if problem:
                self.requests["rejected"] += 1
                self.info["direct_attention_rejected"] = str(self.requests["rejected"])
                self.rlog.warning("direct_attention:bad", f"{DIRECT_ATTENTION}: request rejected: {problem}")
                return
            self.requests["unserved"] += 1
            self.last_request = {"person": req.person, "target": req.target, "timeout_s": float(req.timeout_s)}
            self.info["direct_attention_unserved"] = str(self.requests["unserved"])
        self.rlog.warning(
            "direct_attention:unserved",
            f"{DIRECT_ATTENTION}: direct {req.person}'s attention to {req.target}: valid, but no "
            "behaviour component is running to serve it",
        )

    def _check_request(self, req) -> str:
        persons = [p.name for p in self.knowledge.persons]
        objects = [o.name for o in self.knowledge.objects]
        if req.person not in persons:
            return f"unknown person {req.person!r} (known: {', '.join(persons)})"
        if req.target not in objects:
            return f"unknown target {req.target!r} (objects: {', '.join(objects)})"
        t = float(req.timeout_s)
        if not math.isfinite(t) or t < 0:
            return f"timeout_s must be finite and >= 0, got {t}"
        return ""

    # --- services -----------------------------------------------------------------------------

    def srv_ros2(self) -> dict:
        with self._lock:
            return {
                "domain": self.domain,
                "node": f"/{NODE}",
                "session_id": self.zid,
                "topics": {t: {"type": e[2], "key": str(e[0].key_expr), "sent": e[3]} for t, e in self._pubs.items()},
                "direct_attention": dict(self.requests),
                "last_request": dict(self.last_request),
            }
