"""The contract of every component, in one file, like GenoM3 ``.gen`` files.

Read top to bottom, this is the data flow of docs/ARCHITECTURE.md: the simulator stands in for the
hardware; viman and mocap_client perceive; geo reasons; attention_behaviour chooses where the robot
looks; head_ctrl acts. Every component also has
the runtime's common services (``describe``, ``connect_port``, ``activity_status``,
``interrupt``, ``kill``) and a ``state`` out port (``ComponentState``, 1 Hz).

Service arguments, attribute values and parameters (command-line options) are typed and bounded
data (interfaces/declaration.py), validated by the runtime before any handler runs; a bound named
by a string (``"fov_deg"``) is resolved by the component from its knowledge at start. Each service
returns a record of interfaces/replies.py (checked by the runtime after the handler), names the
errors its handler raises (``throws``) and the activities it ends (``interrupts``). The module
READMEs' contract blocks are generated from here (interfaces/contract_doc.py).
"""

from __future__ import annotations

from shared_attention.interfaces import replies as r
from shared_attention.interfaces.declaration import (
    Arg,
    Bool,
    Component,
    Float,
    InPort,
    Int,
    ListOf,
    OneOf,
    OutPort,
    Record,
    Service,
    Str,
    Task,
    Throw,
    Vec,
    attribute,
)
from shared_attention.interfaces.messages import (
    Attention,
    AttentionEvent,
    BehaviourState,
    CameraImages,
    GroundTruth,
    HeadPose,
    HeadTarget,
    InteractionEvent,
    JointCommand,
    JointState,
    MarkerFrame,
    ObjectPoses,
    PersonsPresent,
    StereoImages,
    Visibility,
)

#: A point in the world frame (m).
POINT_WORLD = Vec(names=("x", "y", "z"), unit="m (world)")
#: How long a simulated fault lasts (s).
FAULT_S = Arg("duration_s", Float(ge=0, le=3600, unit="s"))
#: How a component reaches the robot: our own ports (the simulator), or a ROS 2 robot on rmw_zenoh.
ROBOTS = ("sim", "ros2")
ROS_DOMAIN = Arg("ros_domain", Int(ge=0, le=232), None, doc="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or 0)")
ROS_JOINTS = Arg(
    "ros_joints",
    Str(nonempty=False),
    "",
    doc="the robot's names of the neck's pan and tilt joints, comma separated (default: the knowledge's)",
)
ROS_CAMERAS = Arg(
    "ros_cameras",
    Str(),
    "/head/{camera}",
    doc="each camera's topic prefix ({camera}: the knowledge's camera name): <prefix>/image_raw, <prefix>/camera_info",
)
ROS_CONTROLLER = Arg(
    "ros_controller", Str(), "head_controller", doc="ros2_control's neck controller: /<controller>/joint_trajectory"
)
USE_SIM_TIME = Arg(
    "use_sim_time", Bool(), False, doc="ROS time from the robot's /clock: its stamps mapped to ours (docs/ROS2.md)"
)
#: Where viman's camera and head frames come from on a ROS 2 robot.
FRAMES_FROM = ("knowledge", "tf")
#: The AprilTag families that the detector knows (pupil-apriltags, AprilTag 3).
TAG_FAMILIES = (
    "tag36h11",
    "tag25h9",
    "tag16h5",
    "tagStandard41h12",
    "tagStandard52h13",
    "tagCircle21h7",
    "tagCircle49h12",
    "tagCustom48h12",
)
#: GEO's perspective-taking methods (modules/geo/perspective.py).
GEO_METHODS = ("fast", "naive")
# GEO's and head_ctrl's values that are both an attribute (or argument) and a start parameter
MU = Float(gt=0, le=1)
CONE_DEG = Float(gt=0, le="fov_deg", unit="deg")  # fov_deg: the persons' field of view (GEO resolves it)
DWELL_S = Float(ge=0, le=60, unit="s")
TOLERANCE_DEG = Float(gt=0, le=45, unit="deg")

