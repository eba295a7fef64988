"""``eval SCENARIO --hosts 2``: the loop across two hosts over a real network stack, on one machine.

Two Linux network namespaces joined by a veth pair (``ip netns``, as root): the "robot" one runs
the deployment's router, sim, viman and head_ctrl; the "workstation" one runs mocap_client and
geo, its clock ``--clock-offset-ms`` ahead (the runtime's test-only offset,
``SA_CLOCK_TEST_OFFSET_MS``), and reaches the router through a userspace TCP relay
(evaluation/tcp_relay.py) that delays each way by ``--link-delay-ms``. Every link is TLS with
certificates from deploy/make_certs.sh (evaluation/deploy_files.py). Each host's share is a real
``shared-attention launch SCENARIO --deployment FILE --host NAME``. This process watches the loop
through the robot's router (its Unix socket: namespaces do not separate the file system), scores
it like ``eval``, and always tears everything down (processes, namespaces), on failure and
Ctrl-C too.

Variants (``--variants``): ``base``; ``link_down`` (the veth link taken down for
``--link-down-s`` in the middle: both sides must stay alive, the outage must be in events.jsonl,
and the loop must be correct again within 3 s of the link coming back); ``no_correction`` (the
clock correction turned off: must fail the latency or dwell checks). A single-host run of the
same scenario comes first and another last: the two-host latency p95 may exceed the mean of
their p95s by at most 12 ms (evaluation/run.py ``reference_p95_ms``).
"""

from __future__ import annotations

import bisect
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from shared_attention.evaluation.deploy_files import write_deployment
from shared_attention.evaluation.latency import stage_latencies_ms
from shared_attention.evaluation.monitor import Monitor
from shared_attention.evaluation.scoring import Thresholds, score
from shared_attention.evaluation.thresholds import failures, thresholds_for

#: the two-host latency p95 may exceed the single host's by this much (ms)
LATENCY_MARGIN_MS = 12.0
#: the loop must be correct again this soon after the link comes back (s)
RECOVERY_S = 3.0
#: clock_offset_error_ms must stay within this (ms)
MAX_OFFSET_ERROR_MS = 1.0
ROUTER_PORT = 7447
RELAY_PORT = 7448
VARIANTS = ("base", "link_down", "no_correction")


class NetnsUnavailable(RuntimeError):
    """Not root, or no ``ip netns``: the reason, said once."""


def netns_unavailable() -> str | None:
    """Why two namespaces cannot be made here (None: they can)."""
    if os.geteuid() != 0:
        return "needs root (ip netns add)"
    if shutil.which("ip") is None:
        return "no 'ip' command (iproute2)"
    probe = f"sa-probe-{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f"ip netns add fails: {r.stderr.strip()[:200]}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")


class TwoHosts:
    """The namespaces ``robot`` and ``workstation`` joined by a veth pair; ``close()`` removes
    everything (killing what still runs in them)."""

    def __init__(self, tag: str | None = None):
        tag = tag or f"{os.getpid() % 100000}"
        self.robot, self.ws = f"sa{tag}-robot", f"sa{tag}-ws"
        self.veth_robot, self.veth_ws = f"sa{tag}r", f"sa{tag}w"
        n = os.getpid() % 250 + 1
        self.robot_ip, self.ws_ip = f"10.222.{n}.1", f"10.222.{n}.2"
        try:
            for ns in (self.robot, self.ws):
                _ip("netns", "add", ns)
                _ip("-n", ns, "link", "set", "lo", "up")
            _ip(
                "link",
                "add",
                self.veth_robot,
                "netns",
                self.robot,
                "type",
                "veth",
                "peer",
                self.veth_ws,
                "netns",
                self.ws,
            )
            _ip("-n", self.robot, "addr", "add", f"{self.robot_ip}/30", "dev", self.veth_robot)
            _ip("-n", self.ws, "addr", "add", f"{self.ws_ip}/30", "dev", self.veth_ws)
            _ip("-n", self.robot, "link", "set", self.veth_robot, "up")
            _ip("-n", self.ws, "link", "set", self.veth_ws, "up")
        except BaseException:
            self.close()
            raise

    def prefix(self, ns: str) -> list[str]:
        return ["ip", "netns", "exec", ns]

    def link(self, up: bool) -> None:
        _ip("-n", self.ws, "link", "set", self.veth_ws, "up" if up else "down")

    def close(self) -> None:
        for ns in (self.robot, self.ws):
            r = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
            for pid in r.stdout.split():
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


@contextmanager
def _processes():
    """Popen objects registered in the list are terminated, then killed, on the way out."""
    procs: list[subprocess.Popen] = []
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + 15
        for p in procs:
            try:
                p.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)


