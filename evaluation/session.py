"""``shared-attention launch``: one session of the whole system, watched and scored.

Resolves the scenario (a built-in, a file or ``random:SEED[:N]``), runs a ``LiveSession``
(runtime/session.py) in ``<out>/<scenario>-<time>/``, shows a progress line each second, stops at
the scenario's end (or on Ctrl-C / SIGTERM), scores the session against the ground truth, and
prints a summary and where the session recording is.

Everything is checked before anything starts: the arguments, the output directory, the whole
scenario (knowledge and world). A bad one is one line (file, line, key) and exit code 2; a launch
that fails (a component failing at setup, or dying in a loop) is one line with the reason from
that component's log, and exit code 1. Ctrl-C stops it at any stage.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from shared_attention.evaluation.eye_contact import score_mutual_gaze
from shared_attention.evaluation.head_errors import view_point_of
from shared_attention.evaluation.latency import geo_stage_latencies_ms, stage_latencies_ms
from shared_attention.evaluation.monitor import Monitor, head_pose_sources
from shared_attention.evaluation.requests import RequestRunner, confirm_with_truth
from shared_attention.evaluation.run_series import run_series
from shared_attention.evaluation.scoring import score
from shared_attention.evaluation.scoring_record import save_record
from shared_attention.runtime.launcher import LaunchCancelled, LaunchError
from shared_attention.runtime.lean_imports import refuse_imports
from shared_attention.runtime.proc_stats import bill, sample_launch
from shared_attention.runtime.recording import DEFAULT_SEGMENT_S, recover_runs
from shared_attention.runtime.registry import LAUNCH_ORDER
from shared_attention.runtime.session import (
    LiveSession,
    add_launch_arguments,
    launched_components,
    new_run_dir,
    recording_args,
)
from shared_attention.runtime.stop_signals import stop_on_signals
from shared_attention.scene.scenario import load_root
from shared_attention.scene.yamlread import ScenarioError
from shared_attention.sim.scenario_spec import parse_random, resolve_scenario, scenario_name
from shared_attention.sim.world import load_scenario


def scenario_duration(scenario: str) -> float:
    return load_root(scenario).mapping("world").num("duration_s")


def run_once(
    scenario: str,
    *,
    duration: float | None = None,
    seed: int = 0,
    out: Path = Path("runs"),
    quiet: bool = True,
    record: bool = False,
    time_scale: float = 1.0,
    router: str | None = None,
    components: str = ",".join(LAUNCH_ORDER),
    natnet: bool = False,
    stop: threading.Event | None = None,
    progress: bool = False,
    extra_args: dict[str, list[str]] | None = None,
    startup_timeout_s: float = 180.0,
    viewer: str | None = None,
    plots: Path | None = None,
    segment_s: float = DEFAULT_SEGMENT_S,
    keep_parts: bool = False,
    deployment=None,
    host: str | None = None,
    clock_sync: str = "on",
    before_end: Callable[[LiveSession], dict] | None = None,
) -> dict:
    """Run one session of ``scenario`` and return its summary (scores, run_dir, rrd, pids, reaped).

    Prints nothing when ``quiet``; ``stop`` (set from a signal handler, say) ends it early; with
    ``plots``, writes the run's picture there (evaluation/plots.py, ``summary["plot"]``);
    ``before_end(live)``, called while the system still runs, adds to the summary (a bench's reads).
    Its steps: ``prepare_run`` (everything checked before anything starts), the session watched
    until its end (``watch_until_end``), ``session_summary`` while the system still runs, then
    ``plot_summary`` and the summary file.
    """
    stop = stop or threading.Event()
    name = scenario_name(scenario)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    run_dir, scenario_path, duration = prepare_run(scenario, out, seed, duration, say)
    live = LiveSession(
        scenario_path,
        run_dir,
        seed=seed,
        record=record,
        time_scale=time_scale,
        router=router,
        components=components,
        natnet=natnet,
        extra_args=extra_args,
        quiet=quiet,
        startup_timeout_s=startup_timeout_s,
        viewer=viewer,
        segment_s=segment_s,
        keep_parts=keep_parts,
        cancel=stop,
        deployment=deployment,
        host=host,
        clock_sync=clock_sync,
    )
    say(f"[launch] {name}: {', '.join(live.launch.children)} -> {run_dir}")
    if live.viewer is not None and live.viewer.web_url:
        say(f"[launch] web viewer: {live.viewer.web_url}")
    with live:
        say(
            f"[launch] all alive in {live.startup_s:.1f} s (router {live.launch.router}); "
            f"running {duration:g} s of scenario time"
        )
        monitor = Monitor(live.client, live.clock, head_pose_from=head_pose_sources(live.launch.children))
        paid_from = sample_launch(live.launch, live.client)
        made = watch_until_end(live, monitor, scenario_path, duration, stop, say if progress else None)
        paid_to = sample_launch(live.launch, live.client)
        save_record(monitor.rec, run_dir)
        summary = session_summary(live, monitor, scenario_path)
        summary["bill"] = bill(paid_from, paid_to)  # the launcher's share includes this process's monitor
        if before_end is not None and not stop.is_set():
            summary.update(before_end(live))
        if made:
            summary["requests"] = confirm_with_truth(made, [s.msg for s in monitor.rec.truth])
        summary.update(scenario=name, seed=seed, duration_s=duration, interrupted=stop.is_set())
    summary.update(live.result())
    if plots is not None:
        from shared_attention.evaluation.plots import plot_name

        summary.update(plot_summary(monitor, summary, scenario_path, Path(plots) / plot_name(name, seed)))
    rec_bytes = summary["recording"]["bytes"]
    summary["recording_mb_s"] = round(rec_bytes / 1e6 / max(summary["duration_s"], 1e-9), 4)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def prepare_run(
    scenario: str, out: Path, seed: int, duration: float | None, say: Callable[..., None]
) -> tuple[Path, str, float]:
    """Before any process starts: what a killed launcher left unmerged merged, the whole scenario
    checked (``ScenarioError`` naming file and key), ``out`` writable (``UsageError``); returns
    the run directory, the scenario file the session plays and its duration (s)."""
    recover_runs(out, say)
    if parse_random(scenario) is None:
        load_scenario(scenario)  # the whole scenario, before a directory or a process exists
    check_out_dir(out)
    run_dir = new_run_dir(out, scenario_name(scenario), seed)
    scenario_path = resolve_scenario(scenario, run_dir)
    return run_dir, scenario_path, duration or scenario_duration(scenario_path)


def watch_until_end(
    live: LiveSession,
    monitor: Monitor,
    scenario_path: str,
    duration: float,
    stop: threading.Event,
    progress: Callable[..., None] | None,
) -> list[dict]:
    """Run the session to ``duration`` s of scenario time (or ``stop``): the scenario's robot
    requests made when due, a progress line each second to ``progress``; returns the requests made."""
    requests = RequestRunner(live.client, load_scenario(scenario_path))
    last_progress = -1.0
    while not stop.is_set():
        t = live.elapsed_s()
        if t >= duration:
            break
        requests.poll(t)
        if progress is not None and t - last_progress >= 1.0:
            progress(progress_line(t, monitor))
            last_progress = t
        nxt = requests.next_at_s()
        stop.wait(live.clock.wall_s(1.0 if nxt is None else min(1.0, max(0.01, nxt - t))))
    return requests.finish() if requests.made_any() else []


def session_summary(live: LiveSession, monitor: Monitor, scenario_path: str) -> dict:
    """The scores against the truth (following the scenario's first person, head_ctrl's default;
    each person's head poses against the true head), the stage latencies, the mutual gaze and the
    behaviour's switches; read while the system still runs (GEO's stage times come from its state
    port)."""
    knowledge = load_scenario(scenario_path).knowledge
    follow = knowledge.persons[0].name
    summary = {
        **score(monitor.rec, follow=follow, view_point=view_point_of(knowledge.robot)),
        **stage_latencies_ms(monitor.rec),
        **run_series(monitor.rec),
        **geo_stage_latencies_ms(live.client),
        **score_mutual_gaze(monitor.rec),
    }
    switches = [s.msg for s in monitor.rec.behaviour]
    if switches:
        summary["behaviour_switches"] = [
            {"to": m.behaviour, "person": m.person, "phase": m.phase, "reason": m.reason, "stamp_ns": m.stamp_ns}
            for m in switches
        ]
    return summary


def plot_summary(monitor: Monitor, summary: dict, scenario_path: str, path: Path) -> dict:
    """The run's picture at ``path`` (``plot``), and the gaze picture beside it where the robot led
    (``gaze_plot``: a direct or eye_contact behaviour); ``plot_error`` where it cannot be drawn."""
    from shared_attention.evaluation.plots import plot_gaze, plot_run
    from shared_attention.scene.scenario import load_knowledge

    out: dict = {}
    try:
        out["plot"] = str(plot_run(monitor.rec, summary, path))
        if any(m.msg.behaviour in ("direct", "eye_contact") for m in monitor.rec.behaviour):
            gaze = path.with_name(path.name.replace(".png", "-gaze.png"))
            out["gaze_plot"] = str(plot_gaze(monitor.rec, summary, load_knowledge(scenario_path), gaze))
    except ValueError as e:
        out["plot_error"] = str(e)
    return out


def check_out_dir(out: Path) -> None:
    """``--out`` must be a directory this process can write in (created if missing)."""
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"--out {out}: cannot create it: {e.strerror}") from None
    if not Path(out).is_dir() or not os.access(out, os.W_OK | os.X_OK):
        raise UsageError(f"--out {out}: not a writable directory")


class UsageError(ValueError):
    """A bad command-line value, reported in one line."""


def progress_line(t_s: float, monitor: Monitor) -> str:
    """Once a second: each person's true and GEO's attention (the same person's), and the neck."""
    truths, atts, js = monitor.last_per_person("truth"), monitor.last_per_person("attention"), monitor.last("joints")
    persons = sorted(set(truths) | set(atts))
    head = f"pan {js.position_rad[0] * 57.2958:+5.1f} tilt {js.position_rad[1] * 57.2958:+5.1f} deg" if js else ""

    def one(person: str) -> str:
        truth, att = truths.get(person), atts.get(person)
        attended = (truth.attended or "none") if truth else "?"
        geo = (att.name or "none") if att else "?"
        shared = "shared" if att and att.shared else "      "
        return f"truth: {attended:<10} geo: {geo:<10} {shared}"

    if len(persons) <= 1:
        return f"  t={t_s:5.1f}s  {one(persons[0] if persons else '')}  {head}"
    return f"  t={t_s:5.1f}s  " + " | ".join(f"{p}: {one(p)}" for p in persons) + f"  {head}"


def format_summary(s: dict) -> str:
    lines = ["[launch] summary:"]
    for key in (
        "phases",
        "phase_accuracy",
        "frame_agreement",
        "reaction_median_s",
        "reaction_p95_s",
        "latency_median_ms",
        "latency_p95_ms",
        "attention_events",
        "restarts",
        "recording_mb_s",
    ):
        if key in s:
            v = s[key]
            lines.append(f"    {key:<18} {v:.3f}" if isinstance(v, float) else f"    {key:<18} {v}")
    return "\n".join(lines)


def run_session(args: argparse.Namespace) -> int:
    stop = threading.Event()
    stop_on_signals(stop)
    try:
        components, extra = launched_components(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    deployment = None
    if args.deployment is not None or args.host is not None:
        from shared_attention.runtime.deployment import check_deployment_file

        if args.deployment is None or args.host is None:
            print("error: --deployment FILE and --host NAME go together", file=sys.stderr)
            return 2
        try:
            deployment = check_deployment_file(args.deployment, args.host)
        except ScenarioError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    try:
        for comp, more in recording_args(args.rr_images, args.rr_level).items():
            extra.setdefault(comp, []).extend(more)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        summary = run_once(
            args.scenario,
            duration=args.duration,
            seed=args.seed,
            out=args.out,
            quiet=args.quiet,
            record=args.record,
            time_scale=args.time_scale,
            router=args.router,
            components=components,
            natnet=args.natnet,
            stop=stop,
            progress=True,
            extra_args=extra,
            viewer=args.viewer,
            segment_s=args.segment,
            keep_parts=args.keep_parts,
            deployment=deployment,
            host=args.host,
            clock_sync=args.clock_sync,
        )
    except (ScenarioError, UsageError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except LaunchCancelled:
        print("[launch] interrupted while starting; stopped", file=sys.stderr)
        return 130
    except LaunchError as e:
        print(f"error: launch failed: {e}", file=sys.stderr)
        return 1
    except RuntimeError as e:  # a viewer that cannot open
        print(f"error: {e}", file=sys.stderr, flush=True)
        return 2
    if not args.quiet:
        print(format_summary(summary), flush=True)
        rrd = summary.get("rrd")
        if rrd and Path(rrd).is_dir():
            print(
                f"[launch] session recording: {rrd}/session-*.rrd   (open it with: rerun {rrd}/session-*.rrd)",
                flush=True,
            )
        else:
            print(f"[launch] session recording: {rrd}   (open it with: rerun {rrd})", flush=True)
    return 0


#: the one-line summary (shared_attention/cli.py lists it)
SUMMARY = "Run the whole system on one scenario, watch it and score it against the ground truth."


def main(argv: list[str] | None = None) -> int:
    from shared_attention.runtime.cli_args import CommandParser

    p = CommandParser(prog="shared-attention launch", description=SUMMARY)
    add_launch_arguments(p)
    args = p.parse_args(argv if argv is not None else sys.argv[1:])
    refuse_imports()  # this process launches the loop: no pandas (runtime/lean_imports.py)
    return run_session(args)