SIM = Component(
    name="sim",
    doc="world simulator: the true scene, the scripted person, the robot's cameras, mocap and neck",
    inputs=(InPort("joint_command", JointCommand, "head_ctrl/joint_command", rate_hz=100),),
    outputs=(
        OutPort(
            "stereo",
            StereoImages,
            rate_hz=15,
            doc="left and right camera images with calibration (rendered only while subscribed)",
        ),
        OutPort(
            "person_cameras",
            CameraImages,
            rate_hz=15,
            doc="the knowledge's person cameras (base or world), with the stereo pair's stamp, while subscribed",
        ),
        OutPort("markers", MarkerFrame, rate_hz=120, doc="cap markers, unlabelled, shuffled"),
        OutPort("joint_state", JointState, rate_hz=100, doc="measured neck joints"),
        OutPort("ground_truth", GroundTruth, rate_hz=12, doc="for evaluation only"),
    ),
    services=(
        Service("occlude_markers", "function", (FAULT_S,), r.Occluded, doc="hide the cap (fault)"),
        Service("pause_camera", "function", (FAULT_S,), r.CameraPaused, doc="stop the images (fault)"),
        Service(
            "drop_natnet",
            "function",
            (FAULT_S,),
            r.NatNetDropped,
            doc="NatNet server goes away (fault)",
            throws=(Throw("invalid", "no NatNet server: the simulator runs without --natnet-port"),),
        ),
        Service("scenario", "function", returns=r.ScenarioInfo, doc="name, duration and clock of the scenario"),
        Service(
            "start",
            "function",
            (Arg("start_ns", Int(gt=0, unit="ns"), None),),
            r.TimelineStarted,
            doc="start the timeline (with --wait-start), or resume it at start_ns after a restart",
            throws=(Throw("invalid", "start_ns is in the future"),),
        ),
    ),
    tasks=(
        Task("neck", 0.01, doc="integrate joint commands under velocity limits, publish joint state"),
        Task("mocap", 1 / 120, doc="cap markers on Zenoh and NatNet"),
        # the cameras and the oracle yield the processors to the mocap and neck tasks, which stand
        # in for hardware with processors of its own (a camera frame that comes late is still true)
        Task("camera", 1 / 15, doc="render both cameras", niceness=10),
        Task(
            "truth",
            1 / 12,
            doc="the truth's clock: attention from the true world at every instant of a 12 Hz grid, "
            "those a late cycle missed included (sim/truth_clock.py)",
            niceness=10,
        ),
    ),
    params=(
        Arg("natnet_port", Int(ge=0, le=65535), 0, doc="NatNet command port on 127.0.0.1 (0: no NatNet server)"),
        Arg("natnet_up_axis", OneOf(("y", "z")), "y", doc="NatNet's streamed up axis (Motive's default: y)"),
        Arg(
            "natnet_cap",
            OneOf(("markers", "rigid-body")),
            "markers",
            doc="stream the cap as unlabelled markers (no Motive asset) or as a Motive rigid body",
        ),
        Arg("marker_noise_mm", Float(ge=0, le=100, unit="mm"), 0.5, doc="marker noise per axis"),
        Arg("marker_dropout", Float(ge=0, le=1), 0.0, doc="probability that a marker is lost"),
        Arg("marker_strays", Int(ge=0, le=1000), 0, doc="spurious markers per frame"),
        Arg("image_noise", Float(ge=0, le=255), 2.0, doc="image noise sigma (grey levels)"),
        Arg("image_blur", Float(ge=0, le=50, unit="px"), 0.5, doc="image blur sigma"),
        Arg("faces", Bool(), False, doc="draw a photographic face on each person's head (for face_tracker)"),
        Arg(
            "hri_faces",
            Bool(),
            False,
            doc="with --as ros2-robot: the true heads in view as ROS4HRI faces (/humans/faces/tracked, "
            "face_<id> and gaze_<id> on /tf under each camera's optical frame), for ros4hri_persons",
        ),
        Arg("wait_start", Bool(), False, doc="hold the timeline at t=0 until the start service is called"),
        Arg("start_ns", Int(ge=0, unit="ns"), 0, doc="resume a timeline started at this system time (a restart)"),
        Arg(
            "record_inputs",
            Bool(),
            False,
            doc="log every published marker frame, stereo pair and joint state to rerun for shared-attention play",
        ),
        Arg(
            "as",
            OneOf(("sim", "ros2-robot")),
            "sim",
            doc="ros2-robot: the cameras, joint states and /tf as a ROS 2 robot publishes them, the neck "
            "commanded by JointTrajectory (sim/ros2_robot.py); truth and markers as always",
        ),
        ROS_DOMAIN,
        ROS_JOINTS,
        ROS_CAMERAS,
        ROS_CONTROLLER,
        Arg("ros_compressed", Bool(), False, doc="also publish <prefix>/image_raw/compressed (JPEG)"),
        Arg("ros_clock", Bool(), False, doc="publish /clock and stamp every header in the robot's time (0 at start)"),
        Arg(
            "neck_action",
            Bool(),
            False,
            doc="also serve FollowJointTrajectory on /<controller>/follow_joint_trajectory",
        ),
    ),
)

