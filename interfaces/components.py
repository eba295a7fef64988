"""The contract of every component, in one file, like GenoM3 ``.gen`` files.

Read top to bottom, this is the data flow of docs/ARCHITECTURE.md: the simulator stands in for the
hardware; viman and mocap_client perceive; geo reasons; head_ctrl acts. Every component also has
the runtime's common services (``describe``, ``connect_port``, ``activity_status``,
``interrupt``, ``kill``) and a ``state`` out port (``ComponentState``, 1 Hz).
"""

from __future__ import annotations

from interfaces.declaration import Component, InPort, OutPort, Service, Task
from interfaces.messages import (
    Attention,
    AttentionEvent,
    GroundTruth,
    HeadPose,
    HeadTarget,
    JointCommand,
    JointState,
    MarkerFrame,
    ObjectPoses,
    StereoImages,
    Visibility,
)

SIM = Component(
    name="sim",
    doc="world simulator: the true scene, the scripted person, the robot's cameras, mocap and neck",
    inputs=(
        InPort("joint_command", JointCommand, "head_ctrl/joint_command", rate_hz=100),
    ),
    outputs=(
        OutPort("stereo", StereoImages, rate_hz=15, doc="left and right camera images with calibration"),
        OutPort("markers", MarkerFrame, rate_hz=120, doc="cap markers, unlabelled, shuffled"),
        OutPort("joint_state", JointState, rate_hz=100, doc="measured neck joints"),
        OutPort("ground_truth", GroundTruth, rate_hz=30, doc="for evaluation only"),
    ),
    services=(
        Service("occlude_markers", "function", {"duration_s": "float"}, doc="hide the cap (fault)"),
        Service("pause_camera", "function", {"duration_s": "float"}, doc="stop the images (fault)"),
        Service("drop_natnet", "function", {"duration_s": "float"}, doc="NatNet server goes away (fault)"),
        Service("scenario", "function", returns="dict", doc="name, duration and clock of the scenario"),
        Service("start", "function", {"start_ns": "int (optional)"}, "dict",
                doc="start the timeline (with --wait-start), or resume it at start_ns after a restart"),
    ),
    tasks=(
        Task("neck", 0.01, doc="integrate joint commands under velocity limits, publish joint state"),
        Task("mocap", 1 / 120, doc="cap markers on Zenoh and NatNet"),
        # the cameras and the oracle yield the processors to the mocap and neck tasks, which stand
        # in for hardware with processors of its own (a camera frame that comes late is still true)
        Task("camera", 1 / 15, doc="render both cameras", niceness=10),
        Task("truth", 1 / 30, doc="ground truth and the true scene to rerun", niceness=10),
    ),
)

MOCAP_CLIENT = Component(
    name="mocap_client",
    doc="cap markers -> head pose and gaze of each person",
    inputs=(
        InPort("markers", MarkerFrame, "sim/markers", rate_hz=120, queue=256),
    ),
    outputs=(
        OutPort("head_pose", HeadPose, rate_hz=120, doc="one message per person per frame"),
    ),
    services=(
        Service("calibrate", "activity", {"person": "str", "duration_s": "float", "target": "[x,y,z]"},
                "dict", doc="build a cap model from a static capture looking at a known point"),
        Service("filter_cutoff_hz", "attribute", {"value": "float"}, "float"),
        Service("source", "function", returns="dict", doc="the marker source and its link status"),
    ),
    tasks=(
        Task("track", None, triggers=("markers",), doc="identify, fit and filter each marker frame"),
        Task("source", None, doc="read a NatNet, libmotioncapture or C3D source when configured"),
    ),
)

VIMAN = Component(
    name="viman",
    doc="stereo images + AprilTags -> object poses in the world",
    inputs=(
        InPort("stereo", StereoImages, "sim/stereo", rate_hz=15),
        InPort("joint_state", JointState, "sim/joint_state", rate_hz=100, queue=512),
    ),
    outputs=(
        OutPort("objects", ObjectPoses, rate_hz=15, doc="tracked objects with age and confidence"),
    ),
    services=(
        Service("detector", "attribute",
                {"family": "str", "decimate": "float", "sigma": "float", "refine_edges": "bool"}, "dict"),
        Service("objects", "function", returns="list", doc="the tracked objects now"),
    ),
    tasks=(
        Task("detect", None, triggers=("stereo",), niceness=10,
             doc="detect, estimate, fuse and track on each stereo pair (objects move slowly: yields)"),
        Task("source", None, doc="read video devices, video files or image folders when configured"),
    ),
)

