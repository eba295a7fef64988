"""``shared-attention faults``: a fault schedule on one face_to_face session.

The session plays face_to_face with a longer timeline: the person looks at toolbox, small_box,
cup in turn, one gaze per fault, each held ``hold_s``. ``fault_at_s`` after each gaze shift
(attention is established by then) one fault is injected: kill -9 of each component in turn, a
garbage storm on every subscribed key, markers occluded, camera paused, NatNet dropped (with
``--natnet``), and a 5 s flood of garbage on every key, oversized marker clouds, and
service calls with bad arguments. Per fault:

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
  monitor receives (sim/ground_truth, mocap_client/head_pose, geo/attention, geo/head_target,
  head_ctrl/joint_command), counting within each publisher's run only (a restart starts ``seq``
  at 1 again: what a dead process did not publish is outage, not loss), ignoring messages that
  the storm injected (``source`` not the publisher's name).

The flood, cloud and argument rows add ``extra``: for the flood, the head-target latency p95 during the flood, the
phase accuracy of that gaze (evaluation/scoring.py on the gaze's records), each component's
resident memory before the flood and 30 s after it (``mem_back``: every one within 20 %); for the
marker clouds, mocap_client's memory and the head pose's longest gap; for the bad arguments, each
call's reply (a typed error, or what came back) and whether every component kept its pid.

Each kind of fault is one class (``Fault``: ``inject``, ``settle``, ``measure``, ``failed``) in the
table ``FAULTS``; ``schedule`` lists them in order and ``run_fault`` runs any of them the same way.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np
import yaml
from shared_attention.evaluation.loop_health import LoopHealth
from shared_attention.evaluation.monitor import Monitor
from shared_attention.interfaces import keys
from shared_attention.interfaces.components import ALL_COMPONENTS
from shared_attention.interfaces.messages import (
    BehaviourState,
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
from shared_attention.runtime.lean_imports import refuse_imports
from shared_attention.runtime.registry import LAUNCH_ORDER
from shared_attention.runtime.session import LiveSession, new_run_dir

HOLD_MARGIN_S = 0.3
SCENARIOS = Path(__file__).resolve().parents[1] / "sim" / "scenarios"
TARGETS = ("toolbox", "small_box", "cup")


# --- the scenario ----------------------------------------------------------------------------


def gaze_scenario(
    out_dir: Path,
    gazes: list[str],
    hold_s: float | list[float],
    first_s: float = 2.0,
    gap_s: float = 2.0,
    base: str = "face_to_face",
) -> tuple[Path, list[float]]:
    """face_to_face with a timeline of ``gazes`` (object names), each held ``hold_s`` (one for all,
    or one per gaze); returns the scenario file and the gaze shift times (s)."""
    root = yaml.safe_load((SCENARIOS / f"{base}.yaml").read_text())
    holds = list(hold_s) if isinstance(hold_s, list) else [hold_s] * len(gazes)
    shifts = [first_s + sum(holds[:i]) + i * gap_s for i in range(len(gazes))]
    root["world"]["timeline"] = [
        {"at_s": t, "look_at": g, "hold_s": h, "expect": g} for t, g, h in zip(shifts, gazes, holds, strict=True)
    ]
    root["world"]["duration_s"] = shifts[-1] + holds[-1] + gap_s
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
        return HeadPose(
            person="alice",
            T_world_head=pose,
            gaze_origin_m=(0.0, 0.0, 1.2),
            gaze_dir=(1.0, 0, 0),
            rms_mm=0.5,
            markers_used=4,
        )
    if msg_type is ObjectPoses:
        return ObjectPoses(
            objects=[ObjectPose(object_id=1, name="cup", T_world_object=pose, last_seen_ns=1, confidence=1.0)]
        )
    if msg_type is HeadTarget:
        return HeadTarget(person="alice", element_id=1, name="cup", p_world=(0.8, -0.3, 0.8))
    if msg_type is BehaviourState:
        return BehaviourState(behaviour="direct", reason="x", person="alice", target="cup", p_world=(0.8, -0.3, 0.8))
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
    out = [
        ("random", rng.bytes(int(rng.integers(1, 512)))),
        ("empty", b""),
        ("wrong_version", enc({**raw, "schema": raw["schema"].partition("@")[0] + "@99"})),
        ("wrong_schema", enc({**raw, "schema": "HeadPose@1" if msg_type is not HeadPose else "JointState@1"})),
        ("huge", b"\x92" + bytes(33 * 1024 * 1024)),
    ]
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
            client.put_raw(key, b"\xc1" + blob[i * 16 : (i + 1) * 16])  # 0xc1: never valid msgpack
            sent += 1
    return sent


def flood_process(
    router: str, components: list[str], duration_s: float, seed: int = 0, rate_hz: float = 0.0
) -> tuple[int, int, int]:
    """The flood from a process of its own (another program on the bus, as a real flood is): runs
    ``flood`` in a child Python; returns (payloads sent, wall ns of its first and last put)."""
    import subprocess

    code = (
        "import sys; from shared_attention.runtime.client import Client; "
        "from shared_attention.evaluation.faults import flood, subscribed_keys; "
        "c = Client(sys.argv[1]); "
        "import time; t0 = time.time_ns(); "
        "n = flood(c, subscribed_keys(sys.argv[2].split(',')), float(sys.argv[3]), int(sys.argv[4]), "
        "float(sys.argv[5])); print(n, t0, time.time_ns()); c.close()"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, router, ",".join(components), str(duration_s), str(seed), str(rate_hz)],
        capture_output=True,
        text=True,
        timeout=duration_s + 60,
    )
    if r.returncode != 0:
        raise RuntimeError(f"the flood process failed: {r.stderr[-500:]}")
    n, t0, t1 = (int(x) for x in r.stdout.strip().splitlines()[-1].split())
    return n, t0, t1


def flood(client, key_types: dict[str, type], duration_s: float, seed: int = 0, rate_hz: float = 0.0) -> int:
    """Garbage of every kind but the 33 MB one, on every key in turn, for ``duration_s``: as fast as
    this thread can put it, or ``rate_hz`` payloads a second in all; returns how many were sent."""
    rng = np.random.default_rng(seed)
    payloads = [(key, p) for key, typ in key_types.items() for kind, p in garbage(typ, rng) if kind != "huge"]
    t0 = time.monotonic()
    sent, end = 0, t0 + duration_s
    while time.monotonic() < end:
        for key, p in payloads:
            client.put_raw(key, p)
        sent += len(payloads)
        if rate_hz > 0:
            ahead = t0 + sent / rate_hz - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
    return sent


def marker_clouds(
    client,
    n_valid: int = 3,
    markers: int = 3000,
    n_over: int = 3,
    over: int = 6000,
    huge: int = 1_100_000,
    seed: int = 0,
) -> int:
    """Marker clouds on the markers key: ``n_valid`` valid frames of ``markers`` points (the
    latest real frame's cap markers among strays in the room), then ``n_over`` frames of ``over``
    points, over the message's bound (rejected when their length is read), and one of ``huge``
    points (26 MB: Zenoh may drop it on the way). Returns the payloads sent."""
    rng = np.random.default_rng(seed)
    key = keys.port_key("sim", "markers")
    real = client.latest("sim", "markers", MarkerFrame)
    cap = [tuple(p) for p in real.positions_m] if real is not None else []
    for i in range(n_valid):
        strays = rng.uniform((-1.0, -2.0, 0.0), (3.0, 2.0, 2.5), (markers - len(cap), 3))
        pts = cap + [tuple(map(float, p)) for p in strays]
        frame = MarkerFrame(
            stamp_ns=time.time_ns(),
            seq=10**9 + i,
            source="intruder",
            frame_number=10**9 + i,
            positions_m=[pts[j] for j in rng.permutation(len(pts))],
        )
        client.put_raw(key, msgspec.msgpack.encode(frame))
    for n, times in ((over, n_over), (huge, 1)):
        big = msgspec.msgpack.encode(
            MarkerFrame(stamp_ns=time.time_ns(), source="intruder", frame_number=1, positions_m=[(0.5, 0.0, 1.0)] * n)
        )
        for _ in range(times):
            client.put_raw(key, big)
    return n_valid + n_over + 1


#: (component, service, arguments): each must get a typed error reply, and nothing may die
BAD_CALLS: tuple[tuple[str, str, dict], ...] = (
    ("head_ctrl", "look_at", {"point": [float("nan"), 0.0, 0.0]}),
    ("head_ctrl", "look_at", {"point": [1.0, 2.0]}),
    ("head_ctrl", "look_at", {"point": [100.0, 0.0, 0.0]}),
    ("head_ctrl", "look_at", {"point": "cup"}),
    ("head_ctrl", "look_at", {"point": [0.8, 0.0, 0.8], "tolerance_deg": True}),
    ("geo", "what_does_agent_see", {"agent": [1]}),
    ("geo", "what_does_agent_see", {"agent": "nobody"}),
    ("geo", "mu", {"value": "high"}),
    ("geo", "mu", {"value": -1.0}),
    ("geo", "cone_deg", {"value": 1e300}),
    ("geo", "connect_port", {"port": "head_pose", "source": "nowhere"}),
    ("geo", "connect_port", {"port": "no_such_port", "source": "mocap_client/head_pose"}),
    ("sim", "occlude_markers", {"duration_s": -5}),
    ("sim", "pause_camera", {"duration_s": "long"}),
    ("mocap_client", "filter_cutoff_hz", {"value": float("inf")}),
    ("viman", "detector", {"value": {"no": "such"}}),
    ("geo", "no_such_service", {}),
    ("head_ctrl", "activity_status", {"activity_id": "x"}),
)


def bad_calls(client, calls=BAD_CALLS) -> list[dict]:
    """Each call's outcome: ``error`` (the typed error's kind, or an activity that failed) or
    ``accepted`` (what came back; an activity's final status)."""
    from shared_attention.runtime.client import ServiceCallError

    saved = {(c, s): client.call(c, s) for c, s in (("geo", "mu"), ("geo", "cone_deg"))}
    out = []
    for comp, service, args in calls:
        row: dict = {"call": f"{comp} {service} {json.dumps(args)}"}
        try:
            result = client.call(comp, service, args, timeout_s=3.0)
            if isinstance(result, dict) and "activity_id" in result:
                result = client.wait_activity(comp, result["activity_id"], 5.0)
            if isinstance(result, dict) and result.get("status") == "failed":
                row["error"] = f"activity failed: {result.get('error') or result.get('message') or 'no reason'}"
            else:
                row["accepted"] = result
        except ServiceCallError as e:
            row["error"] = e.kind
            row["message"] = e.message[:160]
        except Exception as e:  # a reply that is not even JSON
            row["error"] = f"malformed reply: {type(e).__name__}"
        out.append(row)
    for (comp, service), value in saved.items():  # a bad value that was taken must not stay
        client.call(comp, service, {"value": value})
    client.call("head_ctrl", "follow")
    return out


def rss_mb(pids: dict[str, int]) -> dict[str, float]:
    """Resident memory of each component (MB), from /proc."""
    out = {}
    for name, pid in pids.items():
        try:
            with open(f"/proc/{pid}/statm") as f:
                out[name] = round(int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6, 1)
        except (OSError, ValueError, IndexError):
            out[name] = float("nan")
    return out


def window_scores(rec, t0_ns: int, t1_ns: int, lag_ns: int = 1_000_000_000) -> dict:
    """Phase accuracy of the ground truth stamped in [t0_ns, t1_ns], against what the system said
    then (its records up to ``lag_ns`` later: GEO's view of a phase's end comes after it)."""
    from shared_attention.evaluation.monitor import Recorder
    from shared_attention.evaluation.scoring import score

    part = Recorder(
        **{
            name: [
                s for s in getattr(rec, name) if t0_ns <= s.msg.stamp_ns <= t1_ns + (0 if name == "truth" else lag_ns)
            ]
            for name in Recorder.__dataclass_fields__
        }
    )
    s = score(part)
    return {"phase_accuracy": s.get("phase_accuracy"), "phases": s.get("phases")}


def latency_p95_ms(monitor, t0_s: float, t1_s: float) -> float | None:
    """p95 of the head target's ``sent_ns - stamp_ns`` (marker frame to head target), received in [t0, t1]."""
    lat = [
        (s.msg.sent_ns - s.msg.stamp_ns) * 1e-6
        for s in monitor.snapshot("head_targets")
        if t0_s <= s.recv_ns * 1e-9 <= t1_s and s.msg.valid and s.msg.source == "geo"
    ]
    return round(float(np.percentile(lat, 95)), 1) if lat else None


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


# --- the faults --------------------------------------------------------------------------------


FLOOD_S = 5.0
MEMORY_AFTER_S = 30.0  # the flood's memory is read again this long after it ends
FLOOD_HOLD_S = 3.0 + FLOOD_S + MEMORY_AFTER_S + 2.0
KILL_RESTART_S = 60.0  # how long a killed component is given to come alive again
FLOOD_P95_MS = 100.0  # the head target's latency p95 allowed during the flood
MEMORY_BACK = 1.2  # after the flood, each component's resident memory within this of its own before


@dataclass
class FaultSession:
    """What a fault acts on and reads: the live session, the loop's health and the run's settings."""

    live: LiveSession
    watch: LoopHealth
    loop: list[str]  # the components of the loop, in launch order
    seed: int = 0
    burst: int = 10_000
    sensor_s: float = 2.0
    flood_rate_hz: float = 0.0

    @property
    def client(self):
        return self.live.client

    @property
    def launch(self):
        return self.live.launch

    def wait_until(self, t_s: float, step_s: float) -> None:
        while self.watch.now_s() < t_s:
            time.sleep(step_s)


class Fault:
    """One fault of the schedule. ``inject`` it (returns the fault's end, system time in s), let it
    ``settle`` after its end, ``measure`` it at the end of its gaze's hold; ``failed`` judges its
    row. ``extra`` gathers the fault's own figures for the row; ``pids0`` and ``mem0`` are the
    components' pids and resident memory (MB) just before the fault."""

    kind = ""  # its key in FAULTS

    def __init__(self, what: str = "") -> None:
        self.what = what
        self.extra: dict = {}
        self.pids0: dict[str, int] = {}
        self.mem0: dict[str, float] = {}

    @property
    def name(self) -> str:
        """The row's name (and ``--only``'s)."""
        raise NotImplementedError

    def hold_s(self, hold_s: float) -> float:
        """How long its gaze is held (the schedule's ``hold_s``, unless the fault needs more)."""
        return hold_s

    def inject(self, s: FaultSession, t0: float) -> float:
        raise NotImplementedError

    def settle(self, s: FaultSession, t_end: float) -> None:
        """Between the fault's end and the end of the hold (nothing, but for the flood)."""

    def measure(self, s: FaultSession, t_shift: float, t_window: float) -> None:
        """At the end of the hold (``t_shift``: the gaze's shift, system time in s)."""

    @staticmethod
    def failed(row: dict) -> bool:
        """Every fault: the loop recovers before the hold ends, and no valid message is lost."""
        return row["recovery_s"] is None or bool(row["lost"])


class Kill(Fault):
    """kill -9 of one component; it ends when the launcher has it alive again under a new pid."""

    kind = "kill"

    @property
    def name(self) -> str:
        return f"kill -9 {self.what}"

    def inject(self, s: FaultSession, t0: float) -> float:
        old = s.launch.pids()[self.what]
        os.kill(old, signal.SIGKILL)
        wait_restarted(s.launch, self.what, old, KILL_RESTART_S)
        return s.watch.now_s()


class Storm(Fault):
    """Every kind of garbage on every key the loop subscribes to, then a burst on each (``storm``)."""

    kind = "storm"
    name = "garbage storm"

    def inject(self, s: FaultSession, t0: float) -> float:
        storm(s.client, subscribed_keys(s.loop), s.burst, s.seed)
        return s.watch.now_s()


class SensorOut(Fault):
    """A sensor out for ``sensor_s``, by the simulator's service ``what``; it ends when the sensor is back."""

    kind = "sensor"
    NAMES = {
        "occlude_markers": "markers occluded 2 s",
        "pause_camera": "camera paused 2 s",
        "drop_natnet": "natnet dropped 2 s",
    }

    @property
    def name(self) -> str:
        return self.NAMES[self.what]

    def inject(self, s: FaultSession, t0: float) -> float:
        s.client.call("sim", self.what, {"duration_s": s.sensor_s})
        return t0 + s.sensor_s


class NoneDies(Fault):
    """A fault that no component may die of: ``same_pids`` in its row."""

    def measure(self, s: FaultSession, t_shift: float, t_window: float) -> None:
        self.extra["same_pids"] = s.launch.pids() == self.pids0

    @staticmethod
    def failed(row: dict) -> bool:
        return Fault.failed(row) or not row.get("extra", {}).get("same_pids", False)


class Flood(NoneDies):
    """``FLOOD_S`` of garbage on every key from a process of its own; its figures: the head target's
    latency p95 during it, the gaze's phase accuracy, the memory before and ``MEMORY_AFTER_S`` after."""

    kind = "flood"
    name = f"flood all keys {FLOOD_S:g} s"

    def hold_s(self, hold_s: float) -> float:
        return max(hold_s, FLOOD_HOLD_S)

    def inject(self, s: FaultSession, t0: float) -> float:
        sent, w0, w1 = flood_process(s.launch.router, s.loop, FLOOD_S, s.seed, s.flood_rate_hz)
        t_end = s.watch.now_s()
        c = s.live.clock  # the flood's own first and last put, in system time
        f0, f1 = ((c.epoch_ns + (w - c.epoch_ns) * c.scale) * 1e-9 for w in (w0, w1))
        self.extra.update(
            sent=sent,
            flood_rate_hz=round(sent / max(1e-9, f1 - f0)),
            flood_s=round(f1 - f0, 2),
            latency_p95_ms=latency_p95_ms(s.watch.monitor, f0, f1),
            latency_p95_before_ms=latency_p95_ms(s.watch.monitor, t0 - 3.0, t0),
        )
        return t_end

    def settle(self, s: FaultSession, t_end: float) -> None:
        s.wait_until(t_end + MEMORY_AFTER_S, 0.05)
        mem1 = rss_mb(s.launch.pids())
        self.extra.update(
            mem_before_mb=self.mem0,
            mem_after_mb=mem1,
            mem_back=all(mem1.get(n, 0) <= MEMORY_BACK * m for n, m in self.mem0.items()),
        )

    def measure(self, s: FaultSession, t_shift: float, t_window: float) -> None:
        self.extra.update(window_scores(s.watch.monitor.rec, int(t_shift * 1e9), int(t_window * 1e9)))
        super().measure(s, t_shift, t_window)

    @staticmethod
    def failed(row: dict) -> bool:
        x = row.get("extra", {})
        p95 = x.get("latency_p95_ms")
        return (
            NoneDies.failed(row)
            or p95 is None
            or p95 > FLOOD_P95_MS
            or x.get("phase_accuracy") != 1.0
            or not x.get("mem_back", False)
        )


class Clouds(NoneDies):
    """Oversized marker clouds on the markers key (``marker_clouds``); its figures: mocap_client's memory."""

    kind = "clouds"
    name = "oversized marker cloud"

    def inject(self, s: FaultSession, t0: float) -> float:
        marker_clouds(s.client, seed=s.seed)
        return s.watch.now_s()

    def measure(self, s: FaultSession, t_shift: float, t_window: float) -> None:
        self.extra.update(
            mocap_mem_before_mb=self.mem0.get("mocap_client"),
            mocap_mem_after_mb=rss_mb(s.launch.pids()).get("mocap_client"),
        )
        super().measure(s, t_shift, t_window)


class BadCalls(NoneDies):
    """Service calls with bad arguments (``BAD_CALLS``); its figures: each call's reply."""

    kind = "calls"
    name = "bad service arguments"

    def inject(self, s: FaultSession, t0: float) -> float:
        self.extra["calls"] = bad_calls(s.client)
        return s.watch.now_s()

    def measure(self, s: FaultSession, t_shift: float, t_window: float) -> None:
        super().measure(s, t_shift, t_window)
        self.extra["typed_errors"] = sum(1 for c in self.extra["calls"] if "error" in c)


#: every kind of fault, by its ``kind``
FAULTS: dict[str, type[Fault]] = {f.kind: f for f in (Kill, Storm, SensorOut, Flood, Clouds, BadCalls)}


def schedule(natnet: bool) -> list[Fault]:
    """The faults in order, one per gaze."""
    out: list[tuple[str, str]] = [("kill", c) for c in LAUNCH_ORDER]
    out += [("storm", ""), ("sensor", "occlude_markers"), ("sensor", "pause_camera")]
    if natnet:
        out.append(("sensor", "drop_natnet"))
    out += [("flood", ""), ("clouds", ""), ("calls", "")]
    return [FAULTS[kind](what) for kind, what in out]


def run_fault(s: FaultSession, fault: Fault, t_start: float, t_shift: float, t_window: float, at_s: float) -> dict:
    """One fault, ``at_s`` after its gaze's shift at ``t_shift``, measured to ``t_window`` (the end of
    the hold); returns its row. Times are system times in s (``t_start``: the session's start)."""
    s.wait_until(t_shift + at_s, 0.01)
    rej0 = rejected_total(s.client, s.loop)
    fault.pids0 = s.launch.pids()
    fault.mem0 = rss_mb(fault.pids0)
    t0 = s.watch.now_s()
    t_end = fault.inject(s, t0)
    fault.settle(s, t_end)
    s.wait_until(t_window, 0.05)
    fault.measure(s, t_shift, t_window)
    outage, recovery = s.watch.outage(t0, t_end, t_window)
    row = {
        "fault": fault.name,
        "at_s": round(t0 - t_start, 2),
        "outage_s": round(outage, 2),
        "recovery_s": None if recovery is None else round(recovery, 2),
        "rejected": max(0, rejected_total(s.client, s.loop) - rej0),
        "lost": s.watch.lost(t0, t_window),
        "fault_s": round(t_end - t0, 2),
        "max_gap_s": s.watch.max_gaps(t0, t_window),
        "attention_seen": s.watch.names(t0, t_window),
        "truth_seen": s.watch.truth_names(t0, t_window),
    }
    if fault.extra:
        row["extra"] = fault.extra
    return row


def run_faults(
    out: Path,
    natnet: bool = False,
    hold_s: float = 18.0,
    fault_at_s: float = 3.0,
    sensor_s: float = 2.0,
    burst: int = 10_000,
    quiet: bool = False,
    seed: int = 0,
    only: list[str] | None = None,
    flood_rate_hz: float = 0.0,
) -> list[dict]:
    """Run the fault schedule (or the faults named in ``only``) on one session; one row per fault,
    and one for the launcher's own kill -9 (``launcher_kill_row``) in a session of its own."""
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    faults = [f for f in schedule(natnet) if not only or f.name in only]
    if not faults:
        raise ValueError(f"no fault named {only} (faults: {', '.join(f.name for f in schedule(natnet))})")
    run_dir = new_run_dir(out, "faults")
    gazes = [TARGETS[i % len(TARGETS)] for i in range(len(faults))]
    holds = [f.hold_s(hold_s) for f in faults]
    scenario, shifts = gaze_scenario(run_dir, gazes, holds)
    live = LiveSession(str(scenario), run_dir, seed=seed, natnet=natnet, startup_timeout_s=120)
    rows: list[dict] = []
    with live:
        watch = LoopHealth(Monitor(live.client, live.clock))
        s = FaultSession(live, watch, list(LAUNCH_ORDER), seed, burst, sensor_s, flood_rate_hz)
        t_start = live.start_ns * 1e-9
        for fault, shift, hold in zip(faults, shifts, holds, strict=True):
            t_window = t_start + shift + hold - HOLD_MARGIN_S  # the gaze's hold ends there
            rows.append(run_fault(s, fault, t_start, t_start + shift, t_window, fault_at_s))
            say(f"[faults] {format_row(rows[-1])}")
    rows.append(launcher_kill_row(run_dir / "launcher_kill", say=say))
    say(f"[faults] {format_row(rows[-1])}")
    result = live.result()
    (run_dir / "faults.json").write_text(
        json.dumps({"rows": rows, "restarts": result["restarts"], "rrd": result["rrd"]}, indent=1)
    )
    return rows


def launcher_kill_row(out: Path, run_s: float = 12.0, say=lambda *a: None) -> dict:
    """kill -9 of the launcher itself, ``run_s`` into a face_to_face session: its components die
    with it (PR_SET_PDEATHSIG), the next launch's recovery (runtime/recording.py ``recover_runs``)
    merges what they left. ``recovery_s``: the merge's time (None: no readable recording);
    ``recording_lost_s``: from the kill back to the last row of the recovered recording."""
    import subprocess

    from shared_attention.runtime.recording import recording_files, recover_runs, rerun_cli

    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "shared_attention.cli",
            "launch",
            "face_to_face",
            "--duration",
            str(run_s * 10),
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    row = {
        "fault": "launcher kill -9",
        "at_s": 0.0,
        "fault_s": 0.0,
        "outage_s": 0.0,
        "recovery_s": None,
        "rejected": 0,
        "lost": 0,
        "recovered": False,
    }
    try:
        run_dir, t_alive = None, None
        end = time.monotonic() + 180.0
        while time.monotonic() < end and t_alive is None and proc.poll() is None:
            time.sleep(0.2)
            run_dir = next(iter(sorted(out.glob("face_to_face-*"))), None)
            if run_dir is not None and '"all_alive"' in _read(run_dir / "events.jsonl"):
                t_alive = time.monotonic()
        if t_alive is None:
            row["error"] = "the launched session never came alive"
            return row
        time.sleep(run_s)
        kill_ns = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        row["at_s"] = round(time.monotonic() - t_alive, 2)
        time.sleep(3.0)  # its components end on their parent's death, flushing what they hold
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    t0 = time.monotonic()
    recovered = recover_runs(out, say)
    row["recovery_s"] = round(time.monotonic() - t0, 2) if recovered else None
    files = recording_files(run_dir)
    ok = bool(files) and all(
        subprocess.run([rerun_cli(), "rrd", "verify", str(f)], capture_output=True, timeout=120).returncode == 0
        for f in files
    )
    if not ok:
        row["recovery_s"] = None
        return row
    import rerun as rr

    last_ns = max(
        max(
            v
            for v in rr.chunk.RrdReader(str(f))
            .stream()
            .collect()
            .reader(index="log_time")
            .to_arrow_table()
            .column("log_time")
            .cast("int64")
            .to_pylist()
            if v is not None
        )
        for f in files
    )
    row.update(recovered=True, recording_lost_s=round((kill_ns - last_ns) * 1e-9, 2), recording=[str(f) for f in files])
    return row


def _read(path: Path) -> str:
    try:
        return path.read_text()
    except OSError:
        return ""


HEADER = f"{'fault':<22} {'at_s':>6} {'fault_s':>7} {'outage_s':>8} {'recovery_s':>10} {'rejected':>8} {'lost':>5}"


def format_row(r: dict) -> str:
    rec = "never" if r["recovery_s"] is None else f"{r['recovery_s']:.2f}"
    line = (
        f"{r['fault']:<22} {r['at_s']:6.1f} {r['fault_s']:7.2f} {r['outage_s']:8.2f} {rec:>10} "
        f"{r['rejected']:8d} {r['lost']:5d}"
    )
    x = r.get("extra", {})
    if "mem_back" in x:
        line += (
            f"  p95 {x['latency_p95_ms']} ms, phase accuracy {x.get('phase_accuracy')}, "
            f"memory back: {x['mem_back']}, same pids: {x['same_pids']}"
        )
    elif "mocap_mem_before_mb" in x:
        line += (
            f"  mocap {x['mocap_mem_before_mb']} -> {x['mocap_mem_after_mb']} MB, "
            f"head pose gap {r['max_gap_s'].get('mocap_client/head_pose')} s, same pids: {x['same_pids']}"
        )
    elif "typed_errors" in x:
        line += f"  {x['typed_errors']}/{len(x['calls'])} typed errors, same pids: {x['same_pids']}"
    return line


def fault_named(name: str) -> type[Fault]:
    """The class of the fault whose rows are named ``name`` (``Fault`` for the launcher's kill)."""
    return next((type(f) for f in schedule(natnet=True) if f.name == name), Fault)


def row_failed(r: dict) -> bool:
    """A fault row that misses its goal: its fault's verdict (``Fault.failed`` and its kinds')."""
    return fault_named(r["fault"]).failed(r)


def main(argv: list[str] | None = None) -> int:
    from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument

    p = CommandParser(
        prog="shared-attention faults",
        description="Inject faults into one face_to_face session and measure each one's outage and recovery.",
    )
    p.add_argument(
        "scenarios", nargs="*", metavar="SCENARIO", help="face_to_face (the only one the schedule is written for)"
    )
    p.add_argument("--out", type=Path, default=Path("runs"), help="where the run directory goes")
    add_json_argument(p, "one row per fault")
    p.add_argument("--natnet", action="store_true", help="mocap over NatNet, and add the NatNet drop")
    p.add_argument("--hold-s", type=float, default=18.0, help="gaze hold: room for a restart and its recovery")
    p.add_argument("--burst", type=int, default=10_000, help="garbage payloads per key of a storm")
    p.add_argument("--seed", type=int, default=0, help="the simulator's random seed (noise, jitter)")
    p.add_argument("--only", default=None, help="comma-separated fault names: run only these")
    p.add_argument(
        "--flood-rate",
        type=float,
        default=0.0,
        help="payloads a second of the flood, in all (default 0: as fast as one process can)",
    )
    a = p.parse_args(argv)
    refuse_imports()  # this process launches the loop: no pandas (runtime/lean_imports.py)
    if any(Path(s).stem != "face_to_face" for s in a.scenarios):
        p.error(f"the fault schedule runs on face_to_face only, got {a.scenarios}")
    only = [x.strip() for x in a.only.split(",")] if a.only else None
    with JsonOut(a.json) as out:
        rows = run_faults(
            a.out, natnet=a.natnet, hold_s=a.hold_s, burst=a.burst, seed=a.seed, only=only, flood_rate_hz=a.flood_rate
        )
        print(HEADER)
        for r in rows:
            print(format_row(r))
        out.write(rows)
    bad = [r for r in rows if row_failed(r)]
    return 0 if not bad and rows else (1 if rows else 2)


if __name__ == "__main__":
    sys.exit(main())
