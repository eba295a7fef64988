"""``shared-attention soak [SCENARIO] --duration S [--json FILE]``: a long session, watched for drift.

The scenario's timeline is repeated until ``--duration`` (the person keeps shifting gaze all along,
so every window has phases to judge). Every ``--sample-every`` seconds the resident memory (RSS,
``/proc/<pid>/status``) of each component is read; every ``--window`` seconds the records of the
window are scored (phase accuracy, end-to-end latency percentiles, the marker frame -> head pose
share of it) and dropped, and each component's processor share over the window is read
(``/proc/<pid>/stat``, % of one core; ``launcher``: this process, the router and the monitor;
``merge``: the recording merges it ran), with each component's busiest threads, and the
machine's own account (``/proc/stat``: busy, iowait, steal by the hypervisor, and ``others``: busy
time that is none of the session's), so a latency that drifts points at the component whose work
grows, or at whatever outside the session took the cores. Each window also has the launch's
``bill`` (runtime/proc_stats.py: per component % of one core, wake-ups a second, PSS with the warm
spares apart, processor time per in-port message; its ``launcher`` is this process, the scoring
monitor included). At the end, per
component: RSS at start and end and the least-squares slope (MB/h) of the samples after
``--warmup``; the recording's disk rate (MB/s: the recording files of the run over its duration);
restarts. Exits 1 when a goal is missed (``SLOPE_GOAL_MB_H``, judged on runs of ``SLOPE_MIN_S``
or more; ``DISK_GOAL_MB_S``, ``LATENCY_DRIFT``, no restarts).
"""

from __future__ import annotations

import os
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from shared_attention.evaluation.latency import stage_latencies_ms
from shared_attention.evaluation.monitor import Monitor
from shared_attention.evaluation.scoring import score
from shared_attention.runtime.lean_imports import refuse_imports
from shared_attention.runtime.proc_stats import bill, sample_launch
from shared_attention.runtime.recording import DEFAULT_SEGMENT_S, recording_bytes
from shared_attention.runtime.session import LiveSession, add_recording_level_arguments, new_run_dir, recording_args
from shared_attention.runtime.stop_signals import stop_on_signals
from shared_attention.scene.scenario import BUILTIN_DIR
from shared_attention.sim.scenario_spec import resolve_scenario, scenario_name

SLOPE_GOAL_MB_H = 5.0
#: a run shorter than this gives slopes without a verdict: over a minute, a component's start-up
#: and its heap's settling are larger than any leak the goal is meant to catch
SLOPE_MIN_S = 600.0
DISK_GOAL_MB_S = 0.5
LATENCY_DRIFT = 0.20  # each window's latency p95 within 20 % of the first window's


def repeated_scenario(spec: str, run_dir: Path, duration_s: float) -> Path:
    """The scenario with its timeline repeated every ``duration_s`` of the original until
    ``duration_s``, written into the run directory."""
    path = Path(resolve_scenario(spec, run_dir))
    if not path.exists():
        path = BUILTIN_DIR / f"{spec}.yaml"
    root = yaml.safe_load(path.read_text())
    world = root["world"]
    period = float(world["duration_s"])
    base = list(world.get("timeline") or [])
    timeline = []
    k = 0
    while base and k * period < duration_s:
        timeline += [
            {**e, "at_s": float(e["at_s"]) + k * period} for e in base if float(e["at_s"]) + k * period < duration_s
        ]
        k += 1
    world["timeline"] = timeline
    world["duration_s"] = float(duration_s)
    out = Path(run_dir) / f"{path.stem}_soak.yaml"
    out.write_text(yaml.safe_dump(root, sort_keys=False))
    return out


def rss_mb(pid: int) -> float | None:
    """Resident memory of ``pid`` in MB (10^6 bytes), None when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024 / 1e6
    except (OSError, ValueError, IndexError):
        return None
    return None


def _stat_s(pid: int, first: int) -> float | None:
    """Fields ``first`` and ``first + 1`` of ``/proc/<pid>/stat`` (after the name), summed, in s."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[first]) + int(fields[first + 1])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def cpu_s(pid: int) -> float | None:
    """Processor time (user + system, s) that ``pid`` has used, None when it is gone."""
    return _stat_s(pid, 11)


def child_cpu_s(pid: int) -> float | None:
    """Processor time (s) of ``pid``'s children that it has waited for (here: the recording merges)."""
    return _stat_s(pid, 13)


