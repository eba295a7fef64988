"""Typed, versioned messages for every port of the system.

Each message is a msgspec ``Struct`` encoded as MessagePack. The ``schema`` tag names the type and
its version (``"HeadPose@2"``); decoding checks the tag, the field types and tuple lengths, array
shapes and that every float is finite. Images travel as raw bytes.

Conventions (docs/ARCHITECTURE.md): SI units, world frame Z up, body frames X forward / Y left /
Z up, camera optical frames X right / Y down / Z forward, quaternions ``quat_xyzw``.
``stamp_ns`` is the time of the data at its source (the sensor), propagated through the stages;
``sent_ns`` is when this message was published. Both come from the system clock.

Bounds per field, declared here with ``msgspec.Meta`` so that the decoder refuses an
over-long list when it reads the list's length, before it decodes an element: a payload over a
bound is rejected (``invalid``) at a cost independent of its size. Checks that need two fields or
the clock are in interfaces/codec.py: an image's size against its calibration, a stamp within
``STAMP_WINDOW_NS`` of the receiver's clock.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Annotated

import msgspec

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

#: markers in one motion-capture frame (a few people in caps, body markers and strays)
MAX_MARKERS = 5000
#: joints in a JointState or JointCommand (a whole humanoid has about 40)
MAX_JOINTS = 64
#: objects in ObjectPoses and GroundTruth, elements in Visibility, candidates in Attention
MAX_ELEMENTS = 1000
#: pixels per image side; an image must also match its calibration's size (codec)
MAX_IMAGE_SIDE = 4096
#: characters in a name or label
MAX_NAME = 256
#: images in one CameraImages (the person cameras a scene declares)
MAX_CAMERAS = 16
#: a stamp (``stamp_ns``, ``sent_ns``) is a non-negative int64; the codec checks it is within this
#: window of the receiver's clock (a day)
STAMP_WINDOW_NS = 86_400 * 10**9
MAX_STAMP_NS = 2**63 - 1

Stamp = Annotated[int, msgspec.Meta(ge=0, le=MAX_STAMP_NS)]
Name = Annotated[str, msgspec.Meta(max_length=MAX_NAME)]
Side = Annotated[int, msgspec.Meta(ge=1, le=MAX_IMAGE_SIDE)]


class Message(msgspec.Struct, kw_only=True, tag_field="schema"):
    """Common header: source timestamp, sequence number, publishing component, and whether the
    publisher's clock was not reconciled with the router host's (offset unknown, or uncertain by
    more than the bound: runtime/timesync.py); a consumer treats such a message as stale."""

    stamp_ns: Stamp = 0
    sent_ns: Stamp = 0
    seq: int = 0
    source: Name = ""
    clock_unsynced: bool = False


def _tag(name: str, version: int) -> str:
    return f"{name}@{version}"


class Pose(msgspec.Struct, array_like=True, forbid_unknown_fields=True):
    """A rigid transform as translation (m) and rotation (quaternion, x y z w)."""

    position_m: Vec3
    quat_xyzw: Quat


# --- sensors ---------------------------------------------------------------------------------------


class MarkerFrame(Message, tag=_tag("MarkerFrame", 1)):
    """One frame of a motion-capture server: marker positions in the world frame (m).

    ``labels`` is empty for unlabelled markers, else one label per position.
    """

    frame_number: int
    positions_m: Annotated[list[Vec3], msgspec.Meta(max_length=MAX_MARKERS)]
    labels: Annotated[list[Name], msgspec.Meta(max_length=MAX_MARKERS)] = []


class HandPosition(msgspec.Struct, kw_only=True):
    """Where a hand's wrist marker is (world, m), ``age_s`` since it was last seen; for a hand
    cluster (version 3), the fitted hand frame: ``p_world_m`` its origin (the hand's centre) and
    ``quat_xyzw`` its orientation (None for a wrist marker)."""

    side: str  # "left" or "right"
    p_world_m: Vec3
    age_s: float = 0.0
    quat_xyzw: Quat | None = None


class HeadPose(Message, tag=_tag("HeadPose", 3)):
    """A person's head pose in the world and the gaze ray (the head's X axis from the eyes), and
    the person's hand markers where the knowledge gives them (version 2: ``hands``; version 3: a
    hand cluster's pose in ``HandPosition.quat_xyzw``, and ``stale_reason``, why a stale pose is
    stale: ``lost: ...`` or ``ambiguous: ...``)."""

    person: str
    T_world_head: Pose
    gaze_origin_m: Vec3
    gaze_dir: Vec3
    rms_mm: float
    markers_used: int
    stale: bool = False
    age_s: float = 0.0
    hands: list[HandPosition] = []
    stale_reason: str = ""


class PersonState(msgspec.Struct, kw_only=True):
    """One declared person: tracked (a pose fitted within the last ``lost_after_s``) or lost.

    ``since_ns``: when the person became tracked or lost (0: never seen); ``last_seen_ns``: the last
    fitted pose's stamp (0: never); ``reason``: why the person is lost (empty when tracked)."""

    person: str
    tracked: bool
    since_ns: int = 0
    last_seen_ns: int = 0
    reason: str = ""


