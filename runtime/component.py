"""The component shell: what a module subclasses to become a running component.

A subclass names its ``declaration`` (interfaces/components.py) and provides, by naming
convention, ``setup()``, ``on_<in port>(msg)``, ``task_<task>()`` (and, for a periodic task with
triggers, optionally ``due_<task>()``: is the newest input the one to start a cycle on; for a
periodic task without triggers, optionally ``idle_<task>()``: how long it may sleep, until
``wake(task)``, before its next cycle: runtime/tasks.py),
``srv_<service>(**args)`` and ``act_<activity>(activity, **args)``, and ``resolve_bounds()``
for the named bounds of its contract. A function service that takes long is answered off Zenoh's
thread: ``defer(name)`` gives the queue its validated calls go to, and a task of the component
answers each with ``answer_deferred(call)`` (a Zenoh callback must never block the session).
``serve()`` first checks that the code covers the contract (every service, activity and task has
its code, taking the declared arguments; every named bound is resolved; every parameter obeys its
rule) and fails at start, naming what is missing, when not; it then binds it all to a Zenoh
session: ports, services (plus the common ones), tasks, the liveliness
token and the 1 Hz ``state`` port. Every call's arguments are validated against the declaration
before the handler runs (``interfaces.declaration.validate_args``): handlers get clean values.
The declaration also holds the handler to its word: a return that is not the declared type is a
contract error (logged, and the caller gets a ``failed`` error naming it, never the stray value),
an error of a kind that the service does not declare in ``throws`` is logged as one, and the
activities a service ``interrupts`` are interrupted before its handler runs (a function waits for
them to end, up to ``INTERRUPT_WAIT_S``).
"""

from __future__ import annotations

import argparse
import gc
import inspect
import logging
import os
import queue
import threading
from dataclasses import dataclass
from typing import Any, ClassVar

import rerun as rr
import zenoh
from shared_attention.interfaces import keys, knobs
from shared_attention.interfaces.declaration import (
    COMMON_SERVICES,
    ArgError,
    Component,
    ReturnError,
    Service,
    UnresolvedBound,
    check_return,
    check_value,
    validate_args,
)
from shared_attention.interfaces.messages import ComponentState, Message
from shared_attention.interfaces.replies import ActivityStarted
from shared_attention.runtime.admission import Admission
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.heap import HeapTrimmer
from shared_attention.runtime.port_record import SKIPPED, log_port
from shared_attention.runtime.ports import InPortBinding, OutPortBinding
from shared_attention.runtime.ratelimit import RateLimitedLog
from shared_attention.runtime.rerun_blueprint import set_time_ns
from shared_attention.runtime.rerun_scalars import ScalarColumns
from shared_attention.runtime.services import (
    ActivityTable,
    ServiceError,
    decode_json,
    encode_json,
    err_reply,
    ok_reply,
    parse_args,
    reply_result,
)
from shared_attention.runtime.tasks import Task, name_os_thread

__all__ = ["ComponentShell", "ContractError", "DeferredCall", "ServiceError"]

_LATER = object()  # _answer's mark: a deferred call, answered by a task
#: How long a function or attribute waits for the activities it interrupts to end (s).
INTERRUPT_WAIT_S = 2.0
#: Plain return types and the Python types of a result that is one as it stands.
_PLAIN: dict[Any, tuple[type, ...]] = {
    None: (type(None),),
    str: (str,),
    int: (int,),
    float: (float, int),
    bool: (bool,),
}


class ContractError(TypeError):
    """The component's code does not cover its declaration: found at start, never at a call."""


@dataclass
class DeferredCall:
    """A validated call of a deferred service, waiting for a task to answer it."""

    query: Any  # zenoh.Query: kept alive until answered, then dropped (the reply's end)
    service: Service
    args: dict[str, Any]