def thread_cpu_s(pid: int) -> dict[str, float]:
    """Processor time (s) per thread name of ``pid`` (threads of one name summed)."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return out
    for t in tasks:
        try:
            head, rest = t.joinpath("stat").read_text().rsplit(")", 1)
            name = head.split("(", 1)[1]
            f = rest.split()
            out[name] = out.get(name, 0.0) + (int(f[11]) + int(f[12])) / tick
        except (OSError, ValueError, IndexError):
            continue
    return out


MACHINE_FIELDS = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")


def machine_cpu_s() -> dict[str, float]:
    """The machine's processor time (s, all cores) by kind, from ``/proc/stat``'s ``cpu`` line."""
    try:
        first = Path("/proc/stat").read_text().split("\n", 1)[0].split()
    except OSError:
        return {}
    tick = os.sysconf("SC_CLK_TCK")
    return {k: int(v) / tick for k, v in zip(MACHINE_FIELDS, first[1:], strict=False)}


def machine_shares(before: dict[str, float], after: dict[str, float], wall_s: float, ours_pct: float) -> dict:
    """% of one core over a window: ``busy`` (user, nice, system, irq, softirq), ``iowait``,
    ``steal`` (taken by the hypervisor) and ``others`` (busy time that is not ``ours_pct``)."""
    if not before or not after or wall_s <= 0:
        return {}
    d = {k: after.get(k, 0.0) - before.get(k, 0.0) for k in MACHINE_FIELDS}
    busy = sum(d[k] for k in ("user", "nice", "system", "irq", "softirq"))
    pct = {
        "busy": 100.0 * busy / wall_s,
        "iowait": 100.0 * d["iowait"] / wall_s,
        "steal": 100.0 * d["steal"] / wall_s,
    }
    pct["others"] = max(0.0, pct["busy"] - ours_pct)
    return {k: round(v, 1) for k, v in pct.items()}


def top_threads(before: dict[str, dict[str, float]], after: dict[str, dict[str, float]], wall_s: float, n: int = 4):
    """Each component's ``n`` busiest thread names over a window, % of one core."""
    out = {}
    for comp, t1 in after.items():
        t0 = before.get(comp, {})
        shares = {k: 100.0 * (v - t0.get(k, 0.0)) / wall_s for k, v in t1.items() if wall_s > 0}
        out[comp] = {k: round(v, 1) for k, v in sorted(shares.items(), key=lambda kv: -kv[1])[:n]}
    return out


def cpu_shares(before: dict[str, tuple[int, float]], after: dict[str, tuple[int, float]], wall_s: float) -> dict:
    """% of one core per component between two readings ``name -> (pid, cpu s)``; a component
    restarted in between (another pid) is left out."""
    out = {}
    for name, (pid, c1) in after.items():
        b = before.get(name)
        if b is not None and b[0] == pid and wall_s > 0:
            out[name] = round(100.0 * (c1 - b[1]) / wall_s, 1)
    return out


def slope_mb_per_h(t_s: list[float], mb: list[float]) -> float | None:
    """Least-squares slope of memory over time, MB per hour (None with fewer than 3 samples)."""
    if len(t_s) < 3:
        return None
    return float(np.polyfit(np.asarray(t_s) / 3600.0, np.asarray(mb), 1)[0])


@dataclass
class MemoryTrace:
    """RSS samples of one component; a restart (new pid) starts the trace again."""

    pid: int = 0
    t_s: list[float] = field(default_factory=list)
    mb: list[float] = field(default_factory=list)
    first_mb: float | None = None

    def add(self, pid: int, t_s: float, mb: float) -> None:
        if pid != self.pid:
            self.pid, self.t_s, self.mb = pid, [], []
        self.t_s.append(t_s)
        self.mb.append(mb)
        if self.first_mb is None:
            self.first_mb = mb

    def summary(self, warmup_s: float) -> dict:
        after = [(t, m) for t, m in zip(self.t_s, self.mb, strict=True) if t >= warmup_s]
        s = slope_mb_per_h([t for t, _ in after], [m for _, m in after])
        return {
            "pid": self.pid,
            "rss_start_mb": _r(self.first_mb),
            "rss_end_mb": _r(self.mb[-1] if self.mb else None),
            "rss_after_warmup_mb": _r(after[0][1] if after else None),
            "samples": len(after),
            "slope_mb_h": _r(s, 2),
            "trace": [[round(t, 1), round(m, 2)] for t, m in zip(self.t_s, self.mb, strict=True)],
        }


