"""``shared-attention launch``: one session of the whole system on a scenario.

Creates ``<out>/<scenario>-<time>/``, launches every component (runtime/launcher.py), starts the
simulator's timeline once all are alive, shows progress each second, stops at the scenario's end
(or on Ctrl-C / SIGTERM), prints a summary and where the session recording is.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from runtime.registry import LAUNCH_ORDER

STATE_FILE = Path(os.environ.get("XDG_RUNTIME_DIR", "/tmp")) / f"shared-attention-{os.getuid()}.json"


def add_launch_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="face_to_face",
                   help="built-in name, a YAML file, or random:SEED[:N_OBJECTS]")
    p.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's)")
    p.add_argument("--out", type=Path, default=Path("runs"), help="where run directories go")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--record", action="store_true", help="keep the raw sensor inputs in the recording")
    p.add_argument("--time-scale", type=float, default=1.0, help="system time per wall second (<1: slower)")
    p.add_argument("--router", default=None, help="router endpoint to open (default: a free loopback port)")
    p.add_argument("--components", default=",".join(LAUNCH_ORDER))
    p.add_argument("--natnet", action="store_true", help="mocap over the simulator's NatNet stream")
    p.add_argument("--quiet", action="store_true")


def scenario_file(scenario: str, run_dir: Path) -> tuple[str, str]:
    """(name, path or built-in name) of a scenario; ``random:SEED[:N]`` is generated into run_dir."""
    if scenario.startswith("random:"):
        from sim.random_scene import random_scenario

        parts = scenario.split(":")
        seed = int(parts[1])
        n = int(parts[2]) if len(parts) > 2 else 4
        path = run_dir / "scenario.yaml"
        run_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(random_scenario(seed, n))
        return f"random-{seed}-{n}", str(path)
    return Path(scenario).stem, scenario


def scenario_duration(scenario: str) -> float:
    from scene.scenario import load_root

    return load_root(scenario).mapping("world").num("duration_s")


def latest_router() -> str | None:
    if os.environ.get("SA_ROUTER"):
        return os.environ["SA_ROUTER"]
    try:
        return json.loads(STATE_FILE.read_text())["router"]
    except (OSError, ValueError, KeyError):
        return None


def component_args(args: argparse.Namespace, natnet_port: int | None = None) -> dict[str, list[str]]:
    extra: dict[str, list[str]] = {"sim": ["--wait-start"]}
    if getattr(args, "record", False):
        extra["sim"].append("--record-inputs")
    if natnet_port:
        extra["sim"] += ["--natnet-port", str(natnet_port)]
        extra["mocap_client"] = ["--source", "natnet", "--natnet-server", "127.0.0.1",
                                 "--natnet-command-port", str(natnet_port)]
    return extra


def run_once(scenario: str, *, duration: float | None = None, seed: int = 0, out: Path = Path("runs"),
             quiet: bool = True, record: bool = False, time_scale: float = 1.0, router: str | None = None,
             components: str = ",".join(LAUNCH_ORDER), natnet: bool = False,
             stop: threading.Event | None = None, progress: bool = False,
             extra_args: dict[str, list[str]] | None = None, startup_timeout_s: float = 180.0) -> dict:
    """Run one session of ``scenario`` and return its summary (scores, run_dir, rrd, pids, reaped).

    Prints nothing when ``quiet``; ``stop`` (set from a signal handler, say) ends it early.
    """
    from evaluation.monitor import Monitor
    from runtime.client import Client
    from runtime.launcher import Launch
    from runtime.zenoh_session import free_tcp_port

    args = argparse.Namespace(scenario=scenario, duration=duration, seed=seed, out=Path(out), quiet=quiet,
                              record=record, time_scale=time_scale, router=router, components=components,
                              natnet=natnet)
    stop = stop or threading.Event()
    stamp = time.strftime("%Y%m%d-%H%M%S")
    tmp_dir = args.out / f"pending-{stamp}-{os.getpid()}-{seed}"
    name, scenario_path = scenario_file(args.scenario, tmp_dir)
    base = f"{name}-{stamp}" if not seed else f"{name}-seed{seed}-{stamp}"
    run_dir, n = args.out / base, 1
    while run_dir.exists():
        n += 1
        run_dir = args.out / f"{base}-{n}"
    if tmp_dir.exists():
        tmp_dir.rename(run_dir)
        scenario_path = str(run_dir / "scenario.yaml")
    duration = args.duration or scenario_duration(scenario_path)
    natnet_port = free_tcp_port() if args.natnet else None
    extra = component_args(args, natnet_port)
    for comp, more in (extra_args or {}).items():
        extra.setdefault(comp, []).extend(more)
    launch = Launch(args.components.split(","), run_dir, scenario=scenario_path, seed=args.seed,
                    router=args.router, time_scale=args.time_scale, extra_args=extra, quiet=args.quiet)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    say(f"[launch] {name}: {', '.join(launch.children)} -> {run_dir}")
    t0 = time.monotonic()
    client = None
    summary: dict = {}
    try:
        launch.start(startup_timeout_s)
        STATE_FILE.write_text(json.dumps({"router": launch.router, "run_dir": str(run_dir)}))
        startup_s = time.monotonic() - t0
        say(f"[launch] all alive in {startup_s:.1f} s (router {launch.router}); "
            f"running {duration:g} s of scenario time")
        client = Client(launch.router)
        monitor = Monitor(client, launch.clock)
        if "sim" in launch.children:
            started = client.call("sim", "start")
            # a restarted simulator resumes the same timeline instead of waiting at t=0
            launch.children["sim"].argv += ["--start-ns", str(started["start_ns"])]
        start = launch.clock.now_ns()
        while not stop.is_set():
            t = (launch.clock.now_ns() - start) * 1e-9
            if t >= duration:
                break
            if progress:
                say(progress_line(t, monitor))
            stop.wait(launch.clock.wall_s(1.0))
        summary = summarise(monitor, launch)
        summary.update(scenario=name, seed=seed, duration_s=duration, startup_s=round(startup_s, 2),
                       interrupted=stop.is_set())
    finally:
        if client is not None:
            client.close()
        procs = [c.proc for c in launch.children.values() if c.proc is not None]
        rrd = launch.stop()
        try:
            STATE_FILE.unlink()
        except OSError:
            pass
    summary["rrd"] = str(rrd) if rrd else None
    summary["pids"] = [p.pid for p in procs]
    summary["reaped"] = all(p.returncode is not None for p in procs)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def run_session(args: argparse.Namespace) -> int:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    summary = run_once(args.scenario, duration=args.duration, seed=args.seed, out=args.out, quiet=args.quiet,
                       record=args.record, time_scale=args.time_scale, router=args.router,
                       components=args.components, natnet=args.natnet, stop=stop, progress=True)
    if not args.quiet:
        print(format_summary(summary), flush=True)
        rrd = summary.get("rrd")
        print(f"[launch] session recording: {rrd}   (open it with: rerun {rrd})", flush=True)
    return 0


def progress_line(t_s: float, monitor) -> str:
    truth, att, js = monitor.last("truth"), monitor.last("attention"), monitor.last("joints")
    attended = (truth.attended or "none") if truth else "?"
    geo = (att.name or "none") if att else "?"
    shared = "shared" if att and att.shared else "      "
    head = (f"pan {js.position_rad[0] * 57.2958:+5.1f} tilt {js.position_rad[1] * 57.2958:+5.1f} deg"
            if js else "")
    return f"  t={t_s:5.1f}s  truth: {attended:<10} geo: {geo:<10} {shared}  {head}"


def summarise(monitor, launch) -> dict:
    from evaluation.latency import stage_latencies_ms
    from evaluation.scoring import score

    s = {**score(monitor.rec), **stage_latencies_ms(monitor.rec)}
    restarts = sum(max(0, c.starts - 1) for c in launch.children.values())
    return {**s, "restarts": restarts, "run_dir": str(launch.run_dir)}


def format_summary(s: dict) -> str:
    lines = ["[launch] summary:"]
    for key in ("phases", "phase_accuracy", "frame_agreement", "reaction_median_s", "reaction_p95_s",
                "latency_median_ms", "latency_p95_ms", "attention_events", "restarts"):
        if key in s:
            v = s[key]
            lines.append(f"    {key:<18} {v:.3f}" if isinstance(v, float) else f"    {key:<18} {v}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="shared-attention launch")
    add_launch_arguments(p)
    return run_session(p.parse_args(argv if argv is not None else sys.argv[1:]))
