"""A live rerun viewer for a session (``launch --viewer``, ``--web``; ``play --viewer``).

``--viewer`` spawns the native viewer, which also serves gRPC on a free loopback port; ``--web``
spawns a headless gRPC server with the browser viewer (``rerun --serve-web``). Every process of the
session then streams to ``rerun+http://127.0.0.1:<port>/proxy`` as well as to its file
(runtime/recording.py), and the launcher sends the default blueprint (runtime/rerun_blueprint.py).
Both bind to 127.0.0.1 only.

A web server ends with its session. The ``rerun`` on the PATH is a Python wrapper that runs the real
binary as its child: terminating the wrapper alone left the binary serving, re-parented to init.
So the viewer is the binary itself where the wheel has it, in a process group of its own that
``Viewer.stop`` terminates whole (then kills, after ``STOP_WAIT_S``); ``stop`` also runs at
interpreter exit, and on Linux a web server gets SIGTERM when the process that started it dies
(``PR_SET_PDEATHSIG``), so not even a killed launcher leaves one behind.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from shared_attention.runtime.recording import rerun_cli
from shared_attention.runtime.zenoh_session import free_tcp_port

KINDS = ("native", "web")
SETTLE_S = 1.5
#: how long ``stop`` waits for the server's group after SIGTERM, and again after SIGKILL
STOP_WAIT_S = 5.0
#: prctl(2)'s option: the signal a child gets when its parent dies
PR_SET_PDEATHSIG = 1


@dataclass
class Viewer:
    kind: str
    proc: subprocess.Popen
    grpc_port: int
    web_port: int = 0

    @property
    def url(self) -> str:
        return f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"

    @property
    def web_url(self) -> str:
        return f"http://127.0.0.1:{self.web_port}/?url={self.url}" if self.web_port else ""

    def stop(self) -> None:
        """Stop a web server and every process of its group; a native viewer window stays open
        for the user to close."""
        if self.kind == "web":
            stop_group(self.proc)


def stop_group(proc: subprocess.Popen, wait_s: float = STOP_WAIT_S) -> None:
    """SIGTERM to ``proc``'s process group (its own, from ``start_new_session``), SIGKILL to what
    is left after ``wait_s``; ``proc`` is reaped. Harmless on a process already gone."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        _signal_group(proc, sig)
        try:
            proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            continue
        _signal_group(proc, signal.SIGKILL)  # a child of the group that outlived its leader
        return


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)  # the group's id is the leader's pid (start_new_session)


def viewer_binary() -> str:
    """The rerun binary itself (the wheel's ``rerun_cli/rerun``), else the ``rerun`` command."""
    try:
        import rerun_cli as wheel
    except ImportError:
        return rerun_cli()
    exe = Path(wheel.__file__).parent / "rerun"
    return str(exe) if exe.is_file() and os.access(exe, os.X_OK) else rerun_cli()


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent dies (Linux; elsewhere nothing)."""
    os.setsid()
    if _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)


def _load_prctl():
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl  # looked up here, not in the forked child
    except (OSError, AttributeError):
        return None


_PRCTL = _load_prctl()


def start_viewer(kind: str, timeout_s: float = 15.0) -> Viewer:
    """Spawn the viewer and wait until its gRPC port accepts connections."""
    if kind not in KINDS:
        raise ValueError(f"viewer must be one of {KINDS}, got {kind!r}")
    grpc_port = free_tcp_port()
    argv = [viewer_binary(), "--bind", "127.0.0.1", "--port", str(grpc_port)]
    web_port = 0
    if kind == "web":
        web_port = free_tcp_port()
        argv += ["--serve-web", "--web-viewer-port", str(web_port)]
    spawn: dict = {"preexec_fn": _die_with_parent} if kind == "web" else {"start_new_session": True}
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **spawn)
    viewer = Viewer(kind, proc, grpc_port, web_port)
    atexit.register(viewer.stop)
    hint = " (no display here? --web serves the viewer to a browser)" if kind == "native" else ""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"rerun viewer exited with {proc.returncode} ({' '.join(argv)}){hint}")
        try:
            with socket.create_connection(("127.0.0.1", grpc_port), timeout=0.2):
                pass
        except OSError:
            time.sleep(0.1)
            continue
        try:  # a native viewer listens before it opens its window, and may die there
            proc.wait(SETTLE_S)
        except subprocess.TimeoutExpired:
            return viewer
        raise RuntimeError(f"rerun viewer exited with {proc.returncode} ({' '.join(argv)}){hint}")
    stop_group(proc)
    raise RuntimeError(f"rerun viewer did not listen on 127.0.0.1:{grpc_port} within {timeout_s:g} s")
