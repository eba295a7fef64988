"""Watches a running system: the ground truth, GEO's attention and head targets, the neck commands.

Everything a session's progress line, its summary and the evaluation need, recorded with the
system clock's receive time. Reads ground truth, which only the evaluation may do.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

from shared_attention.interfaces.messages import (
    Attention,
    AttentionEvent,
    BehaviourState,
    GroundTruth,
    HeadPose,
    HeadTarget,
    InteractionEvent,
    JointCommand,
    JointState,
)
from shared_attention.runtime.client import Client
from shared_attention.runtime.clock import Clock


@dataclass
class Sample:
    recv_ns: int
    msg: object


@dataclass
class Recorder:
    truth: list[Sample] = field(default_factory=list)
    attention: list[Sample] = field(default_factory=list)
    events: list[Sample] = field(default_factory=list)
    interactions: list[Sample] = field(default_factory=list)
    head_targets: list[Sample] = field(default_factory=list)
    head_poses: list[Sample] = field(default_factory=list)
    joints: list[Sample] = field(default_factory=list)
    joint_commands: list[Sample] = field(default_factory=list)
    behaviour: list[Sample] = field(default_factory=list)  # attention_behaviour's switches only


def head_pose_sources(components) -> tuple[str, ...]:
    """The components among ``components`` (names) that publish the persons' heads: an out port
    ``head_pose`` of type ``HeadPose`` (mocap_client, face_tracker, or any other source of persons)."""
    from shared_attention.interfaces.components import ALL_COMPONENTS

    return tuple(
        name
        for name in components
        if name in ALL_COMPONENTS
        and any(o.name == "head_pose" and o.type is HeadPose for o in ALL_COMPONENTS[name].outputs)
    )


class Monitor:
    """``head_pose_from``: the components whose ``head_pose`` port is recorded (``head_pose_sources``
    of a launch; mocap_client by default)."""

    def __init__(
        self, client: Client, clock: Clock, joint_every: int = 5, head_pose_from: tuple[str, ...] = ("mocap_client",)
    ):
        self.clock = clock
        self.rec = Recorder()
        self._lock = threading.Lock()
        self._joint_every, self._joint_n = joint_every, 0
        subs = (
            ("sim", "ground_truth", GroundTruth, "truth"),
            ("geo", "attention", Attention, "attention"),
            ("geo", "events", AttentionEvent, "events"),
            ("geo", "interactions", InteractionEvent, "interactions"),
            ("geo", "head_target", HeadTarget, "head_targets"),
            *((src, "head_pose", HeadPose, "head_poses") for src in head_pose_from),
            ("head_ctrl", "joint_command", JointCommand, "joint_commands"),
        )
        for comp, port, typ, into in subs:  # what the components published (not what a flood injects)
            client.subscribe(comp, port, typ, lambda m, into=into: self._add(into, m), only_publisher=True)
        client.subscribe("sim", "joint_state", JointState, self._on_joint, only_publisher=True)
        client.subscribe("attention_behaviour", "behaviour", BehaviourState, self._on_behaviour, only_publisher=True)

    def _add(self, into: str, msg: object) -> None:
        s = Sample(self.clock.now_ns(), msg)
        with self._lock:
            getattr(self.rec, into).append(s)

    def _on_behaviour(self, msg: BehaviourState) -> None:
        if msg.switched:
            self._add("behaviour", msg)

    def _on_joint(self, msg: JointState) -> None:
        self._joint_n += 1
        if self._joint_n % self._joint_every == 0:
            self._add("joints", msg)

    def now_s(self) -> float:
        return self.clock.now_ns() * 1e-9

    def snapshot(self, name: str) -> list[Sample]:
        """A copy of one record, safe to read while the subscriptions append to it."""
        with self._lock:
            return list(getattr(self.rec, name))

    def take(self) -> Recorder:
        """Everything recorded so far, and a fresh record from now on (a long session scores and
        drops its records window by window, so that watching it does not grow without end)."""
        with self._lock:
            rec, self.rec = self.rec, Recorder()
        return rec

    def last(self, name: str):
        items = getattr(self.rec, name)
        return items[-1].msg if items else None

    def last_per_person(self, name: str, window: int = 64) -> dict:
        """The latest message of each person among the last ``window`` of ``name`` (by person)."""
        out: dict = {}
        for s in reversed(getattr(self.rec, name)[-window:]):
            out.setdefault(s.msg.person, s.msg)
        return out
