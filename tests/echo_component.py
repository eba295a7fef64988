"""A small component for the runtime's tests: every kind of port, service and task."""

from __future__ import annotations

from interfaces.declaration import Arg, Component, Float, InPort, Int, OutPort, Service, Task, attribute
from interfaces.messages import JointState
from runtime.component import ComponentShell, ServiceError

ECHO = Component(
    name="echo",
    doc="echoes joint states, adds numbers, counts",
    inputs=(InPort("ping", JointState, "driver/ping", queue=256),),
    outputs=(OutPort("pong", JointState), OutPort("tick", JointState, rate_hz=100)),
    services=(
        attribute("gain", Float(gt=0)),
        Service("add", "function", (Arg("a", Float()), Arg("b", Float())), "float"),
        Service("count", "activity", (Arg("n", Int(ge=0)), Arg("step_s", Float(gt=0, le=1, unit="s"), 0.01),
                                      Arg("fail_at", Int(ge=1), None, doc="fail when the count gets there")),
                "int"),
    ),
    tasks=(Task("echo", None, triggers=("ping",)), Task("tick", 0.01)),
)


class Echo(ComponentShell):
    declaration = ECHO

    def setup(self) -> None:
        self.gain = 1.0

    def task_echo(self) -> None:
        for msg in self.drain("ping"):
            self.publish("pong", JointState(stamp_ns=msg.stamp_ns, names=msg.names,
                                            position_rad=[self.gain * x for x in msg.position_rad],
                                            velocity_rad_s=msg.velocity_rad_s))

    def task_tick(self) -> None:
        self.publish("tick", JointState(names=[], position_rad=[], velocity_rad_s=[]))

    def srv_gain(self, value: float | None):
        if value is not None:
            self.gain = value
        return self.gain

    def srv_add(self, a: float, b: float) -> float:
        return a + b

    def act_count(self, activity, n: int, step_s: float, fail_at: int | None) -> int:
        i = 0
        while i < n and not activity.interrupted.is_set():
            i += 1
            if i == fail_at:
                raise ServiceError(f"count reached {i}, where it was told to fail", "failed")
            activity.progress = f"{i}/{n}"
            activity.interrupted.wait(step_s)
        return i


class EchoWithoutCount(Echo):
    """Echo whose code lacks the declared ``count`` activity: ``serve()`` must refuse to start."""

    act_count = None
