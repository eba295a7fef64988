"""``shared-attention call`` against real components: arguments that break the
contract, activities that fail, and ``connect_port`` that keeps the old wiring when the new source
is bad. Each call exits non-zero with one clear line on stderr, no traceback, within 10 s."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.messages import JointState
from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch
from shared_attention.runtime.zenoh_session import free_tcp_port

from tests.waiting import wait_until

pytestmark = pytest.mark.system

ECHO = "shared_attention.bench.echo:Echo"
CALL_LIMIT_S = 10.0


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    run = tmp_path_factory.mktemp("cli_contracts")
    lc = Launch(["echo", "head_ctrl", "geo"], run, spec={"echo": ECHO}, record_rrd=False, quiet=True)
    try:
        lc.start(timeout_s=60)
        client = Client(lc.router)
        try:
            yield lc, client
        finally:
            client.close()
    finally:
        pids = [c.proc.pid for c in lc.children.values() if c.proc is not None]
        lc.stop()
        assert not any(_alive(pid) for pid in pids)
        for name in ("echo", "head_ctrl", "geo"):
            log = (run / "logs" / f"{name}.log").read_text()
            assert "Traceback" not in log, log[-3000:]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def call(router: str, *args: str) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    p = subprocess.run(
        [sys.executable, "-m", "shared_attention.runtime.cli", "call", *args, "--router", router],
        capture_output=True,
        text=True,
        timeout=CALL_LIMIT_S + 20,
    )
    return p, time.monotonic() - t0


def one_clear_error(p: subprocess.CompletedProcess, elapsed_s: float, *words: str) -> str:
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    err = p.stderr.strip()
    assert err.startswith("error: ") and "\n" not in err, p.stderr
    assert "Traceback" not in p.stderr + p.stdout
    for w in words:
        assert w in err, err
    assert elapsed_s < CALL_LIMIT_S, elapsed_s
    return err


@pytest.mark.parametrize(
    "args, words",
    [
        (("head_ctrl", "look_at", "point=[NaN,0,0]"), ("invalid: head_ctrl look_at: point=[NaN, 0, 0]", "not finite")),
        (("head_ctrl", "look_at", "point=[1,2]"), ("point=[1, 2]: has 2 elements, not 3", "[x, y, z]")),
        (("head_ctrl", "look_at", "point=[100,0,0]"), ("head_ctrl look_at #", "failed", "more than 100 m")),
        (
            ("geo", "what_does_agent_see", "agent=[1]"),
            ("invalid: geo what_does_agent_see: agent=[1]", "is a list, not a string"),
        ),
        (
            ("head_ctrl", "look_at", "point=[1,0,1]", "tolerance_deg=true"),
            ("tolerance_deg=true: is a bool, not a number", "(0, 45]"),
        ),
        (("head_ctrl", "look_at", "point=[1,0,1]", "tolerence_deg=1"), ("tolerence_deg=1: unknown argument",)),
        (("geo", "mu", "1.5"), ("geo mu: value=1.5: is above 1",)),
        (("geo", "cone_deg", "500"), ("value=500: is above fov_deg = ",)),
        (("geo", "dwell_s", "Infinity"), ("value=Infinity: is not finite",)),
        (("echo", "count", "n=50", "fail_at=3"), ("echo count #", "failed: failed: count reached 3")),
    ],
)
def test_bad_calls_exit_non_zero_with_one_clear_line(system, args, words):
    lc, _ = system
    one_clear_error(*call(lc.router, *args), *words)


def test_an_activity_is_waited_for_and_its_result_printed(system):
    lc, _ = system
    p, elapsed = call(lc.router, "echo", "count", "n=3")
    assert p.returncode == 0, p.stderr
    st = json.loads(p.stdout)
    assert st["status"] == "done" and st["result"] == 3 and elapsed < CALL_LIMIT_S
    p, _ = call(lc.router, "echo", "count", "n=3", "--no-wait")
    assert p.returncode == 0 and json.loads(p.stdout)["status"] == "running"


def test_an_activity_still_running_at_the_timeout_fails_and_says_how_to_stop_it(system):
    lc, client = system
    p, elapsed = call(lc.router, "echo", "count", "n=100000", "step_s=0.01", "--timeout", "1")
    err = one_clear_error(p, elapsed, "timeout: echo count #", "still running", "interrupt activity_id=")
    act_id = int(err.rsplit("activity_id=", 1)[1])
    assert client.call("echo", "interrupt", {"activity_id": act_id})["status"] == "interrupted"


def test_describe_prints_types_ranges_defaults_params_and_resolved_bounds(system):
    lc, _ = system
    p, _ = call(lc.router, "geo", "describe")
    assert p.returncode == 0, p.stderr
    assert "attribute cone_deg: float in (0, fov_deg] deg" in p.stdout
    assert "param --mu float in (0, 1] = 0.5" in p.stdout
    fov = float(p.stdout.split("bound fov_deg = ", 1)[1].split()[0])
    assert 0 < fov <= 180


def _ping(value: float) -> bytes:
    """A ping stamped now (inputs far from the clock are refused, interfaces/codec.py)."""
    return encode(JointState(stamp_ns=time.time_ns(), names=["pan"], position_rad=[value], velocity_rad_s=[0.0]))


def _pong_count(client: Client, got: list, key: str, value: float) -> bool:
    client.put_raw(key, _ping(value), source=key.split("/")[-2])  # as the driver component
    return any(m.position_rad == [value] for m in got)


def test_bad_connect_port_keeps_the_old_wiring_and_a_valid_one_works(system):
    lc, client = system
    got = client.collect("echo", "pong", JointState)
    old_key, new_key = keys.port_key("driver", "ping"), keys.port_key("driver2", "ping")
    assert wait_until(lambda: _pong_count(client, got, old_key, 1.0), 5.0, step_s=0.2)
    for source, words in (
        ("driver/", "has an empty part"),
        ("driver/*", "not a plain name"),
        ("driver", "must be 'component/port'"),
        ("a/$*", "not a plain name"),
        ("", "is empty"),
    ):
        one_clear_error(*call(lc.router, "echo", "connect_port", "port=ping", f"source={source}"), *words)
        assert wait_until(lambda: _pong_count(client, got, old_key, 2.0), 5.0, step_s=0.2), source  # still wired
        got.clear()
    p, _ = call(lc.router, "echo", "connect_port", "port=ping", "source=driver2/ping")
    assert p.returncode == 0 and p.stdout.strip() == new_key, p.stderr
    assert wait_until(lambda: _pong_count(client, got, new_key, 3.0), 5.0, step_s=0.2)
    got.clear()
    client.put_raw(old_key, _ping(4.0), source="driver")
    time.sleep(0.5)
    assert not any(m.position_rad == [4.0] for m in got)  # the old source is no longer heard
    p, _ = call(lc.router, "echo", "connect_port", "port=ping", "source=driver/ping")
    assert p.returncode == 0, p.stderr


def test_geo_head_pose_input_survives_a_bad_connect_port(system):
    lc, client = system

    def head_pose_port():
        st = client.state("geo")
        return None if st is None else next(p for p in st.ports if p.name == "head_pose")

    old_key = keys.port_key("mocap_client", "head_pose")
    one_clear_error(
        *call(lc.router, "geo", "connect_port", "port=head_pose", "source=mocap_client/"),
        "source 'mocap_client/' has an empty part",
    )
    assert head_pose_port().key == old_key
    before = head_pose_port().rejected

    def heard() -> bool:  # geo's subscriber on the old key is alive: it counts what it refuses
        client.put_raw(old_key, b"\x00not a head pose")
        return head_pose_port().rejected > before

    assert wait_until(heard, 5.0, step_s=0.3)
    p, _ = call(lc.router, "geo", "connect_port", "port=head_pose", "source=mocap_client/head_pose")
    assert p.returncode == 0, p.stderr  # no "Undeclared subscriber"
    one_clear_error(*call(lc.router, "geo", "connect_port", "port=nope", "source=a/b"), "no in port 'nope'")


def test_a_component_whose_code_misses_a_declared_activity_fails_at_start(tmp_path):
    t0 = time.monotonic()
    env = dict(os.environ, SA_NAMESPACE=f"broken{os.getpid()}")
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "shared_attention.runtime.run",
            "tests.broken_echo:EchoWithoutCount",
            "--router",
            f"tcp/127.0.0.1:{free_tcp_port()}",
        ],
        capture_output=True,
        text=True,
        timeout=30,
        env=env,
    )
    assert p.returncode == 1
    assert "component echo (EchoWithoutCount): activity 'count' has no act_count()" in p.stderr
    assert "Traceback" not in p.stderr
    assert time.monotonic() - t0 < CALL_LIMIT_S