def _r(v: float | None, nd: int = 1) -> float | None:
    return None if v is None else round(float(v), nd)


def window_row(
    i: int,
    t0_s: float,
    t1_s: float,
    rec,
    restarts: int,
    cpu_pct: dict | None = None,
    machine_pct: dict | None = None,
    threads_pct: dict | None = None,
    window_bill: dict | None = None,
) -> dict:
    s = {**score(rec), **stage_latencies_ms(rec)}
    return {
        "window": i,
        "from_s": round(t0_s, 1),
        "to_s": round(t1_s, 1),
        "phases": s.get("phases", 0),
        "phase_accuracy": s.get("phase_accuracy"),
        "latency_median_ms": s.get("latency_median_ms"),
        "latency_p95_ms": s.get("latency_p95_ms"),
        "head_pose_latency_median_ms": s.get("head_pose_latency_median_ms"),
        "head_pose_latency_p95_ms": s.get("head_pose_latency_p95_ms"),
        "restarts": restarts,
        "cpu_pct": cpu_pct or {},
        "machine_pct": machine_pct or {},
        "threads_pct": threads_pct or {},
        "bill": window_bill or {},
    }


@dataclass
class CpuReading:
    """One reading of everything a window's processor account needs."""

    processes: dict[str, tuple[int, float]]
    threads: dict[str, dict[str, float]]
    machine: dict[str, float]

    @classmethod
    def now(cls, pids: dict[str, int]) -> CpuReading:
        me = os.getpid()
        processes, threads = {}, {}
        for name, pid in {**pids, "launcher": me}.items():
            c = cpu_s(pid)
            if c is not None:
                processes[name] = (pid, c)
                threads[name] = thread_cpu_s(pid)
        merges = child_cpu_s(me)
        if merges is not None:
            processes["merge"] = (me, merges)
        return cls(processes, threads, machine_cpu_s())

    def shares(self, before: CpuReading, wall_s: float) -> tuple[dict, dict, dict]:
        """(per process, the machine's account, each process's busiest threads), % of one core."""
        procs = cpu_shares(before.processes, self.processes, wall_s)
        machine = machine_shares(before.machine, self.machine, wall_s, sum(procs.values()))
        return procs, machine, top_threads(before.threads, self.threads, wall_s)


def run_soak(
    scenario: str = "face_to_face",
    *,
    duration_s: float = 3600.0,
    window_s: float = 600.0,
    warmup_s: float = 300.0,
    sample_every_s: float = 10.0,
    out: Path = Path("runs/soak"),
    rr_images: str | None = None,
    rr_levels: list[str] | None = None,
    segment_s: float = DEFAULT_SEGMENT_S,
    keep_parts: bool = False,
    stop: threading.Event | None = None,
    say=None,
    startup_timeout_s: float = 180.0,
) -> dict:
    """Run one long session and return the soak report (see the module's docstring)."""
    stop = stop or threading.Event()
    say = say or (lambda *a: None)
    run_dir = new_run_dir(out, f"soak-{scenario_name(scenario)}")
    path = repeated_scenario(scenario, run_dir, duration_s)
    extra = recording_args(rr_images, rr_levels)
    live = LiveSession(
        str(path),
        run_dir,
        extra_args=extra,
        startup_timeout_s=startup_timeout_s,
        segment_s=segment_s,
        keep_parts=keep_parts,
    )
    traces: dict[str, MemoryTrace] = {}
    windows: list[dict] = []
    with live:
        monitor = Monitor(live.client, live.clock)
        names = list(live.launch.children)
        t_win, next_sample, restarts_before = 0.0, 0.0, 0
        cpu_before = CpuReading.now(live.launch.pids())
        bill_before = sample_launch(live.launch, live.client)
        while not stop.is_set():
            t = live.elapsed_s()
            if t >= next_sample:
                for n, pid in live.launch.pids().items():
                    mb = rss_mb(pid)
                    if mb is not None:
                        traces.setdefault(n, MemoryTrace()).add(pid, t, mb)
                next_sample += sample_every_s
            end = t >= duration_s
            if t - t_win >= window_s or end:
                restarts = live.restarts()
                cpu_now = CpuReading.now(live.launch.pids())
                shares = cpu_now.shares(cpu_before, live.clock.wall_s(t - t_win))
                cpu_before = cpu_now
                bill_now = sample_launch(live.launch, live.client)
                paid = bill(bill_before, bill_now)
                bill_before = bill_now
                rows = (len(windows), t_win, t, monitor.take(), restarts - restarts_before, *shares)
                windows.append(window_row(*rows, window_bill=paid))
                restarts_before, t_win = restarts, t
                w = windows[-1]
                say(
                    f"[soak] window {w['window']} {w['from_s']:.0f}-{w['to_s']:.0f} s: phases {w['phases']} "
                    f"acc {_fmt(w['phase_accuracy'], '.3f')} lat p95 {_fmt(w['latency_p95_ms'], '.1f')} ms, "
                    f"rss " + ", ".join(f"{n} {traces[n].mb[-1]:.0f}" for n in names if n in traces) + " MB"
                )
            if end:
                break
            stop.wait(live.clock.wall_s(min(1.0, sample_every_s)))
        elapsed_s = live.elapsed_s()
    result = live.result()
    disk = recording_bytes(run_dir)
    report = {
        "scenario": scenario_name(scenario),
        "run_dir": str(run_dir),
        "duration_s": round(elapsed_s, 1),
        "warmup_s": warmup_s,
        "window_s": window_s,
        "interrupted": stop.is_set(),
        "components": {n: traces[n].summary(warmup_s) for n in sorted(traces)},
        "disk_bytes": disk,
        "disk_mb_s": round(disk / 1e6 / max(elapsed_s, 1e-9), 4),
        "recording": result.get("recording", {}),
        "restarts": result["restarts"],
        "reaped": result["reaped"],
        "windows": windows,
    }
    report["slope_judged"] = slope_judged(report)
    report["failures"] = failures(report)
    return report


