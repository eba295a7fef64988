"""The vocabulary of a component's contract, after GenoM3's ``.gen`` files.

A ``Component`` lists its in and out ports (with message types and nominal rates), its services
(``attribute``: get/set with validation; ``function``: immediate; ``activity``: long-running,
interruptible), its periodic tasks and its parameters (command-line options). The runtime binds a
declaration to Zenoh; ``describe`` and the module READMEs (interfaces/contract_doc.py) print it.

A service also declares, as in GenoM, what it returns (a record of interfaces/replies.py, a
message type or a plain type: ``check_return`` holds a handler's return to it), the errors it may
``throw`` (``Throw(kind, when)``) and the activities it ``interrupts`` (started, it ends them
first).

Service arguments, attribute values and parameters are typed data: ``Arg(name, type, default)``
with a type from the small set below (``Float``, ``Int``, ``Bool``, ``Str``, ``OneOf``, ``Vec``,
``ListOf``, ``Record``). ``validate_args`` checks a call against its declaration before any handler
runs: a bool is never a number, NaN and infinity are refused, unknown arguments are refused, and
an ``ArgError`` names the argument, the value and the rule broken. A bound may be a name (a
string) that the component resolves from its knowledge at start (GEO's cone is bounded by the
person's field of view, ``"fov_deg"``).
"""

from __future__ import annotations

import json
import math
import operator
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import msgspec
from shared_attention.interfaces.messages import Message
from shared_attention.interfaces.replies import ActivityReport

#: A bound: a number, a name resolved by the component at start, or none.
Bound = float | int | str | None


class ArgError(ValueError):
    """A value that breaks its declared rule: ``arg`` is the argument's path (``value.pan_deg``,
    ``point[0]``), ``reason`` what is wrong and ``wants`` the declared type."""

    def __init__(self, arg: str, value: Any, reason: str, wants: str = ""):
        self.arg, self.value, self.reason, self.wants = arg, value, reason, wants
        tail = f" (wants {wants})" if wants else ""
        super().__init__(f"{arg}={show(value)}: {reason}{tail}")


class UnresolvedBound(KeyError):
    """A named bound that the component did not resolve: a bug of the component, not of the call."""


def show(value: Any, limit: int = 80) -> str:
    """A value as a caller would have written it (JSON), cut to ``limit`` characters."""
    try:
        text = json.dumps(value, allow_nan=True)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _kind(value: Any) -> str:
    return {
        dict: "an object",
        list: "a list",
        tuple: "a list",
        str: "a string",
        type(None): "null",
        bool: "a bool",
        int: "an integer",
        float: "a number",
    }.get(type(value), type(value).__name__)


def _g(x: float | int | str) -> str:
    return x if isinstance(x, str) else f"{x:g}"


# --- value types ------------------------------------------------------------------------------

_COMPARE = (
    ("gt", operator.le, "at or below"),
    ("ge", operator.lt, "below"),
    ("lt", operator.ge, "at or above"),
    ("le", operator.gt, "above"),
)


@dataclass(frozen=True)
class _Number:
    """A finite number with optional bounds: ``gt``/``ge`` below, ``lt``/``le`` above; ``unit`` is
    for the reader."""

    gt: Bound = None
    ge: Bound = None
    lt: Bound = None
    le: Bound = None
    unit: str = ""
    _name = "number"

    def __str__(self) -> str:
        lo = f"({_g(self.gt)}" if self.gt is not None else f"[{_g(self.ge)}" if self.ge is not None else None
        hi = f"{_g(self.lt)})" if self.lt is not None else f"{_g(self.le)}]" if self.le is not None else None
        if lo and hi:
            rng = f" in {lo}, {hi}"
        elif lo:
            rng = f" {'>' if lo[0] == '(' else '>='} {lo[1:]}"
        elif hi:
            rng = f" {'<' if hi[-1] == ')' else '<='} {hi[:-1]}"
        else:
            rng = ""
        return f"{self._name}{rng}{' ' + self.unit if self.unit else ''}"

    def named_bounds(self) -> set[str]:
        return {b for b in (self.gt, self.ge, self.lt, self.le) if isinstance(b, str)}

    def _finite(self, value: Any, path: str) -> float | int:
        if isinstance(value, bool):
            raise ArgError(path, value, "is a bool, not a number", str(self))
        if not isinstance(value, int | float):
            raise ArgError(path, value, f"is {_kind(value)}, not a number", str(self))
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer beyond any float
            raise ArgError(path, value, "is too large", str(self)) from None
        if not finite:
            raise ArgError(path, value, "is not finite", str(self))
        return value

    def _in_range(self, x: float, path: str, bounds: Mapping[str, float], value: Any = None) -> None:
        for attr, breaks, word in _COMPARE:
            b = getattr(self, attr)
            if b is None:
                continue
            if isinstance(b, str):
                if b not in bounds:
                    raise UnresolvedBound(b)
                lim, named = bounds[b], f"{b} = {_g(bounds[b])}"
            else:
                lim, named = b, _g(b)
            if breaks(x, lim):
                raise ArgError(path, x if value is None else value, f"is {word} {named}", str(self))


