"""``shared-attention eval``: score scenarios through the real multi-process system.

    shared-attention eval [SCENARIO...] [--seeds N] [--random N] [--duration S] [--persons-from SOURCE]
                          [--json FILE] [--plots DIR]

Each scenario (default: the paper scenarios and the four truth scenarios) runs ``--seeds`` times (the simulator's seed
changes sensor noise and jitter) and ``--random N`` adds random scenes ``random:0`` ..
``random:N-1``; runs are sequential, each a full launch (evaluation/session.py ``run_once``) with the
persons' heads from ``--persons-from`` (the truth is the simulator's in every case). Prints
a table, writes one JSON object per scenario and seed, and exits 1 when a run (or the random
scenes pooled) falls below its thresholds (evaluation/thresholds.py).
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

import numpy as np
from shared_attention.evaluation.thresholds import (
    BUILTIN_SCENARIOS,
    RANDOM,
    RUN_GOAL,
    failures,
    is_random,
    thresholds_for,
)
from shared_attention.modules.geo.stage_times import STAGES as GEO_STAGES
from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
from shared_attention.runtime.lean_imports import refuse_imports
from shared_attention.runtime.stop_signals import stop_on_signals

#: the one-line summary (shared_attention/cli.py lists it)
SUMMARY = "Score scenarios through the real multi-process system."

COLUMNS = (
    ("phase_accuracy", "phase acc", "{:.3f}"),
    ("frame_agreement", "frame agr", "{:.3f}"),
    ("expect_agreement", "expect agr", "{:.3f}"),
    ("spurious_events", "spurious", "{:d}"),
    ("reaction_median_s", "react med s", "{:.2f}"),
    ("reaction_p95_s", "react p95 s", "{:.2f}"),
    ("latency_median_ms", "lat med ms", "{:.1f}"),
    ("latency_p95_ms", "lat p95 ms", "{:.1f}"),
    ("head_err_median_deg", "hd med deg", "{:.2f}"),
    ("head_err_p95_deg", "hd p95 deg", "{:.2f}"),
    ("head_pos_err_median_m", "hd pos m", "{:.4f}"),
)
#: each person's head poses against the true head (evaluation/head_errors.py)
HEAD_KEYS = (
    "head_err_median_deg",
    "head_err_p95_deg",
    "head_err_by_yaw_deg",
    "head_err_by_yaw_n",
    "head_pos_err_median_m",
    "head_pos_err_p95_m",
    "head_poses_scored",
    "head_stale_share",
    "head_err_hist_deg",
    "head_pos_err_hist_mm",
)
KEEP = (
    "scenario",
    "seed",
    "person",
    "phases",
    "phase_accuracy",
    "frame_agreement",
    "expect_agreement",
    "expect_ticks",
    "spurious_events",
    "reaction_median_s",
    "reaction_p95_s",
    "reactions",
    "reactions_due",
    "reactions_missed",
    "latency_median_ms",
    "latency_p95_ms",
    "head_pose_latency_median_ms",
    "head_pose_latency_p95_ms",
    "head_target_latency_median_ms",
    "head_target_latency_p95_ms",
    *(f"geo_{stage}_{q}_ms" for stage in GEO_STAGES for q in ("median", "p95")),
    "attention_events",
    "restarts",
    "startup_s",
    "duration_s",
    "interrupted",
    "run_dir",
    "rrd",
    "reaped",
    "phase_detail",
    "reaction_detail",
    "spurious_detail",
    "truth_max_gap_s",
    "truth_rate_hz",
    "frame_disagreements",
    "requests",
    "mutual_gaze_due",
    "mutual_gaze_missed",
    "mutual_gaze_max_s",
    "mutual_gaze_detail",
    "behaviour_switches",
    "error",
    "plot",
    "plot_error",
    "interactions",
    "latency_samples_ms",
    "attention_timeline",
    "bill",
    *HEAD_KEYS,
)
#: the scores that are each person's own (the rest of a row is the session's)
PER_PERSON = (
    "phases",
    "phase_accuracy",
    "frame_agreement",
    "expect_agreement",
    "expect_ticks",
    "spurious_events",
    "reaction_median_s",
    "reaction_p95_s",
    "reactions",
    "reactions_due",
    "reactions_missed",
    "latency_median_ms",
    "latency_p95_ms",
    "attention_events",
    "phase_detail",
    "reaction_detail",
    "spurious_detail",
    "frame_disagreements",
    *HEAD_KEYS,
)


def person_rows(s: dict) -> list[dict]:
    """One row per (scenario, seed, person) of a session's summary: a single-person session gives
    one row as before; with several persons each row carries that person's own scores, and the
    interaction check (joint attention, people gazing, mutual gaze) goes with every row. Each robot
    request goes with its person's row, one for a person with no row of their own (who sits still:
    the truth scores only the acting) with the followed person's: every request is in one row."""
    row = {k: s[k] for k in KEEP if k in s}
    persons = s.get("persons")
    if not persons:
        return [row]
    out = []
    for name, ps in persons.items():
        r = {k: v for k, v in row.items() if k not in PER_PERSON}
        r.update({k: ps[k] for k in PER_PERSON if k in ps})
        r["person"] = name
        r["follows"] = name == s.get("follow_person")
        out.append(r)
    requests = s.get("requests") or []
    if requests:
        home = next((r for r in out if r["follows"]), out[0])
        for r in out:
            mine = [q for q in requests if q.get("person") == r["person"]]
            others = [q for q in requests if q.get("person") not in persons] if r is home else []
            r["requests"] = sorted(mine + others, key=lambda q: q.get("at_s", 0.0))
    return out