MOCAP_CLIENT = Component(
    name="mocap_client",
    doc="cap markers -> head pose and gaze of each person",
    inputs=(InPort("markers", MarkerFrame, "sim/markers", rate_hz=120, doc="tracked in its callback as it comes"),),
    outputs=(
        OutPort("head_pose", HeadPose, rate_hz=120, doc="one message per person per frame"),
        OutPort("faces", HeadPose, rate_hz=10, doc="head_pose's messages of a frame every 0.1 s: for who needs faces"),
        OutPort(
            "persons",
            PersonsPresent,
            rate_hz=2,
            doc="who is tracked or lost, with times: on every change and every 0.5 s",
        ),
    ),
    services=(
        Service(
            "calibrate",
            "activity",
            (Arg("person", Str()), Arg("duration_s", Float(ge=0.1, le=60, unit="s")), Arg("target", POINT_WORLD)),
            r.CapCalibration,
            doc="build a cap model from a static capture looking at a known point",
            throws=(
                Throw("invalid", "unknown person"),
                Throw("invalid", "fewer than 5 frames with the whole cap seen"),
                Throw("invalid", "the head moved more than 20 mm during the capture"),
                Throw("invalid", "no cap model fits the capture"),
            ),
            interrupts=("calibrate",),
        ),
        attribute("filter_cutoff_hz", Float(ge=0.01, le=1000, unit="Hz"), doc="the pose filter's minimum cutoff"),
        Service("source", "function", returns=r.MarkerSourceStatus, doc="the marker source and its link status"),
    ),
    tasks=(Task("source", None, doc="read a NatNet, libmotioncapture or C3D source when configured"),),
    params=(
        Arg("source", OneOf(("zenoh", "natnet", "motioncapture", "c3d")), "zenoh", doc="where the markers come from"),
        Arg("natnet_server", Str(), "127.0.0.1", doc="the NatNet server's address"),
        Arg("natnet_local", Str(), "127.0.0.1", doc="the local address to receive NatNet on"),
        Arg("natnet_command_port", Int(ge=1, le=65535), 1510),
        Arg("natnet_data_port", Int(ge=1, le=65535), 1511),
        Arg("natnet_multicast", Bool(), False),
        Arg("natnet_markers", OneOf(("unlabelled", "labelled")), "unlabelled"),
        Arg(
            "up_axis",
            OneOf(("x", "y", "z", "-x", "-y", "-z")),
            None,
            doc="the source's up axis (natnet: y as Motive streams, motioncapture: z, c3d: the file and its data)",
        ),
        Arg("mc_type", Str(), "vicon", doc="libmotioncapture type: vicon, optitrack..."),
        Arg("mc_host", Str(), "localhost"),
        Arg(
            "rigid_body",
            ListOf(Str()),
            (),
            doc="PERSON=BODY (repeatable): the person's head pose from a rigid body, by its name or its id",
        ),
        Arg("c3d", Str(max_len=4096), None, doc="C3D file for --source c3d"),
        Arg("c3d_markers", Str(), None, doc="head markers of the C3D file, comma separated"),
        Arg("c3d_front", Str(), None, doc="front head markers of the C3D file, comma separated"),
        Arg("c3d_back", Str(), None, doc="back head markers of the C3D file, comma separated"),
        Arg("c3d_allow_truncated", Bool(), False, doc="replay a C3D file with fewer frames than it declares"),
        Arg("c3d_rate", OneOf(("recorded", "fast")), "recorded"),
        Arg("rr_every", Int(ge=0), 12, doc="log every Nth frame to rerun (0: none; 12: 10 Hz of 120)"),
    ),
)