def _events(run_dir: Path) -> list[dict]:
    try:
        return [json.loads(x) for x in (run_dir / "events.jsonl").read_text().splitlines() if x.strip()]
    except (OSError, ValueError):
        return []


def _run_dir(out: Path) -> Path | None:
    dirs = [d for d in out.iterdir() if d.is_dir()] if out.is_dir() else []
    return dirs[0] if len(dirs) == 1 else None


def _wait(what: str, cond, timeout_s: float, stop: threading.Event, procs: list[subprocess.Popen]):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        dead = [p for p in procs if p.poll() is not None]
        if dead:
            raise RuntimeError(f"{what}: a process exited early (code {dead[0].returncode}: {dead[0].args[-6:]})")
        if stop.wait(0.1):
            raise KeyboardInterrupt
    raise RuntimeError(f"{what}: not within {timeout_s:.0f} s")


def run_two_hosts(
    scenario: str,
    out: Path,
    *,
    link_delay_ms: float = 5.0,
    clock_offset_ms: float = 250.0,
    variant: str = "base",
    link_down_s: float = 3.0,
    duration: float | None = None,
    stop: threading.Event | None = None,
    say=lambda *a: None,
) -> dict:
    """One two-host run; returns its row (scores plus hosts, clock_offset_error_ms, link_delay_ms)."""
    from shared_attention.evaluation.session import scenario_duration
    from shared_attention.runtime.client import Client
    from shared_attention.runtime.clock import Clock
    from shared_attention.runtime.live_launches import live_launches
    from shared_attention.sim.scenario_spec import resolve_scenario, scenario_name

    stop = stop or threading.Event()
    out = Path(out).resolve()
    name = scenario_name(scenario)
    base = out / f"{name}-hosts2-{variant}-{time.strftime('%Y%m%d-%H%M%S')}"
    base.mkdir(parents=True)
    scenario_path = resolve_scenario(scenario, base)
    duration = duration or scenario_duration(scenario_path)
    net = TwoHosts()
    row: dict = {"scenario": name, "variant": variant, "hosts": 2, "link_delay_ms": link_delay_ms}
    row["clock_offset_ms"] = clock_offset_ms
    try:
        dep = write_deployment(
            base / "deployment",
            f"tls/{net.robot_ip}:{ROUTER_PORT}",
            f"tls/127.0.0.1:{RELAY_PORT}",
            san=f"IP:{net.robot_ip},IP:127.0.0.1",
        )
        env = {k: v for k, v in os.environ.items() if k not in ("SA_ROUTER", "SA_CLOCK_TEST_OFFSET_MS")}
        env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parent.parent), env.get("PYTHONPATH", "")])
        sync = "off" if variant == "no_correction" else "on"
        launch = [sys.executable, "-m", "shared_attention.cli", "launch", scenario_path, "--deployment", str(dep)]
        launch += ["--quiet", "--clock-sync", sync]
        with _processes() as procs:
            relay_log = open(base / "relay.log", "w")
            relay = [
                sys.executable,
                "-m",
                "shared_attention.evaluation.tcp_relay",
                "--listen",
                f"127.0.0.1:{RELAY_PORT}",
            ]
            relay += ["--to", f"{net.robot_ip}:{ROUTER_PORT}", "--delay-ms", str(link_delay_ms)]
            procs.append(
                subprocess.Popen([*net.prefix(net.ws), *relay], env=env, stdout=relay_log, stderr=subprocess.STDOUT)
            )
            robot = subprocess.Popen(
                [*net.prefix(net.robot), *launch, "--host", "robot", "--out", str(base / "robot")]
                + ["--duration", str(duration)],
                env=env, stdout=open(base / "robot.log", "w"), stderr=subprocess.STDOUT,
            )  # fmt: skip
            procs.append(robot)
            ws_env = dict(env, SA_CLOCK_TEST_OFFSET_MS=repr(float(clock_offset_ms)))
            ws = subprocess.Popen(
                [*net.prefix(net.ws), *launch, "--host", "workstation", "--out", str(base / "workstation")]
                + ["--duration", str(duration + 600)],
                env=ws_env, stdout=open(base / "workstation.log", "w"), stderr=subprocess.STDOUT,
            )  # fmt: skip
            procs.append(ws)
            say(f"[hosts] {name} ({variant}): robot {net.robot} {net.robot_ip}, workstation {net.ws}, -> {base}")
            router = _wait(
                "the robot's launch",
                lambda: next((x["router"] for x in live_launches() if x["pid"] == robot.pid), None),
                120, stop, procs,
            )  # fmt: skip
            clock = Clock(time.time_ns())
            with Client(router, connect_timeout_s=10) as client:
                monitor = Monitor(client, clock)
                robot_dir = _wait("the robot's run directory", lambda: _run_dir(base / "robot"), 60, stop, procs)
                start_ns = _wait(
                    "the timeline's start",
                    lambda: next((e["start_ns"] for e in _events(robot_dir) if e["event"] == "timeline"), None),
                    240, stop, procs,
                )  # fmt: skip
                say(f"[hosts] all alive; running {duration:g} s")
                down_ns = up_ns = None
                end_ns = start_ns + int(duration * 1e9)
                offsets: dict[str, dict] = {}
                while robot.poll() is None and clock.now_ns() < end_ns - 1_500_000_000:
                    if variant == "link_down" and down_ns is None and clock.now_ns() >= start_ns + duration * 0.5e9:
                        net.link(False)
                        down_ns = clock.now_ns()
                        say(f"[hosts] link down for {link_down_s:g} s")
                        stop.wait(link_down_s)
                        net.link(True)
                        up_ns = clock.now_ns()
                    if stop.wait(0.2):
                        raise KeyboardInterrupt
                    if not offsets and clock.now_ns() > start_ns + 5e9:
                        offsets = _clock_states(client)
                offsets = _clock_states(client) or offsets
                row["pids_at_end"] = {n: s["pid"] for n, s in offsets.items()}
                _wait("the robot's launch to end", lambda: robot.poll() is not None, duration + 120, stop, [])
                rec = monitor.take()
            ws.send_signal(signal.SIGTERM)
            ws.wait(60)
        ws_dir = _run_dir(base / "workstation")
        row.update({**score(rec), **stage_latencies_ms(rec)})
        row["run_dir"] = str(robot_dir)
        row["workstation_run_dir"] = str(ws_dir) if ws_dir else None
        row.update(_offset_errors(offsets, clock_offset_ms, sync))
        events = {"robot": _events(robot_dir), "workstation": _events(ws_dir) if ws_dir else []}
        row["restarts"] = sum(e["event"] == "restart" for evs in events.values() for e in evs)
        if variant == "link_down":
            row.update(_outage(rec, events, down_ns, up_ns))
            row.update(_unjudged_in_outage(row, rec, down_ns, up_ns, Thresholds().settle_tail_s))
        row["rrd"] = _merge_hosts(robot_dir, ws_dir)
    finally:
        net.close()
    return row