def plan(
    scenarios: list[str],
    seeds: int,
    n_random: int,
    random_objects: int | None,
    persons: int = 1,
    requests: bool = False,
) -> list[tuple[str, int]]:
    """(scenario, sim seed) of every run, in order (random scenes with ``persons`` acting persons,
    and with a robot request when ``requests``)."""
    runs = [(s, seed) for s in scenarios for seed in range(seeds)]
    suffix = f":{random_objects or ''}" if random_objects or persons > 1 else ""
    suffix += f":{persons}" if persons > 1 else ""
    kind = "random+requests" if requests else "random"
    runs += [(f"{kind}:{i}{suffix}", 0) for i in range(n_random)]
    return runs


def judge(rows: list[dict]) -> list[dict]:
    """Per-run verdicts plus one pooled row for the random scenes; sets ``row["failures"]``."""
    pooled: list[dict] = []
    for r in rows:
        random = is_random(r.get("scenario", ""))
        th = thresholds_for(r.get("scenario", ""), r.get("persons_from", "mocap"))
        r["failures"] = (
            ([r["error"]] if r.get("error") else [])
            + (["interrupted"] if r.get("interrupted") else [])
            + failures(r, th, check_phases=not random)
        )
        for q in r.get("requests", []):
            if not q.get("ok"):
                r["failures"].append(f"request {q['request']}: {q.get('why') or q.get('outcome')}")
        if r.get("phase_accuracy") is not None and r.get("phases", 0) == 0:
            r["failures"].append("no phase could be judged")
        r["passed"] = not r["failures"]
        r["goal"] = RUN_GOAL
        r["meets_goal"] = r["passed"]
    rnd = [r for r in rows if is_random(r.get("scenario", ""))]
    if rnd:
        n = sum(r.get("phases", 0) for r in rnd)
        ok = sum(round(r.get("phase_accuracy", 0.0) * r.get("phases", 0)) for r in rnd)
        acc = ok / n if n else 0.0
        fails = (
            []
            if acc >= RANDOM.min_phase_accuracy
            else [f"pooled phase_accuracy {acc:.3f} < {RANDOM.min_phase_accuracy:g}"]
        )
        pooled.append(
            {
                "scenario": f"random (pooled, {len(rnd)} scenes)",
                "phases": n,
                "phase_accuracy": acc,
                "failures": fails,
                "passed": not fails,
                "pooled": True,
            }
        )
    return pooled


#: A run whose truth ticked below this share of its grid's rate gets a note under the table.
STARVED_TRUTH_SHARE = 0.75