class PersonsPresent(Message, tag=_tag("PersonsPresent", 1)):
    """Who of the declared persons is at the table now: published when someone appears or is lost,
    and as a heartbeat (every ``heartbeat_s``) otherwise. ``stamp_ns``: the marker frame's."""

    persons: list[PersonState]


def persons_present(stamp_ns: int, tracks: Iterable) -> PersonsPresent:
    """The ``persons`` port's message of any person source: its tracks (each with ``person``,
    ``tracked``, ``since_ns``, ``last_seen_ns`` and ``reason``), a tracked person with no reason."""
    return PersonsPresent(
        stamp_ns=int(stamp_ns),
        persons=[
            PersonState(
                person=t.person,
                tracked=bool(t.tracked),
                since_ns=int(t.since_ns),
                last_seen_ns=int(t.last_seen_ns),
                reason="" if t.tracked else t.reason,
            )
            for t in tracks
        ],
    )


class CameraInfo(msgspec.Struct, kw_only=True):
    """Pinhole calibration of one camera, as ROS ``sensor_msgs/CameraInfo``, plus its mounting."""

    camera: Name
    width: Side
    height: Side
    K: tuple[float, float, float, float, float, float, float, float, float]
    D: list[float] = []
    distortion_model: str = "plumb_bob"
    T_head_camera: Pose


class Image(msgspec.Struct, kw_only=True):
    """A raw image: ``mono8`` (1 byte per pixel) or ``rgb8`` (3), row-major, no padding."""

    camera: Name
    width: Side
    height: Side
    encoding: Name
    data: bytes


class StereoImages(Message, tag=_tag("StereoImages", 1)):
    """A synchronised stereo pair, with each camera's calibration."""

    left: Image
    right: Image
    left_info: CameraInfo
    right_info: CameraInfo


class CameraImages(Message, tag=_tag("CameraImages", 1)):
    """The images of the person cameras, taken together at ``stamp_ns``: cameras fixed to the
    robot's base or to the world, whose intrinsics and poses the knowledge declares (each image
    names its camera)."""

    images: Annotated[list[Image], msgspec.Meta(max_length=MAX_CAMERAS)]


class JointState(Message, tag=_tag("JointState", 1)):
    """The robot's neck joints as measured (rad, rad/s)."""

    names: Annotated[list[Name], msgspec.Meta(max_length=MAX_JOINTS)]
    position_rad: Annotated[list[float], msgspec.Meta(max_length=MAX_JOINTS)]
    velocity_rad_s: Annotated[list[float], msgspec.Meta(max_length=MAX_JOINTS)]


class JointCommand(Message, tag=_tag("JointCommand", 1)):
    """Position set-points for the neck joints (rad) with feed-forward velocity (rad/s)."""

    names: Annotated[list[Name], msgspec.Meta(max_length=MAX_JOINTS)]
    position_rad: Annotated[list[float], msgspec.Meta(max_length=MAX_JOINTS)]
    velocity_rad_s: Annotated[list[float], msgspec.Meta(max_length=MAX_JOINTS)]


# --- perception ------------------------------------------------------------------------------------


class ObjectPose(msgspec.Struct, kw_only=True):
    """One tracked object: its pose, when it was last seen, and how much to believe it (0..1)."""

    object_id: int
    name: str
    T_world_object: Pose
    last_seen_ns: int
    confidence: float
    tags_seen: int = 0


class ObjectPoses(Message, tag=_tag("ObjectPoses", 1)):
    objects: Annotated[list[ObjectPose], msgspec.Meta(max_length=MAX_ELEMENTS)]
    unknown_tags: int = 0


class ElementVisibility(msgspec.Struct, kw_only=True):
    """Perspective taking for one element: pixel counts and ``watch = pr_visible / pr_desired``."""

    element_id: int
    name: str
    kind: str
    pr_visible: int
    pr_desired: int
    pr_hidden: int
    watch: float
    visible: bool
    angle_rad: float
    in_cone: bool


class Visibility(Message, tag=_tag("Visibility", 1)):
    """What one agent (a person or a robot camera) sees now."""

    agent: str
    mu: float
    elements: Annotated[list[ElementVisibility], msgspec.Meta(max_length=MAX_ELEMENTS)]


class Candidate(msgspec.Struct, kw_only=True):
    element_id: int
    name: str
    watch: float
    pr_visible: int
    pr_desired: int
    angle_rad: float
    dwell_progress: float


class Attention(Message, tag=_tag("Attention", 2)):
    """A person's attentional object (``element_id`` -1 when none) and the candidates.

    Version 2: ``target_kind``, what the target is: ``object``, ``person`` (named by the person,
    looked at in the face), ``robot`` (named ``robot``, looked at in its head), "" when none.
    ``shared`` is this person's: the robot attends this person's target."""

    person: str
    element_id: int
    name: str
    candidates: Annotated[list[Candidate], msgspec.Meta(max_length=MAX_ELEMENTS)]
    shared: bool = False
    input_stale: bool = False
    target_kind: str = ""


