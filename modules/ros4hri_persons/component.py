"""The ros4hri_persons component: ROS4HRI faces -> each declared person's ``HeadPose`` and ``PersonsPresent``,
as mocap_client publishes them (``launch --persons-from ros4hri``).

It reads, on rmw_zenoh's keys, ``/humans/faces/tracked`` (hri_msgs/IdsList), ``/tf`` and ``/tf_static``
(tf2_msgs/TFMessage; the static frames through a transient-local subscription, so those latched before it
started arrive too): what hri_face_detect and hri_person_manager give. The shell only wires codels: the tf
buffer (scene/tf_buffer.py) resolves ``face_<id>`` and ``gaze_<id>`` in the world frame at the face's stamp,
waiting up to ``tf_wait_s`` for a chain whose newest sample is still older (the robot's head on ``/tf``);
``faces.FaceMatcher`` gives faces to persons by seat and track, rejects jumps, says why a pose is stale;
scene/rep155.py turns REP-155's face frame back into our head frame. Every bad sample is a counted reject
(``info["rejects"]``, one log line with its reason); the loop keeps running.
"""

from __future__ import annotations

import collections
import threading

import zenoh.ext
from shared_attention.interfaces.components import ROS4HRI_PERSONS
from shared_attention.interfaces.messages import HeadPose, PersonsPresent, Pose, persons_present
from shared_attention.modules.ros4hri_persons.faces import Face, FaceMatcher, Update
from shared_attention.runtime import ros2_wire as wire
from shared_attention.runtime import ros4hri_codec as hri
from shared_attention.runtime.component import ComponentShell
from shared_attention.runtime.config_error import ConfigError
from shared_attention.scene.tf_buffer import TfBuffer, TfExtrapolationError, TfLookupError
from shared_attention.scene.transforms import pose_from_T

NODE = "ros4hri_persons"
#: PersonsPresent goes out on every change and at least this often (s)
HEARTBEAT_S = 0.5
#: the track task's longest rest between lists (s): how late a silent detector is noticed
IDLE_S = 0.05
#: tracked lists kept while their tf chains are awaited (30 Hz for tf_wait_s, with room)
PENDING_LISTS = 64


