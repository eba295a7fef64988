"""A small component for the runtime's tests: every kind of port, service and task."""

from __future__ import annotations

from interfaces.declaration import Component, InPort, OutPort, Service, Task
from interfaces.messages import JointState
from runtime.component import ComponentShell, ServiceError

ECHO = Component(
    name="echo",
    doc="echoes joint states, adds numbers, counts",
    inputs=(InPort("ping", JointState, "driver/ping", queue=256),),
    outputs=(OutPort("pong", JointState), OutPort("tick", JointState, rate_hz=100)),
    services=(
        Service("gain", "attribute", {"value": "float > 0"}, "float"),
        Service("add", "function", {"a": "float", "b": "float"}, "float"),
        Service("count", "activity", {"n": "int", "step_s": "float"}, "int"),
    ),
    tasks=(Task("echo", None, triggers=("ping",)), Task("tick", 0.01)),
)


class Echo(ComponentShell):
    declaration = ECHO

    @classmethod
    def add_arguments(cls, parser) -> None:
        parser.add_argument("--fail-setup", default=None, help="raise this at set-up (a crash loop)")

    def setup(self) -> None:
        if self.args.fail_setup:
            raise RuntimeError(self.args.fail_setup)
        self.gain = 1.0

    def task_echo(self) -> None:
        for msg in self.drain("ping"):
            self.publish("pong", JointState(stamp_ns=msg.stamp_ns, names=msg.names,
                                            position_rad=[self.gain * x for x in msg.position_rad],
                                            velocity_rad_s=msg.velocity_rad_s))

    def task_tick(self) -> None:
        self.publish("tick", JointState(names=[], position_rad=[], velocity_rad_s=[]))

    def srv_gain(self, value=None):
        if value is not None:
            if not isinstance(value, int | float) or value <= 0:
                raise ServiceError(f"gain must be a positive number, got {value!r}")
            self.gain = float(value)
        return self.gain

    def srv_add(self, a: float, b: float) -> float:
        return a + b

    def act_count(self, activity, n: int, step_s: float = 0.01) -> int:
        i = 0
        while i < n and not activity.interrupted.is_set():
            i += 1
            activity.progress = f"{i}/{n}"
            activity.interrupted.wait(step_s)
        return i
