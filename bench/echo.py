"""The runtime benchmark's echo component: republishes what it gets, answers with its argument.

It runs as its own process (``Launch`` with the spec ``bench.echo:BenchEcho``), so that the
benchmark measures our ports, services and tasks between processes, as the components use them.
"""

from __future__ import annotations

from interfaces.declaration import Component, InPort, OutPort, Service, Task
from interfaces.messages import JointState, StereoImages
from runtime.component import ComponentShell

#: The component name the benchmark publishes under; the echo's in ports listen to it.
SENDER = "bench_sender"

BENCH_ECHO = Component(
    name="bench_echo",
    doc="the runtime benchmark's echo: republishes what it gets, answers services with their argument",
    inputs=(InPort("ping", JointState, f"{SENDER}/ping", queue=8192),
            InPort("images", StereoImages, f"{SENDER}/images", queue=2048)),
    outputs=(OutPort("pong", JointState), OutPort("images_echo", StereoImages)),
    services=(Service("echo", "function", {"blob": "str"}, "str", doc="returns its argument"),),
    tasks=(Task("echo", None, triggers=("ping",)), Task("echo_images", None, triggers=("images",))),
)


class BenchEcho(ComponentShell):
    declaration = BENCH_ECHO

    def task_echo(self) -> None:
        for msg in self.drain("ping"):
            self.publish("pong", JointState(stamp_ns=msg.stamp_ns, names=msg.names, position_rad=msg.position_rad,
                                            velocity_rad_s=msg.velocity_rad_s))

    def task_echo_images(self) -> None:
        for msg in self.drain("images"):
            self.publish("images_echo", StereoImages(stamp_ns=msg.stamp_ns, left=msg.left, right=msg.right,
                                                     left_info=msg.left_info, right_info=msg.right_info))

    def srv_echo(self, blob: str) -> str:
        return blob
