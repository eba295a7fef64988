"""Another local user cannot open a Zenoh session to a running launch's router.

The router listens on a Unix socket in the launching user's 0700 private directory. A client run
as ``nobody`` (setpriv) tries to open a session to it and to list the live components; it must
fail. The control: the same client, as ``nobody``, against a launch whose router listens on
loopback TCP (the old default), succeeds and sees the component, so the first failure is the
isolation, not a client that cannot run at all.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from shared_attention.runtime.launcher import Launch
from shared_attention.runtime.zenoh_session import free_tcp_port

ECHO = "shared_attention.bench.echo:Echo"
ROOT = Path(__file__).resolve().parents[1]
CLIENT = """
import sys
from shared_attention.runtime.client import Client
try:
    c = Client(sys.argv[1], connect_timeout_s=1.5)
except Exception as e:
    print(f"refused: {type(e).__name__}: {e}")
    sys.exit(3)
print("alive:", ",".join(c.alive()))
c.close()
"""

pytestmark = [
    pytest.mark.system,
    pytest.mark.skipif(os.geteuid() != 0, reason="running a client as another user needs root"),
    pytest.mark.skipif(shutil.which("setpriv") is None, reason="setpriv (util-linux) is not installed"),
]


def as_nobody(endpoint: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["setpriv", "--reuid=nobody", "--regid=nogroup", "--clear-groups", sys.executable, "-c", CLIENT, endpoint],
        capture_output=True,
        text=True,
        timeout=30,
        cwd="/",
        env={"PYTHONPATH": str(ROOT), "PATH": os.environ.get("PATH", "")},
    )


@pytest.fixture
def private(monkeypatch):
    d = tempfile.mkdtemp(prefix="sa-", dir="/tmp")
    os.chmod(d, 0o755)  # even an XDG_RUNTIME_DIR open to all: the private dir below it is 0700
    monkeypatch.setenv("XDG_RUNTIME_DIR", d)
    yield Path(d)
    shutil.rmtree(d, ignore_errors=True)


def test_nobody_cannot_connect_to_a_launch(private, tmp_path):
    probe = as_nobody("tcp/127.0.0.1:1")
    if "ModuleNotFoundError" in probe.stdout + probe.stderr or "Permission denied" in probe.stderr:
        pytest.skip(f"nobody cannot run this checkout's Python: {probe.stderr[-300:]}")
    with Launch(["echo"], tmp_path / "run", spec={"echo": ECHO}, record_rrd=False, quiet=True) as lc:
        assert lc.router.startswith("unixsock-stream/")
        d = Path(lc.router.removeprefix("unixsock-stream/")).parent
        assert d.stat().st_mode & 0o777 == 0o700 and d.stat().st_uid == os.getuid()
        r = as_nobody(lc.router)
        assert r.returncode == 3 and "refused" in r.stdout, r.stdout + r.stderr
        state = list(d.glob("launch-*.json"))
        assert state and all(p.stat().st_mode & 0o777 == 0o600 for p in state)


def test_control_nobody_can_connect_to_a_loopback_tcp_router(private, tmp_path):
    with Launch(
        ["echo"],
        tmp_path / "run",
        spec={"echo": ECHO},
        record_rrd=False,
        quiet=True,
        router=f"tcp/127.0.0.1:{free_tcp_port()}",
    ) as lc:
        r = as_nobody(lc.router)
        if "ModuleNotFoundError" in r.stdout + r.stderr:
            pytest.skip(f"nobody cannot import this checkout: {r.stderr[-300:]}")
        assert r.returncode == 0 and "alive: echo" in r.stdout, r.stdout + r.stderr
