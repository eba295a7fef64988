"""Nothing hangs, and bad input fails fast and clearly: every client command answers
within 3 s when nothing is there; ``ps`` finds live launches by checking each one; bad launch
arguments and bad scenarios are one line and exit code 2, before anything starts.

Each test runs in its own private directory (``XDG_RUNTIME_DIR``), so that other launches on the
machine are not seen.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from shared_attention.runtime.launcher import Launch

from tests.waiting import cli_start_s, wait_until

ECHO = "shared_attention.bench.echo:Echo"
ROOT = Path(__file__).resolve().parents[1]

#: the tests that start processes (the others run the CLI in this process: bad input fails before anything starts)
system = pytest.mark.system


@pytest.fixture
def private(monkeypatch):
    """A fresh, short XDG_RUNTIME_DIR (a Unix socket path holds at most 108 bytes)."""
    d = tempfile.mkdtemp(prefix="sa-", dir="/tmp")
    monkeypatch.setenv("XDG_RUNTIME_DIR", d)
    monkeypatch.delenv("SA_ROUTER", raising=False)
    yield Path(d)
    shutil.rmtree(d, ignore_errors=True)


def sa(*args: str, timeout_s: float = 10.0) -> tuple[subprocess.CompletedProcess, float]:
    """Run the CLI; returns its result and the seconds it took beyond the CLI's own start-up."""
    start_s = cli_start_s()
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "shared_attention", *args], capture_output=True, text=True, timeout=timeout_s, cwd=ROOT
    )
    return r, time.monotonic() - t0 - start_s


def sa_here(capsys, *args: str) -> subprocess.CompletedProcess:
    """Run the CLI in this process (what fails before anything starts needs no process of its own; a
    process or Zenoh session started here fails the test: tests/conftest.py guards unit tests)."""
    from shared_attention.cli import main

    capsys.readouterr()
    finders = list(sys.meta_path)  # a launching command refuses pandas in its process: not in the suite's
    try:
        code = main(list(args))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    finally:
        sys.meta_path[:] = finders
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(args, code or 0, out, err)


def one_clear_line(r: subprocess.CompletedProcess) -> str:
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert "Traceback" not in r.stderr, r.stderr
    assert len(lines) == 1, r.stderr
    return lines[0]


@system
@pytest.mark.parametrize(
    "args",
    [["ps"], ["ps", "--json", "-"], ["call", "geo", "mu", "0.6"], ["call", "geo", "mu", "0.6", "--timeout", "1"]],
)
def test_client_commands_answer_when_no_launch_runs(private, args):
    r, dt = sa(*args)
    assert dt < 3.0 and r.returncode == 1
    assert "no launch is running" in one_clear_line(r)


@system
@pytest.mark.parametrize("args", [["ps"], ["call", "geo", "mu", "0.6"]])
def test_client_commands_answer_when_the_router_is_closed(private, args):
    with socket_port() as port:  # a port nobody listens on
        r, dt = sa(*args, "--router", f"tcp/127.0.0.1:{port}")
        env_r = subprocess.run(
            [sys.executable, "-m", "shared_attention", *args],
            capture_output=True,
            text=True,
            timeout=10,
            cwd=ROOT,
            env=dict(os.environ, SA_ROUTER=f"tcp/127.0.0.1:{port}"),
        )
    for x in (r, env_r):
        assert x.returncode == 1
        assert "no Zenoh router reachable" in one_clear_line(x)
    assert dt < 3.0


@system
def test_zenoh_config_missing_or_invalid(private, tmp_path):
    bad = tmp_path / "bad.json5"
    bad.write_text('{ mode: "client", connect: { endpoints: [ }')
    for path, what in ((tmp_path / "missing.json5", "no such file"), (bad, "not a valid Zenoh configuration")):
        r, dt = sa("ps", "--zenoh-config", str(path))
        assert r.returncode == 1 and dt < 3.0
        line = one_clear_line(r)
        assert what in line and str(path) in line


class socket_port:
    """A loopback TCP port that was free a moment ago (bound, then closed)."""

    def __enter__(self) -> int:
        import socket

        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    def __exit__(self, *exc) -> None:
        pass


