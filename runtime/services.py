"""Services as Zenoh queryables, with JSON arguments and typed replies.

A call's payload is a JSON object of arguments (msgspec's JSON codec: a 100 kB string argument
costs 40 us to encode against the standard library's 300), validated against the service's
declaration by the component shell before the handler runs; the reply is ``{"result": ...}`` or,
through ``reply_err``, ``{"error": kind, "message": ...}``. The shell holds the result to the
service's declared return (``reply_result``: the JSON is encoded once, checked, and sent as it is).
An ``attribute`` handler gets ``value=None`` to read. An ``activity`` starts at once in its own
thread and returns ``{"activity_id": n, "activity": name, "status": ...}``; its status (running,
done, interrupted, failed), progress and result are read with the common ``activity_status``
service and it stops on ``interrupt``. Starting a service interrupts the running activities that
its declaration names in ``interrupts``, as GenoM's ``interrupts`` does.
"""

from __future__ import annotations

import itertools
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec


class ServiceError(Exception):
    """A typed error reply: ``kind`` says what class of failure (invalid, unavailable, failed)."""

    def __init__(self, message: str, kind: str = "invalid"):
        super().__init__(message)
        self.kind = kind


@dataclass
class Activity:
    activity_id: int
    name: str
    status: str = "running"
    progress: str = ""
    result: Any = None
    error: str = ""
    interrupted: threading.Event = field(default_factory=threading.Event)
    done: threading.Event = field(default_factory=threading.Event)

    def as_dict(self) -> dict[str, Any]:
        return {
            "activity_id": self.activity_id,
            "name": self.name,
            "status": self.status,
            "progress": self.progress,
            "result": self.result,
            "error": self.error,
        }


class ActivityTable:
    def __init__(self) -> None:
        self._ids = itertools.count(1)
        self._all: dict[int, Activity] = {}
        self._lock = threading.Lock()

    def start(self, name: str, body: Callable[[Activity], Any], interrupts: tuple[str, ...] = ()) -> Activity:
        """Run ``body`` in a thread of its own as activity ``name``, after interrupting the running
        activities named in ``interrupts`` (without waiting: the new one takes over at once)."""
        with self._lock:
            self._interrupt_locked(interrupts)
            act = Activity(next(self._ids), name)
            self._all[act.activity_id] = act
            # keep the table small: forget finished activities beyond the last 50
            old = [k for k, a in self._all.items() if a.status != "running"][:-50]
            for k in old:
                del self._all[k]
        threading.Thread(target=self._run, args=(act, body), name=f"activity-{name}", daemon=True).start()
        return act

    def _run(self, act: Activity, body: Callable[[Activity], Any]) -> None:
        try:
            act.result = body(act)
            act.status = "interrupted" if act.interrupted.is_set() else "done"
        except ServiceError as e:
            act.status, act.error = "failed", f"{e.kind}: {e}"
        except Exception as e:
            act.status, act.error = "failed", f"{type(e).__name__}: {e}"
        act.done.set()

    def get(self, activity_id: int) -> Activity:
        try:
            return self._all[int(activity_id)]
        except (KeyError, ValueError, TypeError):
            raise ServiceError(f"no activity {activity_id!r}") from None

    def interrupt(self, names: tuple[str, ...], wait_s: float) -> list[Activity]:
        """Interrupt the running activities named ``names`` and wait up to ``wait_s`` for each to end."""
        with self._lock:
            hit = self._interrupt_locked(names)
        deadline = time.monotonic() + wait_s
        for a in hit:
            a.done.wait(max(0.0, deadline - time.monotonic()))
        return hit

    def _interrupt_locked(self, names: tuple[str, ...]) -> list[Activity]:
        hit = [a for a in self._all.values() if a.name in names and a.status == "running"]
        for a in hit:
            a.interrupted.set()
        return hit

    def interrupt_all(self) -> None:
        for a in list(self._all.values()):
            a.interrupted.set()

    def summary(self) -> dict[str, str]:
        return {f"{a.name}#{a.activity_id}": a.status for a in self._all.values()}


def parse_args(payload: bytes) -> dict[str, Any]:
    if not payload:
        return {}
    try:
        args = decode_json(payload)
    except ValueError as e:
        raise ServiceError(f"arguments are not JSON: {e}") from None
    if not isinstance(args, dict):
        raise ServiceError(f"arguments must be a JSON object, got {type(args).__name__}")
    return args


def encode_json(obj: Any) -> bytes:
    """A call's arguments or a reply as JSON (numpy values and message structs as their values),
    as Python's json writes it: msgspec writes a NaN as null, so a text with a null in it is
    written again by json, and a NaN the caller gave reaches the component as NaN, to be refused
    by name."""
    data = _ENCODER.encode(obj)
    if b"null" in data:
        return json.dumps(obj, default=_jsonable_builtins).encode()
    return data


def decode_json(payload: bytes) -> Any:
    """JSON to Python values; also the NaN and Infinity that Python's json writes, so that such an
    argument reaches validation and is refused there by name. Raises ValueError when not JSON."""
    try:
        return _DECODER.decode(payload)
    except msgspec.DecodeError:
        try:
            return json.loads(payload)
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(str(e)) from None


def ok_reply(result: Any) -> bytes:
    return encode_json({"result": result})


def reply_result(result: Any, check: Callable[[Any], Any]) -> bytes:
    """The reply of a result that ``check`` accepts (it gets the JSON values the caller will
    read, and raises when they are not the declared type): the result is encoded once."""
    data = encode_json(result)
    check(decode_json(data))
    return b'{"result":' + data + b"}"


def err_reply(kind: str, message: str) -> bytes:
    return encode_json({"error": kind, "message": message})


def _jsonable(x: Any) -> Any:
    import numpy as np

    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def _jsonable_builtins(x: Any) -> Any:
    if isinstance(x, msgspec.Struct):
        return msgspec.to_builtins(x)
    return _jsonable(x)


_ENCODER = msgspec.json.Encoder(enc_hook=_jsonable)
_DECODER = msgspec.json.Decoder()