GEO = Component(
    name="geo",
    doc="world model, mental rotation, perspective taking -> attention and head target",
    inputs=(
        InPort("head_pose", HeadPose, "mocap_client/head_pose", rate_hz=120),
        InPort("objects", ObjectPoses, "viman/objects", rate_hz=15),
        InPort("joint_state", JointState, "sim/joint_state", rate_hz=100),
    ),
    outputs=(
        OutPort("attention", Attention, rate_hz=30),
        OutPort("events", AttentionEvent, doc="attention start and end"),
        OutPort("visibility", Visibility, rate_hz=30, doc="per agent, per element"),
        OutPort("head_target", HeadTarget, rate_hz=30),
    ),
    services=(
        Service("mu", "attribute", {"value": "float in (0, 1]"}, "float"),
        Service("cone_deg", "attribute", {"value": "float in (0, fov]"}, "float"),
        Service("dwell_s", "attribute", {"value": "float >= 0"}, "float"),
        Service("fixed_obstacles", "attribute", {"value": "[name, ...]"}, "list"),
        Service("what_does_agent_see", "function", {"agent": "str"}, "Visibility"),
    ),
    tasks=(Task("assess", 1 / 30, triggers=("head_pose",),
                doc="render each person's view, assess, decide attention (on a fresh head pose)"),),
)

HEAD_CTRL = Component(
    name="head_ctrl",
    doc="head target -> smooth neck motion within limits",
    inputs=(
        InPort("head_target", HeadTarget, "geo/head_target", rate_hz=30),
        InPort("joint_state", JointState, "sim/joint_state", rate_hz=100),
    ),
    outputs=(
        OutPort("joint_command", JointCommand, rate_hz=100),
    ),
    services=(
        Service("look_at", "activity",
                {"point": "[x,y,z] world m", "tolerance_deg": "float (optional)", "timeout_s": "float = 10"},
                "dict", doc="turn to a point; done when the gaze error is below tolerance (clamped "
                "targets: when the joints reach the nearest reachable gaze); the head then holds"),
        Service("stop", "function", returns="dict", doc="brake smoothly and hold the head there"),
        Service("follow", "function", returns="dict", doc="follow geo's head target (the default mode)"),
        Service("limits", "attribute",
                {"value": "{velocity_rad_s, acceleration_rad_s2, pan_deg: [lo, hi], tilt_deg: [lo, hi]}"},
                "dict", doc="narrow the hardware limits of the scenario (never widen them)"),
    ),
    tasks=(Task("control", 0.01, doc="plan minimum-jerk motion and publish joint commands"),),
)

ROS2 = Component(
    name="ros2",
    doc="the system as ROS 2 sees it: REP-155 frames and topics on rmw_zenoh's keys (off by default)",
    inputs=(
        InPort("head_pose", HeadPose, "mocap_client/head_pose", rate_hz=120, queue=256),
        InPort("joint_state", JointState, "sim/joint_state", rate_hz=100, queue=256),
        InPort("objects", ObjectPoses, "viman/objects", rate_hz=15, queue=16),
        InPort("attention", Attention, "geo/attention", rate_hz=30, queue=64),
        InPort("events", AttentionEvent, "geo/events", queue=64),
        InPort("stereo", StereoImages, "sim/stereo", rate_hz=15, queue=2),
    ),
    services=(
        Service("ros2", "function", returns="dict",
                doc="domain, node, data keys, liveliness tokens, and what ROS 2 sent us"),
    ),
    tasks=(
        # ROS 2 users watch; the robot's own loop comes first
        Task("bridge", None, triggers=("head_pose", "joint_state", "objects", "attention", "events", "stereo"),
             niceness=10, doc="convert to ROS 2 messages (CDR) and put them on rmw_zenoh's keys"),
    ),
)

ALL_COMPONENTS: dict[str, Component] = {c.name: c for c in (SIM, MOCAP_CLIENT, VIMAN, GEO, HEAD_CTRL, ROS2)}