class Ros4hriPersons(ComponentShell):
    declaration = ROS4HRI_PERSONS

    def setup(self) -> None:
        a = self.args
        try:
            self.domain = wire.domain_of(a.ros_domain)
            wire.topic_name(a.faces_topic)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.world = a.world_frame.lstrip("/")
        self.matcher = FaceMatcher(
            {p.name: (p.T_world_head_nominal(), p.p_head_eyes) for p in self.knowledge.persons},
            gate_m=a.gate_m,
            max_jump_m=a.max_jump_m,
            max_age_s=a.max_face_age_s,
            lost_after_s=a.lost_after_s,
        )
        self.tf = TfBuffer()
        self.lock = threading.Lock()
        self.pending: collections.deque[tuple[int, int, list[str]]] = collections.deque(maxlen=PENDING_LISTS)
        self.rejects: collections.Counter[str] = collections.Counter()
        self.lists = 0
        self._last_list_ns = 0
        self._last_presence_ns = 0
        self.node = wire.RosNode(self.session, self.domain, NODE, self.clock.now_ns)
        self.node.subscribe(a.faces_topic, hri.IDS_LIST, self._on_tracked, self._wire_reject)
        self.node.subscribe("/tf", hri.TF_MESSAGE, self._on_tf, self._wire_reject)
        self._static = self._subscribe_latched("/tf_static", hri.TF_MESSAGE, self._on_tf_static)
        self.info.update(
            ros_domain=str(self.domain), topics=f"{a.faces_topic}, /tf, /tf_static", world_frame=self.world, rejects=""
        )

    def teardown(self) -> None:
        self._static.undeclare()
        self._static_token.undeclare()
        self.node.close()

    # --- ROS input (Zenoh's threads) -------------------------------------------------------------

    def _subscribe_latched(self, topic: str, typename: str, on_message):
        """A transient-local subscription as rmw_zenoh declares one: an advanced subscriber that also
        takes what the publishers' caches hold (tf2's static broadcaster latches ``/tf_static``)."""
        # entity id 1000: beyond the node's own counter, which numbers its few other entities from 1
        token = wire.entity_token(
            self.domain, self.node.zid, 0, 1000, "MS", NODE, topic, typename, qos=wire.LATCHED_QOS
        )
        self._static_token = self.session.liveliness().declare_token(token)

        def on_sample(sample) -> None:
            problem = wire.key_problem(str(sample.key_expr), self.domain, topic, typename)
            if problem:
                self._count("ros2_type_hash", problem)
                return
            try:
                msg = wire.deserialize(sample.payload.to_bytes(), typename)
            except Exception as e:  # a payload that does not decode is the sender's fault
                self._count("ros2_undecodable", f"{topic}: does not decode as {typename}: {type(e).__name__}: {e}")
                return
            on_message(msg, 0)

        return zenoh.ext.declare_advanced_subscriber(
            self.session,
            f"{self.domain}/{wire.topic_name(topic)}/*/*",
            on_sample,
            history=zenoh.ext.HistoryConfig(detect_late_publishers=True),
            subscriber_detection=True,
        )

    def _wire_reject(self, kind: str, detail: str) -> None:
        self._count(f"ros2_{kind}", detail)

    def _count(self, kind: str, detail: str) -> None:
        with self.lock:
            self.rejects[kind] += 1
            self.info["rejects"] = ", ".join(f"{k}={n}" for k, n in sorted(self.rejects.items()))
        self.rlog.warning(f"reject:{kind}", f"rejected ({kind}): {detail[:200]}")

    def _on_tracked(self, msg, _source_ns: int) -> None:
        try:
            stamp_ns, ids = hri.ids_from_ros(msg)
        except ValueError as e:
            self._count("ros2_ids", str(e))
            return
        prefix = self.args.ignore_faces
        ours = [i for i in ids if prefix and i.startswith(prefix)]
        if ids and len(ours) == len(ids):
            return  # the ros2 component's own list: our output, not a detector's
        with self.lock:
            self.pending.append((self.clock.now_ns(), stamp_ns, [i for i in ids if i not in ours]))
        self.wake("track")

    def _on_tf(self, msg, _source_ns: int) -> None:
        self._add_tf(msg, static=False)
        if self.pending:  # a list waits for a chain: this may complete it
            self.wake("track")

    def _on_tf_static(self, msg, _source_ns: int) -> None:
        self._add_tf(msg, static=True)

    def _add_tf(self, msg, static: bool) -> None:
        good, bad = hri.tf_from_ros(msg)
        for problem in bad:
            self._count("ros2_tf", problem)
        for parent, child, T, stamp_ns in good:
            try:
                with self.lock:
                    self.tf.add(parent, child, T, stamp_ns, static=static)
            except ValueError as e:
                self._count("ros2_tf", str(e))

    # --- the task -------------------------------------------------------------------------------

    def task_track(self) -> None:
        now_ns = self.clock.now_ns()
        wait_ns = int(self.args.tf_wait_s * 1e9)
        ready: list[tuple[int, list[Face]]] = []
        with self.lock:
            while self.pending:
                arrival_ns, stamp_ns, ids = self.pending[0]
                faces, waiting = self._resolve(stamp_ns, ids)
                if waiting and now_ns - arrival_ns < wait_ns:
                    break  # its chains may still come (the head's /tf lags the camera by up to a period)
                self.pending.popleft()
                ready.append((stamp_ns, faces))
        for stamp_ns, faces in ready:
            self.lists += 1
            self._last_list_ns = now_ns
            self._emit(stamp_ns, self.matcher.update(stamp_ns, faces))
        silent_s = (now_ns - self._last_list_ns) / 1e9
        if self.lists and silent_s > self.args.lost_after_s and now_ns - self._last_presence_ns >= HEARTBEAT_S * 1e9:
            self._emit(now_ns, self.matcher.idle(now_ns, f"lost: no {self.args.faces_topic} for {silent_s:.1f} s"))

    def idle_track(self) -> float:
        """Rest until a list or, while one waits, a transform comes (``wake``); at most ``IDLE_S``."""
        return IDLE_S

    def _resolve(self, stamp_ns: int, ids: list[str]) -> tuple[list[Face], bool]:
        """The listed faces in the world (under the lock), and whether any chain may still be completed."""
        faces, waiting = [], False
        for face_id in ids:
            frame = hri.face_frame(face_id)
            parent = self.tf.parent(frame)
            if parent is None:
                faces.append(Face(face_id, stamp_ns, None, reason=f"stale: {frame} is not on /tf"))
                waiting = True
                continue
            face_ns = self.tf.latest_stamp_ns(parent, frame)
            waiting |= face_ns < stamp_ns  # its frame for this list has not come yet
            try:
                T_world_face = self.tf.lookup(self.world, frame, face_ns)
            except TfExtrapolationError as e:
                faces.append(Face(face_id, face_ns, None, reason=f"stale: {e}"))
                waiting = True
                continue
            except TfLookupError as e:
                faces.append(Face(face_id, face_ns, None, reason=f"stale: {e}"))
                waiting = True  # a static frame may still come
                continue
            T_world_gaze = None
            gaze = hri.gaze_frame(face_id)
            if self.tf.parent(gaze) is not None:
                try:
                    T_world_gaze = self.tf.lookup(self.world, gaze, face_ns)
                except TfLookupError:
                    T_world_gaze = None  # the face's X axis then, as REP-155 allows
            faces.append(Face(face_id, face_ns, T_world_face, T_world_gaze))
        return faces, waiting

    def _emit(self, stamp_ns: int, up: Update) -> None:
        for r in up.rejects:
            self._count(r.kind, r.detail)
        for o in up.outputs:
            pos, q = pose_from_T(o.T_world_head)
            self.publish(
                "head_pose",
                HeadPose(
                    stamp_ns=int(stamp_ns),
                    person=o.person,
                    T_world_head=Pose(pos, q),
                    gaze_origin_m=tuple(float(x) for x in o.gaze_origin_m),
                    gaze_dir=tuple(float(x) for x in o.gaze_dir),
                    rms_mm=0.0,
                    markers_used=0,
                    stale=o.stale,
                    age_s=float(o.age_s),
                    stale_reason=o.reason,
                ),
            )
        if up.changed or stamp_ns - self._last_presence_ns >= HEARTBEAT_S * 1e9:
            self._last_presence_ns = stamp_ns
            self.publish("persons", self._presence(stamp_ns))
        self.info["lists"] = str(self.lists)
        self.info["unknown_faces"] = str(up.unknown_faces)
        self.info["faces"] = ", ".join(
            f"{t.person}=face_{t.face_id}" for t in self.matcher.tracks.values() if t.face_id
        )

    def _presence(self, stamp_ns: int) -> PersonsPresent:
        return persons_present(stamp_ns, self.matcher.tracks.values())