@dataclass(frozen=True)
class Float(_Number):
    """A finite float (an integer is taken as one; a bool never)."""

    _name = "float"

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> float:
        x = float(self._finite(value, path))
        self._in_range(x, path, bounds, value)
        return x

    def parse(self, text: str) -> float:
        return float(text)


@dataclass(frozen=True)
class Int(_Number):
    """An integer (a float with a fraction, or a bool, is refused)."""

    _name = "int"

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> int:
        x = self._finite(value, path)
        if isinstance(x, float):
            raise ArgError(path, value, "is not an integer", str(self))
        self._in_range(x, path, bounds)
        return int(x)

    def parse(self, text: str) -> int:
        return int(text)


@dataclass(frozen=True)
class Bool:
    """``true`` or ``false``, never 0 or 1."""

    def __str__(self) -> str:
        return "bool"

    def named_bounds(self) -> set[str]:
        return set()

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> bool:
        if not isinstance(value, bool):
            raise ArgError(path, value, f"is {_kind(value)}, not true or false", str(self))
        return value

    def parse(self, text: str) -> bool:
        low = text.strip().lower()
        if low not in ("true", "false"):
            raise ValueError(f"{text!r} is not true or false")
        return low == "true"


@dataclass(frozen=True)
class Str:
    """A string of at most ``max_len`` characters; ``nonempty`` refuses ''."""

    max_len: int = 200
    nonempty: bool = True

    def __str__(self) -> str:
        return "str"

    def named_bounds(self) -> set[str]:
        return set()

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> str:
        if not isinstance(value, str):
            raise ArgError(path, value, f"is {_kind(value)}, not a string", str(self))
        if self.nonempty and not value:
            raise ArgError(path, value, "is empty", str(self))
        if len(value) > self.max_len:
            raise ArgError(path, value, f"is longer than {self.max_len} characters", str(self))
        return value

    def parse(self, text: str) -> str:
        return text


@dataclass(frozen=True)
class OneOf:
    """One of a fixed set of strings."""

    choices: tuple[str, ...]

    def __str__(self) -> str:
        return "|".join(self.choices)

    def named_bounds(self) -> set[str]:
        return set()

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> str:
        if not isinstance(value, str) or value not in self.choices:
            raise ArgError(path, value, "is not one of the choices", "one of " + ", ".join(self.choices))
        return value

    def parse(self, text: str) -> str:
        return text


@dataclass(frozen=True)
class Vec(_Number):
    """A fixed-length vector of finite floats, e.g. ``[x, y, z]``; each element within the bounds;
    ``increasing`` for a ``[lo, hi]`` pair. The handler gets a tuple of floats."""

    names: tuple[str, ...] = ("x", "y", "z")
    increasing: bool = False

    def __str__(self) -> str:
        each = str(Float(self.gt, self.ge, self.lt, self.le))
        rng = "" if each == "float" else f", each {each[len('float ') :]}"
        inc = f", {' < '.join(self.names)}" if self.increasing else ""
        return f"[{', '.join(self.names)}]{' ' + self.unit if self.unit else ''}{rng}{inc}"

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> tuple[float, ...]:
        n = len(self.names)
        if not isinstance(value, list | tuple):
            raise ArgError(path, value, f"is {_kind(value)}, not a list of {n} numbers", str(self))
        if len(value) != n:
            raise ArgError(path, value, f"has {len(value)} elements, not {n}", str(self))
        out = []
        for i, x in enumerate(value):
            try:
                x = float(self._finite(x, path))
                self._in_range(x, path, bounds)
            except ArgError as e:
                raise ArgError(path, value, f"element {i} ({self.names[i]}) {e.reason}", str(self)) from None
            out.append(x)
        if self.increasing and any(a >= b for a, b in zip(out, out[1:], strict=False)):
            raise ArgError(path, value, "is not increasing", str(self))
        return tuple(out)

    def parse(self, text: str) -> float:  # one element: argparse reads the vector with nargs
        return float(text)


