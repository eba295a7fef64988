"""Faults on the whole loop, on one face_to_face session where the person holds the
toolbox in view: a garbage storm on every subscribed key, markers occluded, the camera paused,
kill -9 of GEO; then the session recording is read back across the crash.

One session serves the whole file (starting five processes is the slow part); the tests run in
file order, each injecting one fault and checking that the loop is correct again before the next.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest
from shared_attention.evaluation.faults import gaze_scenario, rejected_total, storm, subscribed_keys, wait_restarted
from shared_attention.evaluation.loop_health import LoopHealth
from shared_attention.evaluation.monitor import Monitor
from shared_attention.interfaces.messages import JointCommand
from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch
from shared_attention.runtime.recording import rerun_cli
from shared_attention.runtime.registry import LAUNCH_ORDER

from tests.waiting import wait_until

pytestmark = pytest.mark.system

TARGET = "toolbox"


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("faults")
    scenario, _ = gaze_scenario(run_dir, [TARGET], hold_s=600.0, first_s=0.5)
    launch = Launch(
        list(LAUNCH_ORDER), run_dir / "run", scenario=str(scenario), extra_args={"sim": ["--wait-start"]}, quiet=True
    )
    client = None
    try:
        launch.start(timeout_s=120)
        client = Client(launch.router)
        watch = LoopHealth(Monitor(client, launch.clock))
        client.call("sim", "start")
        # alice rests on the robot (a GEO target; eye contact) until the timeline
        # starts: established means correct and on the toolbox
        assert wait_until(
            lambda: watch.correct_at(now := watch.now_s()) and set(watch.attention_names(now - 0.5, now)) == {TARGET},
            60.0,
        ), "attention never established"
        yield launch, client, watch
    finally:
        if client is not None:
            try:
                client.close()
            except Exception:
                pass  # already closed by the last test
        if not launch.stopping.is_set():
            launch.stop()
        for pid in launch.pids().values():
            assert not _alive(pid)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _settled(watch: LoopHealth, timeout_s: float = 10.0) -> bool:
    """Correct now and for the next 0.5 s."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        t = watch.now_s()
        if all(watch.correct_at(t - k * 0.05) for k in range(10)):
            return True
        time.sleep(0.05)
    return False


def test_garbage_storm_on_every_key_is_counted_and_survived(loop):
    launch, client, watch = loop
    pids = dict(launch.pids())
    rej0 = rejected_total(client, list(LAUNCH_ORDER))
    t0 = watch.now_s()
    key_types = subscribed_keys(list(LAUNCH_ORDER))
    burst = 10_000
    sent = storm(client, key_types, burst=burst)
    assert sent >= burst * len(key_types)
    n_in_ports = sum(1 for c in LAUNCH_ORDER for k in subscribed_keys([c]))
    # every component counts its rejects (state ports publish at 1 Hz)
    want = n_in_ports * burst // 2  # Zenoh may drop part of a burst under congestion: still a storm
    assert wait_until(lambda: rejected_total(client, list(LAUNCH_ORDER)) - rej0 >= want, 15.0, step_s=0.5), (
        f"rejects {rejected_total(client, list(LAUNCH_ORDER)) - rej0} < {want}"
    )
    assert launch.pids() == pids, "a component died or restarted under the storm"
    assert set(client.alive()) >= set(LAUNCH_ORDER)
    for name in LAUNCH_ORDER:
        st = client.state(name)
        assert st is not None and st.status == "running"
        assert all(p.rejected > 0 for p in st.ports if p.direction == "in"), f"{name}: a port saw no garbage"
    for name in LAUNCH_ORDER:  # logged, but rate-limited: one line per port and kind every 2 s
        lines = (launch.run_dir / "logs" / f"{name}.log").read_text().count("rejected a payload")
        assert 0 < lines < 300, f"{name}: {lines} reject lines in its log"
    assert _settled(watch), "the loop is not correct after the storm"
    t1 = watch.now_s()
    # the valid stream in between stayed correct: every attention GEO published names the target
    during = watch.attention_names(t0, t1)
    assert len(during) > 10, f"geo published {len(during)} attentions during and after the storm"
    assert set(during) == {TARGET}, set(during)
    assert watch.lost(t0, t1) == 0


