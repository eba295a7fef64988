"""ros2_control's ``control_msgs/action/FollowJointTrajectory`` over rmw_zenoh, for the neck
(``--neck-action``): its types, the messages of each part, a goal's life, and the two shells (the
robot's server, our client).

An action is three services and two topics under its name (rclcpp's action layer; rmw_zenoh maps a
service to a queryable on the same ``<domain>/<name>/<type>/<hash>`` key as a topic, with the same
attachment on the query and on its reply, and ``SS``/``SC`` liveliness tokens):
``<name>/_action/send_goal`` (``FollowJointTrajectory_SendGoal``), ``<name>/_action/get_result``
(``FollowJointTrajectory_GetResult``), ``<name>/_action/cancel_goal`` (``action_msgs/srv/CancelGoal``),
``<name>/_action/feedback`` (``FollowJointTrajectory_FeedbackMessage``) and ``<name>/_action/status``
(``action_msgs/msg/GoalStatusArray``). The name is the JointTrajectoryController's
``/<controller>/follow_joint_trajectory``.

Types: control_msgs' Jazzy definitions (5.x) written out here; a service's type, whose RIHS01 hash
names its key, is the struct of ``request_message``, ``response_message`` and ``event_message``
(``service_msgs/ServiceEventInfo info``, the request and the response as ``[<=1]`` sequences), as
rosidl describes a service. The construction reproduces the five hashes that a Jazzy rmw_zenoh
declares for ``example_interfaces/action/Fibonacci`` (tests/test_ros2_robot_action.py); the
FollowJointTrajectory hashes are computed the same way, not compared with a ROS installation's.

Checks: a goal whose trajectory fails ``trajectory_from_ros`` is refused (``accepted: false``) and
commands nothing; feedback with a NaN or infinite value is a ``ValueError`` for the client to count.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import uuid
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from shared_attention.interfaces.messages import JointCommand, JointState
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros2_wire as wire

ACTION = "control_msgs/action/FollowJointTrajectory"
SEND_GOAL = f"{ACTION}_SendGoal"
GET_RESULT = f"{ACTION}_GetResult"
CANCEL_GOAL = "action_msgs/srv/CancelGoal"
FEEDBACK = f"{ACTION}_FeedbackMessage"
STATUS = "action_msgs/msg/GoalStatusArray"

#: action_msgs/GoalStatus
STATUS_UNKNOWN, ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = range(7)
TERMINAL = frozenset({SUCCEEDED, CANCELED, ABORTED})
#: FollowJointTrajectory_Result error codes
SUCCESSFUL, INVALID_GOAL, INVALID_JOINTS, GOAL_TOLERANCE_VIOLATED = 0, -1, -2, -5
#: CancelGoal return codes
CANCEL_NONE, CANCEL_REJECTED, CANCEL_UNKNOWN_GOAL, CANCEL_TERMINATED = 0, 1, 2, 3

#: a goal succeeds once its trajectory has ended and every joint is this close to its last point (rad)
GOAL_TOLERANCE_RAD = 0.02
#: how long after its trajectory's end a goal may take to get there before it aborts (s)
GOAL_TIME_TOLERANCE_S = 1.0
#: finished goals kept for get_result
RESULTS_KEPT = 64
#: a query's wait for its reply (s)
QUERY_TIMEOUT_S = 2.0

#: control_msgs' Jazzy (5.x) definitions: the messages, then the action's goal, result and feedback
_CONTROL_MSGS = {
    "control_msgs/msg/JointTolerance": "string name\nfloat64 position\nfloat64 velocity\nfloat64 acceleration",
    "control_msgs/msg/JointComponentTolerance": (
        "uint16 X_AXIS=1\nuint16 Y_AXIS=2\nuint16 Z_AXIS=3\nuint16 TRANSLATION=4\nuint16 ROTATION=5\n"
        "string joint_name\nuint16 component\nfloat64 position\nfloat64 velocity\nfloat64 acceleration"
    ),
}
_GOAL = (
    "trajectory_msgs/msg/JointTrajectory trajectory\n"
    "trajectory_msgs/msg/MultiDOFJointTrajectory multi_dof_trajectory\n"
    "control_msgs/msg/JointTolerance[] path_tolerance\n"
    "control_msgs/msg/JointComponentTolerance[] component_path_tolerance\n"
    "control_msgs/msg/JointTolerance[] goal_tolerance\n"
    "control_msgs/msg/JointComponentTolerance[] component_goal_tolerance\n"
    "builtin_interfaces/msg/Duration goal_time_tolerance"
)
_RESULT = (
    "int32 SUCCESSFUL=0\nint32 INVALID_GOAL=-1\nint32 INVALID_JOINTS=-2\nint32 OLD_HEADER_TIMESTAMP=-3\n"
    "int32 PATH_TOLERANCE_VIOLATED=-4\nint32 GOAL_TOLERANCE_VIOLATED=-5\nint32 error_code\nstring error_string"
)
_FEEDBACK = (
    "std_msgs/msg/Header header\nstring[] joint_names\n"
    "trajectory_msgs/msg/JointTrajectoryPoint desired\ntrajectory_msgs/msg/JointTrajectoryPoint actual\n"
    "trajectory_msgs/msg/JointTrajectoryPoint error\nstring[] multi_dof_joint_names\n"
    "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint multi_dof_desired\n"
    "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint multi_dof_actual\n"
    "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint multi_dof_error"
)
_CANCEL = {
    f"{CANCEL_GOAL}_Request": "action_msgs/msg/GoalInfo goal_info",
    f"{CANCEL_GOAL}_Response": (
        "int8 ERROR_NONE=0\nint8 ERROR_REJECTED=1\nint8 ERROR_UNKNOWN_GOAL_ID=2\nint8 ERROR_GOAL_TERMINATED=3\n"
        "int8 return_code\naction_msgs/msg/GoalInfo[] goals_canceling"
    ),
}
#: service_msgs/ServiceEventInfo as rosidl hashes it: its ``char[16] client_gid`` is uint8 in the IDL
#: (rosbags' store keeps ``char``, a different field type id, and so another hash of every service)
_EVENT_INFO = (
    "uint8 REQUEST_SENT=0\nuint8 REQUEST_RECEIVED=1\nuint8 RESPONSE_SENT=2\nuint8 RESPONSE_RECEIVED=3\n"
    "uint8 event_type\nbuiltin_interfaces/msg/Time stamp\nuint8[16] client_gid\nint64 sequence_number"
)


def service_defs(service: str, request: str, response: str) -> dict[str, str]:
    """A service's four types as rosidl describes them: ``_Request``, ``_Response``, ``_Event``
    (the info, then the request and the response as ``[<=1]`` sequences) and the service itself,
    the struct of ``request_message``, ``response_message`` and ``event_message``."""
    return {
        f"{service}_Request": request,
        f"{service}_Response": response,
        f"{service}_Event": (
            f"service_msgs/msg/ServiceEventInfo info\n{service}_Request[<=1] request\n{service}_Response[<=1] response"
        ),
        service: "\n".join(
            (
                f"{service}_Request request_message",
                f"{service}_Response response_message",
                f"{service}_Event event_message",
            )
        ),
    }


def action_defs(action: str, goal: str, result: str, feedback: str) -> dict[str, str]:
    """An action's derived types (rclcpp's action layer): goal, result, feedback, the SendGoal and
    GetResult services and the FeedbackMessage."""
    uuid_field = "unique_identifier_msgs/msg/UUID goal_id"
    return {
        f"{action}_Goal": goal,
        f"{action}_Result": result,
        f"{action}_Feedback": feedback,
        **service_defs(
            f"{action}_SendGoal",
            f"{uuid_field}\n{action}_Goal goal",
            "bool accepted\nbuiltin_interfaces/msg/Time stamp",
        ),
        **service_defs(f"{action}_GetResult", uuid_field, f"int8 status\n{action}_Result result"),
        f"{action}_FeedbackMessage": f"{uuid_field}\n{action}_Feedback feedback",
    }


_registered = threading.Lock()
_SRV, _SRV_PARSED = "/srv/", "/action/"


def _renamed(value):
    """A parsed definition with its parse-time ``/action/`` names of services put back to ``/srv/``."""
    if isinstance(value, str):
        return value.replace("action_msgs" + _SRV_PARSED, "action_msgs" + _SRV)
    if isinstance(value, tuple):
        return tuple(_renamed(v) for v in value)
    if isinstance(value, list):
        return [_renamed(v) for v in value]
    return value


def register(defs: dict[str, str]):
    """Add ``name -> .msg text`` definitions to ros2_wire's store (rosbags parses msg and action
    names only, so ``action_msgs/srv/`` names are parsed as ``action_msgs/action/`` and renamed)."""
    from rosbags.typesys import get_types_from_msg

    store = wire.typestore()
    parsed: dict = {}
    for name, text in defs.items():
        fix = "action_msgs" + _SRV, "action_msgs" + _SRV_PARSED
        parsed.update(get_types_from_msg(text.replace(*fix), name.replace(*fix)))
    store.register({_renamed(k): _renamed(v) for k, v in parsed.items() if _renamed(k) not in store.types})
    return store


def register_types():
    """FollowJointTrajectory's and CancelGoal's types in ros2_wire's store (once); the store."""
    from rosbags.typesys import get_types_from_msg

    store = wire.typestore()
    with _registered:
        if SEND_GOAL not in store.types:
            info = "service_msgs/msg/ServiceEventInfo"
            store.fielddefs[info] = get_types_from_msg(_EVENT_INFO, info)[info]
            register(_CONTROL_MSGS)
            register(service_defs(CANCEL_GOAL, *_CANCEL.values()))
            register(action_defs(ACTION, _GOAL, _RESULT, _FEEDBACK))
    return store