def _clock_states(client) -> dict[str, dict]:
    out = {}
    for comp in client.alive():
        st = client.state(comp)
        if st is not None:
            out[comp] = {"pid": st.pid, **st.info}
    return out


def _offset_errors(states: dict[str, dict], clock_offset_ms: float, sync: str) -> dict:
    """How far each component's estimated offset is from the true one (minus the test offset on
    the workstation, 0 on the robot), ms; the largest is ``clock_offset_error_ms``."""
    from shared_attention.evaluation.deploy_files import WORKSTATION

    errs, unc = {}, {}
    for comp, info in states.items():
        try:
            est = float(info.get("clock_offset_ms", "nan"))
        except ValueError:
            est = float("nan")
        true = -clock_offset_ms if comp in WORKSTATION else 0.0
        if sync == "off":
            est = 0.0  # nothing is corrected: the error is the offset itself
        errs[comp] = round(abs(est - true), 3) if np.isfinite(est) else None
        unc[comp] = info.get("clock_uncertainty_ms")
    known = [e for e in errs.values() if e is not None]
    return {
        "clock_offset_error_ms": max(known) if known and len(known) == len(errs) else None,
        "clock_offset_errors_ms": errs,
        "clock_uncertainty_ms": unc,
    }


def _outage(rec, events: dict[str, list[dict]], down_ns: int | None, up_ns: int | None) -> dict:
    """The link-down checks: the outage in events.jsonl, nothing restarted, how soon after the link
    came back the loop was correct again (``recovery_s``), and how far the head moved meanwhile."""
    out: dict = {"link_down_at_ns": down_ns, "link_up_at_ns": up_ns}
    # the link_down / link_up pair of the outage (stamped in the router host's time base, at_ns)
    ws = [e for e in events["workstation"] if e["event"] in ("link_down", "link_up") and "at_ns" in e]
    downs = [e for e in ws if e["event"] == "link_down" and down_ns and down_ns <= e["at_ns"] <= (up_ns or 0) + 1e9]
    ups = [e for e in ws if e["event"] == "link_up" and downs and e["at_ns"] > downs[0]["at_ns"]]
    out["outage_in_events"] = bool(downs and ups)
    if downs and ups:
        out["outage_detected_after_s"] = round((downs[0]["at_ns"] - down_ns) * 1e-9, 3)
        out["relinked_after_s"] = round((ups[0]["at_ns"] - up_ns) * 1e-9, 3)
    out["starts_per_component"] = {
        e["component"]: sum(1 for x in evs if x["event"] == "started" and x["component"] == e["component"])
        for evs in events.values()
        for e in evs
        if e["event"] == "started"
    }
    if up_ns is None:
        return out
    truth = sorted((s.msg for s in rec.truth), key=lambda m: m.stamp_ns)
    t_truth = [m.stamp_ns for m in truth]
    fresh = [s for s in rec.attention if s.recv_ns > up_ns and not s.msg.input_stale and t_truth]

    def agrees(s) -> bool:
        i = max(0, bisect.bisect_right(t_truth, s.msg.stamp_ns) - 1)
        return s.msg.name == (truth[i].attended or "")

    ok = [agrees(s) for s in fresh]
    recovery = None
    for i, s in enumerate(fresh):
        window = [ok[j] for j in range(i, len(fresh)) if fresh[j].recv_ns <= s.recv_ns + 1_000_000_000]
        if ok[i] and np.mean(window) >= 0.9:
            recovery = (s.recv_ns - up_ns) * 1e-9
            break
    out["recovery_s"] = round(recovery, 3) if recovery is not None else None
    joints = [s for s in rec.joints if down_ns + 500_000_000 <= s.recv_ns <= up_ns]
    if len(joints) >= 2:
        q = np.array([s.msg.position_rad[:2] for s in joints])
        out["outage_head_motion_deg"] = round(float(np.degrees(np.abs(q - q[0]).max())), 2)
    return out


