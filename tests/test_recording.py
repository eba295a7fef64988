"""The session recording: the image budget, segments, the merge of what a killed launcher left,
the disk guard (runtime/recording.py, runtime/disk_guard.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from shared_attention.runtime.disk_guard import STOP_S, WARN_S, DiskGuard, verdict
from shared_attention.runtime.recording import (
    FLUSH_S,
    STOP_FILE,
    ImageRate,
    SegmentedRecording,
    compress_payload,
    decompress_payload,
    merge_run,
    needs_recovery,
    recording_files,
    rerun_cli,
    segment_dirs,
)

from tests.waiting import cli_start_s, wait_until

ROOT = Path(__file__).resolve().parents[1]


def rows(path: Path, entity: str) -> int:
    table = rr.chunk.RrdReader(str(path)).stream().collect().reader(index="log_time").to_arrow_table()
    cols = [c for c in table.column_names if c.startswith(entity + ":")]
    return sum(1 for v in table.column(cols[0]).to_pylist() if v is not None) if cols else 0


def verify(path: Path) -> None:
    proc = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-500:]


def test_reduced_images_at_most_the_rate_per_camera_on_their_own_stamps():
    rate = ImageRate("reduced", 2.0)
    stamps = [int(i * 1e9 / 15) for i in range(45)]  # 3 s of a 15 Hz camera
    assert sum(rate.due("left", t) for t in stamps) == 6
    assert sum(rate.due("right", t) for t in stamps) == 6  # each camera on its own
    assert all(ImageRate("full").due("left", t) for t in stamps)
    assert not any(ImageRate("off").due("left", t) for t in stamps)
    with pytest.raises(ValueError, match="image mode"):
        ImageRate("some")


def test_payloads_compress_losslessly():
    rng = np.random.default_rng(1)
    img = np.clip(np.tile(np.linspace(40, 220, 640), (480, 1)) + rng.normal(0, 2, (480, 640)), 0, 255)
    data = b"header" + img.astype(np.uint8).tobytes()
    packed = compress_payload(data, 640)
    assert len(packed) < 0.6 * len(data), len(packed) / len(data)
    assert decompress_payload(packed, len(data), 640) == data
    odd = data[:-7]  # not a whole number of rows
    assert decompress_payload(compress_payload(odd, 640), len(odd), 640) == odd
    assert decompress_payload(compress_payload(b"abc"), 3) == b"abc"


def _log(stream: rr.RecordingStream, t0: int, n: int) -> None:
    for i in range(n):
        stream.set_time("time", timestamp=(t0 + i) * 0.01)
        stream.log("value", rr.Scalars(float(t0 + i)))


@pytest.mark.system
def test_segments_rotate_and_merge_into_session_files(tmp_path: Path):
    epoch = time.time_ns()
    rec = SegmentedRecording("probe", tmp_path, "rec-1", epoch_ns=epoch, segment_s=600.0)
    _log(rec.stream, 0, 50)
    rec.tick(epoch + 601 * 10**9)  # the next segment: the first file is finished
    _log(rec.stream, 50, 30)
    rec.tick(epoch + 1201 * 10**9)
    _log(rec.stream, 80, 20)
    rec.close()
    assert [i for i, _ in segment_dirs(tmp_path)] == [0, 1, 2]
    files = merge_run(tmp_path, below=2)  # what the launcher does while the session runs
    assert [f.name for f in files] == ["session-0000.rrd", "session-0001.rrd"]
    assert [i for i, _ in segment_dirs(tmp_path)] == [2] and not (tmp_path / "rrd" / "seg-0000").exists()
    files = merge_run(tmp_path)
    assert [f.name for f in files] == ["session-0000.rrd", "session-0001.rrd", "session-0002.rrd"]
    assert [rows(f, "/value") for f in files] == [50, 30, 20]
    for f in files:
        verify(f)


def columns(path: Path) -> set[str]:
    return set(rr.chunk.RrdReader(str(path)).stream().collect().reader(index="log_time").to_arrow_table().column_names)


@pytest.mark.system
def test_every_segment_starts_with_the_statics_logged_once(tmp_path: Path):
    epoch = time.time_ns()
    rec = SegmentedRecording("probe", tmp_path, "rec-s", epoch_ns=epoch, segment_s=600.0)
    rec.stream.log("world/mesh", rr.Points3D([[0.0, 0.0, 0.0]]), static=True)  # once, at setup
    rec.stream.log("world/mesh", rr.Points3D([[1.0, 0.0, 0.0]]), static=True)  # replaced, not kept twice
    _log(rec.stream, 0, 5)
    rec.tick(epoch + 601 * 10**9)
    _log(rec.stream, 5, 5)
    rec.tick(epoch + 1201 * 10**9)
    _log(rec.stream, 10, 5)
    rec.close()
    assert len(rec.stream.statics) == 2  # the mesh and the world's view coordinates
    files = merge_run(tmp_path)
    assert len(files) == 3
    for f in files:  # each segment opened on its own has the mesh and the conventions
        assert {"/world/mesh:Points3D:positions", "/world:ViewCoordinates:xyz"} <= columns(f), f.name
        assert rows(f, "/value") == 5


@pytest.mark.system
def test_one_segment_is_session_rrd_and_parts_can_be_kept(tmp_path: Path):
    rec = SegmentedRecording("probe", tmp_path, "rec-2")
    _log(rec.stream, 0, 40)
    rec.close()
    part = next((tmp_path / "rrd" / "seg-0000").glob("*.rrd"))
    assert [f.name for f in merge_run(tmp_path, keep_parts=True)] == ["session.rrd"]
    assert part.exists() and rows(tmp_path / "session.rrd", "/value") == 40
    assert recording_files(tmp_path) == [tmp_path / "session.rrd"]
    (tmp_path / "launch.json").write_text(json.dumps({"pid": 2**22 + 12345}))  # a launcher long gone
    assert not needs_recovery(tmp_path)  # finished: the kept parts are not merged again


@pytest.mark.system
def test_the_stop_file_stops_recording_not_the_process(tmp_path: Path):
    rec = SegmentedRecording("probe", tmp_path, "rec-3")
    swapped = []
    rec.on_swap = swapped.append
    _log(rec.stream, 0, 10)
    (tmp_path / "rrd" / STOP_FILE).write_text("disk full\n")
    rec.tick()
    assert rec.stopped and swapped and not swapped[0].is_enabled()
    _log(rec.stream, 10, 10)  # goes nowhere, raises nothing
    rec.close()
    merge_run(tmp_path)
    assert rows(tmp_path / "session.rrd", "/value") == 10


def test_disk_guard_warns_then_stops_recording(tmp_path: Path):
    assert verdict(10**12, 0.5e6)[0] == "ok"
    assert verdict(int(0.5e6 * (WARN_S - 60)), 0.5e6)[0] == "warn"
    assert verdict(int(0.5e6 * (STOP_S - 10)), 0.5e6)[0] == "stop"
    free = {"bytes": 10**12}
    guard = DiskGuard(tmp_path, free=lambda p: free["bytes"])
    assert guard.check(0.0).state == "ok"
    free["bytes"] = int(guard.budget * 20 * 60)
    assert guard.check(60.0).state == "warn" and not (tmp_path / "rrd" / STOP_FILE).exists()
    free["bytes"] = int(guard.budget * 60)
    assert guard.check(120.0).state == "stopped" and (tmp_path / "rrd" / STOP_FILE).exists()


LAUNCHER = """
import sys, time
from pathlib import Path
from shared_attention.runtime.launcher import Launch
lc = Launch(["probe"], Path(sys.argv[1]), spec={"probe": "tests.rr_probe_component:Probe"}, quiet=True,
            warm_spares=False)
