"""The echo component: republishes what it gets, answers services; every kind of port, service
and task, for the runtime benchmark (bench/runtime.py) and the runtime's tests.

It runs as its own process (``Launch`` with the spec ``bench.echo:Echo``), so that what it
measures or proves goes through our ports, services and tasks between processes, as the
components use them. Its inputs listen to a component named ``driver`` (``SENDER``): the bench or
the test that drives it.
"""

from __future__ import annotations

from shared_attention.interfaces.declaration import (
    Arg,
    Component,
    Float,
    InPort,
    Int,
    OutPort,
    Service,
    Str,
    Task,
    Throw,
    attribute,
)
from shared_attention.interfaces.messages import JointState, StereoImages
from shared_attention.runtime.component import ComponentShell, ServiceError

#: The component name the driver publishes under; the echo's in ports listen to it.
SENDER = "driver"

ECHO = Component(
    name="echo",
    doc="echoes joint states and images, adds numbers, counts, answers with its argument",
    # rates above what the runtime benchmark bursts (about 30 000 small messages a second): the
    # in ports' admission (4x the declared rate) would otherwise drop a burst past 250 a second,
    # and the bench's window would wait a second for each lost echo
    inputs=(
        InPort("ping", JointState, f"{SENDER}/ping", queue=8192, rate_hz=25_000),
        InPort("images", StereoImages, f"{SENDER}/images", queue=2048, rate_hz=2_500),
    ),
    outputs=(
        OutPort("pong", JointState),
        OutPort("images_echo", StereoImages),
        OutPort("tick", JointState, rate_hz=100),
    ),
    services=(
        attribute("gain", Float(gt=0)),
        Service("add", "function", (Arg("a", Float()), Arg("b", Float())), float),
        Service(
            "echo", "function", (Arg("blob", Str(max_len=1 << 30, nonempty=False)),), str, doc="returns its argument"
        ),
        Service(
            "count",
            "activity",
            (
                Arg("n", Int(ge=0)),
                Arg("step_s", Float(gt=0, le=1, unit="s"), 0.01),
                Arg("fail_at", Int(ge=1), None, doc="fail when the count gets there"),
            ),
            int,
            throws=(Throw("failed", "the count reached fail_at"),),
        ),
    ),
    tasks=(Task("echo", None, triggers=("ping",)), Task("echo_images", None, triggers=("images",)), Task("tick", 0.01)),
    params=(Arg("fail_setup", Str(), None, doc="raise this at set-up (a crash loop, for the launcher's tests)"),),
)


class Echo(ComponentShell):
    declaration = ECHO

    def setup(self) -> None:
        if self.args.fail_setup:
            raise RuntimeError(self.args.fail_setup)
        self.gain = 1.0

    def task_echo(self) -> None:
        for msg in self.drain("ping"):
            position = msg.position_rad if self.gain == 1.0 else [self.gain * x for x in msg.position_rad]
            self.publish(
                "pong",
                JointState(
                    stamp_ns=msg.stamp_ns, names=msg.names, position_rad=position, velocity_rad_s=msg.velocity_rad_s
                ),
            )

    def task_echo_images(self) -> None:
        for msg in self.drain("images"):
            self.publish(
                "images_echo",
                StereoImages(
                    stamp_ns=msg.stamp_ns,
                    left=msg.left,
                    right=msg.right,
                    left_info=msg.left_info,
                    right_info=msg.right_info,
                ),
            )

    def task_tick(self) -> None:
        self.publish("tick", JointState(names=[], position_rad=[], velocity_rad_s=[]))

    def srv_gain(self, value: float | None):
        if value is not None:
            self.gain = value
        return self.gain

    def srv_add(self, a: float, b: float) -> float:
        return a + b

    def srv_echo(self, blob: str) -> str:
        return blob

    def act_count(self, activity, n: int, step_s: float, fail_at: int | None) -> int:
        i = 0
        while i < n and not activity.interrupted.is_set():
            i += 1
            if i == fail_at:
                raise ServiceError(f"count reached {i}, where it was told to fail", "failed")
            activity.progress = f"{i}/{n}"
            activity.interrupted.wait(step_s)
        return i
