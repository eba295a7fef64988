"""Two hosts over a real network stack (evaluation/hosts.py): two network namespaces, a veth pair,
TLS, the delaying relay; and the relay alone. The namespace test needs root and ``ip netns``."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from shared_attention.evaluation.hosts import netns_unavailable
from shared_attention.evaluation.tcp_relay import RELAY_NICENESS
from shared_attention.runtime.priority import LOOP_NICENESS

REPO = Path(__file__).resolve().parent.parent
WHY = netns_unavailable()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.system
def test_relay_delays_each_way_and_closes_both_sides():
    echo = socket.socket()
    echo.bind(("127.0.0.1", 0))
    echo.listen(1)

    def serve():
        c, _ = echo.accept()
        with c:
            while data := c.recv(4096):
                c.sendall(data)

    threading.Thread(target=serve, daemon=True).start()
    port = _free_port()
    relay = subprocess.Popen(
        [sys.executable, "-m", "shared_attention.evaluation.tcp_relay", "--listen", f"127.0.0.1:{port}"]
        + ["--to", f"127.0.0.1:{echo.getsockname()[1]}", "--delay-ms", "40"],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert "delay 40 ms each way" in relay.stdout.readline()
        if os.geteuid() == 0:  # the link runs above the loop's processes (the network is not on their cores)
            nice = int(Path(f"/proc/{relay.pid}/stat").read_text().rsplit(")", 1)[1].split()[16])
            assert nice == RELAY_NICENESS < LOOP_NICENESS, nice
        with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
            rtts = []
            for i in range(3):
                t0 = time.monotonic()
                s.sendall(f"ping{i}".encode())
                assert s.recv(100) == f"ping{i}".encode()  # in order, intact
                rtts.append(time.monotonic() - t0)
            assert min(rtts) >= 0.080  # 40 ms out and 40 ms back, at least
        echo.close()
    finally:
        relay.send_signal(signal.SIGTERM)
        relay.wait(10)
    assert relay.returncode == 0


def _namespaces() -> set[str]:
    r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    return {line.split()[0] for line in r.stdout.splitlines() if line.strip()}


@pytest.mark.system
@pytest.mark.timeout(480)
@pytest.mark.skipif(WHY is not None, reason=f"two network namespaces: {WHY}")
@pytest.mark.skipif(
    os.environ.get("SA_NETNS") != "1",
    reason="a two-host run (~3 min) whose clock error and phases depend on the 2-core machine's load: "
    "run with SA_NETNS=1 on a quiet machine (shared-attention bench two_hosts gives the numbers)",
)
def test_two_hosts_run_scores_and_tears_down(tmp_path: Path):
    """A short face_to_face across the namespaces: the rows carry hosts, link_delay_ms and a clock
    offset error within 1 ms for a workstation 250 ms ahead; nothing is left behind."""
    before = _namespaces()
    out = tmp_path / "rows.json"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    r = subprocess.run(
        [sys.executable, "-m", "shared_attention.cli", "eval", "face_to_face", "--hosts", "2"]
        + ["--duration", "12", "--link-delay-ms", "5", "--clock-offset-ms", "250", "--no-reference"]
        + ["--out", str(tmp_path / "runs"), "--json", str(out), "--quiet"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=420,
    )
    rows = json.loads(out.read_text())
    assert [x["variant"] for x in rows] == ["base"], r.stdout + r.stderr
    two = rows[0]
    assert two["hosts"] == 2 and two["link_delay_ms"] == 5
    assert two["clock_offset_error_ms"] is not None and two["clock_offset_error_ms"] <= 1.0, two
    assert set(two["clock_offset_errors_ms"]) == {"sim", "viman", "head_ctrl", "mocap_client", "geo"}
    # every phase right: the truth says nothing while the timeline is held (before the router host
    # starts it on every host), so GEO's start-up is no phase
    detail = two.get("phase_detail") or []
    assert detail and all(p["correct"] for p in detail), detail
    assert Path(two["rrd"]).is_file()  # both hosts' parts merged into one recording
    assert _namespaces() == before  # torn down
    ps = subprocess.run(["pgrep", "-f", two["run_dir"]], capture_output=True, text=True)
    assert not ps.stdout.strip(), "processes of the run are still alive"


def test_a_phase_whose_end_falls_in_the_outage_is_not_judged():
    """While the link is down GEO's attention cannot cross to the judge: a phase whose settle tail
    lies in the outage is marked and left out of the accuracy; the others still count."""
    from types import SimpleNamespace as NS

    from shared_attention.evaluation.hosts import _unjudged_in_outage

    base = 1_000_000_000_000
    rec = NS(truth=[NS(msg=NS(stamp_ns=base + int(t * 1e9), t_s=t)) for t in (0.0, 5.0, 10.0, 20.0)])
    detail = [
        {"start_s": 0.5, "end_s": 9.0, "correct": True},  # ended before the cut
        {"start_s": 9.5, "end_s": 14.0, "correct": False},  # its tail (13.7-14.0) in the outage 12-15
        {"start_s": 15.2, "end_s": 20.0, "correct": False},  # after: a real miss, still counted
    ]
    row = {"phase_detail": detail, "phase_accuracy": 1 / 3}
    out = _unjudged_in_outage(row, rec, base + 12 * 10**9, base + 15 * 10**9, tail_s=0.3)
    assert out["phases_in_outage"] == 1 and [p.get("in_outage", False) for p in detail] == [False, True, False]
    assert out["phase_accuracy"] == 0.5
    assert _unjudged_in_outage(row, rec, None, None, 0.3) == {"phases_in_outage": 0}


def test_the_latency_reference_is_both_single_host_runs():
    from shared_attention.evaluation.run import reference_p95_ms

    assert reference_p95_ms([{"latency_p95_ms": 34.5}, {"latency_p95_ms": 45.5}]) == 40.0
    assert reference_p95_ms([{"latency_p95_ms": 30.0}, {"latency_p95_ms": None}]) == 30.0
    assert reference_p95_ms([]) is None
