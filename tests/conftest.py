"""Test set-up: the repository root on sys.path, EGL for pyrender, one recorded face_to_face
session shared by the files that only read it, and the suite's last check: no process it started
is left running.

Markers (registered in pyproject.toml): ``system`` on every test that starts processes or a Zenoh
session (``pytest -m "not system"`` is the unit suite), ``slow`` on the few that run a scenario's
timeline for tens of seconds. The suite runs on two workers (pytest-xdist, ``--dist loadgroup``,
set in pyproject.toml; ``-n 0`` runs it in this process): the system tests are grouped so that a
module's shared launch is made once and no two whole systems run at the same time.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))

#: every process the suite starts inherits this variable (a component, a router, a launcher, a viewer)
SUITE_MARK_VAR = "SA_TEST_SUITE"
SUITE_MARK = (
    f"{os.getpid()}-{Path('/proc/self/stat').read_text().rsplit(')', 1)[1].split()[19]}"
    if (sys.platform.startswith("linux"))
    else str(os.getpid())
)  # this process's pid and start: the same value however often this file is imported
os.environ[SUITE_MARK_VAR] = SUITE_MARK
#: how long processes that are stopping may take to go before the leftover check names them
LEFTOVER_GRACE_S = 5.0
#: the recorded session: face_to_face's toolbox phase runs ~3 s to ~8.5 s, the small box's from ~10 s
RECORDED_DURATION_S = 11.0


# --- the processes the suite leaves --------------------------------------------------------------


def proc_table() -> dict[int, dict]:
    """Every live, non-zombie process: ``{pid: {ppid, start, cmdline, environ}}`` (what is readable)."""
    table = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmdline = (d / "cmdline").read_bytes()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] in ("Z", "X"):
            continue  # exited; its parent has not reaped it yet
        try:
            environ = (d / "environ").read_bytes()
        except OSError:
            environ = b""
        table[int(d.name)] = {"ppid": int(fields[1]), "start": int(fields[19]), "cmdline": cmdline, "environ": environ}
    return table


def descendants_of(pid: int, table: dict[int, dict]) -> set[int]:
    children: dict[int, list[int]] = {}
    for p, row in table.items():
        children.setdefault(row["ppid"], []).append(p)
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in found:
                found.add(c)
                todo.append(c)
    return found


def leftovers(
    table: dict[int, dict], before: set[tuple[int, int]], me: int, mark: bytes, folders: list[bytes]
) -> dict[int, str]:
    """The processes of ``table`` the suite started and left: descendants of ``me``, or carrying the
    suite's mark in their environment, or one of its run folders in their command line; never one
    that ran before the suite (``before``: (pid, start) pairs) nor ``me``."""
    mine = descendants_of(me, table)
    out = {}
    for pid, row in table.items():
        if pid == me or (pid, row["start"]) in before:
            continue
        ours = pid in mine or mark in row["environ"].split(b"\0") or any(f in row["cmdline"] for f in folders)
        if ours:
            out[pid] = row["cmdline"].replace(b"\0", b" ").decode(errors="replace").strip()[:200]
    return out


_BEFORE: set[tuple[int, int]] = set()


def pytest_sessionstart(session: pytest.Session) -> None:
    _BEFORE.update((pid, row["start"]) for pid, row in proc_table().items())


def _run_folders(config: pytest.Config) -> list[bytes]:
    factory = getattr(config, "_tmp_path_factory", None)
    base = getattr(factory, "_basetemp", None)
    return [str(base).encode()] if base is not None else []


_LEFT_IN_WORKERS: list[str] = []


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error) -> None:
    """pytest-xdist's controller: what a worker found left (its ``workeroutput``)."""
    _LEFT_IN_WORKERS.extend(getattr(node, "workeroutput", {}).get("leftovers", []))


def _left_by_this_process(config: pytest.Config) -> list[str]:
    """The processes this pytest process started and left, ended once named."""
    mark = f"{SUITE_MARK_VAR}={SUITE_MARK}".encode()
    folders = _run_folders(config)
    end = time.monotonic() + LEFTOVER_GRACE_S
    while (left := leftovers(proc_table(), _BEFORE, os.getpid(), mark, folders)) and time.monotonic() < end:
        time.sleep(0.2)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return [f"pid {pid}: {cmd}" for pid, cmd in sorted(left.items())]


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """Fail the run when a process it started is still there (and end those processes). Under
    pytest-xdist each worker checks its own and hands the list to the controller, which fails."""
    if not sys.platform.startswith("linux"):
        return
    config = session.config
    if config.pluginmanager.has_plugin("dsession"):  # the controller: it starts only its workers
        lines = list(_LEFT_IN_WORKERS)
    else:
        lines = _left_by_this_process(config)
        if hasattr(config, "workeroutput"):
            config.workeroutput["leftovers"] = lines
            return
    if not lines:
        return
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write("\n")
        reporter.write_sep("=", f"still running, started by the suite: {len(lines)}", red=True)
        for line in lines:
            reporter.write_line(line)
    else:
        print("\n".join(["processes started by the suite are still running:", *lines]), file=sys.stderr)
    session.exitstatus = pytest.ExitCode.TESTS_FAILED


