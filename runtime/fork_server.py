"""The launch's fork server: one preloaded process that forks every component of the product.

The server (``run spare --fork-server SPEC...``, started by runtime/launcher.py) imports every
component's code and does their costly loads (``preload``) once, freezes what that made out of the
collector's way, and then forks a component for each ``fork {"argv": [...], "log": FILE, "env":
{...}}`` line on its stdin, answering ``pid N`` (or ``error WHY``) on its stdout. A forked
component shares the server's pages copy-on-write (the libraries' relocated data, the modules'
objects): each component's private memory is then only what it makes and writes itself. A
restart is one more fork: nothing to import, nothing to warm up behind it.

Nothing is opened before the fork that a child could not keep: no Zenoh session (each component
opens its own after the fork), no rerun recording stream, no OpenGL context (``preload`` only
imports).

Each component is forked twice (the middle process exits at once), so that it is re-parented to
the launcher, which makes itself a child subreaper (``become_subreaper``): the launcher waits for
it, reads its exit code and restarts it as it does a process it started itself
(``ForkedProcess``). Its parent-death signal is set once it is the launcher's, so that it dies
with the launcher, not with the middle process.
"""

from __future__ import annotations

import ctypes
import gc
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable

from shared_attention.runtime.live_launches import pid_alive

_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None
_PR_SET_PDEATHSIG, _PR_SET_CHILD_SUBREAPER = 1, 36
#: runtime/run.py's ``spare --fork-server SPEC...`` starts the server
FORK_SERVER = "--fork-server"
#: how long a forked component waits to be re-parented to the launcher (the middle process exits at once)
REPARENT_WAIT_S = 5.0
#: how often a wait for the server's answer looks at the launch's cancel event
CANCEL_POLL_S = 0.05


def become_subreaper() -> bool:
    """Make this process the reaper of its orphaned descendants (Linux 3.4), so that a component
    forked by the fork server becomes its child; False where that is not possible."""
    if _libc is None:
        return False
    return _libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0


class ForkedProcess:
    """A component forked by the fork server and re-parented to this process: the part of
    ``subprocess.Popen`` that the launcher uses (``pid``, ``returncode``, ``poll``, ``wait``,
    ``send_signal``, ``terminate``, ``kill``)."""

    stdin = None

    def __init__(self, pid: int, args: list[str]):
        self.pid, self.args = pid, args
        self.returncode: int | None = None
        self._lock = threading.Lock()

    def poll(self) -> int | None:
        with self._lock:
            if self.returncode is None:
                try:
                    pid, status = os.waitpid(self.pid, os.WNOHANG)
                except ChildProcessError:  # not ours to wait for (never re-parented): gone
                    self.returncode = -signal.SIGKILL if not pid_alive(self.pid) else None
                    return self.returncode
                if pid == self.pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() >= end:
                raise subprocess.TimeoutExpired(self.args, timeout)
            time.sleep(0.01)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def fork_request(argv: list[str], log: str, env: dict[str, str]) -> bytes:
    """The line that asks the server for one component."""
    return f"fork {json.dumps({'argv': argv, 'log': log, 'env': env})}\n".encode()


class ForkCancelled(RuntimeError):
    """The launch was cancelled while the server was still loading or forking."""


def ask_fork(
    server: subprocess.Popen,
    argv: list[str],
    log: str,
    env: dict[str, str],
    timeout_s: float,
    cancel: threading.Event | None = None,
) -> int:
    """Have ``server`` fork a component (``argv``: runtime/run.py's, after the module); its pid.
    ``RuntimeError`` when the server is gone, refuses or does not answer within ``timeout_s``;
    ``ForkCancelled`` as soon as ``cancel`` is set (a Ctrl-C while the server still loads)."""
    if server.poll() is not None:
        raise RuntimeError(f"the fork server exited with {server.returncode}")
    try:
        server.stdin.write(fork_request(argv, log, env))
        server.stdin.flush()
    except OSError as e:
        raise RuntimeError(f"the fork server does not listen: {e}") from None
    line = _read_line(server.stdout, timeout_s, cancel)
    if line is None and cancel is not None and cancel.is_set():
        raise ForkCancelled("cancelled while the fork server was loading")
    if line is None:
        raise RuntimeError(f"the fork server did not answer within {timeout_s:g} s")
    word, _, rest = line.partition(" ")
    if word != "pid":
        raise RuntimeError(f"the fork server: {line or 'closed its output'}")
    return int(rest)