class AttentionEvent(Message, tag=_tag("AttentionEvent", 2)):
    """Attention started (``kind`` "start") or ended ("end") on an element at ``stamp_ns``.

    Version 2: ``target_kind`` (object, person, robot), as in ``Attention``."""

    person: str
    kind: str
    element_id: int
    name: str
    target_kind: str = ""


class InteractionEvent(Message, tag=_tag("InteractionEvent", 1)):
    """A social gaze relation started (``kind`` "start") or ended ("end") at ``stamp_ns``.

    ``relation``: ``mutual_gaze`` (``persons`` = [the person]: the person attends the robot while the
    robot looks at that person's face), ``people_gazing`` (``persons`` = [A, B]: A attends B, as
    ROS4HRI's /humans/interactions/gazing) or ``joint_attention`` (``persons``: the two or more
    persons who attend the same object ``target``). ``since_ns``: when the relation began (on an
    end, the start it closes)."""

    relation: str
    kind: str
    persons: list[str]
    target: str = ""
    since_ns: int = 0


class HeadTarget(Message, tag=_tag("HeadTarget", 1)):
    """Where the robot should look: the attentional object's centre of gravity (world, m)."""

    person: str
    element_id: int
    name: str
    p_world: Vec3
    valid: bool = True


class BehaviourState(Message, tag=_tag("BehaviourState", 1)):
    """The robot's active head behaviour (attention_behaviour), head_ctrl's selector: ``behaviour``
    is direct, eye_contact, follow or rest. Under ``follow`` head_ctrl takes geo's head target of
    ``person`` straight (no hop through attention_behaviour); under the others it looks at
    ``p_world`` when ``aim`` (else it holds the head). ``phase`` of direct: eye_contact or object;
    ``switched`` when this message reports a switch, with its ``reason``."""

    behaviour: str
    reason: str
    person: str = ""
    target: str = ""
    p_world: Vec3 = (0.0, 0.0, 0.0)
    aim: bool = False
    phase: str = ""
    policy: str = ""
    switched: bool = False


# --- evaluation ------------------------------------------------------------------------------------


class TruthWatch(msgspec.Struct, kw_only=True):
    """The truth's visibility of one element: Watch (pixels visible / pixels desired) and the angle
    from the true line of sight to its centre of gravity."""

    name: str
    watch: float
    pr_visible: int
    pr_desired: int
    angle_rad: float


class GroundTruth(Message, tag=_tag("GroundTruth", 3)):
    """What really is, at one tick of the truth's clock: for evaluation only, never read by a module.

    ``attended`` is the attentional element after the dwell, ``instant`` the one without dwell ("" =
    none), both decided from the true world (sim/truth.py); ``watch`` lists the elements weighed
    (in the cone and its margin, now or at a step of the dwell rules since the last tick);
    ``looking_at`` and ``phase`` say what the gaze script does; ``expect`` is the author's statement
    in force at ``t_s`` (scenario seconds), "?" where none.
    Version 3: ``robot_watch``, the attended element's Watch from the robot's cameras at the neck's
    true angles where the robot looks at it (-1 otherwise), and ``robot_hidden``, the robot looks at
    it and sees it with Watch < mu (the true world does not let it share); ``attended_between``, what
    the dwell rules' steps between the last tick and this one attended (sim/truth.py, 30 Hz)."""

    person: str
    T_world_head: Pose
    objects: list[ObjectPose]
    attended: str
    phase: int
    looking_at: str = ""
    instant: str = ""
    t_s: float = 0.0
    watch: list[TruthWatch] = []
    expect: str = "?"
    robot_watch: float = -1.0
    robot_hidden: bool = False
    attended_between: list[Name] = []  # attended at a step of the dwell rules since the last tick


# --- introspection ---------------------------------------------------------------------------------


class TaskStats(msgspec.Struct, kw_only=True):
    name: str
    period_s: float
    cycles: int
    mean_period_s: float
    jitter_s: float
    max_exec_s: float
    overruns: int


class PortStats(msgspec.Struct, kw_only=True):
    name: str
    direction: str
    key: str
    messages: int
    rejected: int
    dropped: int = 0
    limited: int = 0  # of ``rejected``: over the source's rate, dropped before decoding


class ComponentState(Message, tag=_tag("ComponentState", 1)):
    """The genom_state port: who runs where, task timings, per-port counters."""

    component: str
    pid: int
    started_ns: int
    tasks: list[TaskStats]
    ports: list[PortStats]
    services: list[str]
    activities: dict[str, str] = {}
    status: str = "running"
    info: dict[str, str] = {}


ALL_MESSAGES: tuple[type[Message], ...] = (
    MarkerFrame,
    HeadPose,
    PersonsPresent,
    StereoImages,
    CameraImages,
    JointState,
    JointCommand,
    ObjectPoses,
    Visibility,
    Attention,
    AttentionEvent,
    InteractionEvent,
    HeadTarget,
    BehaviourState,
    GroundTruth,
    ComponentState,
)