def _fmt(v, f: str) -> str:
    return "-" if v is None else format(v, f)


def slope_judged(report: dict) -> bool:
    """Whether the run is long enough for its memory slopes to be judged (``SLOPE_MIN_S``)."""
    duration_s = report.get("duration_s")
    return duration_s is None or duration_s >= SLOPE_MIN_S


def failures(report: dict) -> list[str]:
    out = []
    for n, c in report["components"].items():
        if slope_judged(report) and c["slope_mb_h"] is not None and c["slope_mb_h"] > SLOPE_GOAL_MB_H:
            out.append(f"{n}: memory grows {c['slope_mb_h']:.1f} MB/h > {SLOPE_GOAL_MB_H:g}")
    if report["disk_mb_s"] > DISK_GOAL_MB_S:
        out.append(f"disk rate {report['disk_mb_s']:.3f} MB/s > {DISK_GOAL_MB_S:g}")
    lat = [w["latency_p95_ms"] for w in report["windows"]]
    if lat and lat[0]:
        for w in report["windows"][1:]:
            if w["latency_p95_ms"] is not None and w["latency_p95_ms"] > lat[0] * (1 + LATENCY_DRIFT):
                taken = _taken_outside(w)
                out.append(
                    f"window {w['window']}: latency p95 {w['latency_p95_ms']:.1f} ms > "
                    f"{1 + LATENCY_DRIFT:.2f} x {lat[0]:.1f} ms" + (f" ({taken})" if taken else "")
                )
    if report["restarts"]:
        out.append(f"{report['restarts']} restarts")
    return out


#: processor time taken outside the session (% of one core) worth naming beside a latency miss
OUTSIDE_PCT = 5.0


def _taken_outside(w: dict) -> str:
    """What took the cores outside the session in a window, when it is worth saying: a latency
    miss with the hypervisor's steal or other programs beside it is the machine's, not a drift."""
    m = w.get("machine_pct") or {}
    said = [
        f"{what} took {m[key]:.0f} % of a core"
        for key, what in (("steal", "the hypervisor"), ("others", "other programs"))
        if m.get(key, 0.0) >= OUTSIDE_PCT
    ]
    return "; ".join(said)


