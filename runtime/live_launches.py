"""Where live launches are found, and where their routers listen: one private directory per user.

Every launch makes its router listen on a Unix socket (Zenoh's ``unixsock-stream`` transport) in
the user's private directory (``$XDG_RUNTIME_DIR/shared-attention``, else
``/tmp/shared-attention-<uid>``), mode 0700 and owned by the user, so that no other local user can
reach the router: the socket takes the process's umask, the directory keeps others out. Next to
the socket the launch writes its state file ``launch-<pid>.json`` (mode 0600: router, run
directory, pid). ``ps`` and ``call`` find live launches by checking each state file's process, not
by trusting one file: a stale file (its launcher gone) is removed, with its socket and Zenoh's
lock file beside it, whenever launches are listed and whenever a launch registers (a killed
launcher's three files do not pile up on a machine that runs studies for months). Each component
listens on a socket of its own there too (``p-<pid>-<hex>.sock``, as a peer of the router), swept
the same way once its process is gone.
"""

from __future__ import annotations

import json
import os
import stat
import time
import uuid
from pathlib import Path


class PrivateDirError(RuntimeError):
    """The private directory exists but is not safe (another owner, or open to others)."""


def private_dir() -> Path:
    """The user's private directory, created 0700 if missing; refused if another user owns it."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    d = Path(base) / "shared-attention" if base else Path("/tmp") / f"shared-attention-{os.getuid()}"
    try:
        d.mkdir(mode=0o700, parents=base is not None)
    except FileExistsError:
        pass
    st = os.lstat(d)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
        raise PrivateDirError(f"{d} is not a directory owned by uid {os.getuid()}: refusing to use it")
    if st.st_mode & 0o077:
        os.chmod(d, 0o700)  # ours, but opened up: close it again
    return d


def new_router_endpoint() -> str:
    """A fresh Unix-socket endpoint in the private directory (short: sun_path holds 108 bytes)."""
    return f"unixsock-stream/{private_dir() / f'r-{uuid.uuid4().hex[:10]}.sock'}"


def new_peer_endpoint() -> str:
    """A component's own Unix-socket endpoint (runtime/zenoh_session.py: a peer of the local
    router), named after its process so that a killed component's socket is swept."""
    return f"unixsock-stream/{private_dir() / f'p-{os.getpid()}-{uuid.uuid4().hex[:6]}.sock'}"


def sweep_peer_sockets(d: Path) -> None:
    """Remove the sockets (and Zenoh's lock files) of peers whose process is gone."""
    for sock in d.glob("p-*.sock"):
        try:
            pid = int(sock.name.split("-")[1])
        except (IndexError, ValueError):
            continue
        if not pid_alive(pid):
            _remove_socket(sock)


def socket_path(endpoint: str) -> Path | None:
    prefix = "unixsock-stream/"
    return Path(endpoint[len(prefix) :]) if endpoint.startswith(prefix) else None


def register(router: str, run_dir: Path, pid: int | None = None, deployment: str | None = None) -> Path:
    """Write this launch's state file (0600); returns its path. ``deployment``: the deployment file
    of a launch that is one host's share (the launches of one deployment reach the same system)."""
    pid = pid or os.getpid()
    live_launches()  # the stale ones swept first
    path = private_dir() / f"launch-{pid}.json"
    tmp = path.with_suffix(".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        info = {"router": router, "run_dir": str(Path(run_dir).resolve()), "pid": pid, "started": time.time()}
        if deployment:
            info["deployment"] = str(Path(deployment).resolve())
        json.dump(info, f)
    os.replace(tmp, path)
    return path


def unregister(path: Path | None, router: str | None = None) -> None:
    """Remove a launch's state file, its router's socket and the socket's lock file (Zenoh's)."""
    if path is not None:
        _unlink(path)
    sock = socket_path(router or "")
    if sock is not None:
        _remove_socket(sock)


def _remove_socket(sock: Path) -> None:
    """A Unix socket and Zenoh's lock file beside it, if there."""
    _unlink(sock)
    _unlink(sock.with_name(sock.name + ".lock"))


def _unlink(p: Path) -> None:
    try:
        p.unlink()
    except OSError:
        pass


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user's counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def live_launches() -> list[dict]:
    """The live launches of this user, oldest first; stale state files are removed."""
    try:
        d = private_dir()
    except (OSError, PrivateDirError):
        return []
    sweep_peer_sockets(d)
    out = []
    for path in sorted(d.glob("launch-*.json")):
        try:
            info = json.loads(path.read_text())
            pid = int(info["pid"])
            str(info["router"]), str(info["run_dir"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if not pid_alive(pid):
            unregister(path, info["router"])
            continue
        out.append({**info, "state_file": str(path)})
    return sorted(out, key=lambda x: x.get("started", 0.0))


def pick(run: str | None) -> tuple[list[dict], str | None]:
    """(the live launches, an error line or None): all of them, or the one whose run directory is
    ``run`` (``--run DIR``)."""
    launches = live_launches()
    if run is None:
        return launches, None if launches else "no launch is running (start one with: shared-attention launch)"
    want = Path(run).resolve()
    chosen = [x for x in launches if Path(x["run_dir"]) == want]
    if chosen:
        return chosen, None
    runs = ", ".join(x["run_dir"] for x in launches) or "none"
    return [], f"no live launch runs in {want} (live launches: {runs})"