# --- one recorded session for the files that read it ---------------------------------------------


@pytest.fixture(scope="session")
def recorded_session(tmp_path_factory) -> dict:
    """A face_to_face session launched with ``--record`` for ``RECORDED_DURATION_S`` of its
    timeline: its run folder, the merged ``.rrd``, and the head poses and GEO events collected live
    from the ports while it ran (not from the recording), for the tests that check the recording."""
    from shared_attention.interfaces.messages import AttentionEvent, HeadPose
    from shared_attention.runtime.session import LiveSession
    from shared_attention.scene.scenario import resolve

    run_dir = tmp_path_factory.mktemp("recorded")
    stop = threading.Event()
    with LiveSession(str(resolve("face_to_face")), run_dir, record=True, startup_timeout_s=120) as s:
        heads = s.client.collect("mocap_client", "head_pose", HeadPose)
        events = s.client.collect("geo", "events", AttentionEvent)
        collected_from_ns = s.clock.now_ns()
        while s.elapsed_s() < RECORDED_DURATION_S and not stop.wait(0.1):
            pass
        heads, events = list(heads), list(events)
    result = s.result()
    assert result["reaped"] and result["rrd"], result
    return {
        "rrd": Path(result["rrd"]),
        "heads": heads,
        "events": events,
        "events_from_ns": collected_from_ns,  # when the collection began (the live events before it are not seen)
        "dir": run_dir,
        "duration_s": RECORDED_DURATION_S,
        "result": result,
    }


# --- the system marker, checked ------------------------------------------------------------------


class UnmarkedSystemTest(AssertionError):
    """A test without the ``system`` marker started a process or opened a Zenoh session."""


#: tools a unit test may run: the library look-up of ctypes, git for the file list, and fontconfig's
#: list that matplotlib runs once to build its font cache (a first run on a new machine)
UNIT_TOOLS = frozenset({"git", "ldconfig", "gcc", "cc", "ld", "objdump", "fc-list"})


@pytest.fixture(autouse=True)
def _system_marker_is_complete(request, monkeypatch):
    """A test that is not marked ``system`` may start neither a process (other than ``UNIT_TOOLS``)
    nor a Zenoh session, so that ``-m "not system"`` really is the suite without them."""
    if request.node.get_closest_marker("system") is not None:
        yield
        return
    import subprocess

    import zenoh

    def refused(what: str) -> UnmarkedSystemTest:
        return UnmarkedSystemTest(f"{request.node.nodeid} {what}: mark it @pytest.mark.system")

    execute_child = subprocess.Popen._execute_child

    def guarded_child(self, args, *rest, **kwargs):
        argv = [args] if isinstance(args, (str, bytes, os.PathLike)) else list(args)
        tool = Path(os.fsdecode(argv[0]).split()[0]).name if argv else ""
        if tool not in UNIT_TOOLS:
            raise refused(f"starts a process ({tool})")
        return execute_child(self, args, *rest, **kwargs)

    def refuse(what: str):
        def guard(*args, **kwargs):
            raise refused(what)

        return guard

    monkeypatch.setattr(subprocess.Popen, "_execute_child", guarded_child)
    monkeypatch.setattr(os, "fork", refuse("forks a process"))
    monkeypatch.setattr(zenoh, "open", refuse("opens a Zenoh session"))
    yield


# --- running on two workers (pytest-xdist, ``-n 2 --dist loadgroup``) -----------------------------

#: the files that launch the whole system or a timeline-bound part of it: one worker runs them one
#: after the other, so that two such systems never share the cores (their latencies are asserted)
WHOLE_SYSTEM_FILES = frozenset(
    {
        "test_bench_bill.py",
        "test_bench_cpu_share.py",
        "test_cli_failfast.py",
        "test_evaluation_loop.py",
        "test_faults_loop.py",
        "test_faults_sensors.py",
        "test_faults_garbage.py",
        "test_hands_processes.py",
        "test_head_ctrl_component.py",
        "test_launch_options.py",
        "test_launcher_supervise.py",
        "test_mocap_natnet_launch.py",
        "test_playback.py",
        "test_ros2_live.py",
        "test_ros2_robot_live.py",
        "test_security_loopback.py",
        "test_service_declarations.py",
        "test_session_export.py",
        "test_soak.py",
        "test_viewer_reaped.py",
    }
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group the tests for ``--dist loadgroup``: the whole-system files' system tests in one group,
    every other file's tests in a group of their own (a module's fixtures are made once and its tests
    run in file order, as they do serially)."""
    for item in items:
        name = item.path.name
        if item.get_closest_marker("system") is None:
            item.add_marker(pytest.mark.xdist_group(name))
            continue
        item.add_marker(pytest.mark.xdist_group("whole_system" if name in WHOLE_SYSTEM_FILES else name))