VIMAN = Component(
    name="viman",
    doc="stereo images + AprilTags -> object poses in the world",
    inputs=(
        InPort("stereo", StereoImages, "sim/stereo", rate_hz=15),
        InPort("joint_state", JointState, "sim/joint_state", rate_hz=100, queue=512, pull=True),
    ),
    outputs=(OutPort("objects", ObjectPoses, rate_hz=15, doc="tracked objects with age and confidence"),),
    services=(
        Service(
            "detector",
            "attribute",
            (
                Arg("family", OneOf(TAG_FAMILIES), None),
                Arg("decimate", Float(ge=1, le=8), None),
                Arg("sigma", Float(ge=0, le=10), None),
                Arg("refine_edges", Bool(), None),
            ),
            r.DetectorOptions,
            doc="the AprilTag detector's options: none given reads them",
        ),
        Service("objects", "function", returns=list[r.TrackedObject], doc="the tracked objects now"),
    ),
    tasks=(
        Task(
            "detect",
            None,
            triggers=("stereo",),
            niceness=10,
            doc="detect, estimate, fuse and track on each stereo pair (objects move slowly: yields)",
        ),
        Task("source", None, doc="read video devices, video files or image folders when configured"),
    ),
    params=(
        Arg("family", OneOf(TAG_FAMILIES), "tag36h11"),
        Arg("decimate", Float(ge=1, le=8), 1.0),
        Arg("sigma", Float(ge=0, le=10), 0.8, doc="quad_sigma (blur against noise)"),
        Arg("refine_edges", Bool(), True),
        Arg("left_calib", Str(max_len=4096), None, doc="ROS camera_info YAML + T_head_camera, replaces the port's"),
        Arg("right_calib", Str(max_len=4096), None, doc="ROS camera_info YAML with T_head_camera"),
        Arg("left_source", Str(max_len=4096), None, doc="video device (0, /dev/video0), video file or image folder"),
        Arg("right_source", Str(max_len=4096), None, doc="the right camera's source"),
        Arg("source_rate", Float(gt=0, le=1000, unit="Hz"), 15.0, doc="image folders' frame rate"),
        Arg(
            "fixed_joints",
            Vec(names=("pan", "tilt"), unit="rad"),
            None,
            doc="neck angles to use when no joint state is received",
        ),
        Arg("rr_image_every", Int(ge=0), 3, doc="log every Nth image pair to rerun (0: none)"),
        Arg(
            "robot",
            OneOf(ROBOTS),
            "sim",
            doc="ros2: images, CameraInfo and /joint_states from a ROS 2 robot, not the stereo and joint_state ports",
        ),
        ROS_DOMAIN,
        ROS_JOINTS,
        ROS_CAMERAS,
        Arg("ros_compressed", Bool(), False, doc="subscribe to <prefix>/image_raw/compressed (JPEG, PNG)"),
        USE_SIM_TIME,
        Arg(
            "frames_from",
            OneOf(FRAMES_FROM),
            "knowledge",
            doc="tf: T_world_camera at each image's stamp from the robot's /tf and /tf_static, not the kinematics",
        ),
    ),
)

