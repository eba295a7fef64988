"""Our messages -> ROS 2 messages (rosbags objects), the same for the live component and the
MCAP export: ``RosBridge.convert(msg)`` returns what to publish for one message of ours.

Topics (docs/ROS2.md):

- ``/tf`` (tf2_msgs/TFMessage): REP-155's ``face_<faceID>``, ``gaze_<faceID>`` and
  ``person_<personID>``, the robot's ``head``, ``object_<name>`` (modules/ros2/frames.py);
  ``/tf_static``: the constant camera optical frames, once (latched);
- ``/humans/faces/tracked``, ``/humans/persons/tracked`` (hri_msgs/IdsList),
  ``/humans/persons/<personID>/face_id`` (std_msgs/String, latched),
  ``/humans/interactions/gazing`` (hri_msgs/Gaze: a person looking at a person or at the robot),
  ``/humans/persons/<personID>/engagement_status`` (hri_msgs/EngagementLevel, engagement.py);
- ``/shared_attention/attention`` and ``/shared_attention/events`` (shared_attention_msgs): the
  attentional object, whatever its kind;
- ``/robot/<camera>/image_raw`` and ``/robot/<camera>/camera_info`` (sensor_msgs);
- ``/shared_attention/markers`` (visualization_msgs/MarkerArray): object boxes, each person's
  attentional cone, the attentional object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rosbags.typesys.store import Nodetype
from shared_attention.interfaces.messages import (
    Attention,
    AttentionEvent,
    HeadPose,
    JointState,
    ObjectPoses,
    StereoImages,
)
from shared_attention.modules.ros2 import frames
from shared_attention.modules.ros2.engagement import PersonEngagement, social_engagement
from shared_attention.modules.ros2.types import typestore
from shared_attention.scene.joints import neck_joints
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import T_from_pose, pose_from_T

TF = "/tf"
TF_STATIC = "/tf_static"
FACES_TRACKED = "/humans/faces/tracked"
TRACKED = "/humans/persons/tracked"
GAZING = "/humans/interactions/gazing"
ATTENTION = "/shared_attention/attention"
EVENTS = "/shared_attention/events"
MARKERS = "/shared_attention/markers"
DIRECT_ATTENTION = "/shared_attention/direct_attention"

#: every topic we publish -> its ROS 2 type
TOPICS: dict[str, str] = {
    TF: "tf2_msgs/msg/TFMessage",
    TF_STATIC: "tf2_msgs/msg/TFMessage",
    FACES_TRACKED: "hri_msgs/msg/IdsList",
    TRACKED: "hri_msgs/msg/IdsList",
    GAZING: "hri_msgs/msg/Gaze",
    ATTENTION: "shared_attention_msgs/msg/Attention",
    EVENTS: "shared_attention_msgs/msg/AttentionEvent",
    MARKERS: "visualization_msgs/msg/MarkerArray",
}
ENGAGEMENT_LEVEL = "hri_msgs/msg/EngagementLevel"
#: the one topic we subscribe to
SUBSCRIBED: dict[str, str] = {DIRECT_ATTENTION: "shared_attention_msgs/msg/DirectAttention"}

#: a person is tracked while their latest head pose is fresher than this
TRACKED_MAX_AGE_S = 0.5
#: history depth of the topics: keep last 10; a latched topic keeps its last message only
DEPTH = 10
LATCHED_DEPTH = 1


def engagement_topic(person: str) -> str:
    """REP-155's ``/humans/persons/<personID>/engagement_status`` (hri_msgs/EngagementLevel)."""
    return f"/humans/persons/{frames.check_id(person)}/engagement_status"


def face_id_topic(person: str) -> str:
    """REP-155's latched ``/humans/persons/<personID>/face_id``."""
    return f"/humans/persons/{frames.check_id(person)}/face_id"


def image_topic(camera: str) -> str:
    return f"/robot/{camera}/image_raw"


def camera_info_topic(camera: str) -> str:
    return f"/robot/{camera}/camera_info"