class ComponentShell:
    declaration: ClassVar[Component]

    def __init__(
        self,
        args: argparse.Namespace,
        session: zenoh.Session,
        knowledge: Any,
        clock: Clock,
        rr_stream: rr.RecordingStream,
    ):
        self.args, self.session, self.knowledge, self.clock, self.rr = args, session, knowledge, clock, rr_stream
        self.name = self.declaration.name
        self.log = logging.getLogger(self.name)
        self.rlog = RateLimitedLog(self.log)
        self.stopping = threading.Event()
        self.info: dict[str, str] = {}
        self.started_ns = clock.now_ns()
        self.activities = ActivityTable()
        self.bounds: dict[str, float] = {}
        self._seq: dict[str, int] = {}
        self._outs: dict[str, OutPortBinding] = {}
        self._ins: dict[str, InPortBinding] = {}
        self._tasks: list[Task] = []
        self._queryables: list[Any] = []
        self._deferred: dict[str, queue.Queue] = {}
        self._token = None
        self.timesync = None  # runtime/timesync_zenoh.TimeSync on a deployment: the outputs' clock flag
        self.scalars: ScalarColumns | None = None  # the recording's (runtime/run.py); None: logged at once
        self._rr_stamp_ns = 0
        self.host = knobs.value("SA_HOST") or ""

    # --- to override ------------------------------------------------------------------------

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """Extra command-line options of this component."""

    @classmethod
    def preload(cls) -> None:
        """Costly imports the fork server does once for every fork (e.g. OpenGL)."""

    def resolve_bounds(self) -> dict[str, float]:
        """The values of the named bounds of the contract (e.g. GEO's ``fov_deg``), from the
        knowledge; called once at start, before ``setup``."""
        return {}

    def setup(self) -> None:
        """Once, after the ports exist and before the tasks start."""

    def teardown(self) -> None:
        """Once, after the tasks stopped."""

    # --- for the component's code -------------------------------------------------------------

    def publish(self, port: str, msg: Message) -> None:
        now = self.clock.now_ns()
        seq = self._seq.get(port, 0) + 1
        self._seq[port] = seq
        msg.seq, msg.source, msg.sent_ns = seq, self.name, now
        if self.timesync is not None:
            msg.clock_unsynced = not self.timesync.ok
        if not msg.stamp_ns:
            msg.stamp_ns = now
        out = self._outs[port]
        out.publish(msg)
        if getattr(self.args, "record_ports", False) and port not in SKIPPED:
            log_port(self.rr, self.name, port, msg, out.latest_bytes())

    def wake(self, task: str) -> None:
        """Start task ``task``'s next cycle now if it rests (``idle_<task>()``); else nothing changes."""
        for t in self._tasks:
            if t.name == task:
                t.wake()

    def subscribed(self, port: str) -> bool:
        """Whether any subscriber matches out port ``port`` now (Zenoh's matching status)."""
        return self._outs[port].matching()

    def latest(self, port: str) -> Any:
        return self._ins[port].latest()

    def latest_age_s(self, port: str) -> float:
        return self._ins[port].latest_age_s()

    def drain(self, port: str) -> list[Any]:
        return self._ins[port].drain()

    def reject(self, port: str, detail: str, kind: str = "invalid") -> None:
        self._ins[port].count_reject(kind, detail)

    def unwire(self, port: str) -> None:
        """Stop reading in port ``port``, which this configuration takes from elsewhere (mocap_client's
        NatNet source: no markers over Zenoh). Its subscriber goes, so that its publisher sees no match
        and skips its puts; the ``connect_port`` service wires it again."""
        self._ins[port].close()

    def log_time(self, stamp_ns: int) -> None:
        set_time_ns(self.rr, stamp_ns)
        self._rr_stamp_ns = int(stamp_ns)

    def log_scalar(self, path: str, value: float) -> None:
        """One point of the plot at ``path``, at the stamp of the last ``log_time``: gathered and
        sent as columns by the recording (runtime/rerun_scalars.py), else logged at once."""
        if self.scalars is not None:
            self.scalars.add(path, self._rr_stamp_ns, value)
        elif self.rr is not None:
            self.rr.log(path, rr.Scalars(float(value)))

    def defer(self, service: str, maxsize: int = 8) -> queue.Queue:
        """Answer function service ``service`` off Zenoh's thread: its validated calls go to the
        returned queue (refused as ``unavailable`` when it is full) for a task to ``answer_deferred``."""
        s = self.declaration.service(service)
        if s.kind == "activity":
            raise ValueError(f"{self.name} {service}: an activity already runs in its own thread")
        return self._deferred.setdefault(service, queue.Queue(maxsize))

    def answer_deferred(self, call: DeferredCall) -> None:
        """Run a deferred call's ``srv_<service>`` here and reply as ``_answer`` would."""
        try:
            self._reply(call.query, call.service, lambda: self._handle(call.service, call.args))
        finally:
            call.query.drop()

    # --- binding ------------------------------------------------------------------------------

    def serve(self) -> None:
        """Check the contract, bind, set up, start the tasks, and run until ``stopping`` is set."""
        d = self.declaration
        self.check_contract()
        for p in d.outputs:
            self._outs[p.name] = OutPortBinding(self.session, self.name, p)
        self._outs["state"] = _state_port(self.session, self.name)
        tasks_by_trigger: dict[str, list[Task]] = {}
        for t in d.tasks:
            body = getattr(self, f"task_{t.name}")
            wall_period = t.period_s / self.clock.scale if t.period_s else None  # periods are system time
            task = Task(
                t.name,
                body,
                self.stopping,
                self.rlog,
                wall_period,
                triggered=bool(t.triggers),
                niceness=t.niceness,
                due=getattr(self, f"due_{t.name}", None),
                idle=getattr(self, f"idle_{t.name}", None),
            )
            self._tasks.append(task)
            for port in t.triggers:
                tasks_by_trigger.setdefault(port, []).append(task)
        for p in d.inputs:
            wakers = tasks_by_trigger.get(p.name, [])
            self._ins[p.name] = InPortBinding(
                self.session,
                p,
                self.rlog,
                getattr(self, f"on_{p.name}", None),
                (lambda ws=wakers: [w.news() for w in ws]) if wakers else None,
                admission=Admission(_source_rate_hz(p) * self.clock.scale if _source_rate_hz(p) else None),
                now_ns=self.clock.now_ns,
                stamp_window_ns=_stamp_window_ns(),
            )
        for port, source in getattr(self.args, "connect", None) or ():  # --connect: the launch's rewiring
            if port not in self._ins:
                from shared_attention.runtime.config_error import ConfigError

                raise ConfigError(f"--connect {port}={source}: no in port {port!r} (in ports: {', '.join(self._ins)})")
            self._ins[port].connect(source)
        self.setup()
        # what start-up made (modules, the scene, the codels' tables) lives as long as the process:
        # out of the collector's way, a full collection walks only what the loop allocates since
        # (a full walk of the start-up's objects holds the GIL ~80 ms on this machine)
        gc.freeze()
        for p in self._ins.values():
            p.ready = True
        for s in (*d.services, *COMMON_SERVICES):
            self._queryables.append(
                self.session.declare_queryable(keys.service_key(self.name, s.name), lambda q, s=s: self._answer(q, s))
            )
        for p in self._ins.values():
            threading.Thread(target=p.fetch_latest, daemon=True).start()
        for task in self._tasks:
            task.start()
        threading.Thread(target=self._state_loop, name="state", daemon=True).start()
        self._token = self.session.liveliness().declare_token(keys.alive_key(self.name))
        self.log.info("%s up (pid %d)", self.name, os.getpid())
        self.stopping.wait()  # set by a signal's watcher (runtime/stop_signals.py), kill, or a task
        self._shutdown()

    @classmethod
    def check_code(cls) -> None:
        """Every declared service, activity and task has its code, taking the declared arguments
        (``ContractError`` naming each one missing otherwise). Needs no session: ``runtime.run``
        calls it before it connects."""
        d = cls.declaration
        problems = []
        for s in d.services:
            prefix, skip = ("act_", 2) if s.kind == "activity" else ("srv_", 1)  # self (and activity)
            fn = getattr(cls, f"{prefix}{s.name}", None)
            if not callable(fn):
                problems.append(f"{s.kind} {s.name!r} has no {prefix}{s.name}()")
            elif (why := _signature_problem(fn, s, skip)) is not None:
                problems.append(f"{prefix}{s.name}() does not take the declared arguments: {why}")
        for t in d.tasks:
            if not callable(getattr(cls, f"task_{t.name}", None)):
                problems.append(f"task {t.name!r} has no task_{t.name}()")
        for p in d.inputs:
            if p.pull and callable(getattr(cls, f"on_{p.name}", None)):
                problems.append(f"in port {p.name!r} is a pull port: on_{p.name}() would never run")
        if problems:
            raise ContractError(f"component {d.name} ({cls.__name__}): " + "; ".join(problems))

    def check_contract(self) -> None:
        """``check_code``, then: every named bound resolves and every parameter obeys its rule."""
        d = self.declaration
        self.check_code()
        self.bounds = dict(self.resolve_bounds())
        missing = sorted(d.named_bounds() - set(self.bounds))
        if missing:
            raise ContractError(
                f"component {d.name} ({type(self).__name__}): resolve_bounds() gives no value for {missing}"
            )
        for p in d.params:
            try:
                setattr(self.args, p.name, check_value(p, getattr(self.args, p.name, p.default), self.bounds))
            except ArgError as e:
                raise ContractError(
                    f"component {d.name}: parameter --{p.name.replace('_', '-')} "
                    f"{e.value}: {e.reason} (wants {e.wants})"
                ) from None

    def _shutdown(self) -> None:
        self.activities.interrupt_all()
        for task in self._tasks:
            task.join(2.0)
        try:
            self.teardown()
        except Exception as e:
            self.rlog.exception("teardown", e)
        self._publish_state("stopping")
        if self._token is not None:
            self._token.undeclare()
        for q in self._queryables:
            q.undeclare()
        for p in self._ins.values():
            p.close()
        for p in self._outs.values():
            p.close()

    def _answer(self, query: zenoh.Query, service) -> None:
        def run() -> Any:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            args = parse_args(payload)
            later = self._deferred.get(service.name)
            if later is None:
                return self._dispatch(service, args)
            try:
                later.put_nowait(DeferredCall(query, service, self._validated(service, args)))
            except queue.Full:
                raise ServiceError(
                    f"{self.name} {service.name}: {later.maxsize} calls already waiting", "unavailable"
                ) from None
            return _LATER

        self._reply(query, service, run)

    def _reply(self, query: zenoh.Query, service, run) -> None:
        try:
            result = run()
            if result is _LATER:
                return
            started = service.kind == "activity" and service not in COMMON_SERVICES
            returns = ActivityStarted if started else service.returns
            if type(result) in _PLAIN.get(returns, ()):  # a str, a number: checked as it is, not decoded again
                data = ok_reply(result)
            else:
                data = reply_result(result, lambda v: self._conform(service, v, returns))
            query.reply(query.key_expr, data)
        except ServiceError as e:
            query.reply_err(err_reply(e.kind, str(e)))
        except Exception as e:
            self.rlog.exception(f"service {service.name}", e)
            query.reply_err(err_reply("failed", f"{type(e).__name__}: {e}"))

    def _validated(self, service: Service, args: dict[str, Any]) -> dict[str, Any]:
        try:
            return validate_args(service, args, self.bounds)
        except ArgError as e:
            raise ServiceError(f"{self.name} {service.name}: {e}", "invalid") from None
        except UnresolvedBound as e:  # check_contract makes this impossible; say so if it happens
            raise ServiceError(f"{self.name} {service.name}: bound {e} is not resolved", "failed") from None

    def _dispatch(self, service: Service, args: dict[str, Any]) -> Any:
        clean = self._validated(service, args)
        if service in COMMON_SERVICES:
            return getattr(self, f"_common_{service.name}")(**clean)
        if service.kind == "activity":
            body = lambda a: self._run_activity(service, a, clean)  # noqa: E731
            act = self.activities.start(service.name, body, service.interrupts)
            return {"activity_id": act.activity_id, "activity": service.name, "status": act.status}
        return self._handle(service, clean)

    def _handle(self, service: Service, clean: dict[str, Any]) -> Any:
        """A function's or attribute's handler, after the activities it interrupts have ended."""
        if service.interrupts:
            self.activities.interrupt(service.interrupts, INTERRUPT_WAIT_S)
        try:
            return getattr(self, f"srv_{service.name}")(**clean)
        except ServiceError as e:
            self._check_throw(service, e)
            raise

    def _run_activity(self, service: Service, activity, clean: dict[str, Any]) -> Any:
        """An activity's body, in its thread; its result held to the declared return."""
        try:
            result = getattr(self, f"act_{service.name}")(activity, **clean)
        except ServiceError as e:
            self._check_throw(service, e)
            raise
        self._conform(service, decode_json(encode_json(result)), service.returns)
        return result

    def _conform(self, service: Service, value: Any, returns: Any) -> None:
        """``value`` (the reply's JSON values) is of type ``returns``; otherwise a contract error:
        logged, and a ``failed`` ServiceError for the caller."""
        try:
            check_return(service, value, returns)
        except ReturnError as e:
            self.rlog.error(f"contract:{service.name}", f"contract: {self.name} {e}")
            raise ServiceError(f"{self.name} {service.name}: contract: {e}", "failed") from None

    def _check_throw(self, service: Service, e: ServiceError) -> None:
        """Log an error whose kind the service does not declare (the caller still gets it)."""
        if e.kind not in service.throw_kinds():
            declared = ", ".join(sorted(service.throw_kinds())) or "none"
            self.rlog.error(
                f"contract:{service.name}:{e.kind}",
                f"contract: {self.name} {service.name} raised {e.kind} ({e}), not a declared throw ({declared})",
            )

    # --- common services ----------------------------------------------------------------------

    def _common_describe(self) -> str:
        return self.declaration.describe(self.bounds)

    def _common_connect_port(self, port: str, source: str) -> str:
        if port not in self._ins:
            raise ServiceError(f"no in port {port!r} (in ports: {', '.join(self._ins)})")
        try:
            self._ins[port].connect(source)
        except ValueError as e:
            raise ServiceError(str(e)) from None
        return self._ins[port].key

    def _common_activity_status(self, activity_id: int) -> dict:
        return self.activities.get(activity_id).as_dict()

    def _common_interrupt(self, activity_id: int) -> dict:
        act = self.activities.get(activity_id)
        act.interrupted.set()
        act.done.wait(2.0)
        return act.as_dict()

    def _common_kill(self) -> None:
        self.stopping.set()

    # --- state --------------------------------------------------------------------------------

    def state(self, status: str = "running") -> ComponentState:
        tasks = [t.timer.stats(t.name) for t in self._tasks]
        ports = [p.stats() for p in (*self._ins.values(), *self._outs.values())]
        info = dict(self.info)
        if self.host:
            info["host"] = self.host
        if self.timesync is not None:
            info.update(self.timesync.status())
        for t in self._tasks:
            if t.timer.errors:
                info[f"task_{t.name}_errors"] = str(t.timer.errors)
        return ComponentState(
            component=self.name,
            pid=os.getpid(),
            started_ns=self.started_ns,
            tasks=tasks,
            ports=ports,
            services=[s.name for s in self.declaration.services],
            activities=self.activities.summary(),
            status=status,
            info=info,
        )

    def _publish_state(self, status: str = "running") -> None:
        try:
            self.publish("state", self.state(status))
        except Exception as e:
            self.rlog.exception("state", e)

    def _state_loop(self) -> None:
        name_os_thread("state")
        heap = HeapTrimmer()
        while not self.stopping.is_set():
            self._publish_state()
            heap.tick()
            self.stopping.wait(1.0)


