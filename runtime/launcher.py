"""The multi-process launcher: a Zenoh router, one process per component, supervision, one session.

``Launch`` starts the router on a Unix socket in the user's private directory (registered there for
``ps``: runtime/live_launches.py), each component as its own process (logs in
``<run_dir>/logs/<component>.log``), waits until every component's liveliness token is there,
restarts a component that dies (at most ``max_restarts`` per minute, each event logged in
``events.jsonl``; the launch's fork server, one process that has imported and loaded every
component's code, forks each component of the product and every restart, so that they share its
pages copy-on-write (runtime/fork_server.py);
giving up is reported once, with the reason read from the component's log; a component that exits
with code 2, a configuration error, is not restarted and fails the start at once), and on stop
(Ctrl-C, SIGTERM, the scenario's end) terminates every process, then merges the session's recording
into ``<run_dir>/session.rrd`` (or ``session-NNNN.rrd``, one per segment: runtime/recording.py).
While it runs it merges each finished segment and checks the disk once a minute
(runtime/disk_guard.py). Children get PR_SET_PDEATHSIG, so not even a kill -9 of the launcher leaves
orphans; the recording parts it leaves are merged by ``shared-attention merge`` or the next launch.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import select
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from shared_attention.interfaces import keys
from shared_attention.runtime.clock import Clock, clock_test_offset_ns
from shared_attention.runtime.config_error import EXIT_CONFIG
from shared_attention.runtime.disk_guard import CHECK_S, DiskGuard
from shared_attention.runtime.fork_server import (
    FORK_SERVER,
    ForkCancelled,
    ForkedProcess,
    ask_fork,
    become_subreaper,
)
from shared_attention.runtime.live_launches import new_router_endpoint, register, unregister
from shared_attention.runtime.priority import (
    SPARE_NICENESS,
    SPARE_POLICY,
    can_raise_priority,
    loop_niceness,
    set_niceness,
    set_threads_niceness,
    threads,
    wanted_loop_niceness,
)
from shared_attention.runtime.recording import (
    BLUEPRINT_FILE,
    DEFAULT_SEGMENT_S,
    MIMALLOC_PURGE_DELAY_MS,
    RERUN_FLUSH_TICK_S,
    merge_run,
    merge_session,
    segment_index,
)
from shared_attention.runtime.zenoh_session import router_config

#: a component's exit code for a configuration error (bad scenario, bad option): not restarted
CONFIG_ERROR_EXIT = EXIT_CONFIG

_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def _child_setup(niceness: int, policy: int | None = None) -> None:
    """In the child before exec: die with the launcher (PR_SET_PDEATHSIG), take its niceness
    (and its scheduling policy: a loading fork server's ``SCHED_IDLE``)."""
    if _libc is not None:
        _libc.prctl(1, signal.SIGTERM)
    if niceness != os.getpriority(os.PRIO_PROCESS, 0):
        try:
            os.setpriority(os.PRIO_PROCESS, 0, niceness)
        except OSError:
            pass  # not allowed: the launcher's own
    if policy is not None:
        try:
            os.sched_setscheduler(0, policy, os.sched_param(0))
        except OSError:
            pass  # not allowed: the normal policy


#: runtime/run.py's first argument for the launch's fork server, and its log's name
SPARE_ARG = SPARE_LOG = "spare"
#: started by their own process, not forked, at the launch's start: the simulator, which a real
#: robot replaces, shares no pages with the product (the product's memory in a bill is its own);
#: a restart of it is forked as any other
COLD_AT_START = ("sim",)
#: how long the fork server may take to answer: its first answer comes once it has loaded every
#: component's code (seconds of imports on a loaded machine), each later one after a fork
FORK_LOAD_TIMEOUT_S = 90.0
FORK_TIMEOUT_S = 10.0

#: the supervision's longest sleep: an exit wakes it at once; this often it also takes in the
#: processes started since (a restart's) and sees the launch stopping
SUPERVISE_WAIT_S = 1.0
#: where a process cannot be waited for by its pidfd (no pidfd_open): how often it is polled
SUPERVISE_POLL_S = 0.05


def wait_exits(procs: list[subprocess.Popen], pidfds: dict[int, int], timeout_s: float) -> None:
    """Sleep until one of ``procs`` ends, or ``timeout_s``. Each process is waited for by its
    pidfd (Linux 5.3: readable once it exits; ``pidfds`` keeps them across calls, pid -> fd, and
    closes those of processes no longer given); without one, a short poll."""
    pids = {p.pid for p in procs}
    for pid in set(pidfds) - pids:
        os.close(pidfds.pop(pid))
    for pid in pids - set(pidfds):
        try:
            pidfds[pid] = os.pidfd_open(pid)
        except (AttributeError, OSError):  # no pidfd here, or already reaped: poll
            time.sleep(SUPERVISE_POLL_S)
            return
    if pidfds:
        select.select(list(pidfds.values()), [], [], timeout_s)
    else:
        time.sleep(min(timeout_s, SUPERVISE_POLL_S))


class LaunchError(RuntimeError):
    """The launch could not start: a component failed at setup, or kept dying."""


class LaunchCancelled(LaunchError):
    """``cancel`` was set (Ctrl-C) while the components were starting."""


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_EXCEPTION = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Exit|Interrupt)\b")


