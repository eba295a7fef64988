"""By default nothing listens beyond loopback, and the router not even there: it
listens on a Unix socket in a 0700 directory.

Launches components as the launcher does (router in this process, one process per component),
then reads every socket of this process and of every descendant from ``/proc/<pid>/fd`` and
``/proc/<pid>/net/{tcp,tcp6,udp,udp6}``, and checks that each listening TCP socket and each
bound UDP socket is on 127.0.0.0/8 or ::1.
"""

from __future__ import annotations

import ipaddress
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from shared_attention.runtime.launcher import Launch

ECHO = "shared_attention.bench.echo:Echo"
TCP_LISTEN = "0A"
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads Linux /proc")


@dataclass(frozen=True)
class Sock:
    pid: int
    proto: str
    address: ipaddress.IPv4Address | ipaddress.IPv6Address
    port: int
    state: str

    @property
    def loopback(self) -> bool:
        a = self.address
        if isinstance(a, ipaddress.IPv6Address) and a.ipv4_mapped is not None:
            a = a.ipv4_mapped
        return a.is_loopback

    def __str__(self) -> str:
        return f"pid {self.pid} ({_comm(self.pid)}) {self.proto} {self.address}:{self.port} state {self.state}"


def _comm(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")[:120]
    except OSError:
        return "?"


def _address(hex_addr: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    """/proc/net/* addresses: 32-bit words in host byte order (little-endian here)."""
    raw = bytes.fromhex(hex_addr)
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4)) if sys.byteorder == "little" else raw
    family = socket.AF_INET if len(raw) == 4 else socket.AF_INET6
    return ipaddress.ip_address(socket.inet_ntop(family, words))


def socket_inodes(pid: int) -> set[int]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def inet_sockets(pid: int) -> list[Sock]:
    """The pid's own TCP and UDP sockets (the net tables list the whole namespace: filter by inode)."""
    mine = socket_inodes(pid)
    out = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        lines = Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]
        for line in lines:
            f = line.split()
            local, state, inode = f[1], f[3], int(f[9])
            if inode in mine:
                addr, port = local.split(":")
                out.append(Sock(pid, proto, _address(addr), int(port, 16), state))
    return out


def descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(p.name))
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in found:
                found.add(c)
                todo.append(c)
    return found


def exposed(pids: set[int]) -> tuple[list[Sock], list[Sock]]:
    """(every listening TCP or bound UDP socket, those of them not on loopback)."""
    bound = []
    for pid in sorted(pids):
        try:
            socks = inet_sockets(pid)
        except (FileNotFoundError, ProcessLookupError):
            continue  # a process that ended meanwhile
        bound += [s for s in socks if s.proto.startswith("udp") or s.state == TCP_LISTEN]
    return bound, [s for s in bound if not s.loopback]


def test_the_proc_reader_sees_a_wildcard_socket():
    # the check itself must be able to fail: a socket on 0.0.0.0 and one on loopback
    with socket.socket() as wild, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as local:
        wild.bind(("0.0.0.0", 0))
        wild.listen()
        local.bind(("127.0.0.1", 0))
        bound, bad = exposed({os.getpid()})
        wild_port, local_port = wild.getsockname()[1], local.getsockname()[1]
        assert any(s.port == wild_port and s.proto == "tcp" for s in bad)
        assert any(s.port == local_port and s.proto == "udp" and s.loopback for s in bound)
    assert _address("0100007F") == ipaddress.ip_address("127.0.0.1")
    assert _address("00000000000000000000000001000000") == ipaddress.ip_address("::1")
    assert Sock(0, "tcp6", _address("0000000000000000FFFF00000100007F"), 1, TCP_LISTEN).loopback


def _check_launch(lc: Launch) -> list[Sock]:
    pids = {os.getpid()} | descendants(os.getpid())
    assert set(lc.pids().values()) <= pids and len(lc.pids()) == len(lc.children)
    bound, bad = exposed(pids)
    assert not bad, "sockets beyond loopback:\n" + "\n".join(map(str, bad))
    assert lc.router.startswith("unixsock-stream/"), lc.router  # the default: no TCP port at all
    path = lc.router.removeprefix("unixsock-stream/")
    assert path in unix_listening(os.getpid()), (
        f"the router's listening socket {lc.router} was not found: the check would see nothing"
    )
    assert os.stat(os.path.dirname(path)).st_mode & 0o777 == 0o700
    return bound


def unix_listening(pid: int) -> set[str]:
    """Paths of the pid's listening Unix sockets (/proc/net/unix, filtered by inode)."""
    mine = socket_inodes(pid)
    out = set()
    for line in Path(f"/proc/{pid}/net/unix").read_text().splitlines()[1:]:
        f = line.split()
        if len(f) >= 8 and int(f[6]) in mine and f[5] == "01" and int(f[3], 16) & 0x10000:  # LISTEN, ACC
            out.add(f[7])
    return out


@pytest.mark.system
def test_echo_component_binds_only_loopback(tmp_path):
    with Launch(["echo"], tmp_path / "run", spec={"echo": ECHO}, record_rrd=False, quiet=True) as lc:
        bound = _check_launch(lc)
    assert all(s.loopback for s in bound)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.system
def test_the_whole_system_binds_only_loopback(tmp_path):
    """All real components, with the motion capture over NatNet (UDP) instead of Zenoh."""
    from shared_attention.runtime.registry import LAUNCH_ORDER

    natnet, data = _free_udp_port(), _free_udp_port()
    extra = {
        "sim": ["--natnet-port", str(natnet)],
        "mocap_client": ["--source", "natnet", "--natnet-command-port", str(natnet), "--natnet-data-port", str(data)],
    }
    lc = Launch(list(LAUNCH_ORDER), tmp_path / "run", record_rrd=False, quiet=True, extra_args=extra)
    try:
        # five processes importing pyrender, apriltags and rerun at once: slow on a loaded 2-core machine
        lc.start(timeout_s=float(os.environ.get("SA_TEST_SYSTEM_START_S", "40")))
    except Exception as e:  # a system that does not start proves nothing about its sockets: a failure
        lc.stop()
        pytest.fail(f"the real components did not start: {e}")
    try:
        mocap = lc.pids()["mocap_client"]
        deadline = time.monotonic() + 15.0  # the NatNet source binds its sockets in its own task
        while True:
            bound = _check_launch(lc)
            if any(s.pid == mocap and s.proto == "udp" for s in bound) or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        sim = lc.pids()["sim"]
        assert any(s.pid == sim and s.proto == "udp" and s.port == natnet for s in bound), (
            f"the sim's NatNet server (udp {natnet}) was not among the checked sockets"
        )
        assert any(s.pid == lc.pids()["mocap_client"] and s.proto == "udp" for s in bound)
    finally:
        lc.stop()