@dataclass(frozen=True)
class ListOf:
    """A list of values of one type (at most ``max_len``); the handler gets a tuple."""

    item: Any
    max_len: int = 1000

    def __str__(self) -> str:
        return f"[{self.item}, ...]"

    def named_bounds(self) -> set[str]:
        return self.item.named_bounds()

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> tuple:
        if not isinstance(value, list | tuple):
            raise ArgError(path, value, f"is {_kind(value)}, not a list", str(self))
        if len(value) > self.max_len:
            raise ArgError(path, value, f"has more than {self.max_len} elements", str(self))
        return tuple(self.item.check(x, f"{path}[{i}]", bounds) for i, x in enumerate(value))


@dataclass(frozen=True)
class Record:
    """An object with known keys, each an ``Arg``; unknown keys are refused, absent optional keys
    are filled with their default when it is not None and left out otherwise."""

    fields: tuple[Arg, ...]

    def __str__(self) -> str:
        return "{" + ", ".join(f"{f.name}{'?' if f.optional else ''}: {f.type}" for f in self.fields) + "}"

    def named_bounds(self) -> set[str]:
        return set().union(*(f.type.named_bounds() for f in self.fields))

    def check(self, value: Any, path: str, bounds: Mapping[str, float]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise ArgError(path, value, f"is {_kind(value)}, not an object", str(self))
        return _check_fields(self.fields, value, path + ".", bounds, fill_none=False)


#: No default: the argument is required.
REQUIRED: Any = type("Required", (), {"__repr__": lambda self: "REQUIRED"})()


@dataclass(frozen=True)
class Arg:
    """A service argument, an attribute's value, a record's field or a component parameter.
    ``default=None`` makes it optional with no value (the handler gets None)."""

    name: str
    type: Any
    default: Any = REQUIRED
    doc: str = ""

    def __post_init__(self) -> None:
        if self.default is not REQUIRED and self.default is not None and not self.type.named_bounds():
            self.type.check(self.default, self.name, {})  # a declared default obeys its own rule

    @property
    def optional(self) -> bool:
        return self.default is not REQUIRED

    def __str__(self) -> str:
        if self.default is REQUIRED:
            dflt = ""
        elif self.default is None:
            dflt = " (optional)"
        else:
            dflt = f" = {show(list(self.default) if isinstance(self.default, tuple) else self.default)}"
        return f"{self.name}: {self.type}{dflt}"


def _check_fields(
    fields: tuple[Arg, ...], values: Mapping[str, Any], prefix: str, bounds: Mapping[str, float], fill_none: bool
) -> dict[str, Any]:
    known = {f.name: f for f in fields}
    for k in values:
        if k not in known:
            takes = ", ".join(known) or "nothing"
            raise ArgError(f"{prefix}{k}", values[k], f"unknown argument (takes {takes})")
    out: dict[str, Any] = {}
    for f in fields:
        v = values.get(f.name)
        if v is None:
            if not f.optional:
                raise ArgError(f"{prefix}{f.name}", None, "is required", str(f.type))
            if f.default is not None or fill_none:
                out[f.name] = f.default
            continue
        out[f.name] = f.type.check(v, f"{prefix}{f.name}", bounds)
    return out


def validate_args(
    service: Service, values: Mapping[str, Any], bounds: Mapping[str, float] | None = None
) -> dict[str, Any]:
    """The clean arguments of a call (every declared one, defaults filled, None where optional and
    absent), or ``ArgError``. ``bounds`` resolves named bounds (``UnresolvedBound`` when one is
    missing)."""
    return _check_fields(service.args, values, "", bounds or {}, fill_none=True)


def check_value(arg: Arg, value: Any, bounds: Mapping[str, float] | None = None) -> Any:
    """One value (a parameter's) against its declaration; None gives the default when optional."""
    if value is None:
        if not arg.optional:
            raise ArgError(arg.name, None, "is required", str(arg.type))
        return arg.default
    return arg.type.check(value, arg.name, bounds or {})


# --- the contract -----------------------------------------------------------------------------


@dataclass(frozen=True)
class OutPort:
    name: str
    type: type[Message]
    rate_hz: float | None = None
    doc: str = ""


@dataclass(frozen=True)
class InPort:
    """An input, wired by default to ``default_source`` (``component/port``); re-wirable at run time.

    ``pull``: the port costs nothing until the component reads it (``latest``, ``drain``): its
    samples wait in Zenoh and are checked when read, in the reader's thread (runtime/ports.py). For
    ports that only a task reads; a pull port triggers no task and has no ``on_<port>`` handler."""

    name: str
    type: type[Message]
    default_source: str
    rate_hz: float | None = None
    queue: int = 1
    doc: str = ""
    pull: bool = False


#: The kinds of a service's error reply: the call is wrong (``invalid``), something it needs is not
#: there now (``unavailable``), or it was tried and did not succeed (``failed``).
ERROR_KINDS = ("invalid", "unavailable", "failed")


@dataclass(frozen=True)
class Throw:
    """An error a service's handler may raise, like GenoM's ``throw``: its kind and when."""

    kind: Literal["invalid", "unavailable", "failed"]
    when: str

    def __post_init__(self) -> None:
        if self.kind not in ERROR_KINDS:
            raise ValueError(f"throw {self.when!r}: unknown kind {self.kind!r} (kinds: {', '.join(ERROR_KINDS)})")

    def __str__(self) -> str:
        return f"{self.kind} ({self.when})"


class ReturnError(ValueError):
    """A handler's return that is not its service's declared type: a bug of the component."""


@dataclass(frozen=True)
class Service:
    """A service: its typed arguments, what it returns (for an activity: its result, read with
    ``activity_status``; the call itself answers ``ActivityStarted``), the errors its handler may
    raise and the activities of its component that it interrupts. An attribute's arguments are all
    optional: a call with none reads it."""

    name: str
    kind: Literal["attribute", "function", "activity"]
    args: tuple[Arg, ...] = ()
    returns: Any = None
    doc: str = ""
    throws: tuple[Throw, ...] = ()
    interrupts: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("attribute", "function", "activity"):
            raise ValueError(f"service {self.name}: unknown kind {self.kind!r}")
        if not all(isinstance(a, Arg) for a in self.args):
            raise TypeError(f"service {self.name}: args must be Arg(...) declarations")
        if self.kind == "attribute" and any(not a.optional for a in self.args):
            raise ValueError(f"attribute {self.name}: every argument must be optional (none given reads it)")
        if isinstance(self.returns, str):
            raise TypeError(f"service {self.name}: returns must be a type (a record of interfaces/replies.py)")
        if not all(isinstance(t, Throw) for t in self.throws):
            raise TypeError(f"service {self.name}: throws must be Throw(...) declarations")
        if isinstance(self.interrupts, str):
            raise TypeError(f"service {self.name}: interrupts must be a tuple of activity names")

    def named_bounds(self) -> set[str]:
        return set().union(*(a.type.named_bounds() for a in self.args))

    def throw_kinds(self) -> set[str]:
        """The error kinds the handler may raise (argument errors, ``invalid``, are the runtime's)."""
        return {t.kind for t in self.throws}


def type_text(tp: Any) -> str:
    """A return type as the contract prints it: a record by its name, ``[T, ...]``, ``T?``."""
    if tp is None or tp is type(None):
        return "null"
    if tp is Any:
        return "any"
    origin, targs = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        rest = [a for a in targs if a is not type(None)]
        inner = " | ".join(type_text(a) for a in rest)
        return f"{inner}?" if len(rest) < len(targs) else inner
    if origin in (list, tuple) and targs:
        return f"[{type_text(targs[0])}, ...]"
    if origin is dict and targs:
        return f"{{{type_text(targs[0])}: {type_text(targs[1])}}}"
    return getattr(tp, "__name__", str(tp))


def records_of(tp: Any) -> list[type[msgspec.Struct]]:
    """The records a return type names, itself first, then those of its fields (each once)."""
    out: list[type[msgspec.Struct]] = []

    def walk(t: Any) -> None:
        if isinstance(t, type) and issubclass(t, msgspec.Struct):
            if t in out or issubclass(t, Message):
                return
            out.append(t)
            for f in msgspec.structs.fields(t):
                walk(f.type)
            return
        for a in typing.get_args(t):
            walk(a)

    walk(tp)
    return out


def record_text(cls: type[msgspec.Struct]) -> str:
    """``Name {key: type, key?: type}``: ``?`` marks a key that may be absent."""
    fields = [f"{f.encode_name}{'' if f.required else '?'}: {type_text(f.type)}" for f in msgspec.structs.fields(cls)]
    return f"{cls.__name__} {{{', '.join(fields)}}}"


def check_return(service: Service, value: Any, returns: Any = ...) -> Any:
    """``value`` (JSON values: what the reply carries) as ``service.returns`` (or ``returns``), or
    ``ReturnError`` naming the service, the type declared and what is wrong."""
    tp = service.returns if returns is ... else returns
    try:
        return msgspec.convert(value, tp)
    except msgspec.ValidationError as e:
        raise ReturnError(f"{service.name} returned {show(value)}: {e} (declared {type_text(tp)})") from None


def attribute(name: str, value: Any, doc: str = "", returns: Any = None, throws: tuple[Throw, ...] = ()) -> Service:
    """An attribute with one ``value`` argument: ``value`` absent (None) reads, given sets; it
    returns the value in force (its type follows ``value``'s; a ``Record`` needs ``returns``)."""
    if returns is None:
        returns = _value_type(value)
    return Service(name, "attribute", (Arg("value", value, None),), returns, doc, throws)


def _value_type(t: Any) -> Any:
    """The Python type of a value declared as ``t`` (what an attribute reads back)."""
    if isinstance(t, ListOf):
        return list[_value_type(t.item)]
    if isinstance(t, Vec):
        return list[float]
    simple = {Float: float, Int: int, Bool: bool, Str: str, OneOf: str}.get(type(t))
    if simple is None:
        raise TypeError(f"an attribute of {t} needs returns=<a record>")
    return simple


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

    def schedule(self) -> str:
        """When the task runs, as the contract prints it (``every 10 ms``, ``on stereo, nice +10``)."""
        if self.period_s and self.triggers:
            when = f"every {self.period_s * 1000:g} ms, on a fresh " + " or ".join(self.triggers)
        elif self.period_s:
            when = f"every {self.period_s * 1000:g} ms"
        elif self.triggers:
            when = "on " + ", ".join(self.triggers)
        else:
            when = "own loop"
        return when + (f", nice +{self.niceness}" if self.niceness else "")

    def __post_init__(self) -> None:
        if not 0 <= self.niceness <= 19:
            raise ValueError(f"task {self.name}: niceness {self.niceness} is outside 0..19")


@dataclass(frozen=True)
class Component:
    """A component's contract. ``params`` are its command-line options (``--dwell-s`` for
    ``dwell_s``), typed and bounded like service arguments."""

    name: str
    doc: str
    inputs: tuple[InPort, ...] = ()
    outputs: tuple[OutPort, ...] = ()
    services: tuple[Service, ...] = ()
    tasks: tuple[Task, ...] = ()
    params: tuple[Arg, ...] = field(default=())

    def __post_init__(self) -> None:
        pulled = {p.name for p in self.inputs if p.pull}
        for t in self.tasks:
            for name in t.triggers:
                if name in pulled:
                    raise ValueError(
                        f"{self.name} task {t.name}: triggered by {name!r}, a pull port (nothing wakes it)"
                    )
        activities = {s.name for s in self.services if s.kind == "activity"}
        for s in self.services:
            for name in s.interrupts:
                if name not in activities:
                    known = ", ".join(sorted(activities)) or "none"
                    raise ValueError(f"{self.name} {s.name}: interrupts {name!r}, not an activity ({known})")

    def input(self, name: str) -> InPort:
        return _find(self.inputs, name, self.name, "in port")

    def output(self, name: str) -> OutPort:
        return _find(self.outputs, name, self.name, "out port")

    def service(self, name: str) -> Service:
        return _find(self.services, name, self.name, "service")

    def task(self, name: str) -> Task:
        return _find(self.tasks, name, self.name, "task")

    def named_bounds(self) -> set[str]:
        """Every named bound that the component must resolve at start."""
        return set().union(*(s.named_bounds() for s in self.services), *(p.type.named_bounds() for p in self.params))

    def describe(self, bounds: Mapping[str, float] | None = None) -> str:
        """The contract as text, like a ``.gen`` file; ``bounds``: the named bounds' values."""
        lines = [f"component {self.name}  # {self.doc}"]
        for p in self.inputs:
            rate = f" @{p.rate_hz:g}Hz" if p.rate_hz else ""
            lines.append(f"  in   {p.name}: {p.type.__name__}{rate}  <- {p.default_source}")
        for p in self.outputs:
            rate = f" @{p.rate_hz:g}Hz" if p.rate_hz else ""
            lines.append(f"  out  {p.name}: {p.type.__name__}{rate}")
        for s in self.services:
            if s.kind == "attribute" and [a.name for a in s.args] == ["value"]:
                record = isinstance(s.returns, type) and issubclass(s.returns, msgspec.Struct)
                lines.append(f"  attribute {s.name}: {s.args[0].type}{' -> ' + s.returns.__name__ if record else ''}")
            else:
                args = ", ".join(str(a) for a in s.args)
                lines.append(f"  {s.kind:<9} {s.name}({args}) -> {type_text(s.returns)}")
            lines += [f"    throws {t.kind}: {t.when}" for t in s.throws]
            if s.interrupts:
                lines.append(f"    interrupts {', '.join(s.interrupts)}")
        lines += [f"  task {t.name} {t.schedule()}" for t in self.tasks]
        for p in self.params:
            doc = f"  # {p.doc}" if p.doc else ""
            lines.append(f"  param --{p.name.replace('_', '-')} {str(p).split(': ', 1)[1]}{doc}")
        for name in sorted(self.named_bounds()):
            value = (bounds or {}).get(name)
            lines.append(f"  bound {name} = {'(resolved at start)' if value is None else _g(value)}")
        for cls in self.records():
            lines.append(f"  record {record_text(cls)}")
        return "\n".join(lines)

    def records(self) -> list[type[msgspec.Struct]]:
        """The records the services return, in the order they first appear (messages left out:
        they are the ports' types)."""
        out: list[type[msgspec.Struct]] = []
        for s in self.services:
            out += [r for r in records_of(s.returns) if r not in out]
        return out


def _find(items, name: str, component: str, what: str):
    for item in items:
        if item.name == name:
            return item
    raise KeyError(f"{component} has no {what} {name!r}")


#: Services that the runtime gives every component.
COMMON_SERVICES: tuple[Service, ...] = (
    Service("describe", "function", returns=str, doc="the component's declaration as text"),
    Service(
        "connect_port",
        "function",
        (Arg("port", Str()), Arg("source", Str(), doc="component/port")),
        str,
        doc="re-wire an in port to another component/port, like GenoM's connect_port; returns the new key",
        throws=(Throw("invalid", "no such in port, or a source that is not component/port"),),
    ),
    Service(
        "activity_status",
        "function",
        (Arg("activity_id", Int(ge=1)),),
        ActivityReport,
        doc="an activity's status, progress and result",
        throws=(Throw("invalid", "no such activity"),),
    ),
    Service(
        "interrupt",
        "function",
        (Arg("activity_id", Int(ge=1)),),
        ActivityReport,
        doc="interrupt an activity and wait for it (at most 2 s)",
        throws=(Throw("invalid", "no such activity"),),
    ),
    Service("kill", "function", doc="stop the component cleanly (its activities are interrupted)"),
)
