"""The command line: argument parsing, and ps / call against a running component."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from shared_attention.runtime.cli import parse_call_args
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.launcher import Launch


def test_call_arguments():
    assert parse_call_args([]) == {}
    assert parse_call_args(["0.6"]) == {"value": 0.6}
    assert parse_call_args(["point=[1, 2, 3]", "name=cup"]) == {"point": [1, 2, 3], "name": "cup"}
    assert parse_call_args(['{"a": 1}']) == {"a": 1}
    with pytest.raises(ValueError):
        parse_call_args(["a=1", "oops"])


def test_scaled_clock_runs_slower():
    c = Clock(epoch_ns=1_000_000_000, scale=0.5)
    assert c.wall_s(1.0) == 2.0
    assert set(c.env()) == {"SA_CLOCK_EPOCH_NS", "SA_CLOCK_SCALE"}
    with pytest.raises(ValueError):
        import os

        os.environ["SA_CLOCK_SCALE"] = "-1"
        try:
            Clock.from_env()
        finally:
            del os.environ["SA_CLOCK_SCALE"]


def _cli(*args: str, router: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "shared_attention.runtime.cli", *args, "--router", router],
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.system
def test_ps_and_call_against_a_live_component(tmp_path):
    with Launch(
        ["echo"], tmp_path / "run", spec={"echo": "shared_attention.bench.echo:Echo"}, record_rrd=False, quiet=True
    ) as lc:
        ps = _cli("ps", "--json", "-", router=lc.router)
        assert ps.returncode == 0, ps.stderr
        rows = json.loads(ps.stdout)
        assert [r["component"] for r in rows] == ["echo"]
        assert rows[0]["pid"] == lc.pids()["echo"]
        assert {p["key"] for p in rows[0]["ports"]} >= {"sa/driver/ping", "sa/echo/pong", "sa/echo/state"}
        ok = _cli("call", "echo", "add", "a=2", "b=3", router=lc.router)
        assert ok.returncode == 0 and json.loads(ok.stdout) == 5
        bad = _cli("call", "echo", "gain", "-5", router=lc.router)
        assert bad.returncode == 1 and "invalid" in bad.stderr