def test_markers_occluded_head_pose_stale_attention_kept_head_holds(loop):
    launch, client, watch = loop
    from shared_attention.interfaces.messages import Attention, HeadPose

    poses = client.collect("mocap_client", "head_pose", HeadPose)
    atts = client.collect("geo", "attention", Attention)
    cmds = client.collect("head_ctrl", "joint_command", JointCommand)
    client.call("sim", "occlude_markers", {"duration_s": 2.0})
    t0 = time.monotonic()
    time.sleep(0.8)
    n_att, n_cmd = len(atts), len(cmds)
    time.sleep(0.9)  # still occluded
    assert time.monotonic() - t0 < 2.0, "the machine is too slow to observe the occlusion"
    stale_poses = poses[-3:]
    assert stale_poses and all(p.stale for p in stale_poses), "mocap_client did not say its head pose is stale"
    during = [a for a in atts[n_att:] if a.source == "geo"]
    assert during, "geo stopped publishing attention while its input was stale"
    assert all(a.input_stale and a.name == TARGET for a in during), {(a.name, a.input_stale) for a in during}
    held = [c.position_rad for c in cmds[n_cmd:] if c.source == "head_ctrl"]
    # a resting neck is commanded every HOLD_PERIOD_S (0.1 s): at least 6 holds in the 0.9 s
    assert len(held) >= 6, f"only {len(held)} hold commands in 0.9 s"
    spread = max(max(c[j] for c in held) - min(c[j] for c in held) for j in range(2))
    assert spread < 1e-3, f"the head moved {spread:.4f} rad while the markers were hidden"
    assert wait_until(lambda: not atts[-1].input_stale and not poses[-1].stale, 4.0), "input still stale"
    assert _settled(watch), "attention not correct again after the occlusion"


def test_camera_paused_objects_kept_with_decaying_confidence(loop):
    launch, client, watch = loop
    before = {o["name"]: o for o in client.call("viman", "objects")}
    assert TARGET in before
    client.call("sim", "pause_camera", {"duration_s": 2.0})
    time.sleep(0.5)
    early = {o["name"]: o for o in client.call("viman", "objects")}
    time.sleep(1.0)
    late = {o["name"]: o for o in client.call("viman", "objects")}
    assert set(late) == set(before), "objects were forgotten while the camera was paused"
    for name in late:
        assert late[name]["age_s"] > early[name]["age_s"] >= 0.3
        assert late[name]["confidence"] < early[name]["confidence"], name
        assert late[name]["position_m"] == early[name]["position_m"]
    assert watch.correct_at(watch.now_s()), "geo lost the attention while the camera was paused"
    time.sleep(1.0)
    assert wait_until(lambda: client.call("viman", "objects")[0]["age_s"] < 0.5, 5.0), "images did not resume"


def test_kill9_geo_restarted_and_attention_correct_within_3s(loop):
    launch, client, watch = loop
    old = launch.pids()["geo"]
    os.kill(old, signal.SIGKILL)
    assert wait_restarted(launch, "geo", old, 90.0), "geo was not restarted"
    t_alive = time.monotonic()
    assert wait_until(lambda: watch.correct_at(watch.now_s()), 3.0), "attention not correct within 3 s of restart"
    assert time.monotonic() - t_alive <= 3.0
    events = (launch.run_dir / "events.jsonl").read_text()
    assert '"restart"' in events and '"geo"' in events


def test_session_recording_readable_across_the_crash(loop):
    launch, client, watch = loop

    def geo_parts():
        return sorted((launch.run_dir / "rrd").glob("seg-*/geo-*.rrd"), key=lambda p: -p.stat().st_size)

    # the restarted geo's file appears with its recording's first flush
    assert wait_until(lambda: len(geo_parts()) >= 2, 10.0), (
        f"expected the killed and the restarted geo's recordings, got {geo_parts()}"
    )
    parts = geo_parts()
    # the killed process's own file has no footer (it never closed) but reads up to its last flush
    proc = subprocess.run([rerun_cli(), "rrd", "print", str(parts[0])], capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-500:]
    printed = proc.stdout
    client.close()
    rrd = launch.stop()
    assert rrd is not None and rrd.stat().st_size > 0
    proc = subprocess.run([rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-500:]
    assert not any((launch.run_dir / "rrd").glob("seg-*/*.rrd")), "the parts were not deleted after the merge"
    assert printed.count(b"/geo/") > 10, "the killed geo's recording is empty"