def camera_topics(cameras) -> dict[str, str]:
    out: dict[str, str] = {}
    for c in cameras:
        out[image_topic(c)] = "sensor_msgs/msg/Image"
        out[camera_info_topic(c)] = "sensor_msgs/msg/CameraInfo"
    return out


def gaze_receiver(sender: str, target: str, target_kind: str) -> str | None:
    """REP-155's Gaze receiver for ``sender`` attending to ``target``: a known person's id, ``""``
    for the robot (an unset receiver), None for no Gaze message (no target, an object, oneself)."""
    if target_kind == "robot":
        return ""
    if target_kind == "person" and target and target != sender:
        return target
    return None


@dataclass(frozen=True)
class RosMessage:
    topic: str
    typename: str
    stamp_ns: int
    msg: object


def make(typename: str, **fields):
    """A rosbags message of ``typename`` with every field not given set to its zero value."""
    store = typestore()
    cls = store.types[typename]
    out = {}
    for name, (kind, desc) in store.fielddefs[typename][1]:
        out[name] = fields.pop(name) if name in fields else _zero(kind, desc)
    if fields:
        raise TypeError(f"{typename} has no field(s) {sorted(fields)}")
    return cls(**out)


def _zero(kind, desc):
    if kind == Nodetype.BASE:
        t = desc[0]
        return "" if t == "string" else False if t == "bool" else 0.0 if t.startswith("float") else 0
    if kind == Nodetype.NAME:
        return make(desc)
    sub_kind, sub_desc = desc[0]
    if kind == Nodetype.ARRAY:
        n = desc[1]
        if sub_kind == Nodetype.BASE and sub_desc[0] != "string":
            return np.zeros(n, dtype=_NP.get(sub_desc[0], np.float64))
        return [_zero(sub_kind, sub_desc) for _ in range(n)]
    if sub_kind == Nodetype.BASE and sub_desc[0] != "string":
        return np.zeros(0, dtype=_NP.get(sub_desc[0], np.float64))
    return []


_NP = {
    "float64": np.float64,
    "float32": np.float32,
    "uint8": np.uint8,
    "int8": np.int8,
    "int32": np.int32,
    "uint32": np.uint32,
    "int16": np.int16,
    "uint16": np.uint16,
    "int64": np.int64,
    "uint64": np.uint64,
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "octet": np.uint8,
}


def pose_T(pose) -> np.ndarray:
    """Our ``Pose`` message as a 4x4 matrix."""
    return T_from_pose(pose.position_m, pose.quat_xyzw)


