"""``shared-attention bench bill [--scenarios A,B] [--settle S] [--duration S] [--natnet] [--json FILE]``:
the product's processor and memory bill, per component, beside its goal.

Each scenario is launched (its timeline repeated so that it outlasts the window), left to settle
``--settle`` seconds (start-up), then every process of the launch is read from /proc at the start
and the end of ``--duration`` seconds (runtime/proc_stats.py): % of one core, wake-ups a second
(voluntary context switches), PSS (MB), the launch's fork server (``spare``, which forks every
component: runtime/fork_server.py) apart, and each component's processor time per message of each
in port. The product is everything but the simulator, which a real robot replaces: the components
and the launcher (this process: the router, which brokers discovery while the components, its
peers, send each other their samples directly; the supervision; the recording's merges; no scoring
runs in it), and in its PSS their fork server (whose processor time is listed apart). Beside the
bill, the rates that a cut must keep (mocap frames, GEO's decisions per person, ViMan's images per
camera), so that a cut that saves work by doing less of it is seen.

``--natnet``: the markers come as a lab's Motive sends them, over the simulator's NatNet stream
straight to mocap_client, instead of over Zenoh from the simulator (a simulator's convenience). The
mocap rate is then mocap_client's head poses per person.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
from shared_attention.runtime.lean_imports import refuse_imports
from shared_attention.runtime.proc_stats import TOP_THREADS, bill, sample_launch
from shared_attention.runtime.session import add_recording_level_arguments

SCENARIOS = ("face_to_face", "two_people", "three_people")
#: the product's processor goal (% of one core) by the number of persons; more persons: the
#: three persons' goal plus the same step per person
PRODUCT_GOAL_PCT = {1: 50.0, 2: 62.0, 3: 75.0}
LAUNCHER_GOAL_PCT = 3.0
HEAD_CTRL_GOAL_PCT = 3.0
PSS_GOAL_MB = 800.0  # the product's PSS, its fork server included
#: the rates the bill is paid for (Hz) with one person: the marker stream, GEO's decisions per
#: person, ViMan's images per camera (a stereo pair is one image of each)
RATE_GOALS_HZ = {"mocap_frames_s": 120.0, "geo_decisions_s": 30.0, "viman_images_s": 15.0}


def rate_goals_hz(persons: int) -> dict[str, float]:
    """The rates a scene of ``persons`` persons is paid for: GEO's decisions per person are its
    contract's (the assess task's 30 Hz a person, or ``cycles_hz`` shared among the persons when
    that is less: three persons, 20 Hz each)."""
    from shared_attention.interfaces.components import GEO

    cycles_hz = next(a.default for a in GEO.params if a.name == "cycles_hz")
    geo_hz = min(RATE_GOALS_HZ["geo_decisions_s"], cycles_hz / max(1, persons))
    return {**RATE_GOALS_HZ, "geo_decisions_s": round(geo_hz, 1)}


#: a rate holds within this share of its goal (a window's count against a nominal clock)
RATE_TOLERANCE = 0.95
#: seconds of scenario beyond the window, so that the timeline never ends inside it
MARGIN_S = 15.0


def product_goal_pct(persons: int) -> float:
    """The product's processor goal for a scene of ``persons`` persons (% of one core)."""
    if persons in PRODUCT_GOAL_PCT:
        return PRODUCT_GOAL_PCT[persons]
    step = (PRODUCT_GOAL_PCT[3] - PRODUCT_GOAL_PCT[1]) / 2
    return PRODUCT_GOAL_PCT[3] + step * (max(1, persons) - 3)


def rates(b: dict, persons: int) -> dict[str, float | None]:
    """The work a bill paid for (Hz), from its ports' message rates (None: not measured)."""
    m = b.get("msgs_per_s", {})

    def rate(component: str, port: str, per: int = 1) -> float | None:
        v = m.get(component, {}).get(port)
        return None if v is None else round(v / max(1, per), 1)

    frames = rate("mocap_client", "in/markers") or rate("mocap_client", "out/head_pose", persons)
    return {
        "mocap_frames_s": frames,
        "geo_decisions_s": rate("geo", "out/attention", persons),
        "viman_images_s": rate("viman", "in/stereo"),
        "viman_assessed_s": rate("viman", "out/objects"),
    }


def goal_text(persons: int) -> str:
    rate = ", ".join(f"{k.removesuffix('_s')} >= {v:g}/s" for k, v in rate_goals_hz(persons).items())
    return (
        f"product <= {product_goal_pct(persons):g} % of a core, launcher and head_ctrl <= "
        f"{LAUNCHER_GOAL_PCT:g} %, PSS <= {PSS_GOAL_MB:g} MB; {rate} (within {1 - RATE_TOLERANCE:.0%})"
    )