FACE_TRACKER = Component(
    name="face_tracker",
    doc="the robot's camera images -> each person's head pose and gaze, from the face (no cap)",
    inputs=(
        InPort("stereo", StereoImages, "sim/stereo", rate_hz=15),
        InPort("joint_state", JointState, "sim/joint_state", rate_hz=100, queue=512, pull=True),
        InPort("person_cameras", CameraImages, "sim/person_cameras", rate_hz=15),
    ),
    outputs=(
        OutPort("head_pose", HeadPose, rate_hz=15, doc="one message per seen person per frame, as mocap_client's"),
        OutPort(
            "persons", PersonsPresent, rate_hz=2, doc="who is tracked or lost, with times: on changes and every 0.5 s"
        ),
    ),
    services=(
        attribute("max_yaw_deg", Float(ge=10, le=90, unit="deg"), doc="a face turned further from the camera is stale"),
        attribute("min_face_px", Float(ge=8, le=400, unit="px"), doc="a smaller face is stale"),
    ),
    tasks=(
        Task(
            "track",
            None,
            triggers=("stereo", "person_cameras"),
            niceness=5,
            doc="detect, mesh, fit and match each instant's faces to the declared persons: the person cameras' "
            "images as they come, the stereo pair's for the persons those miss",
        ),
        Task("source", None, doc="read a video file, a video device or an image folder when configured"),
    ),
    params=(
        Arg("detector", OneOf(("short", "full")), "short", doc="BlazeFace short range (crops) or full range"),
        Arg("stereo_fit", Bool(), True, doc="fit triangulated landmarks where both cameras see the face"),
        Arg(
            "source",
            Str(max_len=4096),
            None,
            doc="one camera instead of the port: video file, device (0, /dev/video0), image folder",
        ),
        Arg("source_calib", Str(max_len=4096), None, doc="the source's ROS camera_info YAML with T_head_camera"),
        Arg("source_rate", Float(gt=0, le=1000, unit="Hz"), 15.0, doc="image folders' frame rate"),
        Arg(
            "fixed_joints",
            Vec(names=("pan", "tilt"), unit="rad"),
            None,
            doc="neck angles to use when no joint state is received",
        ),
    ),
)

ROS4HRI_PERSONS = Component(
    name="ros4hri_persons",
    doc="ROS4HRI faces (/humans/faces/tracked, face_<id> and gaze_<id> on /tf) -> each person's head pose and "
    "gaze, as mocap_client's",
    outputs=(
        OutPort(
            "head_pose", HeadPose, rate_hz=30, doc="one message per seen person per tracked list, as mocap_client's"
        ),
        OutPort(
            "persons", PersonsPresent, rate_hz=2, doc="who is tracked or lost, with times: on changes and every 0.5 s"
        ),
    ),
    tasks=(
        Task(
            "track",
            0.01,
            doc="on each tracked list (resting up to 50 ms between): resolve its faces in the tf buffer "
            "(waiting up to tf_wait_s for the chain), match them to the declared persons, publish",
        ),
    ),
    params=(
        ROS_DOMAIN,
        Arg("faces_topic", Str(), "/humans/faces/tracked", doc="hri_msgs/IdsList of the tracked face ids"),
        Arg("world_frame", Str(), "world", doc="the tf frame that is the knowledge's world (Z up)"),
        Arg(
            "gate_m",
            Float(gt=0, le=2, unit="m"),
            0.35,
            doc="a new face farther from a seat's predicted head is no one's",
        ),
        Arg(
            "max_jump_m",
            Float(gt=0, le=10, unit="m"),
            0.5,
            doc="a face frame that moves farther between two samples is a counted reject",
        ),
        Arg("max_face_age_s", Float(gt=0, le=10, unit="s"), 0.25, doc="a listed face whose frame is older is stale"),
        Arg("lost_after_s", Float(gt=0, le=60, unit="s"), 0.5, doc="a person not seen for this long is lost"),
        Arg("tf_wait_s", Float(ge=0, le=2, unit="s"), 0.1, doc="how long a list waits for its faces' tf chains"),
        Arg(
            "ignore_faces",
            Str(nonempty=False),
            "mocap_",
            doc="face ids with this prefix are never read (the ros2 component's own faces; empty: none)",
        ),
    ),
)