def _read_line(stream, timeout_s: float, cancel: threading.Event | None = None) -> str | None:
    """One line from a pipe, or None after ``timeout_s`` or once ``cancel`` is set (the server
    answers one line a request)."""
    fd = stream.fileno()
    data = b""
    end = time.monotonic() + timeout_s
    while not data.endswith(b"\n"):
        left = end - time.monotonic()
        if left <= 0 or (cancel is not None and cancel.is_set()):
            return None
        if not select.select([fd], [], [], min(left, CANCEL_POLL_S))[0]:
            continue
        chunk = os.read(fd, 1)
        if not chunk:
            break
        data += chunk
    return data.decode(errors="replace").strip()


# --- the server's side ----------------------------------------------------------------------------


def serve_forks(
    load: Callable[[], None],
    run_component: Callable[[list[str]], int],
    stdin=None,
    stdout=None,
) -> int:
    """``load()`` every component's code, then fork ``run_component(argv)`` for each ``fork``
    request on ``stdin`` (one ``pid N`` or ``error WHY`` line on ``stdout`` each) until it closes."""
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    load()
    gc.collect()
    gc.freeze()  # the loaded objects stay where they are: a child's collections do not copy their pages
    launcher = os.getppid()
    for line in stdin:
        word, _, rest = line.strip().partition(" ")
        if not word:
            continue
        try:
            req = json.loads(rest) if word == "fork" else None
            if not isinstance(req, dict) or not isinstance(req.get("argv"), list):
                raise ValueError(f'want \'fork {{"argv": [...], "log": FILE, "env": {{...}}}}\', got {line.strip()!r}')
            pid = _double_fork(req, launcher, run_component)
        except (ValueError, OSError) as e:
            stdout.write(f"error {e}\n")
        else:
            stdout.write(f"pid {pid}\n")
        stdout.flush()
    return 0


def _double_fork(req: dict, launcher: int, run_component: Callable[[list[str]], int]) -> int:
    """Fork the component of ``req`` through a middle process that exits at once; its pid."""
    r, w = os.pipe()
    middle = os.fork()
    if middle == 0:  # the middle process
        try:
            os.close(r)
            pid = os.fork()
            if pid == 0:
                os.close(w)
                _become_component(req, launcher, run_component)  # never returns
            os.write(w, str(pid).encode())
        finally:
            os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        said = f.read()
    os.waitpid(middle, 0)
    if not said:
        raise OSError("the middle process forked nothing")
    return int(said)


def set_cmdline(args: list[str]) -> bool:
    """Show ``args`` as this process's command line (``ps``, ``pgrep -f``, /proc/PID/cmdline): a
    forked component would otherwise show the server's. Written over the original arguments'
    memory, cut to their length; False where /proc or ctypes cannot do it."""
    try:
        with open("/proc/self/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        start, end = int(fields[45]), int(fields[46])  # arg_start, arg_end (fields 48 and 49)
    except (OSError, ValueError, IndexError):
        return False
    size = end - start
    if size <= 1:
        return False
    data = "\0".join(args).encode()[: size - 1]
    ctypes.memmove(start, data.ljust(size, b"\0"), size)
    return True


def _become_component(req: dict, launcher: int, run_component: Callable[[list[str]], int]) -> None:
    """In the forked component: its environment, its log as stdout and stderr, no stdin, its
    parent-death signal once the launcher is its parent; then run it."""
    code = 1
    try:
        end = time.monotonic() + REPARENT_WAIT_S
        while os.getppid() != launcher and time.monotonic() < end:
            time.sleep(0.001)
        if _libc is not None:
            _libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != launcher:  # the launcher is gone (or is no subreaper): nobody to serve
            os._exit(1)
        env = req.get("env")
        if isinstance(env, dict):
            os.environ.clear()
            os.environ.update({str(k): str(v) for k, v in env.items()})
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.close(null)
        if req.get("log"):
            fd = os.open(req["log"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            os.close(fd)
        sys.stdin = open(0, closefd=False)  # noqa: SIM115 (the process's own descriptors)
        sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
        argv = [str(a) for a in req["argv"]]
        sys.argv = ["shared_attention.runtime.run", *argv]
        set_cmdline([sys.executable, "-m", "shared_attention.runtime.run", *argv])
        code = run_component(argv)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except BaseException:
        import traceback

        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