def header(stamp_ns: int, frame_id: str = frames.WORLD):
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return make(
        "std_msgs/msg/Header", stamp=make("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec), frame_id=frame_id
    )


def stamp_ns_of(hdr) -> int:
    return int(hdr.stamp.sec) * 1_000_000_000 + int(hdr.stamp.nanosec)


def ros_pose(T: np.ndarray):
    p, q = pose_from_T(T)
    return make(
        "geometry_msgs/msg/Pose",
        position=make("geometry_msgs/msg/Point", x=p[0], y=p[1], z=p[2]),
        orientation=make("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]),
    )


def transform_stamped(stamp_ns: int, parent: str, child: str, T: np.ndarray):
    p, q = pose_from_T(T)
    tf = make(
        "geometry_msgs/msg/Transform",
        translation=make("geometry_msgs/msg/Vector3", x=p[0], y=p[1], z=p[2]),
        rotation=make("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]),
    )
    return make(
        "geometry_msgs/msg/TransformStamped", header=header(stamp_ns, parent), child_frame_id=child, transform=tf
    )


def T_of_transform(t) -> np.ndarray:
    """A ``geometry_msgs/Transform`` back to a 4x4 matrix."""
    return T_from_pose(
        (t.translation.x, t.translation.y, t.translation.z), (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w)
    )


def _colour(r: float, g: float, b: float, a: float = 1.0):
    return make("std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=a)


def _point(p):
    return make("geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]), z=float(p[2]))


def cone_segments(
    apex: np.ndarray, axis: np.ndarray, half_rad: float, length_m: float = 1.2, n: int = 16
) -> np.ndarray:
    """Pairs of points (2k, 3) drawing a cone as a LINE_LIST: generatrices and the rim."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    u = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(u) < 1e-6:
        u = np.cross(axis, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    rim = apex + length_m * axis + length_m * np.tan(half_rad) * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    segs = [p for q in rim[::2] for p in (apex, q)]
    segs += [p for i in range(n) for p in (rim[i], rim[(i + 1) % n])]
    return np.array(segs)


class RosBridge:
    """Keeps what a conversion needs from earlier messages (latest head poses, objects, the robot's
    joints) and turns each message of ours into ROS 2 messages. No I/O."""

    def __init__(self, knowledge: Knowledge):
        self.k = knowledge
        self.kinds = {o.name: "object" for o in knowledge.objects}
        self.kinds.update({p.name: "person" for p in knowledge.persons})
        self.kinds[knowledge.robot.name] = "robot"
        self.kinds["robot"] = "robot"  # GEO names the robot as a target 'robot', whatever its model's name
        self.extents = {o.name: np.asarray(o.extents_m, dtype=float) for o in knowledge.objects}
        self.cone_half_rad = {p.name: float(np.radians(p.cone_deg) / 2.0) for p in knowledge.persons}
        for p in knowledge.persons:
            frames.check_id(p.name)
        self.heads: dict[str, HeadPose] = {}
        self.objects: ObjectPoses | None = None
        self.T_world_robot_head: np.ndarray | None = None  # from the latest joint state
        self.engagement = {p.name: PersonEngagement() for p in knowledge.persons}
        self.face_ids_sent: set[str] = set()  # persons whose latched face_id went out
        self.static_sent = False

    def topics(self) -> dict[str, str]:
        faces = {face_id_topic(p.name): "std_msgs/msg/String" for p in self.k.persons}
        engagement = {engagement_topic(p.name): ENGAGEMENT_LEVEL for p in self.k.persons}
        return {**TOPICS, **faces, **engagement, **camera_topics(self.k.robot.cameras)}

    def latched(self) -> frozenset[str]:
        """The topics published once and kept for late subscribers (transient local, depth 1)."""
        return frozenset({TF_STATIC} | {face_id_topic(p.name) for p in self.k.persons})

    def convert(self, msg) -> list[RosMessage]:
        if isinstance(msg, HeadPose):
            return self.from_head_pose(msg)
        if isinstance(msg, JointState):
            return self.from_joint_state(msg)
        if isinstance(msg, ObjectPoses):
            return self.from_objects(msg)
        if isinstance(msg, Attention):
            return self.from_attention(msg)
        if isinstance(msg, AttentionEvent):
            return self.from_event(msg)
        if isinstance(msg, StereoImages):
            return self.from_stereo(msg)
        return []

    # --- per message ------------------------------------------------------------------------

    def from_head_pose(self, hp: HeadPose) -> list[RosMessage]:
        self.heads[hp.person] = hp
        T_head = pose_T(hp.T_world_head)
        T_face = frames.T_world_face(T_head, hp.gaze_origin_m)
        face, s = frames.face_id(hp.person), hp.stamp_ns
        tfs = [
            transform_stamped(s, frames.WORLD, frames.face_frame(face), T_face),
            transform_stamped(
                s,
                frames.face_frame(face),
                frames.gaze_frame(face),
                frames.T_face_gaze(T_head, np.asarray(hp.gaze_dir, dtype=float)),
            ),
            transform_stamped(s, frames.WORLD, frames.person_frame(hp.person), T_face),
        ]
        ids = sorted(p for p, h in self.heads.items() if not h.stale and (s - h.stamp_ns) * 1e-9 <= TRACKED_MAX_AGE_S)
        out = [
            RosMessage(TF, TOPICS[TF], s, make(TOPICS[TF], transforms=tfs)),
            RosMessage(
                FACES_TRACKED,
                TOPICS[FACES_TRACKED],
                s,
                make(TOPICS[FACES_TRACKED], header=header(s), ids=[frames.face_id(p) for p in ids]),
            ),
            RosMessage(TRACKED, TOPICS[TRACKED], s, make(TOPICS[TRACKED], header=header(s), ids=ids)),
        ]
        if hp.person not in self.face_ids_sent:
            self.face_ids_sent.add(hp.person)
            topic = face_id_topic(hp.person)
            out.append(RosMessage(topic, "std_msgs/msg/String", s, make("std_msgs/msg/String", data=face)))
        return out

    def from_joint_state(self, js: JointState) -> list[RosMessage]:
        (pan, tilt), _ = neck_joints(js)
        r, s = self.k.robot, js.stamp_ns
        self.T_world_robot_head = r.T_world_head(pan, tilt)
        tfs = [transform_stamped(s, frames.WORLD, frames.ROBOT_HEAD, self.T_world_robot_head)]
        out = [RosMessage(TF, TOPICS[TF], s, make(TOPICS[TF], transforms=tfs))]
        if not self.static_sent:
            self.static_sent = True
            static = [
                transform_stamped(s, frames.ROBOT_HEAD, frames.camera_frame(name), cam.T_head_camera)
                for name, cam in r.cameras.items()
            ]
            out.append(RosMessage(TF_STATIC, TOPICS[TF_STATIC], s, make(TOPICS[TF_STATIC], transforms=static)))
        return out

    def from_objects(self, op: ObjectPoses) -> list[RosMessage]:
        self.objects = op
        tfs = [
            transform_stamped(op.stamp_ns, frames.WORLD, frames.object_frame(o.name), pose_T(o.T_world_object))
            for o in op.objects
        ]
        return [RosMessage(TF, TOPICS[TF], op.stamp_ns, make(TOPICS[TF], transforms=tfs))] if tfs else []

    def from_attention(self, a: Attention) -> list[RosMessage]:
        s = a.stamp_ns
        target = a.name if a.element_id >= 0 else ""
        watch = next((c.watch for c in a.candidates if c.element_id == a.element_id), 0.0) if target else 0.0
        cands = [
            make(
                "shared_attention_msgs/msg/Candidate",
                name=c.name,
                element_id=c.element_id,
                watch=c.watch,
                pr_visible=c.pr_visible,
                pr_desired=c.pr_desired,
                angle_rad=c.angle_rad,
                dwell_progress=c.dwell_progress,
            )
            for c in a.candidates
        ]
        att = make(
            TOPICS[ATTENTION],
            header=header(s),
            person=a.person,
            target=target,
            target_kind=(a.target_kind or self.kinds.get(target, "object")) if target else "",
            target_id=a.element_id,
            watch=float(watch),
            shared=bool(a.shared),
            input_stale=bool(a.input_stale),
            candidates=cands,
        )
        out = [RosMessage(ATTENTION, TOPICS[ATTENTION], s, att)]
        receiver = gaze_receiver(a.person, target, att.target_kind)
        if receiver is not None:
            gaze = make(TOPICS[GAZING], header=header(s), sender=a.person, receiver=receiver)
            out.append(RosMessage(GAZING, TOPICS[GAZING], s, gaze))
        out.append(RosMessage(MARKERS, TOPICS[MARKERS], s, self.markers(a)))
        return out + self.engagement_of(a, target)

    def engagement_of(self, a: Attention, target: str) -> list[RosMessage]:
        """The person's engagement level (engagement.py) when an assessment is due: from the
        latest head pose and robot head, and whether our attention has the robot as the target."""
        state, hp = self.engagement.get(a.person), self.heads.get(a.person)
        if state is None:
            return []
        s = a.stamp_ns
        if hp is None or hp.stale or self.T_world_robot_head is None:
            level = state.level if state.expire(s) else None
        else:
            score = social_engagement(
                self.T_world_robot_head,
                np.asarray(hp.gaze_origin_m, dtype=float),
                np.asarray(hp.gaze_dir, dtype=float),
                bool(target) and (a.target_kind or self.kinds.get(target, "object")) == "robot",
            )
            level = state.assess(s, score)
        if level is None:
            return []
        msg = make(ENGAGEMENT_LEVEL, header=header(s), level=level)
        return [RosMessage(engagement_topic(a.person), ENGAGEMENT_LEVEL, s, msg)]

    def from_event(self, ev: AttentionEvent) -> list[RosMessage]:
        m = make(
            TOPICS[EVENTS],
            header=header(ev.stamp_ns),
            person=ev.person,
            kind=ev.kind,
            target=ev.name,
            target_id=ev.element_id,
        )
        return [RosMessage(EVENTS, TOPICS[EVENTS], ev.stamp_ns, m)]

    def from_stereo(self, st: StereoImages) -> list[RosMessage]:
        out = []
        for img, info in ((st.left, st.left_info), (st.right, st.right_info)):
            frame = frames.camera_frame(info.camera)
            hdr = header(st.stamp_ns, frame)
            channels = 3 if img.encoding == "rgb8" else 1
            image = make(
                "sensor_msgs/msg/Image",
                header=hdr,
                height=img.height,
                width=img.width,
                encoding=img.encoding,
                is_bigendian=0,
                step=img.width * channels,
                data=np.frombuffer(img.data, dtype=np.uint8),
            )
            K = np.asarray(info.K, dtype=float)
            P = np.hstack([K.reshape(3, 3), np.zeros((3, 1))]).ravel()
            d = np.asarray(info.D if info.D else [0.0] * 5, dtype=float)
            cinfo = make(
                "sensor_msgs/msg/CameraInfo",
                header=hdr,
                height=info.height,
                width=info.width,
                distortion_model=info.distortion_model,
                d=d,
                k=K,
                r=np.eye(3).ravel(),
                p=P,
            )
            out.append(RosMessage(image_topic(info.camera), "sensor_msgs/msg/Image", st.stamp_ns, image))
            out.append(RosMessage(camera_info_topic(info.camera), "sensor_msgs/msg/CameraInfo", st.stamp_ns, cinfo))
        return out

    # --- markers ----------------------------------------------------------------------------

    def markers(self, a: Attention):
        s = a.stamp_ns
        marker = "visualization_msgs/msg/Marker"
        ms = []
        objs = self.objects.objects if self.objects is not None else []
        for i, o in enumerate(objs):
            ext = self.extents.get(o.name, np.full(3, 0.05))
            attended = o.object_id == a.element_id
            ms.append(
                make(
                    marker,
                    header=header(s),
                    ns="objects",
                    id=i,
                    type=1,
                    action=0,  # CUBE, ADD
                    pose=ros_pose(pose_T(o.T_world_object)),
                    scale=make("geometry_msgs/msg/Vector3", x=ext[0], y=ext[1], z=ext[2]),
                    color=_colour(1.0, 0.0, 1.0, 0.8) if attended else _colour(0.9, 0.6, 0.1, 0.5),
                    text=o.name,
                )
            )
        hp = self.heads.get(a.person)
        if hp is not None:
            segs = cone_segments(
                np.asarray(hp.gaze_origin_m),
                np.asarray(hp.gaze_dir),
                self.cone_half_rad.get(a.person, np.radians(15.0)),
            )
            ms.append(
                make(
                    marker,
                    header=header(s),
                    ns=f"cone/{a.person}",
                    id=0,
                    type=5,
                    action=0,  # LINE_LIST
                    pose=ros_pose(np.eye(4)),
                    scale=make("geometry_msgs/msg/Vector3", x=0.005),
                    color=_colour(1.0, 0.8, 0.0, 0.9),
                    points=[_point(p) for p in segs],
                )
            )
        attended_obj = next((o for o in objs if o.object_id == a.element_id), None)
        m = make(
            marker,
            header=header(s),
            ns=f"attended/{a.person}",
            id=0,
            type=9,  # TEXT_VIEW_FACING
            action=0 if attended_obj is not None else 2,  # ADD or DELETE
            scale=make("geometry_msgs/msg/Vector3", z=0.06),
            color=_colour(1.0, 0.0, 1.0),
            text=f"{a.person} -> {a.name}" + (" (shared)" if a.shared else ""),
        )
        if attended_obj is not None:
            T = pose_T(attended_obj.T_world_object)
            T[2, 3] += 0.15
            m.pose = ros_pose(T)
        ms.append(m)
        return make("visualization_msgs/msg/MarkerArray", markers=ms)