GEO = Component(
    name="geo",
    doc="world model, mental rotation, perspective taking -> attention, visibility, what each agent sees",
    inputs=(
        InPort("head_pose", HeadPose, "mocap_client/head_pose", rate_hz=120),
        InPort("objects", ObjectPoses, "viman/objects", rate_hz=15, pull=True),
        InPort("joint_state", JointState, "sim/joint_state", rate_hz=100, pull=True),
    ),
    outputs=(
        OutPort("attention", Attention, rate_hz=30),
        OutPort("events", AttentionEvent, doc="attention start and end"),
        OutPort("interactions", InteractionEvent, doc="mutual_gaze, people_gazing and joint_attention start and end"),
        OutPort("visibility", Visibility, rate_hz=30, doc="per agent, per element"),
        OutPort(
            "head_target",
            HeadTarget,
            rate_hz=30,
            doc="per person: the attentional object's centre, as soon as decided (before the robot's "
            "view check); head_ctrl follows it straight while attention_behaviour's behaviour is follow",
        ),
    ),
    services=(
        attribute("mu", MU, doc="visibility threshold on Watch = visible / desired pixels"),
        attribute("cone_deg", CONE_DEG, doc="attentional cone, within the field of view"),
        attribute("dwell_s", DWELL_S, doc="time an element must hold the attention"),
        attribute(
            "fixed_obstacles",
            ListOf(Str()),
            doc="elements that occlude but are never attended",
            throws=(Throw("invalid", "a name that is not an obstacle or object of the world model"),),
        ),
        Service(
            "what_does_agent_see",
            "function",
            (Arg("agent", Str()),),
            Visibility,
            doc="the agent's latest visibility of every element",
            throws=(Throw("invalid", "no view of that agent yet"),),
        ),
        Service(
            "visible_to",
            "function",
            (
                Arg("person", Str()),
                Arg("object", Str()),
                Arg("reach_m", Float(gt=0, le=5, unit="m"), 0.8, doc="the robot's reach for a suggestion"),
                Arg("suggest", Bool(), True, doc="search where the object would be visible"),
            ),
            r.VisibleTo,
            doc="is the object visible to the person from where they are (Watch >= mu, in "
            "the cone); why not (hidden_by: <element>, outside_field_of_view, too_small); and the "
            "nearest spot on the table top, within reach, where they would see it",
            throws=(
                Throw("invalid", "unknown person or object"),
                Throw("unavailable", "8 calls already waiting for the place task"),
            ),
        ),
    ),
    tasks=(
        Task(
            "assess",
            1 / 30,
            triggers=("head_pose",),
            doc="render a person's view, assess, decide attention (on a fresh head pose; several "
            "persons' cycles interleave, modules/geo/pose_slots.py)",
        ),
        Task(
            "place",
            None,
            triggers=(),
            niceness=10,
            doc="visible_to's checks and placement search, on a snapshot of the world model with a "
            "renderer of its own, at a lower priority (never holding the assess task's lock)",
        ),
    ),
    params=(
        Arg("width", Int(ge=16, le=4096, unit="px"), 320, doc="person view width"),
        Arg("height", Int(ge=16, le=4096, unit="px"), 240, doc="person view height"),
        Arg("robot_width", Int(ge=16, le=4096, unit="px"), 160, doc="robot camera render width"),
        Arg("robot_height", Int(ge=16, le=4096, unit="px"), 120, doc="robot camera render height"),
        Arg("method", OneOf(GEO_METHODS), "fast", doc="perspective taking: fast (one SEG render) or naive"),
        Arg("mu", MU, 0.5, doc="the mu attribute at start"),
        Arg("dwell_s", DWELL_S, 0.4, doc="the dwell_s attribute at start"),
        Arg("cone_deg", CONE_DEG, None, doc="default: the person model's"),
        Arg("stale_s", Float(gt=0, le=60, unit="s"), 0.5, doc="a head pose older than this is stale"),
        Arg(
            "cycles_hz",
            Float(gt=0, le=1000, unit="Hz"),
            60.0,
            doc="assessments a second, all persons together: each person at the assess task's 30 Hz "
            "or this shared among them, the lower (three persons: 20 Hz each)",
        ),
        Arg("rr_every", Int(ge=0), 6, doc="log images to rerun every Nth cycle (0: never)"),
        Arg(
            "place_budget_s",
            Float(gt=0, le=60, unit="s"),
            2.0,
            doc="the placement search's wall-time budget: past it, the best answer so far (none)",
        ),
    ),
)

