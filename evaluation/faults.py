"""``shared-attention eval --faults``: a fault schedule on one face_to_face session (issue 9).

The session plays face_to_face with a longer timeline: the person looks at toolbox, small_box,
cup in turn, one gaze per fault, each held ``hold_s``. ``fault_at_s`` after each gaze shift
(attention is established by then) one fault is injected: kill -9 of each component in turn, a
garbage storm on every subscribed key, markers occluded, camera paused, NatNet dropped (with
``--natnet``). Per fault:

- ``outage_s``: time, from the fault's start to the end of that gaze's hold, during which the loop was
  not correct. The loop is *correct* (evaluation/loop_health.py) at time t when GEO's latest attention (received within
  ``FRESH_S``) names the ground truth's attended object and head_ctrl's joint commands are
  fresh (received within ``FRESH_S``). Sampled every 20 ms on the monitor's receive times.
- ``recovery_s``: from the fault's end (the restarted component alive again; the storm sent; the
  sensor back) to the first time the loop is correct and stays so for ``STABLE_S``. 0 when it
  never went wrong; None when it did not recover before the end of the hold.
- ``rejected``: increase, over the fault's window, of the sum of every in port's ``rejected``
  counter read from the components' state ports (a restarted component starts again from 0).
- ``lost``: valid messages lost during the fault's window: sequence gaps in the valid streams the
  monitor receives (sim/ground_truth, mocap_client/head_pose, geo/attention, attention_behaviour/head_target,
  head_ctrl/joint_command), counting within each publisher's run only (a restart starts ``seq``
  at 1 again: what a dead process did not publish is outage, not loss), ignoring messages that
  the storm injected (``source`` not the publisher's name).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

import msgspec
import numpy as np
import yaml

from evaluation.loop_health import LoopHealth
from evaluation.monitor import Monitor
from interfaces import keys
from interfaces.components import ALL_COMPONENTS
from interfaces.messages import (
    CameraInfo,
    HeadPose,
    HeadTarget,
    Image,
    JointCommand,
    JointState,
    MarkerFrame,
    ObjectPose,
    ObjectPoses,
    Pose,
    StereoImages,
)
from runtime.registry import LAUNCH_ORDER
from runtime.session import LiveSession, new_run_dir

HOLD_MARGIN_S = 0.3
SCENARIOS = Path(__file__).resolve().parents[1] / "sim" / "scenarios"
TARGETS = ("toolbox", "small_box", "cup")


# --- the scenario ----------------------------------------------------------------------------


def gaze_scenario(out_dir: Path, gazes: list[str], hold_s: float, first_s: float = 2.0,
                  gap_s: float = 2.0, base: str = "face_to_face") -> tuple[Path, list[float]]:
    """face_to_face with a timeline of ``gazes`` (object names), each held ``hold_s``; returns the
    scenario file and the gaze shift times (s)."""
    root = yaml.safe_load((SCENARIOS / f"{base}.yaml").read_text())
    shifts = [first_s + i * (hold_s + gap_s) for i in range(len(gazes))]
    root["world"]["timeline"] = [{"at_s": t, "look_at": g, "hold_s": hold_s, "expect": g}
                                 for t, g in zip(shifts, gazes, strict=True)]
    root["world"]["duration_s"] = shifts[-1] + hold_s + gap_s
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{base}_faults.yaml"
    path.write_text(yaml.safe_dump(root, sort_keys=False))
    return path, shifts


# --- garbage -----------------------------------------------------------------------------------


def _template(msg_type: type) -> msgspec.Struct:
    """One valid message of each in-port type (the storm mutates it)."""
    pose = Pose((0.7, 0.0, 0.8), (0.0, 0.0, 0.0, 1.0))
    if msg_type is JointState or msg_type is JointCommand:
        return msg_type(names=["pan", "tilt"], position_rad=[0.0, 0.5], velocity_rad_s=[0.0, 0.0])
    if msg_type is MarkerFrame:
        return MarkerFrame(frame_number=1, positions_m=[(0.1, 0.2, 1.2)] * 4)
    if msg_type is HeadPose:
        return HeadPose(person="alice", T_world_head=pose, gaze_origin_m=(0.0, 0.0, 1.2), gaze_dir=(1.0, 0, 0),
                        rms_mm=0.5, markers_used=4)
    if msg_type is ObjectPoses:
        return ObjectPoses(objects=[ObjectPose(object_id=1, name="cup", T_world_object=pose, last_seen_ns=1,
                                               confidence=1.0)])
    if msg_type is HeadTarget:
        return HeadTarget(person="alice", element_id=1, name="cup", p_world=(0.8, -0.3, 0.8))
    if msg_type is StereoImages:
        img = Image(camera="left", width=4, height=4, encoding="mono8", data=bytes(16))
        info = CameraInfo(camera="left", width=4, height=4, K=(2.0, 0, 2, 0, 2.0, 2, 0, 0, 1), T_head_camera=pose)
        return StereoImages(left=img, right=img, left_info=info, right_info=info)
    raise TypeError(f"no garbage template for {msg_type.__name__}")


def _first(obj, pred, path=()):
    """The path to the first value in nested builtins for which ``pred`` holds."""
    if pred(obj):
        return path
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else ()
    for k, v in items:
        if k == "schema":
            continue
        p = _first(v, pred, (*path, k))
        if p is not None:
            return p
    return None


def _set(obj, path, value):
    for k in path[:-1]:
        obj = obj[k]
    obj[path[-1]] = value


def _raw(msg_type: type):
    """The template as plain dicts and lists (tuples too become lists), ready to mutate."""
    return msgspec.msgpack.decode(msgspec.msgpack.encode(_template(msg_type)))


def garbage(msg_type: type, rng: np.random.Generator) -> list[tuple[str, bytes]]:
    """Malformed payloads for an in port of ``msg_type``: (kind, bytes)."""
    raw = _raw(msg_type)
    enc = msgspec.msgpack.encode
    out = [("random", rng.bytes(int(rng.integers(1, 512)))), ("empty", b""),
           ("wrong_version", enc({**raw, "schema": raw["schema"].partition("@")[0] + "@99"})),
           ("wrong_schema", enc({**raw, "schema": "HeadPose@1" if msg_type is not HeadPose else "JointState@1"})),
           ("huge", b"\x92" + bytes(33 * 1024 * 1024))]
    for kind, value in (("nan", float("nan")), ("inf", float("inf"))):
        bad = _raw(msg_type)
        p = _first(bad, lambda v: isinstance(v, float))
        if p is not None:
            _set(bad, p, value)
            out.append((kind, enc(bad)))
    bad = _raw(msg_type)
    p = _first(bad, lambda v: isinstance(v, list) and len(v) >= 2 and all(isinstance(x, float | int) for x in v))
    if p is not None:  # a fixed-size tuple one short, or a joint list that no longer matches its names
        parent = bad
        for k in p[:-1]:
            parent = parent[k]
        parent[p[-1]] = parent[p[-1]][:-1]
        out.append(("wrong_shape", enc(bad)))
    bad = _raw(msg_type)
    p = _first(bad, lambda v: isinstance(v, float | int) and not isinstance(v, bool))
    if p is not None:
        _set(bad, p, "not a number")
        out.append(("wrong_type", enc(bad)))
    return out


def subscribed_keys(components: list[str]) -> dict[str, type]:
    """Every key that a component of ``components`` subscribes to, with its message type."""
    out: dict[str, type] = {}
    for name in components:
        for p in ALL_COMPONENTS[name].inputs:
            comp, _, port = p.default_source.partition("/")
            out[keys.port_key(comp, port)] = p.type
    return out


def storm(client, key_types: dict[str, type], burst: int = 10_000, seed: int = 0) -> int:
    """Every kind of garbage on every key, then a burst of ``burst`` random payloads on each; returns
    how many payloads were sent."""
    rng = np.random.default_rng(seed)
    sent = 0
    for key, typ in key_types.items():
        for _kind, payload in garbage(typ, rng):
            client.put_raw(key, payload)
            sent += 1
    for key in key_types:
        blob = rng.bytes(burst * 16)
        for i in range(burst):
            client.put_raw(key, b"\xc1" + blob[i * 16:(i + 1) * 16])  # 0xc1: never valid msgpack
            sent += 1
    return sent


def rejected_total(client, components: list[str]) -> int:
    """Sum of the in ports' ``rejected`` counters of ``components`` (state ports)."""
    total = 0
    for name in components:
        st = client.state(name, timeout_s=2.0)
        if st is not None:
            total += sum(p.rejected for p in st.ports if p.direction == "in")
    return total