def _state_port(session: zenoh.Session, component: str) -> OutPortBinding:
    from shared_attention.interfaces.declaration import OutPort

    return OutPortBinding(session, component, OutPort("state", ComponentState, 1.0, "genom_state"))


def _stamp_window_ns() -> int:
    """How far from the clock an input's stamp may be: a day, or ``SA_STAMP_WINDOW_S`` (a replay
    of an older recording sets it)."""
    from shared_attention.interfaces.messages import STAMP_WINDOW_NS

    try:
        return int(float(knobs.value("SA_STAMP_WINDOW_S") or "") * 1e9)
    except ValueError:
        return STAMP_WINDOW_NS


def _source_rate_hz(port) -> float | None:
    """The declared rate of the out port an in port is wired to by default (its own if it says)."""
    from shared_attention.interfaces.components import ALL_COMPONENTS

    if port.rate_hz:
        return port.rate_hz
    comp, _, name = port.default_source.partition("/")
    decl = ALL_COMPONENTS.get(comp)
    return next((o.rate_hz for o in decl.outputs if o.name == name), None) if decl else None


def _signature_problem(fn, service: Service, skip: int) -> str | None:
    """Why ``fn`` cannot be called with every declared argument by name (None when it can)."""
    try:
        params = list(inspect.signature(fn).parameters.values())[skip:]
        inspect.Signature(params).bind(**{a.name: None for a in service.args})
    except TypeError as e:
        return str(e)
    return None