ATTENTION_BEHAVIOUR = Component(
    name="attention_behaviour",
    doc="the robot's head behaviour: follow, eye contact, direct a person's attention, rest -> "
    "which head target head_ctrl takes (and where its own behaviours look)",
    inputs=(
        InPort("attended", HeadTarget, "geo/head_target", rate_hz=30, doc="each person's attentional object"),
        InPort(
            "head_pose",
            HeadPose,
            "mocap_client/faces",
            rate_hz=10,
            queue=64,
            pull=True,
            doc="the persons' faces (10 Hz): drained when arbitrating, the newest of each person kept",
        ),
        InPort(
            "joint_state",
            JointState,
            "sim/joint_state",
            rate_hz=100,
            doc="where the head looks: direct's phases start when it is on the face, the object",
            pull=True,
        ),
    ),
    outputs=(
        OutPort(
            "behaviour",
            BehaviourState,
            rate_hz=30,
            doc="the active behaviour, at each switch (with its reason), on change and at least at 10 Hz: head_ctrl's "
            "selector (follow: geo's head target of ``person``; else the point ``p_world`` when ``aim``)",
        ),
    ),
    services=(
        attribute(
            "follow",
            Str(),
            doc="whom to follow: person:<name>, latest or majority",
            throws=(Throw("invalid", "not a policy, or an unknown person"),),
        ),
        Service(
            "direct_attention",
            "activity",
            (
                Arg("person", Str()),
                Arg("object", Str()),
                Arg("timeout_s", Float(gt=0, le=600, unit="s"), 6.0),
                Arg("reach_m", Float(gt=0, le=5, unit="m"), 0.8, doc="the robot's reach for a suggestion"),
            ),
            r.DirectAttentionResult,
            doc="carry the person's attention to the object: ask geo whether they can see it "
            "(else fail at once with the reason and a suggested spot), eye contact, then look at the "
            "object; done when geo reports their attention on it; outcome timeout at the timeout",
            throws=(
                Throw("invalid", "unknown person"),
                Throw("failed", "geo's visible_to answered an error"),
                Throw("unavailable", "geo's visible_to did not answer in time"),
            ),
            interrupts=("direct_attention",),
        ),
        Service("behaviour", "function", returns=r.BehaviourReport, doc="the active behaviour and the last switches"),
    ),
    tasks=(Task("arbitrate", 1 / 30, doc="timers of the behaviours: direct's phases, stale inputs, eye contact"),),
    params=(
        Arg("follow", Str(), "latest", doc="the follow attribute at start"),
        Arg("eye_contact_s", Float(ge=0, le=10, unit="s"), 0.8, doc="eye contact before a referential look"),
        Arg("stale_s", Float(gt=0, le=60, unit="s"), 0.5, doc="an attention or face older than this is stale"),
        Arg("rest_point", POINT_WORLD, None, doc="where rest looks (default: hold the head where it is)"),
    ),
)

