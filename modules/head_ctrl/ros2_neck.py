"""head_ctrl's neck on a ROS 2 robot (``--robot ros2``): ``/joint_states`` in, ros2_control's
``/<controller>/joint_trajectory`` out.

Each control tick's set-point (already within our limits: the controller plans inside them)
goes out as a one-point ``trajectory_msgs/JointTrajectory`` (positions, velocities, reached one
control period after arrival). ``/joint_states`` is read for the neck's two joints (the robot's
names from ``--ros-joints``); a JointState without them, with a NaN, or a sample of another type
or type hash is rejected on the ``joint_state`` in port with its reason and measures nothing.
With ``neck_action`` each set-point is a ``control_msgs/FollowJointTrajectory`` goal instead
(runtime/ros2_action.py); a refused goal or feedback with a NaN is counted the same way.
With ``use_sim_time`` the joint states' stamps are the robot's ``/clock`` time, mapped to ours.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import msgspec
from shared_attention.interfaces.messages import JointCommand, JointState
from shared_attention.runtime import ros2_codec as codec
from shared_attention.runtime.ros2_wire import RosNode

NODE = "head_ctrl"


class RosNeck:
    """``reject(kind, detail)`` counts a bad joint state; ``on_state(js)`` sees each good one."""

    def __init__(
        self,
        session,
        domain_id: int,
        now_ns: Callable[[], int],
        reject: Callable[[str, str], None],
        on_state: Callable[[JointState], None],
        controller: str = codec.CONTROLLER,
        ros_joints: tuple[str, str] = ("pan", "tilt"),
        period_s: float = 0.01,
        use_sim_time: bool = False,
        neck_action: bool = False,
    ):
        self.reject, self.on_state, self.ros_joints, self.period_s = reject, on_state, ros_joints, period_s
        self._lock = threading.Lock()
        self._latest: JointState | None = None
        self.node = RosNode(
            session, domain_id, NODE, now_ns, use_sim_time=use_sim_time, reject=lambda k, d: reject(f"ros2_{k}", d)
        )
        self.trajectory_topic = codec.trajectory_topic(controller)
        self.trajectory = None if neck_action else self.node.publisher(self.trajectory_topic, codec.TRAJECTORY)
        self.action = None
        if neck_action:  # each set-point a FollowJointTrajectory goal instead
            from shared_attention.runtime import ros2_action

            self.action = ros2_action.ActionClient(
                self.node,
                ros2_action.action_name(controller),
                ros_joints,
                lambda k, d: reject(f"ros2_{k}", d),
                period_s,
            )
            self.trajectory_topic = ros2_action.action_name(controller)
        self.node.subscribe(
            codec.JOINT_STATES, codec.JOINT_STATE, self._on_joint_state, lambda k, d: reject(f"ros2_{k}", d)
        )

    def _on_joint_state(self, msg, _source_ns: int) -> None:
        try:
            js = codec.joint_state_from_ros(msg, self.ros_joints)
        except ValueError as e:
            self.reject("ros2_joint_state", f"{codec.JOINT_STATES}: {e}")
            return
        js = msgspec.structs.replace(js, stamp_ns=self.node.clock.to_local(js.stamp_ns))
        with self._lock:
            self._latest = js
        self.on_state(js)

    def latest(self) -> JointState | None:
        with self._lock:
            return self._latest

    def command(self, cmd: JointCommand) -> None:
        if self.action is not None:
            self.action.send(cmd)
        else:
            self.trajectory.put(codec.trajectory_to_ros(cmd, self.ros_joints, self.period_s))

    def close(self) -> None:
        if self.action is not None:
            try:
                self.action.cancel_all()  # the robot holds, as when a node's action client goes
            except Exception:  # a session already closing: nothing left to cancel through
                pass
        self.node.close()
