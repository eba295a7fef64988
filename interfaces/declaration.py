"""The vocabulary of a component's contract, after GenoM3's ``.gen`` files.

A ``Component`` lists its in and out ports (with message types and nominal rates), its services
(``attribute``: get/set with validation; ``function``: immediate; ``activity``: long-running,
interruptible) and its periodic tasks. The runtime binds a declaration to Zenoh; ``ps`` and the
docs print it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from interfaces.messages import Message


@dataclass(frozen=True)
class OutPort:
    name: str
    type: type[Message]
    rate_hz: float | None = None
    doc: str = ""


@dataclass(frozen=True)
class InPort:
    """An input, wired by default to ``default_source`` (``component/port``); re-wirable at run time."""

    name: str
    type: type[Message]
    default_source: str
    rate_hz: float | None = None
    queue: int = 1
    doc: str = ""


@dataclass(frozen=True)
class Service:
    name: str
    kind: Literal["attribute", "function", "activity"]
    args: dict[str, str] = field(default_factory=dict)
    returns: str = "null"
    doc: str = ""


@dataclass(frozen=True)
class Task:
    """A thread of execution. Periodic when ``period_s`` is set; woken by a new message on any of
    ``triggers`` when they are set; both: periodic with each cycle started by a fresh trigger
    (runtime/tasks.py); with neither, a loop of its own that runs until the component stops.

    ``niceness`` is GenoM's task priority, as a Linux niceness added to the process's (0..19): a
    task off the marker-to-head-target path raises it, so that it yields the processors."""

    name: str
    period_s: float | None
    triggers: tuple[str, ...] = ()
    doc: str = ""
    niceness: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.niceness <= 19:
            raise ValueError(f"task {self.name}: niceness {self.niceness} is outside 0..19")


@dataclass(frozen=True)
class Component:
    name: str
    doc: str
    inputs: tuple[InPort, ...] = ()
    outputs: tuple[OutPort, ...] = ()
    services: tuple[Service, ...] = ()
    tasks: tuple[Task, ...] = ()

    def input(self, name: str) -> InPort:
        return _find(self.inputs, name, self.name, "in port")

    def output(self, name: str) -> OutPort:
        return _find(self.outputs, name, self.name, "out port")

    def service(self, name: str) -> Service:
        return _find(self.services, name, self.name, "service")

    def task(self, name: str) -> Task:
        return _find(self.tasks, name, self.name, "task")

    def describe(self) -> str:
        """The contract as text, like a ``.gen`` file."""
        lines = [f"component {self.name}  # {self.doc}"]
        for p in self.inputs:
            rate = f" @{p.rate_hz:g}Hz" if p.rate_hz else ""
            lines.append(f"  in   {p.name}: {p.type.__name__}{rate}  <- {p.default_source}")
        for p in self.outputs:
            rate = f" @{p.rate_hz:g}Hz" if p.rate_hz else ""
            lines.append(f"  out  {p.name}: {p.type.__name__}{rate}")
        for s in self.services:
            args = ", ".join(f"{k}: {v}" for k, v in s.args.items())
            lines.append(f"  {s.kind:<9} {s.name}({args}) -> {s.returns}")
        for t in self.tasks:
            if t.period_s and t.triggers:
                when = f"every {t.period_s * 1000:g} ms, on a fresh " + " or ".join(t.triggers)
            elif t.period_s:
                when = f"every {t.period_s * 1000:g} ms"
            elif t.triggers:
                when = "on " + ", ".join(t.triggers)
            else:
                when = "own loop"
            nice = f", nice +{t.niceness}" if t.niceness else ""
            lines.append(f"  task {t.name} {when}{nice}")
        return "\n".join(lines)


def _find(items, name: str, component: str, what: str):
    for item in items:
        if item.name == name:
            return item
    raise KeyError(f"{component} has no {what} {name!r}")


#: Services that the runtime gives every component.
COMMON_SERVICES: tuple[Service, ...] = (
    Service("describe", "function", returns="str", doc="the component's declaration as text"),
    Service("connect_port", "function", {"port": "str", "source": "str"}, "str",
            doc="re-wire an in port to another component/port, like GenoM's connect_port"),
    Service("activity_status", "function", {"activity_id": "int"}, "dict"),
    Service("interrupt", "function", {"activity_id": "int"}, "dict"),
    Service("kill", "function", doc="stop the component cleanly"),
)
