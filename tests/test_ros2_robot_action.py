"""control_msgs/FollowJointTrajectory for the neck (runtime/ros2_action.py): the action's keys and
types, a goal's life on the robot, and head_ctrl's client against the simulated robot's server on
the in-process stand-in session (queries answered by queryables), rejects counted."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shared_attention.interfaces.messages import JointCommand, JointState
from shared_attention.modules.head_ctrl.ros2_neck import RosNeck
from shared_attention.runtime import ros2_action as act
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime import ros2_wire as wire
from shared_attention.scene.scenario import load_knowledge
from shared_attention.sim.ros2_robot import Ros2Robot
from test_ros2_robot import FakeSession, _Bytes, _Sample, fnmatchcase


class _Query:
    def __init__(self, key: str, payload: bytes, attachment: bytes | None, on_reply):
        self.key_expr, self.payload = key, _Bytes(payload)
        self.attachment = None if attachment is None else _Bytes(attachment)
        self._on_reply = on_reply

    def reply(self, key, payload: bytes, attachment: bytes | None = None) -> None:
        self._on_reply(type("Reply", (), {"ok": _Sample(key, payload, attachment), "err": None})())


class ActionSession(FakeSession):
    """The stand-in session with queryables: a get reaches the queryable of its key at once."""

    def __init__(self):
        super().__init__()
        self.queryables: dict[str, object] = {}

    def declare_queryable(self, key: str, handler):
        self.queryables[key] = handler
        return type("Q", (), {"undeclare": lambda _self: self.queryables.pop(key, None)})()

    def get(self, key: str, handler, payload: bytes = b"", attachment: bytes | None = None, timeout=None):
        for pattern, serve in list(self.queryables.items()):
            if fnmatchcase(key, pattern):
                serve(_Query(key, payload, attachment, handler))


def cmd(pan: float, tilt: float = 0.0) -> JointCommand:
    return JointCommand(stamp_ns=0, names=["pan", "tilt"], position_rad=[pan, tilt], velocity_rad_s=[0.0, 0.0])


def js(stamp_ns: int, pan: float, tilt: float = 0.0) -> JointState:
    return JointState(stamp_ns=stamp_ns, names=["pan", "tilt"], position_rad=[pan, tilt], velocity_rad_s=[0.0, 0.0])


@pytest.fixture()
def pair(monkeypatch):
    import zenoh.ext  # the latched publishers (/tf_static, status) as plain ones on the stand-in

    monkeypatch.setattr(zenoh.ext, "declare_advanced_publisher", lambda s, key, **_kw: s.declare_publisher(key))
    s, clock, robot_rejects, neck_rejects = ActionSession(), [1_000_000_000], [], []
    robot = Ros2Robot(
        s,
        0,
        load_knowledge("face_to_face"),
        lambda: clock[0],
        lambda k, d: robot_rejects.append((k, d)),
        neck_action=True,
    )
    neck = RosNeck(s, 0, lambda: clock[0], lambda k, d: neck_rejects.append((k, d)), lambda _js: None, neck_action=True)
    return s, clock, robot, neck, robot_rejects, neck_rejects


def test_the_actions_keys_and_type_hashes_are_rmw_zenohs():
    act.register_types()
    key = wire.topic_key(0, act.part(act.action_name("head_controller"), "send_goal"), act.SEND_GOAL)
    assert key.startswith(
        "0/head_controller/follow_joint_trajectory/_action/send_goal/"
        "control_msgs::action::dds_::FollowJointTrajectory_SendGoal_/RIHS01_"
    )
    hashes = {t: wire.type_hash(t) for t in (act.SEND_GOAL, act.GET_RESULT, act.CANCEL_GOAL, act.FEEDBACK)}
    assert len(set(hashes.values())) == 4 and all(len(h) == len("RIHS01_") + 64 for h in hashes.values())
    fields = [n for n, _ in wire.typestore().fielddefs[act.SEND_GOAL][1]]
    assert fields == ["request_message", "response_message", "event_message"]  # a service as rosidl describes it


#: what a Jazzy rmw_zenoh declares for example_interfaces/action/Fibonacci (its keys' RIHS01 hashes)
FIBONACCI = {
    "SendGoal": "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557",
    "GetResult": "RIHS01_1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57",
    "FeedbackMessage": "RIHS01_c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2",
}
CANCEL_GOAL_HASH = "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"
STATUS_HASH = "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e"


def test_service_and_action_hashes_are_rosidls_checked_on_fibonacci():
    act.register_types()
    fib = "example_interfaces/action/Fibonacci"
    act.register(act.action_defs(fib, "int32 order", "int32[] sequence", "int32[] sequence"))
    assert {n: wire.type_hash(f"{fib}_{n}") for n in FIBONACCI} == FIBONACCI
    assert wire.type_hash(act.CANCEL_GOAL) == CANCEL_GOAL_HASH and wire.type_hash(act.STATUS) == STATUS_HASH


def test_a_goal_succeeds_at_its_end_within_tolerance_and_a_new_one_preempts_it():
    t = act.GoalTracker(tolerance_rad=0.02, time_tolerance_s=1.0)
    traj = codec.Trajectory(("pan", "tilt"), 0, (codec.Waypoint(0.5, (0.3, 0.0), (0.0, 0.0)),))
    first = t.accept(b"a" * 16, traj, 0)
    assert t.step(400_000_000, [0.3, 0.0]) is None  # before the trajectory's end
    second = t.accept(b"b" * 16, traj, 100_000_000)
    assert first.status == act.CANCELED and "preempted" in first.error_string
    assert t.step(700_000_000, [0.2, 0.0]) is None  # ended, not there yet, within the time tolerance
    assert t.step(800_000_000, [0.295, 0.0]) is second and second.status == act.SUCCEEDED
    third = t.accept(b"c" * 16, traj, 0)
    assert t.step(1_600_000_000, [0.0, 0.0]) is third and third.status == act.ABORTED
    assert third.error_code == act.GOAL_TOLERANCE_VIOLATED
    assert t.cancel(b"c" * 16) == (act.CANCEL_TERMINATED, []) and t.cancel(b"z" * 16)[0] == act.CANCEL_UNKNOWN_GOAL
    t.accept(b"d" * 16, traj, 0)
    code, goals = t.cancel(bytes(16))  # the zero id: every goal
    assert code == act.CANCEL_NONE and [g.goal_id for g in goals] == [b"d" * 16] and t.active is None


def test_head_ctrls_goals_move_the_robots_neck_with_feedback_and_status(pair):
    s, clock, robot, neck, robot_rejects, neck_rejects = pair
    assert neck.trajectory is None  # the action instead of the topic
    neck.command(cmd(0.4))
    assert robot.follower.received == 1 and neck.action.counts["accepted"] == 1
    clock[0] += 10_000_000
    due = robot.due(clock[0])
    assert due.position_rad == [0.4, 0.0]
    robot.publish_joints(js(clock[0], 0.1))
    fb = neck.action.latest_feedback
    assert fb.goal_id == neck.action.goal_id and fb.actual_rad == (0.1, 0.0)
    assert fb.error_rad == pytest.approx((0.3, 0.0))
    assert neck.action.latest_status == act.EXECUTING
    clock[0] += 10_000_000
    robot.publish_joints(js(clock[0], 0.395))  # past the goal's end, within tolerance
    assert neck.action.latest_status == act.SUCCEEDED and robot.action.goals["succeeded"] == 1
    assert robot_rejects == [] and neck_rejects == []


def test_get_result_of_a_finished_goal_and_a_waiting_one(pair):
    s, clock, robot, neck, *_ = pair
    goal = neck.command(cmd(0.2)) or neck.action.goal_id
    key = wire.topic_key(0, act.part(act.action_name("head_controller"), "get_result"), act.GET_RESULT)
    got = []
    req = wire.make(f"{act.GET_RESULT}_Request", goal_id=act._uuid(goal))
    payload = wire.serialize(req, f"{act.GET_RESULT}_Request")
    decode = lambda r: got.append(wire.deserialize(r.ok.payload.to_bytes(), f"{act.GET_RESULT}_Response"))  # noqa: E731
    s.get(key, decode, payload=payload, attachment=wire.encode_attachment(1, 0, bytes(16)))
    assert got == []  # running: answered when it ends
    clock[0] += 20_000_000
    robot.due(clock[0])
    robot.publish_joints(js(clock[0], 0.2))
    assert [r.status for r in got] == [act.SUCCEEDED] and got[0].result.error_code == act.SUCCESSFUL
    s.get(key, decode, payload=payload, attachment=wire.encode_attachment(2, 0, bytes(16)))
    assert [r.status for r in got] == [act.SUCCEEDED, act.SUCCEEDED]


def test_a_bad_goal_is_refused_and_nan_feedback_is_a_counted_reject(pair):
    s, clock, robot, neck, robot_rejects, neck_rejects = pair
    neck.action.ros_names = ("arm", "tilt")  # goals naming a joint the robot's neck does not have
    neck.command(cmd(0.4))
    assert robot.follower.received == 0 and robot.action.goals["refused"] == 1
    assert robot_rejects[0][0] == "action_goal" and neck_rejects[0][0] == "ros2_action_refused"
    neck.action.ros_names = ("pan", "tilt")
    msg = act.feedback_message(b"x" * 16, 1, ("pan", "tilt"), cmd(math.nan), js(1, 0.0))
    put = wire.serialize(msg, act.FEEDBACK)
    s.put(
        wire.topic_key(0, act.part(act.action_name("head_controller"), "feedback"), act.FEEDBACK),
        put,
        wire.encode_attachment(1, 0, bytes(16)),
    )
    assert neck_rejects[-1][0] == "ros2_action_feedback" and "nan" in neck_rejects[-1][1]
    assert neck.action.latest_feedback is None  # nothing kept from it


def test_cancel_holds_the_neck_where_it_is(pair):
    s, clock, robot, neck, *_ = pair
    neck.command(cmd(0.8))
    clock[0] += 5_000_000
    robot.due(clock[0])
    robot.publish_joints(js(clock[0], 0.25))
    neck.action.cancel_all()
    assert robot.action.goals["canceled"] == 1 and neck.action.latest_status == act.CANCELED
    clock[0] += 5_000_000
    assert np.allclose(robot.due(clock[0]).position_rad, [0.25, 0.0])