SECOND_LAUNCH = """
import sys, time
from pathlib import Path
from shared_attention.runtime.launcher import Launch
lc = Launch(["echo"], Path(sys.argv[1]), spec={"echo": "shared_attention.bench.echo:Echo"},
            record_rrd=False, quiet=True)
lc.start(timeout_s=30)
print("up", flush=True)
time.sleep(120)
"""


@system
def test_ps_lists_every_live_launch_and_skips_a_killed_one(private, tmp_path):
    with Launch(["echo"], tmp_path / "first", spec={"echo": ECHO}, record_rrd=False, quiet=True) as first:
        second = subprocess.Popen(
            [sys.executable, "-c", SECOND_LAUNCH, str(tmp_path / "second")], stdout=subprocess.PIPE, text=True, cwd=ROOT
        )
        try:
            assert second.stdout.readline().strip() == "up"
            r, _ = sa("ps", "--json", "-")
            rows = json.loads(r.stdout)
            assert r.returncode == 0 and sorted(Path(x["run_dir"]).name for x in rows) == ["first", "second"]
            picked, _ = sa("ps", "--json", "-", "--run", str(tmp_path / "second"))
            assert [Path(x["run_dir"]).name for x in json.loads(picked.stdout)] == ["second"]
            call, _ = sa("call", "echo", "add", "a=1", "b=2")
            assert call.returncode == 1 and "pick one with --run DIR" in one_clear_line(call)
            call, _ = sa("call", "echo", "add", "a=1", "b=2", "--run", str(tmp_path / "first"))
            assert call.returncode == 0 and json.loads(call.stdout) == 3
            state_files = list((private / "shared-attention").glob("launch-*.json"))
            assert len(state_files) == 2 and all(p.stat().st_mode & 0o777 == 0o600 for p in state_files)
            second.send_signal(signal.SIGKILL)  # its echo dies with it (PR_SET_PDEATHSIG); its state file stays
            second.wait(10)
            r, dt = sa("ps", "--json", "-")
            assert r.returncode == 0 and dt < 3.0
            assert [Path(x["run_dir"]).name for x in json.loads(r.stdout)] == ["first"]
            assert [x["pid"] for x in json.loads(r.stdout)] == [first.pids()["echo"]]
            assert len(list((private / "shared-attention").glob("launch-*.json"))) == 1  # the stale one removed
            gone, dt = sa("ps", "--run", str(tmp_path / "second"))
            assert gone.returncode == 1 and dt < 3.0 and "no live launch runs in" in one_clear_line(gone)
        finally:
            if second.poll() is None:
                second.kill()
                second.wait(10)


# --- the launcher's arguments and the scenario --------------------------------------------------


def _scenario(tmp_path: Path, edit) -> Path:
    import yaml

    root = yaml.safe_load((ROOT / "sim" / "scenarios" / "face_to_face.yaml").read_text())
    edit(root)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(root, sort_keys=False))
    return path


def _unknown_key(root):
    root["knowledge"]["objects"][0]["colur"] = [1, 0, 0]


def _nan_coordinate(root):
    root["world"]["objects"]["toolbox"]["position"] = [float("nan"), 0.0, 0.8]


def _thousand_objects(root):
    base = root["knowledge"]["objects"][0]
    root["knowledge"]["objects"] = [
        {**base, "name": f"o{i}", "id": i + 1, "tags": [{**base["tags"][0], "id": i + 1}]} for i in range(1000)
    ]


@pytest.mark.parametrize(
    "edit, where",
    [
        (_unknown_key, "knowledge.objects[0].colur"),
        (_nan_coordinate, "world.objects.toolbox.position"),
        (_thousand_objects, "knowledge.objects"),
    ],
)
def test_bad_scenario_fails_before_anything_starts(private, tmp_path, capsys, edit, where):
    path = _scenario(tmp_path, edit)
    r = sa_here(capsys, "launch", str(path), "--out", str(tmp_path / "runs"))
    line = one_clear_line(r)
    assert r.returncode == 2
    assert line.startswith(f"error: {path}:") and where in line, line
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())  # nothing started