def _unjudged_in_outage(row: dict, rec, down_ns: int | None, up_ns: int | None, tail_s: float) -> dict:
    """The phases whose end the judge could not see: a phase is judged on GEO's attention over its
    last ``tail_s``, and while the link is down none of it crosses to the judge (it listens on the
    robot's side), so a phase whose tail falls in the outage would be judged on a message older than
    the phase's end. Those are marked ``in_outage``, counted in ``phases_in_outage`` and left out of
    ``phase_accuracy``; the loop's recovery is checked apart (``recovery_s``)."""
    truth = sorted((s.msg for s in rec.truth), key=lambda m: m.stamp_ns)
    detail = row.get("phase_detail") or []
    if down_ns is None or up_ns is None or not truth or not detail:
        return {"phases_in_outage": 0}
    base_ns = truth[0].stamp_ns - int(truth[0].t_s * 1e9)  # the truth's scenario seconds in stamps
    t_down, t_up = (down_ns - base_ns) * 1e-9, (up_ns - base_ns) * 1e-9
    for ph in detail:
        if ph["end_s"] - tail_s < t_up and ph["end_s"] > t_down:
            ph["in_outage"] = True
    judged = [ph for ph in detail if not ph.get("in_outage")]
    out = {"phases_in_outage": len(detail) - len(judged), "phase_detail": detail}
    if judged:
        out["phase_accuracy"] = float(np.mean([ph["correct"] for ph in judged]))
    return out


def _merge_hosts(robot_dir: Path, ws_dir: Path | None) -> str | None:
    """The workstation's recording parts merged into the robot's session.rrd: one timeline (every
    stamp is in the router host's time base)."""
    from shared_attention.runtime.recording import merge_hosts

    if not (robot_dir / "session.rrd").exists():
        return None
    return str(merge_hosts(robot_dir, [ws_dir] if ws_dir else []))


def check_row(row: dict, single_p95_ms: float | None) -> list[str]:
    """Why a two-host row fails (empty: it passes)."""
    # the eval's thresholds, the latency one replaced by the two-host criterion: at most the single
    # host's p95 of the same evaluation plus LATENCY_MARGIN_MS (the link's delay and one more router)
    why = [f for f in failures(row, thresholds_for(row["scenario"])) if not f.startswith("latency_p95_ms")]
    if row.get("latency_p95_ms") is None:
        why.append("no latency measured")
    elif single_p95_ms is not None:
        if row["latency_p95_ms"] > single_p95_ms + LATENCY_MARGIN_MS:
            why.append(f"latency_p95_ms {row['latency_p95_ms']:.1f} > single-host {single_p95_ms:.1f} + 12")
    err = row.get("clock_offset_error_ms")
    if err is None or err > MAX_OFFSET_ERROR_MS:
        why.append(f"clock_offset_error_ms {err} > {MAX_OFFSET_ERROR_MS}")
    if row["variant"] == "link_down":
        if not row.get("outage_in_events"):
            why.append("the outage is not in the workstation's events.jsonl")
        if row.get("restarts"):
            why.append(f"{row['restarts']} restarts during the run")
        rec = row.get("recovery_s")
        if rec is None or rec > RECOVERY_S:
            why.append(f"recovery_s {rec} > {RECOVERY_S}")
    return why