def log_reason(log: Path, max_bytes: int = 16384) -> str:
    """Why a component stopped, in one line from its log: its configuration error, else the last
    exception's message, else the last ERROR line, else the last line."""
    try:
        with open(log, "rb") as f:
            f.seek(max(0, os.path.getsize(log) - max_bytes))
            lines = [_ANSI.sub("", x).rstrip() for x in f.read().decode(errors="replace").splitlines()]
    except OSError:
        return "no log"
    lines = [x for x in lines if x.strip()]
    for pick in (
        lambda x: "configuration error:" in x,
        lambda x: _EXCEPTION.match(x),
        lambda x: " ERROR " in x,
        lambda x: not x[0].isspace(),
    ):
        for line in reversed(lines):
            if pick(line):
                return line[:300]
    return "empty log"


@dataclass
class Child:
    name: str
    argv: list[str]
    proc: subprocess.Popen | None = None
    failed: str = ""  # why it is not restarted any more (given up, configuration error)
    spec: str = ""  # what runtime/run.py runs: a component name, or package.module:Class
    restarts: deque = field(default_factory=deque)
    starts: int = 0


class Launch:
    def __init__(
        self,
        components: list[str],
        run_dir: Path,
        scenario: str = "face_to_face",
        seed: int = 0,
        router: str | None = None,
        time_scale: float = 1.0,
        extra_args: dict[str, list[str]] | None = None,
        max_restarts: int = 5,
        spec: dict[str, str] | None = None,
        record_rrd: bool = True,
        quiet: bool = False,
        warm_spares: bool = True,
        viewer_url: str | None = None,
        segment_s: float = DEFAULT_SEGMENT_S,
        keep_parts: bool = False,
        cancel: threading.Event | None = None,
        stamp_window_s: float | None = None,
        deployment=None,
        host: str | None = None,
        clock_sync: str = "on",
    ):
        self.run_dir = Path(run_dir)
        # several machines (runtime/deployment.py): this host's share of the deployment
        self.deployment, self.host, self.clock_sync = deployment, host, clock_sync
        self.router_host = deployment is None or host == deployment.router_host
        self.timesync = None
        self.linked: bool | None = None  # the link to the deployment's router (None: one machine)
        self._queryables: list = []
        (self.run_dir / "logs").mkdir(parents=True, exist_ok=True)
        self.scenario, self.seed, self.max_restarts, self.quiet = scenario, seed, max_restarts, quiet
        self.router = router or new_router_endpoint()
        self.cancel = cancel or threading.Event()
        self.stamp_window_s = stamp_window_s  # None: the in ports' default (a day)
        self._state_file: Path | None = None
        skew = clock_test_offset_ns()
        self.clock = Clock(time.time_ns() + skew, time_scale, skew)
        self.recording_id = str(uuid.uuid4())
        self.record_rrd = record_rrd
        self.viewer_url = viewer_url
        self.segment_s, self.keep_parts = float(segment_s), keep_parts
        self.segment_epoch_ns = time.time_ns()
        self.disk = DiskGuard(self.run_dir)
        self._merge_lock = threading.Lock()
        self.warm_spares = warm_spares
        self._may_renice = warm_spares and can_raise_priority()
        self.niceness = loop_niceness()  # the loop's processes (runtime/priority.py)
        self.stopping = threading.Event()
        self._events = open(self.run_dir / "events.jsonl", "a")
        self._lock = threading.Lock()
        self.alive: set[str] = set()
        self.session: zenoh.Session | None = None
        extra_args = extra_args or {}
        spec = spec or {}
        self.spare: subprocess.Popen | None = None  # the fork server (runtime/fork_server.py)
        self._server_loaded = False  # it has answered once: its code is loaded
        self._server_idle = False  # it waits at the lowest priority: what it forks is given the loop's
        self.children = {
            name: Child(
                name,
                [
                    sys.executable,
                    "-m",
                    "shared_attention.runtime.run",
                    spec.get(name, name),
                    "--scenario",
                    scenario,
                    "--seed",
                    str(seed),
                    "--router",
                    self.router,
                    *(["--run-dir", str(self.run_dir)] if record_rrd else []),
                    *extra_args.get("*", []),
                    *extra_args.get(name, []),
                ],
                spec=spec.get(name, name),
            )
            for name in components
        }

    # --- life cycle ---------------------------------------------------------------------------

    def start(self, timeout_s: float = 30.0) -> None:
        before = threads()
        if self.deployment is None:
            self.session = zenoh.open(router_config(self.router))
        else:
            self._open_deployment(timeout_s)
        set_threads_niceness(threads() - before, self.niceness)  # the router forwards the loop's samples
        if self.niceness > wanted_loop_niceness():
            self.event(
                "no_priority",
                niceness=self.niceness,
                wanted=wanted_loop_niceness(),
                why="lowering a niceness needs root or CAP_SYS_NICE: under load or a flood the loop "
                "shares the processors with every other program (docs/FAULTS.md)",
            )
        self._state_file = register(
            self.router, self.run_dir, deployment=str(self.deployment.file) if self.deployment else None
        )
        self._liveliness = self.session.liveliness().declare_subscriber(
            keys.alive_prefix(), self._on_alive, history=True
        )
        with open(self.run_dir / "launch.json", "w") as f:
            json.dump(
                {
                    "router": self.router,
                    "recording_id": self.recording_id,
                    "scenario": self.scenario,
                    "seed": self.seed,
                    "components": list(self.children),
                    "pid": os.getpid(),
                    "host": self.host,
                    "deployment": str(self.deployment.file) if self.deployment else None,
                },
                f,
                indent=1,
            )
        if self.record_rrd:
            self._write_blueprint()
            self._check_disk()
        if self.warm_spares and become_subreaper():
            self._spawn_spare(idle=False)  # nothing runs yet: it loads at the loop's priority
        for child in self.children.values():
            if self.cancel.is_set():
                raise LaunchCancelled("interrupted while the components were starting")
            self._spawn(child, first=True)
        if not self.wait_alive(list(self.children), timeout_s):
            if self.cancel.is_set():
                raise LaunchCancelled("interrupted while the components were starting")
            failed = [c for c in self.children.values() if c.failed]
            if failed:
                raise LaunchError("; ".join(f"{c.name} {c.failed}" for c in failed))
            missing = sorted(set(self.children) - self.alive)
            raise LaunchError(
                f"components not alive after {timeout_s:.0f} s: {', '.join(missing)} (see {self.run_dir / 'logs'})"
            )
        self.event("all_alive", components=sorted(self.alive))
        self._supervisor = threading.Thread(target=self._supervise, name="supervisor", daemon=True)
        self._supervisor.start()
        if self.record_rrd:
            threading.Thread(target=self._recording_loop, name="recording", daemon=True).start()

    def wait_alive(self, names: list[str], timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and not self.cancel.is_set():
            if set(names) <= self.alive:
                return True
            for n in names:
                c = self.children.get(n)
                if c and not c.failed and c.proc and c.proc.poll() is not None and not self.stopping.is_set():
                    self._died(c, "while starting")
            if any(self.children[n].failed for n in names if n in self.children):
                return False
            self.cancel.wait(0.05)
        return set(names) <= self.alive

    def stop(self, timeout_s: float = 8.0) -> Path | None:
        """Stop every component and merge the session recording; returns its path."""
        self.stopping.set()
        spare = self.spare
        if spare is not None and spare.poll() is None:
            spare.stdin.close()  # the fork server exits when its stdin closes
        procs = [c.proc for c in self.children.values() if c.proc and c.proc.poll() is None]
        procs += [spare] if spare is not None and spare.poll() is None else []
        for p in procs:
            p.send_signal(signal.SIGTERM)
        end = time.monotonic() + timeout_s
        for p in procs:
            try:
                p.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
                self.event("killed", component=self._name_of(p))
        self.event("stopped")
        if self.timesync is not None:
            self.timesync.stop()
        for q in self._queryables:
            q.undeclare()
        self._queryables = []
        if self.session is not None:
            if getattr(self, "_liveliness", None) is not None:
                self._liveliness.undeclare()
            self.session.close()
            self.session = None
        self._events.close()
        unregister(self._state_file, self.router)
        self._state_file = None
        if not self.record_rrd or not self.router_host:
            return None  # another host's parts stay in rrd/: merged on the router host's run
        try:
            with self._merge_lock:
                return merge_session(self.run_dir, self.keep_parts)
        except (RuntimeError, OSError, subprocess.TimeoutExpired) as e:
            print(f"[launch] the recording parts stay in {self.run_dir / 'rrd'}: {e}", file=sys.stderr)
            return None

    def _write_blueprint(self) -> None:
        """The session's default viewer layout, once (runtime/rerun_blueprint.py)."""
        from shared_attention.runtime.recording import APP_ID
        from shared_attention.runtime.rerun_blueprint import write_blueprint_rrd
        from shared_attention.scene.scenario import load_knowledge

        try:
            persons = [p.name for p in load_knowledge(self.scenario).persons]
        except Exception as e:  # the components report a bad scenario themselves
            self.event("blueprint_failed", error=str(e))
            return
        (self.run_dir / "rrd").mkdir(parents=True, exist_ok=True)
        try:
            write_blueprint_rrd(
                self.run_dir / "rrd" / BLUEPRINT_FILE, APP_ID, self.recording_id, persons, self.viewer_url
            )
        except Exception as e:  # a viewer that went away never stops a launch
            self.event("blueprint_failed", error=str(e))

    # --- several machines -----------------------------------------------------------------------

    def _open_deployment(self, timeout_s: float) -> None:
        """The router host opens the deployment's router and serves the time and its launch; every
        host opens its own router linked to it; another host waits for the router host, takes its
        recording id and keeps its own clock's offset (runtime/timesync_zenoh.py)."""
        from shared_attention.interfaces import keys
        from shared_attention.runtime.timesync_zenoh import TimeSync, serve_time, wait_for_time_service

        d = self.deployment
        if self.clock.scale != 1.0:
            raise LaunchError("--time-scale is not supported across machines (the clocks run at wall time)")
        if self.router_host:  # one router: the deployment's endpoint and this host's Unix socket
            try:
                self.session = zenoh.open(d.router_config(self.router))
            except zenoh.ZError as e:
                raise LaunchError(f"the deployment's router cannot listen on {d.router_endpoint}: {e}") from None
        else:
            self.session = zenoh.open(d.local_router_config(self.host, self.router))
        if self.router_host:
            self._queryables.append(serve_time(self.session, self.clock))
            info = {"recording_id": self.recording_id, "run_dir": str(self.run_dir.resolve()), "host": self.host}
            self._queryables.append(
                self.session.declare_queryable(
                    keys.launch_info_key(), lambda q: q.reply(keys.launch_info_key(), json.dumps(info).encode())
                )
            )
        else:
            end = time.monotonic() + timeout_s
            while not wait_for_time_service(self.session, self.clock, 1.0):
                if self.cancel.is_set():
                    raise LaunchCancelled("interrupted while waiting for the router host")
                if time.monotonic() > end:
                    raise LaunchError(
                        f"the router host {d.router_host!r} does not answer at {d.router_endpoint} "
                        f"after {timeout_s:.0f} s (is its launch running? is the link up?)"
                    )
            for reply in self.session.get(keys.launch_info_key(), timeout=2.0):
                if reply.ok is not None:
                    self.recording_id = json.loads(reply.ok.payload.to_bytes())["recording_id"]
            if self.clock_sync == "on":
                self.timesync = TimeSync(self.session, self.clock, d.bound_ms)
                self.timesync.burst(8)
                self.timesync.start()
        # another host: linked to the router host's router; the router host: another host's router is
        # linked to it (link_up / link_down then say when the other hosts come and go)
        self.linked = not self.router_host
        self.event("linked", host=self.host, router=d.router_endpoint, **self.clock_status())
        threading.Thread(target=self._watch_link, name="link", daemon=True).start()

    def clock_status(self) -> dict[str, str]:
        if self.timesync is not None:
            return self.timesync.status()
        if self.router_host:
            return {"clock_offset_ms": "0.000", "clock_uncertainty_ms": "0.000", "clock_ok": "true"}
        return {"clock_offset_ms": "uncorrected", "clock_uncertainty_ms": "unknown", "clock_ok": "false"}

    def _watch_link(self) -> None:
        """``link_down`` / ``link_up`` in events.jsonl when this host's router loses or regains the
        deployment's router (Zenoh reconnects by itself, every deployment.RETRY_MS); on the router
        host, when the last other host's router goes and when one comes."""
        down_at: float | None = None  # the first link_up (on the router host) ends no outage
        while not self.stopping.wait(0.1):
            session = self.session
            if session is None:
                return
            try:
                up = bool(list(session.info.routers_zid()))
            except Exception:
                return
            if up == self.linked:
                continue
            at_ns = self.clock.now_ns()  # the router host's time base on every host
            self.linked = up
            if up:
                if self.timesync is not None:
                    self.timesync.burst()
                outage = {} if down_at is None else {"down_s": round(time.monotonic() - down_at, 3)}
                self.event("link_up", host=self.host, at_ns=at_ns, **outage, **self.clock_status())
            else:
                down_at = time.monotonic()
                self.event("link_down", host=self.host, at_ns=at_ns, router=self.deployment.router_endpoint)

    def wait_for_components(self, names: list[str], timeout_s: float) -> bool:
        """Until every one of ``names`` (on any host) is alive."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and not self.cancel.is_set():
            if set(names) <= self.alive:
                return True
            self.cancel.wait(0.05)
        return set(names) <= self.alive

    # --- supervision --------------------------------------------------------------------------

    def _env(self) -> dict[str, str]:
        """The environment of every process of the launch."""
        env = dict(
            os.environ,
            SA_ROUTER=self.router,
            SA_RECORDING_ID=self.recording_id,
            SA_SEGMENT_EPOCH_NS=str(self.segment_epoch_ns),
            SA_SEGMENT_S=repr(self.segment_s),
            RERUN_FLUSH_TICK_SECS=os.environ.get("RERUN_FLUSH_TICK_SECS", repr(RERUN_FLUSH_TICK_S)),
            MIMALLOC_PURGE_DELAY=os.environ.get("MIMALLOC_PURGE_DELAY", str(MIMALLOC_PURGE_DELAY_MS)),
            PYTHONUNBUFFERED="1",
            **self.clock.env(),
        )
        if self.viewer_url:
            env["SA_RERUN_URL"] = self.viewer_url
        if self.deployment is not None:
            env.update(
                SA_HOST=self.host, SA_CLOCK_SYNC=self.clock_sync, SA_CLOCK_BOUND_MS=repr(self.deployment.bound_ms)
            )
        if self.stamp_window_s is not None:
            env["SA_STAMP_WINDOW_S"] = repr(float(self.stamp_window_s))
        return env

    def _popen(
        self, log_name: str, argv: list[str], stdin, niceness: int = 0, policy: int | None = None, stdout=None
    ) -> subprocess.Popen:
        """Start ``argv`` with its output (or only its stderr, with ``stdout``) in its log."""
        env = self._env()
        with open(self.run_dir / "logs" / f"{log_name}.log", "ab") as log:
            return subprocess.Popen(
                argv,
                stdout=log if stdout is None else stdout,
                stderr=subprocess.STDOUT if stdout is None else log,
                env=env,
                stdin=stdin,
                preexec_fn=lambda: _child_setup(niceness, policy),
            )

    def rewire(self, name: str, port: str, source: str) -> list[str]:
        """Keep a live rewiring of ``name``'s in port ``port`` (a ``connect_port`` call) in its argv
        as ``--connect PORT=SOURCE``: a restart, cold or a promoted spare (which gets the whole
        argv with its 'go'), comes back wired the same. Returns the argv."""
        child = self.children[name]
        child.argv += ["--connect", f"{port}={source}"]
        return child.argv

    def _spawn_spare(self, idle: bool = True) -> None:
        """Start the launch's fork server (runtime/fork_server.py): one process that imports and
        loads every component's code once and forks each component of the product and every
        restart, so that what they load is in memory once, shared copy-on-write, and a restart
        costs only the component's set-up. ``idle``: it loads at the lowest priority (a server
        started again while the loop runs) when this launcher may give the priority back to what
        it forks (runtime/priority.py); the one started with the launch loads at the loop's."""
        self._server_idle = idle and self._may_renice
        niceness = SPARE_NICENESS if self._server_idle else self.niceness
        policy = SPARE_POLICY if self._server_idle else None
        specs = list(dict.fromkeys(c.spec for c in self.children.values()))
        argv = [sys.executable, "-m", "shared_attention.runtime.run", SPARE_ARG, FORK_SERVER, *specs]
        self.spare = self._popen(SPARE_LOG, argv, subprocess.PIPE, niceness, policy, stdout=subprocess.PIPE)
        self._server_loaded = False

    def _fork(self, child: Child, cancel: threading.Event | None = None) -> ForkedProcess | None:
        """``child`` forked by the fork server; None (and the server stopped) when it cannot.
        ``cancel``: a set event ends the wait for the server at once (``LaunchCancelled``)."""
        server = self.spare
        if server is None:
            return None
        log = str(self.run_dir / "logs" / f"{child.name}.log")
        timeout_s = FORK_TIMEOUT_S if self._server_loaded else FORK_LOAD_TIMEOUT_S
        try:
            pid = ask_fork(server, child.argv[3:], log, self._env(), timeout_s, cancel)
        except ForkCancelled:
            raise LaunchCancelled("interrupted while the components were starting") from None
        except (RuntimeError, ValueError) as e:
            self.event("fork_server_failed", component=child.name, why=str(e))
            self.spare = None
            if server.poll() is None:
                server.kill()
                server.wait(5)
            return None
        self._server_loaded = True
        proc = ForkedProcess(pid, child.argv)
        if self._server_idle:
            try:
                set_niceness(self.niceness, pid, normal_policy=True)  # the loop's
            except OSError:
                proc.kill()  # could not be given its priority back: started cold instead
                proc.wait(5)
                return None
        return proc

    def _spawn(self, child: Child, first: bool = False) -> None:
        """Start ``child``: forked by the fork server when there is one (the simulator's first
        start apart: ``COLD_AT_START``), else a process of its own."""
        proc = None if first and child.name in COLD_AT_START else self._fork(child, self.cancel if first else None)
        child.proc = proc or self._popen(child.name, child.argv, subprocess.DEVNULL, self.niceness)
        child.starts += 1
        warm = {"warm": True} if proc is not None else {}
        self.event("started", component=child.name, pid=child.proc.pid, start=child.starts, **warm)

    def _died(self, child: Child, when: str = "") -> None:
        """A component's process ended: restart it, unless it reported a configuration error."""
        code = child.proc.returncode
        log = self.run_dir / "logs" / f"{child.name}.log"
        if code == CONFIG_ERROR_EXIT:
            child.failed = f"failed at setup (configuration error): {log_reason(log)}"
            self.event("config_error", component=child.name, why=log_reason(log), log=str(log))
            return
        self._restart(child, f"exited with {code}{' ' + when if when else ''}")

    def _restart(self, child: Child, why: str) -> None:
        now = time.monotonic()
        while child.restarts and now - child.restarts[0] > 60.0:
            child.restarts.popleft()
        if len(child.restarts) >= self.max_restarts:
            log = self.run_dir / "logs" / f"{child.name}.log"
            child.failed = (
                f"kept dying ({self.max_restarts} restarts within 60 s, last {why}): {log_reason(log)} (see {log})"
            )
            self.event("gave_up", component=child.name, why=why, reason=log_reason(log))
            return
        child.restarts.append(now)
        self.event("restart", component=child.name, why=why)
        self._spawn(child)
        if self.warm_spares and not self.stopping.is_set() and (self.spare is None or self.spare.poll() is not None):
            self._spawn_spare()  # the fork server is gone: a new one for the next restart

    def _supervise(self) -> None:
        """Restart each component whose process ends: woken by the exit itself (``wait_exits``),
        so that supervising costs nothing while every process runs."""
        pidfds: dict[int, int] = {}
        try:
            while not self.stopping.is_set():
                procs = [c.proc for c in self.children.values() if c.proc is not None and not c.failed]
                wait_exits(procs, pidfds, SUPERVISE_WAIT_S)
                for child in self.children.values():
                    p = child.proc
                    if p is not None and not child.failed and p.poll() is not None and not self.stopping.is_set():
                        self._died(child)
        finally:
            for fd in pidfds.values():
                os.close(fd)

    def _recording_loop(self) -> None:
        """The disk guard every minute; each finished segment merged (its parts deleted)."""
        next_check = time.monotonic() + CHECK_S
        while not self.stopping.wait(5.0):
            if time.monotonic() >= next_check:
                next_check += CHECK_S
                self._check_disk()
            # a segment is finished once every process has moved on (they look every 2 s)
            current = segment_index(time.time_ns() - 10_000_000_000, self.segment_epoch_ns, self.segment_s)
            with self._merge_lock:
                if self.stopping.is_set():
                    return
                if not self.router_host:
                    continue
                try:
                    merge_run(self.run_dir, self.keep_parts, below=current)
                except (RuntimeError, OSError, subprocess.TimeoutExpired) as e:
                    self.event("merge_failed", error=str(e)[:300])

    def _check_disk(self) -> None:
        was_stopped = self.disk.stopped
        c = self.disk.check(self.clock.elapsed_s())
        if c.state != "ok" and not was_stopped:
            self.event(
                f"disk_{c.state}",
                free_mb=round(c.free_bytes / 1e6, 1),
                rate_mb_s=round(c.rate_bytes_s / 1e6, 4),
                left_min=round(c.left_s / 60, 1),
            )

    def _on_alive(self, sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(name)
            else:
                self.alive.discard(name)
        if not self.stopping.is_set():
            self.event("alive" if sample.kind == zenoh.SampleKind.PUT else "lost", component=name)

    def _name_of(self, proc: subprocess.Popen) -> str:
        return next((c.name for c in self.children.values() if c.proc is proc), "?")

    def event(self, kind: str, **fields) -> None:
        row = {"t_s": round(self.clock.elapsed_s(), 3), "event": kind, **fields}
        with self._lock:
            if not self._events.closed:
                self._events.write(json.dumps(row) + "\n")
                self._events.flush()
        if not self.quiet and kind in (
            "restart",
            "gave_up",
            "config_error",
            "lost",
            "killed",
            "disk_warn",
            "disk_stop",
            "disk_stopped",
            "merge_failed",
            "link_down",
            "link_up",
            "no_priority",
        ):
            print(f"[launch] {kind}: {fields}", file=sys.stderr, flush=True)

    def pids(self) -> dict[str, int]:
        return {n: c.proc.pid for n, c in self.children.items() if c.proc and c.proc.poll() is None}

    def __enter__(self) -> Launch:
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        if not self.stopping.is_set():
            self.stop()