def wait_restarted(launch, name: str, old_pid: int, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        pid = launch.pids().get(name)
        if pid is not None and pid != old_pid and name in launch.alive:
            return True
        time.sleep(0.02)
    return False


# --- the schedule ------------------------------------------------------------------------------


def schedule(natnet: bool) -> list[tuple[str, str]]:
    """(fault, what): the faults in order, one per gaze."""
    out = [(f"kill -9 {c}", c) for c in LAUNCH_ORDER]
    out += [("garbage storm", ""), ("markers occluded 2 s", "occlude_markers"), ("camera paused 2 s", "pause_camera")]
    if natnet:
        out.append(("natnet dropped 2 s", "drop_natnet"))
    return out


def run_faults(out: Path, natnet: bool = False, hold_s: float = 18.0, fault_at_s: float = 3.0,
               sensor_s: float = 2.0, burst: int = 10_000, quiet: bool = False, seed: int = 0) -> list[dict]:
    """Run the fault schedule on one session; returns one row per fault."""
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    faults = schedule(natnet)
    run_dir = new_run_dir(out, "faults")
    gazes = [TARGETS[i % len(TARGETS)] for i in range(len(faults))]
    scenario, shifts = gaze_scenario(run_dir, gazes, hold_s)
    loop = list(LAUNCH_ORDER)
    live = LiveSession(str(scenario), run_dir, seed=seed, natnet=natnet, startup_timeout_s=120)
    rows: list[dict] = []
    with live:
        client, launch = live.client, live.launch
        watch = LoopHealth(Monitor(client, live.clock))
        t_start = live.start_ns * 1e-9
        for i, (fault, what) in enumerate(faults):
            t_fault = t_start + shifts[i] + fault_at_s
            t_window = t_start + shifts[i] + hold_s - HOLD_MARGIN_S  # the gaze's hold ends there
            while watch.now_s() < t_fault:
                time.sleep(0.01)
            rej0 = rejected_total(client, loop)
            t0 = watch.now_s()
            if fault.startswith("kill"):
                old = launch.pids()[what]
                os.kill(old, signal.SIGKILL)
                wait_restarted(launch, what, old, 60.0)
                t_end = watch.now_s()
            elif fault == "garbage storm":
                storm(client, subscribed_keys(loop), burst, seed)
                t_end = watch.now_s()
            else:
                client.call("sim", what, {"duration_s": sensor_s})
                t_end = t0 + sensor_s
            while watch.now_s() < t_window:
                time.sleep(0.05)
            outage, recovery = watch.outage(t0, t_end, t_window)
            row = {"fault": fault, "at_s": round(t0 - t_start, 2), "outage_s": round(outage, 2),
                   "recovery_s": None if recovery is None else round(recovery, 2),
                   "rejected": max(0, rejected_total(client, loop) - rej0),
                   "lost": watch.lost(t0, t_window), "fault_s": round(t_end - t0, 2),
                   "max_gap_s": watch.max_gaps(t0, t_window), "attention_seen": watch.names(t0, t_window),
                   "truth_seen": watch.truth_names(t0, t_window)}
            rows.append(row)
            say(f"[faults] {format_row(row)}")
    result = live.result()
    (run_dir / "faults.json").write_text(json.dumps({"rows": rows, "restarts": result["restarts"],
                                                     "rrd": result["rrd"]}, indent=1))
    return rows


HEADER = f"{'fault':<22} {'at_s':>6} {'fault_s':>7} {'outage_s':>8} {'recovery_s':>10} {'rejected':>8} {'lost':>5}"


def format_row(r: dict) -> str:
    rec = "never" if r["recovery_s"] is None else f"{r['recovery_s']:.2f}"
    return (f"{r['fault']:<22} {r['at_s']:6.1f} {r['fault_s']:7.2f} {r['outage_s']:8.2f} {rec:>10} "
            f"{r['rejected']:8d} {r['lost']:5d}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="shared-attention eval --faults", description=__doc__.split("\n")[0])
    p.add_argument("scenarios", nargs="*", help="face_to_face (the only one the schedule is written for)")
    p.add_argument("--faults", action="store_true", help="(the eval command's switch; implied here)")
    p.add_argument("--out", type=Path, default=Path("runs"))
    p.add_argument("--json", type=Path, default=None, help="write one row per fault")
    p.add_argument("--natnet", action="store_true", help="mocap over NatNet, and add the NatNet drop")
    p.add_argument("--hold-s", type=float, default=18.0, help="gaze hold: room for a restart and its recovery")
    p.add_argument("--burst", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if any(Path(s).stem != "face_to_face" for s in a.scenarios):
        p.error(f"the fault schedule runs on face_to_face only, got {a.scenarios}")
    rows = run_faults(a.out, natnet=a.natnet, hold_s=a.hold_s, burst=a.burst, seed=a.seed)
    print(HEADER)
    for r in rows:
        print(format_row(r))
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    bad = [r for r in rows if r["recovery_s"] is None or r["lost"]]
    return 0 if not bad and rows else (1 if rows else 2)


if __name__ == "__main__":
    sys.exit(main())