def misses(row: dict) -> list[str]:
    """Every goal the scenario's row misses, in words (empty: all met)."""
    out = []
    goal = product_goal_pct(row["persons"])
    if row["product_cpu_pct"] > goal:
        out.append(f"product {row['product_cpu_pct']:.1f} % > {goal:g} %")
    for name, limit in (("launcher", LAUNCHER_GOAL_PCT), ("head_ctrl", HEAD_CTRL_GOAL_PCT)):
        v = row["cpu_pct"].get(name)
        if v is None:
            out.append(f"{name} not measured")
        elif v > limit:
            out.append(f"{name} {v:.1f} % > {limit:g} %")
    if row["product_pss_mb"] > PSS_GOAL_MB:
        out.append(f"PSS {row['product_pss_mb']:.0f} MB > {PSS_GOAL_MB:g} MB")
    for key, hz in rate_goals_hz(row["persons"]).items():
        v = row["rates"].get(key)
        if v is None or v < hz * RATE_TOLERANCE:
            out.append(f"{key} {'-' if v is None else f'{v:.1f}'} < {hz:g}")
    return out


def scenario_row(scenario: str, persons: int, b: dict, recording: str = "default") -> dict:
    """A scenario's JSON row: the product's bill (the simulator apart), its rates, goal and verdict."""
    outside = {n: {k: b[k].get(n) for k in ("cpu_pct", "wakeups_per_s", "pss_mb")} for n in ("sim",)}
    keep = {k: {n: v for n, v in b[k].items() if n != "sim"} for k in ("cpu_pct", "wakeups_per_s", "pss_mb")}
    row = {
        "scenario": scenario,
        "recording": recording,
        "persons": persons,
        "product_cpu_pct": b["product_cpu_pct"],
        **keep,
        "launcher_cpu_pct": keep["cpu_pct"].get("launcher"),
        "head_ctrl_cpu_pct": keep["cpu_pct"].get("head_ctrl"),
        "merge_cpu_pct": b["merge_cpu_pct"],
        "product_pss_mb": b["product_pss_mb"],
        "spares_cpu_pct": b["spares_cpu_pct"],
        "spares": {n: v for n, v in b["spares"].items() if n != "sim"},
        "cpu_us_per_msg": b["cpu_us_per_msg"],
        "threads": {n: v for n, v in b["threads"].items() if n != "sim"},
        "msgs_per_s": b["msgs_per_s"],
        "rates": rates(b, persons),
        "outside_product": outside,
        "window_s": b["window_s"],
        "goal": goal_text(persons),
    }
    row.update(row["rates"])
    row["misses"] = misses(row)
    row["meets_goal"] = not row["misses"]
    return row


def format_row(row: dict) -> str:
    """The bill of one scenario as a table, each figure beside its goal."""
    lines = [
        f"{row['scenario']} ({row['persons']} person{'s' if row['persons'] > 1 else ''}), "
        f"{row['window_s']:g} s window, recording: {row.get('recording', 'default')}, "
        f"markers: {row.get('markers', 'zenoh')}",
        f"  {'process':<34}{'% core':>8}{'wake-ups/s':>12}{'PSS MB':>9}  µs CPU per message (in ports)",
    ]
    for n, pct in sorted(row["cpu_pct"].items(), key=lambda kv: -kv[1]):
        per = ", ".join(f"{p} {us:.0f}" for p, us in row["cpu_us_per_msg"].get(n, {}).items())
        pss = row["pss_mb"].get(n)
        lines.append(
            f"  {n:<34}{pct:>8.1f}{row['wakeups_per_s'].get(n, 0):>12.0f}{'-' if pss is None else f'{pss:.0f}':>9}"
            f"  {per}"
        )
        busiest = list(row.get("threads", {}).get(n, {}).items())[:TOP_THREADS]
        if busiest:
            said = ", ".join(f"{t} {c:.1f} {w:.0f}" for t, (c, w) in busiest)
            lines.append(f"      threads (% core, wake-ups/s): {said}")
    if row["merge_cpu_pct"]:
        lines.append(f"  {'recording merges':<34}{row['merge_cpu_pct']:>8.1f}")
    for n, s in row["spares"].items():
        pss = "-" if s["pss_mb"] is None else f"{s['pss_mb']:.0f}"
        lines.append(f"  {n + ' (fork server)':<34}{s['cpu_pct']:>8.1f}{s['wakeups_per_s']:>12.0f}{pss:>9}")
    goal = product_goal_pct(row["persons"])
    lines.append(f"  {'the product':<34}{row['product_cpu_pct']:>8.1f}{'':>12}{row['product_pss_mb']:>9.0f}")
    lines.append(f"  (% of a core without the spares: theirs {row['spares_cpu_pct']:.1f} %; PSS with them)")
    lines.append(f"  goal: product <= {goal:g} %, PSS <= {PSS_GOAL_MB:g} MB, launcher and head_ctrl <= 3 %")
    for n, o in row["outside_product"].items():
        if o["cpu_pct"] is not None:
            lines.append(f"  ({n}, outside the product: {o['cpu_pct']:.1f} % of a core)")
    r, goals = row["rates"], rate_goals_hz(row["persons"])
    lines.append(
        "  rates: "
        + ", ".join(f"{k} {'-' if r.get(k) is None else r[k]:g} (goal {v:g})" for k, v in goals.items())
        + (f", viman_assessed_s {r['viman_assessed_s']:g}" if r.get("viman_assessed_s") is not None else "")
    )
    lines.append("  meets the goal" if row["meets_goal"] else "  MISSES: " + "; ".join(row["misses"]))
    return "\n".join(lines)