def action_name(controller: str) -> str:
    return f"/{controller.strip('/')}/follow_joint_trajectory"


def part(name: str, which: str) -> str:
    """``<name>/_action/<which>``: send_goal, get_result, cancel_goal, feedback, status."""
    return f"{name}/_action/{which}"


def new_goal_id() -> bytes:
    return uuid.uuid4().bytes


def _uuid(goal_id: bytes):
    return wire.make("unique_identifier_msgs/msg/UUID", uuid=np.frombuffer(goal_id, dtype=np.uint8).copy())


def _time(stamp_ns: int):
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return wire.make("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def goal_id_of(msg) -> bytes:
    return bytes(np.asarray(msg.uuid, dtype=np.uint8))


# --- the messages ----------------------------------------------------------------------------


def goal_request(cmd: JointCommand, ros_names: Sequence[str], goal_id: bytes, time_from_start_s: float):
    """A set-point as a ``SendGoal`` request: a one-point trajectory (as on the topic)."""
    register_types()
    traj = codec.trajectory_to_ros(cmd, ros_names, time_from_start_s)
    return wire.make(f"{SEND_GOAL}_Request", goal_id=_uuid(goal_id), goal=wire.make(f"{ACTION}_Goal", trajectory=traj))


def goal_from_request(msg, ros_names: Sequence[str]) -> tuple[bytes, codec.Trajectory]:
    """The goal's id and its checked trajectory; ValueError as ``trajectory_from_ros`` says."""
    return goal_id_of(msg.goal_id), codec.trajectory_from_ros(msg.goal.trajectory, ros_names)


def goal_response(accepted: bool, stamp_ns: int):
    return wire.make(f"{SEND_GOAL}_Response", accepted=bool(accepted), stamp=_time(stamp_ns))


def _point(values: Sequence[float], velocities: Sequence[float] = ()):
    return wire.make(
        "trajectory_msgs/msg/JointTrajectoryPoint",
        positions=np.asarray(values, dtype=np.float64),
        velocities=np.asarray(velocities, dtype=np.float64),
    )


def feedback_message(
    goal_id: bytes, stamp_ns: int, ros_names: Sequence[str], desired: JointCommand, actual: JointState
):
    """desired, actual and their difference for the neck's joints, as the controller reports them."""
    register_types()
    d, a = np.asarray(desired.position_rad, float), np.asarray(actual.position_rad, float)
    fb = wire.make(
        f"{ACTION}_Feedback",
        header=wire.header(stamp_ns),
        joint_names=list(ros_names),
        desired=_point(d, desired.velocity_rad_s),
        actual=_point(a, actual.velocity_rad_s),
        error=_point(d - a),
    )
    return wire.make(FEEDBACK, goal_id=_uuid(goal_id), feedback=fb)


@dataclass(frozen=True)
class Feedback:
    goal_id: bytes
    stamp_ns: int
    actual_rad: tuple[float, ...]
    error_rad: tuple[float, ...]


def feedback_from_ros(msg, ros_names: Sequence[str]) -> Feedback:
    """The neck's part of a feedback message. ValueError: other joints, or a NaN/infinite value."""
    fb = msg.feedback
    names = list(fb.joint_names)
    if sorted(names) != sorted(ros_names):
        raise ValueError(f"feedback names {names}, the neck's joints are {', '.join(ros_names)}")
    for what in ("desired", "actual", "error"):
        pt = getattr(fb, what)
        for field_name in ("positions", "velocities"):
            values = [float(v) for v in getattr(pt, field_name)]
            bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
            if bad:
                raise ValueError(f"feedback {what}.{field_name}[{bad[0]}] is {values[bad[0]]}")
    order = [names.index(n) for n in ros_names]
    actual = tuple(float(fb.actual.positions[i]) for i in order) if len(fb.actual.positions) == len(names) else ()
    error = tuple(float(fb.error.positions[i]) for i in order) if len(fb.error.positions) == len(names) else ()
    return Feedback(goal_id_of(msg.goal_id), wire.stamp_ns_of(fb.header), actual, error)


def status_array(goals: Sequence[tuple[bytes, int, int]]):
    """``GoalStatusArray`` of ``(goal_id, accepted_ns, status)``."""
    infos = [
        wire.make(
            "action_msgs/msg/GoalStatus",
            goal_info=wire.make("action_msgs/msg/GoalInfo", goal_id=_uuid(g), stamp=_time(t)),
            status=s,
        )
        for g, t, s in goals
    ]
    return wire.make(STATUS, status_list=infos)


def result_response(status: int, error_code: int = SUCCESSFUL, error_string: str = ""):
    register_types()
    result = wire.make(f"{ACTION}_Result", error_code=error_code, error_string=error_string)
    return wire.make(f"{GET_RESULT}_Response", status=status, result=result)


def cancel_request(goal_id: bytes = bytes(16), stamp_ns: int = 0):
    """Cancel one goal, or (zero id, zero stamp) every goal: CancelGoal's own convention."""
    register_types()
    info = wire.make("action_msgs/msg/GoalInfo", goal_id=_uuid(goal_id), stamp=_time(stamp_ns))
    return wire.make(f"{CANCEL_GOAL}_Request", goal_info=info)


# --- a goal's life on the robot: no I/O ------------------------------------------------------


@dataclass
class Goal:
    goal_id: bytes
    trajectory: codec.Trajectory
    accepted_ns: int
    start_ns: int
    status: int = EXECUTING
    error_code: int = SUCCESSFUL
    error_string: str = ""


class GoalTracker:
    """The robot side: one active goal (a new one preempts it, as the JointTrajectoryController
    does: the old one is canceled), its end judged against where the neck is, and the finished
    goals' results kept for get_result."""

    def __init__(self, tolerance_rad: float = GOAL_TOLERANCE_RAD, time_tolerance_s: float = GOAL_TIME_TOLERANCE_S):
        self.tolerance_rad, self.time_tolerance_s = tolerance_rad, time_tolerance_s
        self.active: Goal | None = None
        self.finished: OrderedDict[bytes, Goal] = OrderedDict()

    def accept(self, goal_id: bytes, traj: codec.Trajectory, now_ns: int) -> Goal:
        if self.active is not None:
            self._finish(self.active, CANCELED, SUCCESSFUL, "preempted by a new goal")
        self.active = Goal(goal_id, traj, now_ns, traj.start_ns or now_ns)
        return self.active

    def _finish(self, goal: Goal, status: int, code: int, why: str) -> None:
        goal.status, goal.error_code, goal.error_string = status, code, why
        self.finished[goal.goal_id] = goal
        while len(self.finished) > RESULTS_KEPT:
            self.finished.popitem(last=False)
        if self.active is goal:
            self.active = None

    def step(self, now_ns: int, position_rad: Sequence[float]) -> Goal | None:
        """Judge the active goal at ``now_ns`` with the neck at ``position_rad`` (our joint order);
        the goal if it just ended."""
        g = self.active
        if g is None:
            return None
        end_s = g.trajectory.points[-1].t_s
        elapsed_s = (now_ns - g.start_ns) * 1e-9
        if elapsed_s < end_s:
            return None
        target = dict(zip(g.trajectory.names, g.trajectory.points[-1].position_rad, strict=True))
        ours = dict(zip(("pan", "tilt"), position_rad, strict=False))
        err = max(abs(target[n] - ours[n]) for n in target)
        if err <= self.tolerance_rad:
            self._finish(g, SUCCEEDED, SUCCESSFUL, "")
        elif elapsed_s > end_s + self.time_tolerance_s:
            self._finish(
                g, ABORTED, GOAL_TOLERANCE_VIOLATED, f"{err:.3f} rad from the goal {self.time_tolerance_s} s late"
            )
        else:
            return None
        return g

    def cancel(self, goal_id: bytes) -> tuple[int, list[Goal]]:
        """CancelGoal: the active goal if it is ``goal_id`` (or every goal for the zero id)."""
        g = self.active
        if g is not None and goal_id in (g.goal_id, bytes(16)):
            self._finish(g, CANCELED, SUCCESSFUL, "canceled")
            return CANCEL_NONE, [g]
        if goal_id in self.finished:
            return CANCEL_TERMINATED, []
        return (CANCEL_UNKNOWN_GOAL if goal_id != bytes(16) else CANCEL_NONE), []

    def result(self, goal_id: bytes) -> Goal | None:
        """The finished goal of that id (None: running or unknown)."""
        return self.finished.get(goal_id)

    def statuses(self) -> list[tuple[bytes, int, int]]:
        """What ``_action/status`` lists: the active goal and the finished ones kept."""
        goals = [*self.finished.values(), *([self.active] if self.active else [])]
        return [(g.goal_id, g.accepted_ns, g.status) for g in goals[-8:]]


# --- the shells ------------------------------------------------------------------------------


def _decode(data: bytes, typename: str):
    return wire.deserialize(data, typename)


class ActionServer:
    """The robot's FollowJointTrajectory server (sim/ros2_robot.py): queryables for the three
    services, publishers for feedback and status. ``on_goal(traj)`` starts the accepted goal's
    trajectory, ``on_cancel()`` holds the neck; ``reject(kind, detail)`` counts a refused goal."""

    def __init__(
        self,
        node: wire.RosNode,
        name: str,
        ros_names: Sequence[str],
        now_ns: Callable[[], int],
        on_goal: Callable[[codec.Trajectory], None],
        on_cancel: Callable[[], None],
        reject: Callable[[str, str], None],
        robot_to_local: Callable[[int], int] = lambda ns: ns,
    ):
        register_types()
        self.node, self.name, self.ros_names, self.now_ns = node, name, tuple(ros_names), now_ns
        self.robot_to_local = robot_to_local  # a goal's header stamp is the robot's time
        self.on_goal, self.on_cancel, self.reject = on_goal, on_cancel, reject
        self.tracker = GoalTracker()
        self._lock = threading.Lock()
        self._waiting: dict[bytes, list] = {}  # get_result queries of running goals
        self.goals = {"accepted": 0, "refused": 0, "succeeded": 0, "canceled": 0, "aborted": 0}
        self.feedback = node.publisher(part(name, "feedback"), FEEDBACK)
        self.status = node.publisher(part(name, "status"), STATUS, latched=True)
        self._queryables = []
        for which, typename, handler in (
            ("send_goal", SEND_GOAL, self._send_goal),
            ("get_result", GET_RESULT, self._get_result),
            ("cancel_goal", CANCEL_GOAL, self._cancel_goal),
        ):
            service = part(name, which)
            node.entity("SS", service, typename)
            key = wire.topic_key(node.domain, service, typename)
            self._queryables.append(
                node.session.declare_queryable(key, lambda q, h=handler, t=typename: self._serve(q, h, t))
            )

    def _serve(self, query, handler, typename: str) -> None:
        try:
            att = wire.decode_attachment(query.attachment.to_bytes()) if query.attachment is not None else None
            request = _decode(query.payload.to_bytes(), f"{typename}_Request")
        except Exception as e:  # the caller's fault: counted, and no reply
            self.reject("action_request", f"{self.name}: {typename} request: {type(e).__name__}: {e}")
            return
        reply = handler(query, request, att)
        if reply is not None:
            self._reply(query, reply, typename, att)

    def _reply(self, query, response, typename: str, att) -> None:
        seq, gid = (att.sequence, att.gid) if att is not None else (0, bytes(16))
        query.reply(
            query.key_expr,
            wire.serialize(response, f"{typename}_Response"),
            attachment=wire.encode_attachment(seq, self.node.now_ns(), gid),
        )

    def _send_goal(self, _query, request, _att):
        now = self.now_ns()
        try:
            goal_id, traj = goal_from_request(request, self.ros_names)
            if traj.start_ns:
                traj = dataclasses.replace(traj, start_ns=self.robot_to_local(traj.start_ns))
        except ValueError as e:
            self.reject("action_goal", f"{part(self.name, 'send_goal')}: {e}")
            with self._lock:
                self.goals["refused"] += 1
            return goal_response(False, now)
        with self._lock:
            preempted = self.tracker.active
            self.tracker.accept(goal_id, traj, now)
            self.goals["accepted"] += 1
            if preempted is not None:
                self.goals["canceled"] += 1
        self.on_goal(traj)
        if preempted is not None:
            self._answer_waiting(preempted)
        self._put_status()
        return goal_response(True, now)

    def _get_result(self, query, request, att):
        goal_id = goal_id_of(request.goal_id)
        with self._lock:
            g = self.tracker.result(goal_id)
            if g is None and self.tracker.active is not None and self.tracker.active.goal_id == goal_id:
                self._waiting.setdefault(goal_id, []).append((query, att))  # answered when it ends
                return None
        if g is None:
            return result_response(STATUS_UNKNOWN, INVALID_GOAL, "unknown goal")
        return result_response(g.status, g.error_code, g.error_string)

    def _cancel_goal(self, _query, request, _att):
        with self._lock:
            code, goals = self.tracker.cancel(goal_id_of(request.goal_info.goal_id))
            self.goals["canceled"] += len(goals)
        if goals:
            self.on_cancel()
            for g in goals:
                self._answer_waiting(g)
            self._put_status()
        infos = [
            wire.make("action_msgs/msg/GoalInfo", goal_id=_uuid(g.goal_id), stamp=_time(g.accepted_ns)) for g in goals
        ]
        return wire.make(f"{CANCEL_GOAL}_Response", return_code=code, goals_canceling=infos)

    def _answer_waiting(self, g: Goal) -> None:
        with self._lock:
            waiting = self._waiting.pop(g.goal_id, [])
        for query, att in waiting:
            self._reply(query, result_response(g.status, g.error_code, g.error_string), GET_RESULT, att)

    def _put_status(self) -> None:
        with self._lock:
            statuses = self.tracker.statuses()
        self.status.put(status_array(statuses))

    def step(self, now_ns: int, desired: JointCommand | None, actual: JointState) -> None:
        """Each joint state (``actual`` stamped in the robot's time, ``now_ns`` ours): the active
        goal's feedback, and its end when it is reached."""
        with self._lock:
            g = self.tracker.active
            ended = self.tracker.step(now_ns, actual.position_rad)
            if ended is not None:
                self.goals["succeeded" if ended.status == SUCCEEDED else "aborted"] += 1
        if g is not None and desired is not None:
            self.feedback.put(feedback_message(g.goal_id, actual.stamp_ns, self.ros_names, desired, actual))
        if ended is not None:
            self._answer_waiting(ended)
            self._put_status()

    def close(self) -> None:
        for q in self._queryables:
            q.undeclare()


class ActionClient:
    """head_ctrl's FollowJointTrajectory client: each set-point a goal (``send``), the robot's
    feedback and status read. A refused goal, a reply that does not decode and feedback with a NaN
    are counted with ``reject(kind, detail)``; nothing is commanded from feedback."""

    def __init__(
        self,
        node: wire.RosNode,
        name: str,
        ros_names: Sequence[str],
        reject: Callable[[str, str], None],
        period_s: float = 0.01,
    ):
        register_types()
        self.node, self.name, self.ros_names, self.reject, self.period_s = (
            node,
            name,
            tuple(ros_names),
            reject,
            period_s,
        )
        self._lock = threading.Lock()
        self.sequence = 0
        self.goal_id: bytes | None = None  # the latest goal sent
        self.latest_feedback: Feedback | None = None
        self.latest_status: int = STATUS_UNKNOWN
        self.counts = {"sent": 0, "accepted": 0, "refused": 0, "feedback": 0}
        self.keys = {}
        self.gids = {}
        for which, typename in (("send_goal", SEND_GOAL), ("cancel_goal", CANCEL_GOAL)):
            service = part(name, which)
            self.gids[which] = wire.gid_for(node.entity("SC", service, typename))
            self.keys[which] = wire.topic_key(node.domain, service, typename)
        node.subscribe(part(name, "feedback"), FEEDBACK, self._on_feedback, reject)
        node.subscribe(part(name, "status"), STATUS, self._on_status, reject)

    def _call(self, which: str, typename: str, request, on_reply: Callable[[object], None]) -> None:
        with self._lock:
            self.sequence += 1
            seq = self.sequence
        att = wire.encode_attachment(seq, self.node.now_ns(), self.gids[which])

        def on_query_reply(reply) -> None:
            if reply.ok is None:
                self.reject("action_reply", f"{part(self.name, which)}: {reply.err.payload.to_string()}")
                return
            try:
                on_reply(_decode(reply.ok.payload.to_bytes(), f"{typename}_Response"))
            except Exception as e:  # the server's fault, never ours
                self.reject("action_reply", f"{part(self.name, which)}: {type(e).__name__}: {e}")

        self.node.session.get(
            self.keys[which],
            on_query_reply,
            payload=wire.serialize(request, f"{typename}_Request"),
            attachment=att,
            timeout=QUERY_TIMEOUT_S,
        )

    def send(self, cmd: JointCommand) -> bytes:
        """Send ``cmd`` as a new goal (it preempts the last); its goal id."""
        goal_id = new_goal_id()
        with self._lock:
            self.goal_id = goal_id
            self.counts["sent"] += 1

        def on_reply(resp) -> None:
            with self._lock:
                self.counts["accepted" if resp.accepted else "refused"] += 1
            if not resp.accepted:
                self.reject("action_refused", f"{part(self.name, 'send_goal')}: the robot refused the goal")

        self._call("send_goal", SEND_GOAL, goal_request(cmd, self.ros_names, goal_id, self.period_s), on_reply)
        return goal_id

    def cancel_all(self) -> None:
        self._call("cancel_goal", CANCEL_GOAL, cancel_request(), lambda _resp: None)

    def _on_feedback(self, msg, _source_ns: int) -> None:
        try:
            fb = feedback_from_ros(msg, self.ros_names)
        except ValueError as e:
            self.reject("action_feedback", f"{part(self.name, 'feedback')}: {e}")
            return
        with self._lock:
            self.latest_feedback = fb
            self.counts["feedback"] += 1

    def _on_status(self, msg, _source_ns: int) -> None:
        with self._lock:
            mine = [s for s in msg.status_list if goal_id_of(s.goal_info.goal_id) == self.goal_id]
            if mine:
                self.latest_status = int(mine[-1].status)
