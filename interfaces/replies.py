"""The typed replies of the components' services: one record per return, as GenoM's ``.gen``
gives each service its output type.

A record is a msgspec ``Struct`` that names every key a handler may return and refuses any other
(``forbid_unknown_fields``); a key that a handler returns only in some outcomes has a default. The
runtime checks a handler's return against its service's record (``declaration.check_return``)
and sends the handler's own JSON on: a caller sees exactly the keys the handler returned.
"""

from __future__ import annotations

from typing import Any

import msgspec


class Reply(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    """Base of the service records: no key beyond the declared ones."""


# --- runtime ----------------------------------------------------------------------------------


class ActivityStarted(Reply):
    """The immediate reply of every activity: its id, for ``activity_status`` and ``interrupt``."""

    activity_id: int
    activity: str
    status: str


class ActivityReport(Reply):
    """An activity's state: ``status`` running, done, interrupted or failed; ``result`` the
    activity's declared return once it ended; ``error`` ``<kind>: <message>`` when it failed."""

    activity_id: int
    name: str
    status: str
    progress: str
    result: Any
    error: str


# --- sim --------------------------------------------------------------------------------------


class Occluded(Reply):
    occluded_s: float


class CameraPaused(Reply):
    paused_s: float


class NatNetDropped(Reply):
    dropped_s: float


class TimelineStarted(Reply):
    """When the simulated timeline started (system ns)."""

    start_ns: int


class GazeStep(Reply):
    """One scripted gaze of the scenario's timeline."""

    at_s: float
    look_at: str
    hold_s: float
    expect: str | None
    offset_deg: list[float]
    person: str


class ExpectWindow(Reply):
    """A window in which the scenario states whom or what a person attends ("" = nothing)."""

    person: str
    from_s: float
    to_s: float
    attended: str
    source: str


class ScenarioInfo(Reply):
    """The scenario being simulated, its timeline and the simulator's clock."""

    name: str
    description: str
    file: str
    duration_s: float
    seed: int
    t_s: float
    person: str
    persons: list[str]
    objects: list[str]
    gazes: list[GazeStep]
    expect: list[ExpectWindow]
    natnet_port: int
    clock_scale: float


# --- mocap_client -----------------------------------------------------------------------------


class CapCalibration(Reply):
    """The cap model built by ``calibrate`` (or, interrupted, only ``interrupted`` and ``frames``)."""

    frames: int
    interrupted: bool = False
    person: str | None = None
    spread_mm: float | None = None
    labels: list[str] | None = None
    p_head_markers_m: list[list[float]] | None = None
    p_head_eyes_m: list[float] | None = None


class MarkerSourceStatus(Reply):
    """Where the markers come from and the link's state; each source fills its own keys
    (zenoh: ``port``, ``age_s``; natnet: the server, its clock and the counters; c3d: the file)."""

    kind: str
    connected: bool | None = None
    port: str | None = None
    age_s: float | None = None
    server: str | None = None
    mode: str | None = None
    up_axis: str | None = None
    error: str | None = None
    last_error: str | None = None
    frames: int | None = None
    reconnects: int | None = None
    bad_packets: int | None = None
    dropped_stamp_back: int | None = None
    natnet: str | None = None
    clock_hz: int | None = None
    latency_ms: float | None = None
    drift_ppm: float | None = None
    file: str | None = None
    frames_declared: int | None = None
    rate_hz: float | None = None
    warnings: list[str] | None = None


# --- viman ------------------------------------------------------------------------------------


class DetectorOptions(Reply):
    """The AprilTag detector's options in force."""

    family: str
    decimate: float
    sigma: float
    refine_edges: bool
    sharpening: float
    threads: int


class TrackedObject(Reply):
    """One tracked object: its pose in the world, when last seen, its confidence (0..1)."""

    object_id: int
    name: str
    position_m: list[float]
    quat_xyzw: list[float]
    last_seen_ns: int
    age_s: float
    confidence: float


# --- geo --------------------------------------------------------------------------------------


class PlacementSuggestion(Reply):
    """Where on the table the object would be visible to the person (``p_world`` None: no spot,
    ``why`` says why)."""

    p_world: list[float] | None
    tried: int
    on: str
    why: str = ""
    distance_m: float | None = None
    watch: float | None = None
    search_s: float | None = None


class VisibleTo(Reply):
    """Whether the object is visible to the person now, why not, and a spot where it would be."""

    person: str
    object: str
    visible: bool
    watch: float
    mu: float
    in_cone: bool
    angle_deg: float
    pr_desired: int
    reason: str
    hidden_by: str
    p_object: list[float]
    suggestion: PlacementSuggestion | None
    answer_s: float | None = None


# --- attention_behaviour ----------------------------------------------------------------------


class DirectAttentionResult(Reply):
    """How ``direct_attention`` ended: ``outcome`` succeeded, not_visible, timeout or interrupted."""

    person: str
    object: str
    watch: float
    suggestion: PlacementSuggestion | None
    outcome: str
    reason: str
    time_to_joint_attention_s: float | None
    hidden_by: str | None = None
    total_s: float | None = None
    gaze_on_object: bool | None = None


class BehaviourSwitch(Reply):
    """One switch of the active behaviour (``from`` "" at the first)."""

    t_ns: int
    from_: str | None = msgspec.field(name="from")
    to: str
    phase: str
    reason: str


class BehaviourReport(Reply):
    """The active behaviour, the follow policy and the last switches."""

    behaviour: str
    reason: str
    phase: str
    target: str
    policy: str
    switches: list[BehaviourSwitch]


# --- head_ctrl --------------------------------------------------------------------------------


class LookAtResult(Reply):
    """Where ``look_at`` left the head: the gaze error and joints (deg), whether the target was
    clamped to the reachable range and why, and how long it took."""

    interrupted: bool
    clamped: bool
    reason: str
    error_deg: float | None
    pan_deg: float | None
    tilt_deg: float | None
    duration_s: float
    superseded: bool = False


class HeadMode(Reply):
    """head_ctrl's mode after ``stop`` (hold, with the joint goal) or ``follow``."""

    mode: str
    goal_deg: list[float] | None = None


class FollowLatency(Reply):
    """Marker frame -> followable head target, over the samples kept (ms; None when none)."""

    count: int
    median_ms: float | None
    p95_ms: float | None


class NeckLimits(Reply):
    """The neck's limits in force."""

    pan_deg: list[float]
    tilt_deg: list[float]
    velocity_rad_s: float
    acceleration_rad_s2: float


# --- ros2 -------------------------------------------------------------------------------------


class RosTopic(Reply):
    type: str
    key: str
    sent: int


class DirectAttentionRequests(Reply):
    """ROS 2 DirectAttention requests: received, rejected as invalid, not served."""

    received: int
    rejected: int
    unserved: int


class RosRequest(Reply):
    """The last valid DirectAttention request (empty before the first)."""

    person: str | None = None
    target: str | None = None
    timeout_s: float | None = None


class RosBridgeStatus(Reply):
    """The bridge as ROS 2 sees it: domain, node, the topics sent and the requests received."""

    domain: int
    node: str
    session_id: str
    topics: dict[str, RosTopic]
    direct_attention: DirectAttentionRequests
    last_request: RosRequest