def measure(
    scenario: str,
    settle_s: float,
    duration_s: float,
    out: Path,
    stop: threading.Event,
    extra_args: dict[str, list[str]] | None = None,
    natnet: bool = False,
) -> dict:
    """Launch ``scenario`` (``extra_args``: more arguments per component, ``*`` for every one;
    ``natnet``: the markers over NatNet), let it settle, and return its row (``scenario_row``)."""
    from shared_attention.evaluation.soak import repeated_scenario
    from shared_attention.runtime.session import LiveSession, new_run_dir
    from shared_attention.scene.scenario import load_knowledge
    from shared_attention.sim.scenario_spec import scenario_name

    run_dir = new_run_dir(out, f"bill-{scenario_name(scenario)}")
    path = repeated_scenario(scenario, run_dir, settle_s + duration_s + MARGIN_S)
    persons = len(load_knowledge(str(path)).persons)
    with LiveSession(str(path), run_dir, cancel=stop, extra_args=extra_args, natnet=natnet) as live:
        stop.wait(settle_s)
        before = sample_launch(live.launch, live.client)
        stop.wait(duration_s)
        after = sample_launch(live.launch, live.client)
        if stop.is_set():
            raise KeyboardInterrupt
    said = " ".join(f"{c}: {' '.join(v)}" for c, v in (extra_args or {}).items()) or "default"
    row = scenario_row(scenario_name(scenario), persons, bill(before, after), said)
    row["markers"] = "natnet" if natnet else "zenoh"
    return row


def main(argv: list[str] | None = None) -> int:
    ap = CommandParser(
        prog="shared-attention bench bill",
        description="The product's processor and memory bill per component (all but sim), beside its goal.",
    )
    ap.add_argument(
        "--scenarios", default=",".join(SCENARIOS), help=f"comma-separated scenarios (default {','.join(SCENARIOS)})"
    )
    ap.add_argument("--settle", type=float, default=20.0, metavar="S", help="seconds after the start before sampling")
    ap.add_argument("--duration", type=float, default=20.0, metavar="S", help="seconds of the measured window")
    ap.add_argument(
        "--natnet",
        action="store_true",
        help="the markers over the simulator's NatNet stream, as a lab's Motive sends them (default: over Zenoh)",
    )
    add_recording_level_arguments(ap)
    ap.add_argument("--out", type=Path, default=None, help="where the run directories go (default: a temporary one)")
    add_json_argument(ap, "one object per scenario (a list)")
    a = ap.parse_args(argv)
    refuse_imports()  # this process launches the loop: no pandas (runtime/lean_imports.py)
    with JsonOut(a.json) as out:
        return _main(a, ap, out)


def _main(a: argparse.Namespace, ap: argparse.ArgumentParser, out: JsonOut) -> int:
    from shared_attention.runtime.launcher import LaunchError
    from shared_attention.runtime.stop_signals import stop_on_signals
    from shared_attention.scene.scenario import load_knowledge
    from shared_attention.sim.scenario_spec import parse_random

    scenarios = [s for s in a.scenarios.split(",") if s]
    if not scenarios:
        ap.error("--scenarios needs at least one scenario")
    if a.settle < 0 or not a.duration > 0:
        ap.error("--settle must be >= 0 and --duration > 0")
    from shared_attention.runtime.session import recording_args

    try:
        extra = recording_args(a.rr_images, a.rr_level)
    except ValueError as e:
        ap.error(str(e))
    with tempfile.TemporaryDirectory(prefix="sa-bill-") as tmp:
        for s in scenarios:
            try:
                if parse_random(s) is None:
                    load_knowledge(s)
            except ValueError as e:  # ScenarioError: the file, the key
                ap.error(str(e))
        stop = threading.Event()
        stop_on_signals(stop)
        rows: list[dict] = []
        t0 = time.monotonic()
        for s in scenarios:
            try:
                rows.append(measure(s, a.settle, a.duration, a.out or Path(tmp), stop, extra, a.natnet))
            except KeyboardInterrupt:
                print("bill: interrupted", file=sys.stderr)
                return 130
            except LaunchError as e:
                print(f"bill: {s}: the launch failed: {e}", file=sys.stderr)
                return 1
            print(format_row(rows[-1]), flush=True)
            out.write(rows, partial=True)
    out.write(rows)
    met = sum(r["meets_goal"] for r in rows)
    print(f"[bill] {met}/{len(rows)} scenarios meet the goal ({time.monotonic() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