def format_report(r: dict) -> str:
    lines = [
        f"soak {r['scenario']}: {r['duration_s']:.0f} s, warm-up {r['warmup_s']:g} s, run {r['run_dir']}",
        f"{'component':<14}{'rss start MB':>14}{'after warm-up':>15}{'rss end MB':>12}{'slope MB/h':>12}",
    ]
    for n, c in r["components"].items():
        lines.append(
            f"{n:<14}{_fmt(c['rss_start_mb'], '.1f'):>14}{_fmt(c['rss_after_warmup_mb'], '.1f'):>15}"
            f"{_fmt(c['rss_end_mb'], '.1f'):>12}{_fmt(c['slope_mb_h'], '+.2f'):>12}"
        )
    lines.append(f"disk: {r['disk_bytes'] / 1e6:.1f} MB, {r['disk_mb_s']:.3f} MB/s; restarts {r['restarts']}")
    lines.append(
        f"{'window':>6}{'from s':>8}{'to s':>8}{'phases':>8}{'phase acc':>11}{'lat med ms':>12}"
        f"{'lat p95 ms':>12}{'pose p95 ms':>13}{'restarts':>10}  % of a core (machine: busy, others, steal, iowait)"
    )
    for w in r["windows"]:
        cpu = ", ".join(f"{n} {v:.0f}" for n, v in sorted(w.get("cpu_pct", {}).items()))
        m = w.get("machine_pct") or {}
        if m:
            cpu += f" (machine: {m['busy']:.0f}, {m['others']:.0f}, {m['steal']:.0f}, {m['iowait']:.0f})"
        lines.append(
            f"{w['window']:>6}{w['from_s']:>8.0f}{w['to_s']:>8.0f}{w['phases']:>8}"
            f"{_fmt(w['phase_accuracy'], '.3f'):>11}{_fmt(w['latency_median_ms'], '.1f'):>12}"
            f"{_fmt(w['latency_p95_ms'], '.1f'):>12}{_fmt(w.get('head_pose_latency_p95_ms'), '.1f'):>13}"
            f"{w['restarts']:>10}  {cpu}"
        )
        b = w.get("bill") or {}
        if b:
            wake = ", ".join(f"{n} {v:.0f}" for n, v in sorted(b["wakeups_per_s"].items()))
            lines.append(
                f"{'':>6}  bill: product {b['product_cpu_pct']:.0f} % of a core, PSS {b['product_pss_mb']:.0f} MB "
                f"(spares included); wake-ups/s {wake}"
            )
    lines.append("[soak] PASS" if not r["failures"] else "[soak] FAIL: " + "; ".join(r["failures"]))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument

    p = CommandParser(prog="shared-attention soak", description="Run one long session and watch it for drift.")
    p.add_argument(
        "scenario", nargs="?", default="face_to_face", help="built-in name or YAML file (its timeline repeats)"
    )
    p.add_argument("--duration", type=float, default=3600.0, metavar="S", help="seconds of scenario time")
    p.add_argument("--window", type=float, default=600.0, metavar="S", help="seconds per scored window")
    p.add_argument(
        "--warmup",
        type=float,
        default=None,
        help="seconds left out of the slopes (default: 300, or a third of a shorter run)",
    )
    p.add_argument("--sample-every", type=float, default=10.0, metavar="S", help="seconds between memory samples")
    p.add_argument(
        "--segment", type=float, default=DEFAULT_SEGMENT_S, metavar="S", help="recording segment length (seconds)"
    )
    add_recording_level_arguments(p)
    p.add_argument("--keep-parts", action="store_true", help="keep the per-component recording parts")
    p.add_argument("--out", type=Path, default=Path("runs/soak"), help="where the run directory goes")
    add_json_argument(p, "the report (windows, slopes, failures)")
    p.add_argument("--quiet", action="store_true", help="no progress lines, only the report")
    a = p.parse_args(argv)
    refuse_imports()  # this process launches the loop: no pandas (runtime/lean_imports.py)
    with JsonOut(a.json) as out:
        return _soak_main(a, p, out)


def _soak_main(a, p, out) -> int:
    if a.duration <= 0 or a.window <= 0 or a.sample_every <= 0:
        p.error("--duration, --window and --sample-every must be positive")
    warmup = a.warmup if a.warmup is not None else min(300.0, a.duration / 3)
    stop = threading.Event()
    stop_on_signals(stop)
    say = (lambda *m: None) if a.quiet else (lambda *m: print(*m, flush=True))
    r = run_soak(
        a.scenario,
        duration_s=a.duration,
        window_s=a.window,
        warmup_s=warmup,
        sample_every_s=a.sample_every,
        out=a.out,
        rr_images=a.rr_images,
        rr_levels=a.rr_level,
        segment_s=a.segment,
        keep_parts=a.keep_parts,
        stop=stop,
        say=say,
    )
    out.write(r)
    print(format_report(r))
    return 0 if not r["failures"] else 1


if __name__ == "__main__":
    sys.exit(main())