def starved_truth_notes(rows: list[dict]) -> list[str]:
    """A line for each run whose truth ticked well below its grid's rate: its task (niceness 10)
    starved on a loaded machine, so that run's latency and its coarser truth say as much about
    the machine as about the system (docs/EVAL.md)."""
    from shared_attention.interfaces.components import SIM

    nominal_hz = 1.0 / SIM.task("truth").period_s
    out, seen = [], set()
    for r in rows:
        key = (r.get("spec", r.get("scenario")), r.get("seed"))
        hz = r.get("truth_rate_hz")
        if key in seen or hz is None or hz >= STARVED_TRUTH_SHARE * nominal_hz:
            continue
        seen.add(key)
        gap = r.get("truth_max_gap_s")
        out.append(
            f"[eval] note: {key[0]} seed {key[1]}: the truth ticked at {hz:.1f} Hz of its {nominal_hz:g}"
            + (f" (longest gap {gap:.2f} s)" if gap is not None else "")
            + ": its task starved on a loaded machine"
        )
    return out


def format_table(rows: list[dict]) -> str:
    head = (
        f"{'scenario':<28}{'seed':>5}{'person':>8}{'phases':>7}"
        + "".join(f"{h:>12}" for _, h, _ in COLUMNS)
        + f"{'joint':>7}{'gazing':>7}  result"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = "".join(f"{(f.format(r[k]) if r.get(k) is not None else '-'):>12}" for k, _, f in COLUMNS)
        seed = "" if r.get("pooled") else str(r.get("seed", ""))
        it = r.get("interactions") or {}
        joint = f"{it['joint_attention_found']}/{it['joint_attention_due']}" if it else "-"
        gazing = f"{it['people_gazing_found']}/{it['people_gazing_due']}" if it else "-"
        verdict = "pass" if r.get("passed") else "FAIL: " + "; ".join(r.get("failures", []))
        lines.append(
            f"{r.get('scenario', '?'):<28}{seed:>5}{r.get('person', '') or '':>8}{r.get('phases', 0):>7}{cells}"
            f"{joint:>7}{gazing:>7}  {verdict}"
        )
    return "\n".join(lines)


def format_head_yaw(rows: list[dict]) -> str:
    """A line per person-run with scored head poses: the median head error (deg) in each 15 deg bin
    of the true head's yaw to the robot's head camera, and the poses in it; then all of them pooled."""
    from shared_attention.evaluation.head_errors import HIST_BIN_DEG, pooled

    lines = []
    for r in rows:
        bins, n = r.get("head_err_by_yaw_deg"), r.get("head_err_by_yaw_n") or {}
        if bins:
            cells = ", ".join(f"{k}: {v:.2f} ({n.get(k, 0)})" for k, v in bins.items())
            who = f" {r['person']}" if r.get("person") else ""
            lines.append(f"[eval] head error by yaw, {r.get('scenario', '?')} seed {r.get('seed', '')}{who}: {cells}")
    p = pooled(rows)
    if p:
        pos = p["head_pos_err_median_m"]
        lines.append(
            f"[eval] head error over {p['person_runs']} person-runs ({p['head_poses_scored']} poses, to "
            f"{HIST_BIN_DEG:g} deg): median {p['head_err_median_deg']:.2f} deg, p95 {p['head_err_p95_deg']:.2f} deg; "
            f"position median " + ("-" if pos is None else f"{pos * 100:.1f} cm")
        )
    return "\n".join(lines)


def format_requests(rows: list[dict]) -> str:
    """One line per robot request, then the tallies of the issue's claims."""
    lines = [f"{'scenario':<28}{'request':<46}{'expect':>12}{'outcome':>12}{'t_JA s':>8}  reason"]
    qs = [(r.get("scenario", "?"), q) for r in rows for q in r.get("requests", [])]
    for name, q in qs:
        t = q.get("time_to_joint_attention_s")
        lines.append(
            f"{name:<28}{q['request']:<46}{q.get('expect') or '-':>12}{q['outcome']:>12}"
            f"{'-' if t is None else f'{t:.2f}':>8}  {q.get('reason') or ''}"
            + ("" if q.get("ok") else f"  FAIL: {q.get('why')}")
        )
    vis = [q for _, q in qs if q.get("expect") == "succeeded"]
    hid = [q for _, q in qs if q.get("expect") == "not_visible"]
    t_ja = [q["time_to_joint_attention_s"] for q in vis if q.get("time_to_joint_attention_s") is not None]
    lines.append(
        f"[requests] visible: {sum(q['outcome'] == 'succeeded' for q in vis)}/{len(vis)} succeeded; "
        f"hidden: {sum(q['outcome'] == 'not_visible' for q in hid)}/{len(hid)} refused, "
        f"{sum(bool(q.get('ok')) for q in hid)}/{len(hid)} with the expected reason and a seen spot; "
        f"time to joint attention p95 " + (f"{float(np.percentile(t_ja, 95)):.2f} s" if t_ja else "-")
    )
    return "\n".join(lines)


HOST_COLUMNS = (
    ("hosts", "hosts", "{:d}"),
    ("link_delay_ms", "delay ms", "{:g}"),
    ("clock_offset_error_ms", "clk err ms", "{:.3f}"),
    ("recovery_s", "recover s", "{:.2f}"),
)


def hosts_main(args: argparse.Namespace, p: argparse.ArgumentParser, out: JsonOut) -> int:
    """``eval SCENARIO --hosts 2``: a single-host run, each variant across two namespaces, and a
    single-host run again (the latency reference is both single runs')."""
    from shared_attention.evaluation.hosts import VARIANTS, check_row, netns_unavailable, run_two_hosts
    from shared_attention.evaluation.session import run_once

    variants = [v for v in args.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad or not variants or len(args.scenarios) != 1:
        p.error(f"--hosts 2 takes one SCENARIO and --variants from {', '.join(VARIANTS)} (got {bad or variants})")
    why = netns_unavailable()
    if why:
        print(f"error: --hosts 2 {why}", file=sys.stderr)
        return 2
    scenario = args.scenarios[0]
    stop = threading.Event()
    stop_on_signals(stop)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    rows: list[dict] = []
    refs: list[dict] = []

    def reference(when: str) -> None:
        say(f"[eval] {scenario}: single host {when} (the latency reference)")
        single = run_once(
            scenario, duration=args.duration, out=args.out, stop=stop, startup_timeout_s=args.startup_timeout
        )
        ref = {k: single[k] for k in KEEP if k in single}
        ref.update(hosts=1, variant=f"single ({when})", link_delay_ms=0)
        rows.append(ref)
        refs.append(ref)
        judge([ref])

    if not args.no_reference:
        reference("first")
    two: list[dict] = []
    for v in variants:
        if stop.is_set():
            break
        try:
            row = run_two_hosts(
                scenario,
                args.out,
                link_delay_ms=args.link_delay_ms,
                clock_offset_ms=args.clock_offset_ms,
                variant=v,
                link_down_s=args.link_down_s,
                duration=args.duration,
                stop=stop,
                say=say,
            )
        except KeyboardInterrupt:
            row = {"scenario": scenario, "variant": v, "hosts": 2, "failures": ["interrupted"]}
        except Exception as e:  # a run that cannot start is a failed run
            row = {"scenario": scenario, "variant": v, "hosts": 2, "failures": [f"{type(e).__name__}: {e}"]}
        rows.append(row)
        two.append(row)
        out.write(rows, partial=True)
    if not args.no_reference and not stop.is_set():
        reference("last")
    single_p95 = reference_p95_ms(refs)
    for row in two:
        if "failures" not in row:
            row["failures"] = check_row(row, single_p95)
        row["single_host_p95_ms"] = single_p95
        row["passed"] = not row["failures"]
        if row["variant"] == "no_correction":  # it must fail: that it does shows the correction is what passes
            row["expected_to_fail"] = True
    print(format_hosts_table(rows))
    out.write(rows)
    ok = len(two) == len(variants) and all(r["passed"] != bool(r.get("expected_to_fail")) for r in two)
    print(f"[eval] {'PASS' if ok else 'FAIL'}: --hosts 2 {', '.join(variants)}")
    return 0 if ok else 1


def reference_p95_ms(refs: list[dict]) -> float | None:
    """The single-host latency p95 that the two-host rows are held to: the mean of the reference
    runs' (one before the variants, one after). A 24 s run's p95 varies by several ms from run to
    run on two shared cores; two runs, around the variants, halve that and cancel a drift."""
    p95 = [r["latency_p95_ms"] for r in refs if r.get("latency_p95_ms") is not None]
    return float(np.mean(p95)) if p95 else None


def format_hosts_table(rows: list[dict]) -> str:
    cols = COLUMNS[:2] + COLUMNS[6:] + HOST_COLUMNS
    head = f"{'scenario':<16}{'variant':<15}" + "".join(f"{h:>12}" for _, h, _ in cols) + "  result"
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = "".join(f"{(f.format(r[k]) if r.get(k) is not None else '-'):>12}" for k, _, f in cols)
        if r.get("expected_to_fail"):
            verdict = ("fails, as it must: " if not r["passed"] else "PASSES, but must fail: ") + "; ".join(
                r.get("failures", [])
            )
        else:
            verdict = "pass" if r.get("passed") else "FAIL: " + "; ".join(r.get("failures", []))
        lines.append(f"{r.get('scenario', '?'):<16}{r.get('variant', ''):<15}{cells}  {verdict}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--faults" in argv:  # the fault schedule is a command of its own (evaluation/faults.py)
        print("error: --faults: the fault schedule is the command shared-attention faults", file=sys.stderr)
        return 2
    p = CommandParser(prog="shared-attention eval", description=SUMMARY)
    p.add_argument(
        "scenarios",
        nargs="*",
        metavar="SCENARIO",
        help=f"names, YAML files or random:SEED[:N] (default: {' '.join(BUILTIN_SCENARIOS)})",
    )
    p.add_argument("--seeds", type=int, default=1, help="simulator seeds per scenario (0..N-1)")
    p.add_argument("--random", type=int, default=0, metavar="N", help="add N random scenes random:0..N-1")
    p.add_argument(
        "--requests",
        action="store_true",
        help="the random scenes carry a robot request (direct_attention) and a responding person",
    )
    p.add_argument("--no-paper", action="store_true", help="without SCENARIOs: only the random scenes")
    p.add_argument("--random-objects", type=int, default=None, help="objects per random scene")
    p.add_argument("--persons", type=int, default=1, choices=(1, 2, 3, 4), help="acting persons per random scene")
    p.add_argument(
        "--duration", type=float, default=None, metavar="S", help="seconds per run (default: the scenario's)"
    )
    p.add_argument("--out", type=Path, default=Path("runs/eval"), help="where run directories go")
    add_json_argument(p, "the results (a list: one row per scenario, seed and person, then the pooled rows)")
    p.add_argument("--time-scale", type=float, default=1.0, help="system time per wall second (<1: slower)")
    p.add_argument(
        "--startup-timeout",
        type=float,
        default=180.0,
        metavar="S",
        help="seconds for every component to come alive (a loaded 2-core machine needs minutes)",
    )
    p.add_argument(
        "--plots",
        type=Path,
        default=None,
        metavar="DIR",
        help="write one PNG per run: attention against the truth, reactions, latency",
    )
    p.add_argument("--quiet", action="store_true", help="only the table")
    from shared_attention.runtime.session import PERSON_SOURCES, add_robot_arguments

    p.add_argument(
        "--persons-from",
        choices=PERSON_SOURCES,
        default="mocap",
        help="where the persons' heads come from, as launch's --persons-from (camera: face_tracker, no mocap); "
        "the truth is the same",
    )
    add_robot_arguments(p, domain=True)
    g = p.add_argument_group("several machines (evaluation/hosts.py; root, ip netns)")
    g.add_argument("--hosts", type=int, choices=(1, 2), default=1, help="2: robot and workstation namespaces")
    g.add_argument("--link-delay-ms", type=float, default=5.0, help="the relay's delay each way (ms)")
    g.add_argument("--clock-offset-ms", type=float, default=250.0, help="the workstation's clock ahead by (ms)")
    g.add_argument(
        "--variants",
        default="base",
        help="comma-separated: base, link_down (the link down --link-down-s in the middle), "
        "no_correction (clock correction off: must fail)",
    )
    g.add_argument("--link-down-s", type=float, default=3.0, help="how long link_down takes the link down (s)")
    g.add_argument("--no-reference", action="store_true", help="skip the single-host run (no latency comparison then)")
    args = p.parse_args(argv)
    refuse_imports()  # this process launches the loop: no pandas (runtime/lean_imports.py)
    with JsonOut(args.json) as out:
        if args.hosts == 2:
            if args.persons_from != "mocap":
                p.error(f"--hosts 2 runs with the persons from mocap (got --persons-from {args.persons_from})")
            return hosts_main(args, p, out)
        return eval_main(args, p, out)


def eval_components(args: argparse.Namespace) -> tuple[str, dict[str, list[str]]]:
    """The components every run launches and their extra arguments: launch's own choice for the
    same ``--persons-from`` and ``--robot`` (runtime/session.py ``launched_components``)."""
    from shared_attention.runtime.registry import LAUNCH_ORDER
    from shared_attention.runtime.session import launched_components

    return launched_components(argparse.Namespace(**{**vars(args), "components": ",".join(LAUNCH_ORDER)}))


def eval_main(args: argparse.Namespace, p: argparse.ArgumentParser, out: JsonOut) -> int:
    """The scenarios and seeds, one launch each, scored; the table, and the rows to ``out``."""
    if args.seeds < 1 or args.random < 0:
        p.error("--seeds must be >= 1 and --random >= 0")
    scenarios = args.scenarios or ([] if args.no_paper else list(BUILTIN_SCENARIOS))
    runs = plan(scenarios, args.seeds, args.random, args.random_objects, args.persons, args.requests)
    stop = threading.Event()
    stop_on_signals(stop)
    from shared_attention.evaluation.session import run_once

    try:
        components, extra = eval_components(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    rows: list[dict] = []
    for i, (scenario, seed) in enumerate(runs):
        if stop.is_set():
            break
        if not args.quiet:
            print(f"[eval] {i + 1}/{len(runs)} {scenario} seed {seed} ...", flush=True)
        try:
            s = run_once(
                scenario,
                duration=args.duration,
                seed=seed,
                out=args.out,
                quiet=True,
                time_scale=args.time_scale,
                stop=stop,
                startup_timeout_s=args.startup_timeout,
                plots=args.plots,
                components=components,
                extra_args=extra,
            )
        except Exception as e:  # a run that cannot start is a failed run, not a crashed evaluation
            s = {"scenario": scenario, "seed": seed, "error": f"{type(e).__name__}: {e}"}
        new = person_rows(s)
        for row in new:
            row.setdefault("scenario", scenario)
            row["spec"] = scenario
            row["persons_from"] = args.persons_from
        rows += new
        if not args.quiet:
            judge(new)
            print("\n".join(format_table(new).splitlines()[2:]), flush=True)
        out.write(rows, partial=True)  # after every run: an interrupted evaluation keeps what it measured
    pooled = judge(rows)
    print(format_table(rows + pooled))
    for line in starved_truth_notes(rows):
        print(line)
    if any(r.get("head_err_by_yaw_deg") for r in rows):
        print(format_head_yaw(rows))
    if any(r.get("requests") for r in rows):
        print(format_requests(rows))
    out.write(rows + pooled)
    done = {(r["spec"], r.get("seed")) for r in rows}
    ok_runs = sum(all(r["passed"] for r in rows if (r["spec"], r.get("seed")) == k) for k in done)
    passed = bool(rows) and len(done) == len(runs) and all(r["passed"] for r in rows + pooled)
    print(f"[eval] {'PASS' if passed else 'FAIL'}: {ok_runs}/{len(runs)} runs pass ({len(rows)} rows)")
    return 0 if passed else 1