HEAD_CTRL = Component(
    name="head_ctrl",
    doc="head target -> smooth neck motion within limits",
    inputs=(
        InPort("head_target", HeadTarget, "geo/head_target", rate_hz=30, doc="each person's attended point"),
        InPort(
            "behaviour",
            BehaviourState,
            "attention_behaviour/behaviour",
            rate_hz=30,
            doc="which target to follow (without it, or stale: geo's latest head target)",
        ),
        InPort(
            "joint_state",
            JointState,
            "sim/joint_state",
            rate_hz=100,
            pull=True,
            doc="the measured neck, read by each control tick (a resting neck's hold ticks see a push)",
        ),
    ),
    outputs=(
        OutPort("joint_command", JointCommand, rate_hz=100),
        OutPort(
            "joint_state",
            JointState,
            doc="with --robot ros2: the neck's joints as the robot reports them on /joint_states (launch wires "
            "geo's and attention_behaviour's joint_state here when no simulator runs)",
        ),
    ),
    services=(
        Service(
            "look_at",
            "activity",
            (
                Arg("point", POINT_WORLD),
                Arg("tolerance_deg", TOLERANCE_DEG, None, doc="default: --tolerance-deg"),
                Arg("timeout_s", Float(gt=0, le=600, unit="s"), 10.0),
            ),
            r.LookAtResult,
            doc="turn to a point; done when the gaze error is below tolerance (clamped "
            "targets: when the joints reach the nearest reachable gaze); the head then holds",
            throws=(
                Throw("invalid", "a target not 3 finite numbers, beyond 100 m or too near the aim's origin"),
                Throw("invalid", "the target changed under it other than by an interrupting service"),
                Throw("invalid", "not settled within timeout_s"),
            ),
            interrupts=("look_at",),
        ),
        Service(
            "stop",
            "function",
            returns=r.HeadMode,
            doc="brake smoothly and hold the head there",
            interrupts=("look_at",),
        ),
        Service(
            "follow",
            "function",
            returns=r.HeadMode,
            doc="follow the head target attention_behaviour selects (the default mode)",
            interrupts=("look_at",),
        ),
        Service(
            "follow_latency",
            "function",
            (Arg("reset", Bool(), False),),
            r.FollowLatency,
            doc="marker frame -> GEO head target followable here (at its port, or at the switch to "
            "follow that selects it): count, median, p95 (ms)",
        ),
        attribute(
            "limits",
            Record(
                (
                    Arg("velocity_rad_s", Float(gt=0, unit="rad/s"), None),
                    Arg("acceleration_rad_s2", Float(gt=0, unit="rad/s2"), None),
                    Arg("pan_deg", Vec(names=("lo", "hi"), ge=-180, le=180, increasing=True, unit="deg"), None),
                    Arg("tilt_deg", Vec(names=("lo", "hi"), ge=-180, le=180, increasing=True, unit="deg"), None),
                )
            ),
            doc="narrow the hardware limits of the scenario (never widen them); the keys left out stay",
            returns=r.NeckLimits,
            throws=(Throw("invalid", "a limit wider than the hardware's, or a range the head is outside of"),),
        ),
    ),
    tasks=(
        Task(
            "control",
            0.01,
            doc="plan minimum-jerk motion and publish joint commands, every 20 ms while the neck moves (the plan "
            "7 ms ahead); once the move has ended, only every 0.1 s (the hold command) until an input or a "
            "service call wakes it",
        ),
    ),
    params=(
        Arg("view", Str(), "view", doc="what to centre the target in: 'view' (stereo midpoint) or a camera"),
        Arg("rr_every", Int(ge=0), 10, doc="log the joints to rerun every N control periods (0: never; 10: 10 Hz)"),
        Arg("tolerance_deg", TOLERANCE_DEG, 0.2, doc="look_at is done below this gaze error"),
        Arg(
            "follow_person",
            Str(nonempty=False),
            "",
            doc="whose head target to follow (default: the knowledge's first person)",
        ),
        Arg(
            "robot",
            OneOf(ROBOTS),
            "sim",
            doc="ros2: read /joint_states and command /<controller>/joint_trajectory (limits stay ours)",
        ),
        ROS_DOMAIN,
        ROS_JOINTS,
        ROS_CONTROLLER,
        USE_SIM_TIME,
        Arg("neck_action", Bool(), False, doc="command the neck by FollowJointTrajectory goals, not the topic"),
    ),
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
        Service(
            "ros2",
            "function",
            returns=r.RosBridgeStatus,
            doc="domain, node, data keys, liveliness tokens, and what ROS 2 sent us",
        ),
    ),
    tasks=(
        # ROS 2 users watch; the robot's own loop comes first
        Task(
            "bridge",
            None,
            triggers=("head_pose", "joint_state", "objects", "attention", "events", "stereo"),
            niceness=10,
            doc="convert to ROS 2 messages (CDR) and put them on rmw_zenoh's keys",
        ),
    ),
    params=(
        Arg("ros_domain", Int(ge=0, le=232), None, doc="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or 0)"),
        Arg("image_every", Int(ge=0), 1, doc="publish one stereo pair in N on /robot/<camera>/image_raw (0: none)"),
        USE_SIM_TIME,
    ),
)

ALL_COMPONENTS: dict[str, Component] = {
    c.name: c
    for c in (SIM, MOCAP_CLIENT, VIMAN, FACE_TRACKER, ROS4HRI_PERSONS, GEO, ATTENTION_BEHAVIOUR, HEAD_CTRL, ROS2)
}