lc.start(timeout_s=20)
print("alive", flush=True)
time.sleep(60)
"""


@pytest.mark.system
@pytest.mark.timeout(30)
def test_merge_recovers_the_recording_of_a_launcher_killed_with_kill9(tmp_path: Path):
    run_dir = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.monotonic()
    launcher = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER, str(run_dir)], stdout=subprocess.PIPE, env=env, cwd=ROOT
    )
    try:
        assert launcher.stdout.readline().strip() == b"alive"
        time.sleep(2.5)  # the probe logs 100 rows a second, flushed every 2 s
        launcher.send_signal(signal.SIGKILL)
        launcher.wait(5)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait(5)
    pid = json.loads((run_dir / "launch.json").read_text())["pid"]
    assert pid == launcher.pid
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_alive(p) for p in _probe_pids(run_dir)):
        time.sleep(0.05)  # the probe dies with its launcher (PR_SET_PDEATHSIG)
    assert not (run_dir / "session.rrd").exists() and needs_recovery(run_dir)
    t_merge = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "shared_attention.cli", "merge", str(run_dir)],
        env=env,
        cwd=ROOT,
        capture_output=True,
        timeout=30,
    )
    merge_s = time.monotonic() - t_merge
    assert proc.returncode == 0, proc.stdout.decode() + proc.stderr.decode()
    assert b"session.rrd" in proc.stdout
    verify(run_dir / "session.rrd")
    assert rows(run_dir / "session.rrd", "/probe/value") >= 100  # at least the first second and a half
    assert not needs_recovery(run_dir) and not segment_dirs(run_dir)
    start_s = cli_start_s()  # the merge and the launcher are each a fresh interpreter
    assert merge_s - start_s < 10.0, f"the merge took {merge_s:.1f} s, {start_s:.1f} s of it the CLI's start"
    # ~5 s on a quiet machine: start, 2.5 s of recording, kill, merge
    assert time.monotonic() - t0 - 2 * start_s < 25.0


def test_merge_of_a_directory_without_a_recording_says_so(tmp_path: Path, capsys):
    from shared_attention.cli import main

    assert main(["merge", str(tmp_path)]) == 1  # in this process: the unit guard fails it if it starts one
    assert "no recording" in capsys.readouterr().err


def _probe_pids(run_dir: Path) -> list[int]:
    return [int(p.stem.rsplit("-", 1)[1]) for p in (run_dir / "rrd").glob("seg-*/probe-*.rrd")]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").exists() and "zombie" not in Path(f"/proc/{pid}/status").read_text()


@pytest.mark.system
@pytest.mark.timeout(60)
def test_a_full_disk_stops_the_recording_and_not_the_component(tmp_path: Path):
    from shared_attention.runtime.launcher import Launch

    lc = Launch(
        ["probe"], tmp_path / "run", spec={"probe": "tests.rr_probe_component:Probe"}, quiet=True, warm_spares=False
    )
    try:
        lc.start(timeout_s=30)
        log = lc.run_dir / "logs" / "probe.log"
        time.sleep(FLUSH_S + 0.5)  # two seconds of rows at least before the disk fills (checked below)
        lc.disk.free = lambda p: int(lc.disk.budget * 60)  # one minute of recording left
        lc._check_disk()
        assert (lc.run_dir / "rrd" / STOP_FILE).exists()
        events = (lc.run_dir / "events.jsonl").read_text()
        assert '"disk_stopped"' in events
        # the probe reads the STOP file at its next flush (FLUSH_S)
        wait_until(lambda: "recording stopped" in log.read_text(), 3 * FLUSH_S, "the probe to stop its recording")
        part = next((lc.run_dir / "rrd").glob("seg-*/probe-*.rrd"))
        size = part.stat().st_size
        time.sleep(FLUSH_S + 0.5)  # a whole flush period: nothing more may reach the file
        assert part.stat().st_size == size, "still recording"
        assert "probe" in lc.alive and lc.children["probe"].proc.poll() is None  # still running
    finally:
        rrd = lc.stop()
    assert rrd is not None and rows(rrd, "/probe/value") >= 200


@pytest.mark.system
def test_scalar_plots_go_out_as_columns_with_their_stamps(tmp_path: Path):
    from shared_attention.runtime.rerun_scalars import ScalarColumns

    rec = SegmentedRecording("probe", tmp_path, "rec-sc")
    t0 = 1_700_000_000_000_000_000
    for i in range(40):
        rec.scalars.add("geo/alice/watch/cup", t0 + i * 33_333_333, 0.01 * i)
        rec.scalars.add("attention/alice/geo", t0 + i * 33_333_333, float(i % 3))
    assert rec.scalars.pending() == 80
    rec.close()  # what is still gathered goes out before the file closes
    assert rec.scalars.pending() == 0 and rec.scalars.sent == 80
    (f,) = merge_run(tmp_path)
    t = rr.chunk.RrdReader(str(f)).stream().collect().reader(index="time").to_arrow_table()
    # the stamps as integers of ns: pyarrow's Python datetimes stop at microseconds (and need pandas for ns)
    stamps = t.column("time").cast(pa.int64()).to_pylist()
    watch = t.column("/geo/alice/watch/cup:Scalars:scalars").to_pylist()
    got = {s: w[0] for s, w in zip(stamps, watch, strict=True) if w}
    assert got == {t0 + i * 33_333_333: pytest.approx(0.01 * i) for i in range(40)}
    off = ScalarColumns(enabled=False)
    off.add("x", 1, 1.0)
    assert off.pending() == 0  # a recording that is off gathers nothing