def test_missing_scenario_and_yaml_syntax_error(private, tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\nknowledge: [1, 2\n")
    for spec, what in (
        (str(tmp_path / "nope.yaml"), "cannot read"),
        ("no_such_builtin", "no such file"),
        (str(broken), "not valid YAML"),
    ):
        r = sa_here(capsys, "launch", spec, "--out", str(tmp_path / "runs"))
        assert r.returncode == 2 and what in one_clear_line(r)


@pytest.mark.parametrize(
    "args, what",
    [
        (["--duration", "-1"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--duration", "inf"], "--duration"),
        (["--time-scale", "0"], "--time-scale"),
    ],
)
def test_bad_launch_arguments(private, tmp_path, capsys, args, what):
    r = sa_here(capsys, "launch", *args, "--out", str(tmp_path / "runs"))
    assert r.returncode == 2
    line = [x for x in r.stderr.splitlines() if x.startswith("shared-attention launch: error:")]
    assert line and what in line[0] and "Traceback" not in r.stderr


def test_out_on_a_read_only_place(private, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    r = sa_here(capsys, "launch", "--out", "/proc/sa-runs")
    assert r.returncode == 2 and "--out /proc/sa-runs" in one_clear_line(r)
    if os.getuid() != 0:  # root writes anywhere but /proc
        ro.chmod(0o500)
        r = sa_here(capsys, "launch", "--out", str(ro))
        assert r.returncode == 2 and "not a writable directory" in one_clear_line(r)


@system
def test_a_component_failing_at_setup_is_not_restarted(private, tmp_path):
    """A component that exits with a configuration error fails the start at once, with the reason
    from its log, and is started once (no restart loop)."""
    lc = Launch(
        ["echo"],
        tmp_path / "run",
        spec={"echo": ECHO},
        record_rrd=False,
        quiet=True,
        extra_args={"echo": ["--scenario", str(tmp_path / "nope.yaml")]},
    )
    t0 = time.monotonic()
    with pytest.raises(RuntimeError) as e:
        lc.start(timeout_s=60)
    lc.stop()
    assert time.monotonic() - t0 < 20.0
    assert "configuration error" in str(e.value) and "nope.yaml" in str(e.value)
    assert lc.children["echo"].starts == 1
    events = [json.loads(x)["event"] for x in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    assert events.count("config_error") == 1 and "restart" not in events


@system
def test_a_restart_loop_is_reported_once_with_the_reason_from_the_log(private, tmp_path):
    lc = Launch(
        ["echo"],
        tmp_path / "run",
        spec={"echo": ECHO},
        record_rrd=False,
        quiet=True,
        max_restarts=2,
        warm_spares=False,
        extra_args={"echo": ["--fail-setup", "the gripper is on fire"]},
    )
    with pytest.raises(RuntimeError) as e:
        lc.start(timeout_s=60)
    lc.stop()
    assert "kept dying" in str(e.value) and "RuntimeError: the gripper is on fire" in str(e.value)
    events = [json.loads(x) for x in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    kinds = [x["event"] for x in events]
    assert kinds.count("gave_up") == 1 and kinds.count("restart") == 2 and lc.children["echo"].starts == 3
    assert next(x for x in events if x["event"] == "gave_up")["reason"].endswith("the gripper is on fire")


@system
def test_ctrl_c_while_starting_acts_within_3_s(private, tmp_path):
    """SIGINT while the components are still importing: the launcher stops within 3 s."""
    p = subprocess.Popen(
        [sys.executable, "-m", "shared_attention", "launch", "--out", str(tmp_path / "runs")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert wait_until(lambda: any((tmp_path / "runs").glob("*/launch.json")), 20.0)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        p.wait(10)
        assert time.monotonic() - t0 < 3.0  # acts at once, even while the fork server still loads
        out, err = p.communicate()
        assert p.returncode == 130 and "Traceback" not in err, err
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10)


@system
def test_a_component_with_a_bad_zenoh_config_exits_2_in_one_line(private, tmp_path):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    for path in (tmp_path / "missing.json5", bad):
        r, dt = sa("component", ECHO, "--zenoh-config", str(path))
        line = one_clear_line(r)
        assert r.returncode == 2 and dt < 10.0 and "configuration error: --zenoh-config" in line and str(path) in line
