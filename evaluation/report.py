"""``shared-attention report [--quick] [--from DIR] [--save DIR] --out docs/RESULTS.md``: the results page.

Runs every benchmark and evaluation that states a goal (``JOBS``), each as its own subprocess
(``python -m shared_attention.cli ... --json FILE``), and writes one Markdown page: a header naming
the machine (cores, CPU model, GL renderer), the date and the package version; one table per area,
each row beside its goal and whether it meets it, under the exact command that produced it; and
plots in ``img/`` beside the page (the loop's latency distributions, one scene's attention against
the truth over time, the soak's memory and processor lines). The JSON of every command, its log
and a manifest (``manifest.json``: commands, exit statuses, durations, machine) go to ``--save``;
``--from DIR`` renders the page again from such a folder without running anything. A command that
fails gives a row saying so and why, never a crashed report. With ``<!-- results:begin -->`` and
``<!-- results:end -->`` in the README, the block between them becomes a short summary table.

``--quick`` runs fewer scenes, faults and repeats, and a short soak: under 10 minutes on 2 cores.
The full report also runs the loop's scenes beside busy processes (``Load``: both cores at the
loop's niceness; one core with the loop at the default priority) with the quiet run of the same
sitting beside them.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from shared_attention.evaluation.thresholds import PERSON_SOURCE_SCENARIOS

#: the one-line summary (shared_attention/cli.py lists it)
SUMMARY = "Run the benchmarks and evaluations and write the results page: tables beside their goals, plots."
README = Path("README.md")
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
MANIFEST = "manifest.json"
#: how long a stopped command gets after SIGTERM before SIGKILL (a launch merges its recording)
STOP_GRACE_S = 30.0
#: how many characters of a failed command's last output line its row quotes
WHY_CHARS = 240


@dataclass(frozen=True)
class Column:
    """A table column: the row's ``key``, its header, and how a value reads (``fmt``: a format spec)."""

    key: str
    head: str
    fmt: str = ""


@dataclass(frozen=True)
class Job:
    """One command of the page: its words (``cmd``), its options in full and in ``--quick``, the
    table's area and columns, and how a row is named and judged."""

    name: str
    area: str
    cmd: tuple[str, ...]
    full: tuple[str, ...]
    quick: tuple[str, ...]
    columns: tuple[Column, ...]
    timeout_s: float = 600.0
    quick_timeout_s: float = 300.0
    what: str = ""
    rows: Callable[[object], list[dict]] | None = None
    #: the figures of the README's summary: each column's range over the rows with a goal
    #: (``head``: a template, ``{}`` the range)
    headline: tuple[Column, ...] = ()
    #: processes that keep a core busy while the command runs (``Load``), and the environment
    #: the command gets beyond this process's
    load: Load | None = None
    env: tuple[tuple[str, str], ...] = ()
    #: run in the full report only (not ``--quick``)
    full_only: bool = False

    def argv(self, quick: bool, json_path: str) -> list[str]:
        return [*self.cmd, *(self.quick if quick else self.full), "--json", json_path]


@dataclass(frozen=True)
class Load:
    """``busy`` processes that each keep one core busy, at the loop's own niceness (``at_loop``:
    runtime/priority.py, where this process may set it) or at the default one."""

    busy: int
    at_loop: bool = True

    def niceness(self) -> int:
        from shared_attention.runtime.priority import loop_niceness

        return loop_niceness() if self.at_loop else os.getpriority(os.PRIO_PROCESS, 0)

    def words(self) -> str:
        n = self.niceness()
        where = "the loop's niceness" if self.at_loop else "the default niceness"
        return f"beside {self.busy} busy process{'es' if self.busy > 1 else ''} at {where} ({n:+d})"


# --- the rows of each command's JSON --------------------------------------------------------------


def parse_json_output(text: str) -> object:
    """One JSON document, or JSON lines (one object a line) as a list."""
    text = text.strip()
    if not text:
        raise ValueError("empty JSON output")
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return [json.loads(line) for line in text.splitlines() if line.strip()]


def plain_rows(data: object) -> list[dict]:
    """A list of rows as it is; an object with ``rows`` gives its rows, then itself as a total row."""
    if isinstance(data, list):
        return [r for r in data if isinstance(r, dict)]
    if isinstance(data, dict):
        if isinstance(data.get("rows"), list):
            total = {k: v for k, v in data.items() if k != "rows"}
            return [r for r in data["rows"] if isinstance(r, dict)] + ([{"case": "all", **total}] if total else [])
        return [data]
    raise ValueError(f"expected a JSON list or object, got {type(data).__name__}")


def bill_rows(data: object) -> list[dict]:
    """bench bill's rows with mocap_client's share beside the launcher's (what NatNet moves)."""
    return [{**r, "mocap_client_cpu_pct": r.get("cpu_pct", {}).get("mocap_client")} for r in plain_rows(data)]


def fault_rows(data: object) -> list[dict]:
    """Fault rows with their goal (the fault recovers, nothing lost, its budgets kept: ``row_failed``)."""
    from shared_attention.evaluation.faults import row_failed

    out = []
    for r in plain_rows(data):
        try:
            meets = not row_failed(r)
        except (KeyError, TypeError):
            meets = None
        out.append({**r, "goal": "recovers, nothing lost, budgets kept", "meets_goal": meets})
    return out


def soak_rows(data: object) -> list[dict]:
    """A soak's report as rows: each component's memory slope, the disk rate, each window's loop."""
    from shared_attention.evaluation.soak import (
        DISK_GOAL_MB_S,
        LATENCY_DRIFT,
        SLOPE_GOAL_MB_H,
        SLOPE_MIN_S,
        slope_judged,
    )

    if not isinstance(data, dict) or "components" not in data:
        return plain_rows(data)
    rows = []
    judged = slope_judged(data)  # a short soak's slope is noise: reported, no verdict
    slope_goal = f"<= {SLOPE_GOAL_MB_H:g} MB/h" if judged else f"no verdict under {SLOPE_MIN_S:g} s"
    for name, c in data["components"].items():
        slope = c.get("slope_mb_h")
        rows.append(
            {
                "case": f"{name} memory",
                "rss_start_mb": c.get("rss_start_mb"),
                "rss_end_mb": c.get("rss_end_mb"),
                "figure": slope,
                "slope_mb_h": slope,
                "unit": "MB/h",
                "goal": slope_goal,
                "meets_goal": None if slope is None or not judged else slope <= SLOPE_GOAL_MB_H,
            }
        )
    disk = data.get("disk_mb_s")
    rows.append(
        {
            "case": "recording's disk rate",
            "figure": disk,
            "unit": "MB/s",
            "goal": f"<= {DISK_GOAL_MB_S:g} MB/s",
            "meets_goal": None if disk is None else disk <= DISK_GOAL_MB_S,
        }
    )
    windows = data.get("windows") or []
    first = windows[0].get("latency_p95_ms") if windows else None
    for w in windows:
        p95 = w.get("latency_p95_ms")
        ok = None if p95 is None or first is None else p95 <= first * (1 + LATENCY_DRIFT)
        rows.append(
            {
                "case": f"window {w.get('window')} ({w.get('from_s', 0):.0f}-{w.get('to_s', 0):.0f} s) latency p95",
                "phase_accuracy": w.get("phase_accuracy"),
                "figure": p95,
                "latency_p95_ms": p95,
                "unit": "ms",
                "goal": f"<= window 0 + {LATENCY_DRIFT:.0%}",
                "meets_goal": ok,
            }
        )
    rows.append(
        {"case": "restarts", "figure": data.get("restarts"), "goal": "0", "meets_goal": not data.get("restarts")}
    )
    return rows


#: eval's goal on the page: every run passes its scene's thresholds; the latency is reported
#: beside it, no goal of its own (on a quiet machine it sits near the machine's floor)
EVAL_GOAL = "passes its scene's thresholds"
#: the loaded runs' goal (beside busy processes): as the quiet one's, and the latency within this
LOADED_P95_MS = 50.0
LOADED_GOAL = f"passes, phase accuracy 1.0, latency p95 <= {LOADED_P95_MS:g} ms"


def eval_rows(data: object) -> list[dict]:
    """eval's rows, each with a case name and its verdict against the scenario's thresholds (the
    goal); the latency's own goal is left to the eval's output (reported, not judged here)."""
    out = []
    for r in plain_rows(data):
        case = str(r.get("scenario", "?")) + ("" if r.get("pooled") else f" seed {r.get('seed', 0)}")
        if r.get("person"):
            case += f" ({r['person']})"
        verdict = "pass" if r.get("passed") else "FAIL: " + "; ".join(r.get("failures") or ["?"])
        out.append({**r, "case": case, "verdict": verdict, "goal": EVAL_GOAL, "meets_goal": bool(r.get("passed"))})
    return out


def loaded_eval_rows(data: object) -> list[dict]:
    """eval's rows beside busy processes (or the quiet run of the same sitting), judged by
    ``LOADED_GOAL``: the run passes, every phase is right, the latency p95 holds."""
    out = []
    for r in eval_rows(data):
        p95 = r.get("latency_p95_ms")
        meets = bool(r.get("passed")) and r.get("phase_accuracy") == 1.0 and p95 is not None and p95 <= LOADED_P95_MS
        out.append({**r, "goal": LOADED_GOAL, "meets_goal": meets})
    return out


def reported_rows(data: object) -> list[dict]:
    """Rows that are reported without a goal of their own (their command's goal left out)."""
    return [{k: v for k, v in r.items() if k not in ("goal", "meets_goal")} for r in plain_rows(data)]


C = Column
#: the scenes of the loaded runs, and their columns
LOADED_SCENES = ("face_to_face", "occluded_cup", "laptop", "hand_occlusion")
LOADED_COLUMNS = (
    C("case", "run"),
    C("phase_accuracy", "phase acc", ".3f"),
    C("latency_median_ms", "latency med ms", ".1f"),
    C("latency_p95_ms", "latency p95 ms", ".1f"),
    C("verdict", "thresholds"),
)
#: the scenes of the rows over ROS 2 and from the cameras
ROS2_SCENES = ("face_to_face", "occluded_cup", "hand_occlusion", "two_people")
CAMERA_SCENES = PERSON_SOURCE_SCENARIOS
SOURCE_COLUMNS = (
    C("case", "run"),
    C("phase_accuracy", "phase acc", ".3f"),
    C("frame_agreement", "frame agr", ".3f"),
    C("head_err_median_deg", "head err med deg", ".1f"),
    C("head_err_p95_deg", "head err p95 deg", ".1f"),
    C("head_pos_err_median_m", "head pos err m", ".3f"),
    C("latency_median_ms", "latency med ms", ".1f"),
    C("latency_p95_ms", "latency p95 ms", ".1f"),
    C("verdict", "thresholds"),
)
#: bench bill's options and table, with the markers over Zenoh and over NatNet
BILL_ARGS = ("--scenarios", "face_to_face,three_people", "--settle", "15", "--duration", "10")
BILL_COLUMNS = (
    C("scenario", "scenario"),
    C("product_cpu_pct", "product % of a core", ".1f"),
    C("launcher_cpu_pct", "launcher %", ".1f"),
    C("head_ctrl_cpu_pct", "head_ctrl %", ".1f"),
    C("mocap_client_cpu_pct", "mocap_client %", ".1f"),
    C("product_pss_mb", "PSS MB (spares incl.)", ".0f"),
    C("mocap_frames_s", "mocap frames/s", ".0f"),
    C("geo_decisions_s", "GEO decisions/s", ".1f"),
    C("viman_images_s", "ViMan images/s", ".1f"),
)

JOBS: tuple[Job, ...] = (
    Job(
        "eval",
        "Whole loop (eval)",
        ("eval",),
        ("--seeds", "2"),
        ("face_to_face",),
        (
            C("case", "run"),
            C("phase_accuracy", "phase acc", ".3f"),
            C("frame_agreement", "frame agr", ".3f"),
            C("reaction_median_s", "reaction med s", ".2f"),
            C("latency_median_ms", "latency med ms", ".1f"),
            C("latency_p95_ms", "latency p95 ms", ".1f"),
            C("verdict", "thresholds"),
        ),
        timeout_s=3600.0,
        quick_timeout_s=300.0,
        what="every scenario through the real processes; the goal: each run passes its scene's thresholds; the "
        "loop's latency, marker frame -> head target, is reported beside it",
        rows=eval_rows,
        headline=(C("phase_accuracy", "phase accuracy {}", ".3f"), C("latency_p95_ms", "latency p95 {} ms", ".1f")),
    ),
    *(
        Job(
            name,
            area,
            ("eval",),
            LOADED_SCENES,
            LOADED_SCENES,
            LOADED_COLUMNS,
            timeout_s=1200.0,
            what=what,
            rows=loaded_eval_rows,
            headline=(C("latency_p95_ms", "latency p95 {} ms", ".1f"),),
            load=load,
            env=env,
            full_only=True,
        )
        for name, area, what, load, env in (
            (
                "eval_quiet",
                "Whole loop, quiet",
                "the loaded runs' scenes on a quiet machine, in the same sitting",
                None,
                (),
            ),
            (
                "eval_busy",
                "Whole loop, both cores busy",
                "the same scenes beside two processes that keep both cores busy at the loop's own niceness",
                Load(2),
                (),
            ),
            (
                "eval_default_priority",
                "Whole loop, default priority, one core busy",
                "the same scenes with the loop at the default priority (SA_LOOP_NICENESS=0, as a user who is not "
                "root gets) beside one busy process",
                Load(1, at_loop=False),
                (("SA_LOOP_NICENESS", "0"),),
            ),
        )
    ),
    *(
        Job(
            name,
            area,
            ("eval",),
            (*scenes, *args),
            (*scenes, *args),
            SOURCE_COLUMNS,
            timeout_s=1800.0,
            quick_timeout_s=1800.0,
            what=what,
            rows=eval_rows,
            headline=(C("phase_accuracy", "phase accuracy {}", ".3f"),),
            full_only=True,
        )
        for name, area, scenes, args, what in (
            (
                "eval_ros2_ref",
                "Whole loop, the simulator's own ports",
                ROS2_SCENES,
                (),
                "the ROS 2 rows' scenes without --robot ros2, in the same sitting (their reference)",
            ),
            (
                "eval_ros2",
                "Whole loop over ROS 2",
                ROS2_SCENES,
                ("--robot", "ros2"),
                "the loop on a ROS 2 robot (the simulator as one: images, /joint_states, JointTrajectory on "
                "rmw_zenoh keys); the goal: each run passes; the table above is its reference, the same sitting",
            ),
            (
                "eval_ros4hri",
                "Persons from ROS4HRI",
                ("face_to_face", "two_people"),
                ("--robot", "ros2", "--persons-from", "ros4hri"),
                "the persons from ROS4HRI faces (/humans/faces/tracked, face_<id> on /tf) instead of the cap",
            ),
            (
                "eval_camera",
                "Persons from the robot's cameras",
                CAMERA_SCENES,
                ("--persons-from", "camera"),
                "no motion capture: the persons' heads from the faces in the robot's cameras (face_tracker); "
                "the head errors against the true head",
            ),
        )
    ),
    Job(
        "geo",
        "GEO",
        ("bench", "geo"),
        (),
        ("--quick", "--repeat", "10"),
        (
            C("resolution", "resolution"),
            C("objects", "objects"),
            C("single_moving_ms", "one render ms", ".2f"),
            C("ours_ms", "assessment ms", ".2f"),
            C("ours_hz", "assessments/s", ".0f"),
            C("ours_over_single", "over one render", ".2f"),
        ),
        what="one person's visibility assessment against a single render of the scene: reported, no goal of its "
        "own (check holds it advisory)",
        rows=reported_rows,
        headline=(C("ours_ms", "assessment {} ms", ".2f"), C("ours_over_single", "{}x one render", ".2f")),
    ),
    Job(
        "viman",
        "ViMan",
        ("bench", "viman"),
        (),
        ("throughput", "--duration", "3"),
        (
            C("bench", "bench"),
            C("distance_m", "distance m", ".1f"),
            C("angle_deg", "angle deg", ".0f"),
            C("mode", "mode"),
            C("pos_rms_mm", "pos rms mm", ".1f"),
            C("rot_rms_deg", "rot rms deg", ".2f"),
            C("pairs_per_s", "stereo pairs/s", ".1f"),
            C("ms_per_pair", "ms/pair", ".1f"),
        ),
        what="tag pose accuracy, and stereo throughput at 640x480",
        headline=(C("pairs_per_s", "{} stereo pairs/s", ".1f"),),
    ),
    Job(
        "mocap",
        "mocap_client",
        ("bench", "mocap"),
        (),
        ("--duration", "3"),
        (
            C("noise_mm", "noise mm", ".1f"),
            C("dropout", "dropout", ".0%"),
            C("fps", "frames/s", ".0f"),
            C("rms_deg", "orient rms deg", ".3f"),
            C("pos_rms_mm", "pos rms mm", ".2f"),
            C("filter_lag_ms", "filter lag ms"),
        ),
        what="unlabelled marker clouds at 120 Hz to head poses",
        headline=(C("fps", "{} frames/s", ".0f"),),
    ),
    Job(
        "runtime",
        "Runtime",
        ("bench", "runtime"),
        (),
        ("--quick",),
        (
            C("case", "case"),
            C("payload", "payload"),
            C("ours_median_ms", "ours med ms", ".3f"),
            C("ours_p99_ms", "ours p99 ms", ".3f"),
            C("raw_median_ms", "raw med ms", ".3f"),
            C("ours_msgs_s", "ours msg/s", ".0f"),
            C("raw_msgs_s", "raw msg/s", ".0f"),
            C("ratio", "ratio", ".2f"),
        ),
        what="the runtime's overhead between processes on loopback against raw Zenoh",
        headline=(C("ratio", "ours/raw {}x", ".2f"), C("ours_p99_ms", "round trip p99 {} ms", ".2f")),
    ),
    Job(
        "head_ctrl",
        "head_ctrl",
        ("bench", "head_ctrl"),
        (),
        ("--duration", "2"),
        (
            C("case", "case"),
            C("settle_2px_s", "settled within 2 px s", ".2f"),
            C("ticks", "ticks"),
            C("mean_period_ms", "mean period ms", ".3f"),
            C("p99_dev_ms", "p99 |dev| ms", ".3f"),
            C("overruns", "overruns"),
            C("tick_p99_ms", "tick p99 ms", ".3f"),
        ),
        what="the neck's moves (the time to settle within 2 px) and the 100 Hz control loop in real time",
        headline=(C("mean_period_ms", "period {} ms", ".3f"),),
    ),
    Job(
        "ros2",
        "ros2",
        ("bench", "ros2"),
        (),
        ("--repeat", "100"),
        (
            C("port", "port"),
            C("case", "case"),
            C("rate_hz", "rate Hz", "g"),
            C("median_ms", "median ms", ".3f"),
            C("p99_ms", "p99 ms", ".3f"),
            C("core_share_pct", "% of a core", ".2f"),
        ),
        what="our messages to ROS 2 messages and CDR, per port at its nominal rate",
        rows=plain_rows,
        headline=(C("core_share_pct", "{} % of a core", ".1f"),),
    ),
    Job(
        "faults",
        "Faults",
        ("faults",),
        ("face_to_face",),
        ("face_to_face", "--only", "kill -9 geo,markers occluded 2 s,bad service arguments", "--hold-s", "12"),
        (
            C("fault", "fault"),
            C("at_s", "at s", ".1f"),
            C("outage_s", "outage s", ".2f"),
            C("recovery_s", "recovery s", ".2f"),
            C("rejected", "rejected"),
            C("lost", "lost"),
        ),
        timeout_s=1800.0,
        quick_timeout_s=300.0,
        what="faults injected into one face_to_face session",
        rows=fault_rows,
        headline=(C("outage_s", "outage {} s", ".2f"), C("recovery_s", "recovery {} s", ".2f")),
    ),
    Job(
        "soak",
        "Soak",
        ("soak",),
        ("face_to_face", "--duration", "1800", "--window", "300"),
        ("face_to_face", "--duration", "60", "--window", "20", "--sample-every", "2"),
        (
            C("case", "what"),
            C("rss_start_mb", "rss start MB", ".1f"),
            C("rss_end_mb", "rss end MB", ".1f"),
            C("phase_accuracy", "phase acc", ".3f"),
            C("figure", "figure", ".2f"),
            C("unit", "unit"),
        ),
        timeout_s=2400.0,
        quick_timeout_s=240.0,
        what="one long session watched for drift",
        rows=soak_rows,
        headline=(
            C("slope_mb_h", "memory slope {} MB/h", ".1f"),
            C("latency_p95_ms", "window latency p95 {} ms", ".1f"),
        ),
    ),
    Job(
        "bill",
        "Processor bill",
        ("bench", "bill"),
        (),
        BILL_ARGS,
        BILL_COLUMNS,
        timeout_s=900.0,
        quick_timeout_s=240.0,
        what="what the product (every component but the simulator, the launcher included) takes of the machine",
        rows=bill_rows,
        headline=(C("product_cpu_pct", "product {} % of a core", ".0f"), C("product_pss_mb", "PSS {} MB", ".0f")),
    ),
    Job(
        "bill_natnet",
        "Processor bill, markers over NatNet",
        ("bench", "bill"),
        ("--natnet",),
        ("--natnet", *BILL_ARGS),
        BILL_COLUMNS,
        timeout_s=900.0,
        quick_timeout_s=240.0,
        what="the same bill with the markers as a lab's Motive sends them (NatNet, straight to mocap_client)",
        rows=bill_rows,
        headline=(C("product_cpu_pct", "product {} % of a core", ".0f"),),
    ),
)
JOB_NAMES = tuple(j.name for j in JOBS)


# --- what ran: a command's outcome ----------------------------------------------------------------


@dataclass
class Outcome:
    """What one command gave: its command line, exit status, time, JSON (or why there is none)."""

    name: str
    command: str
    rc: int | None = None
    duration_s: float | None = None
    data: object = None
    error: str | None = None
    extra: dict = field(default_factory=dict)

    def manifest(self) -> dict:
        return {
            "command": self.command,
            "rc": self.rc,
            "duration_s": self.duration_s,
            "error": self.error,
            **({"load": self.extra["load"]} if self.extra.get("load") else {}),
        }


def job_rows(job: Job, outcome: Outcome) -> tuple[list[dict], str | None]:
    """The table rows of ``outcome`` and why there are none (its failure, or JSON it cannot read)."""
    if outcome.data is None:
        return [], outcome.error or "no JSON output"
    try:
        return (job.rows or plain_rows)(outcome.data), None
    except (ValueError, TypeError, KeyError, AttributeError) as e:
        return [], f"unreadable JSON: {type(e).__name__}: {e}"


# --- Markdown -------------------------------------------------------------------------------------


def cell(value: object, fmt: str = "") -> str:
    """A table cell: numbers by ``fmt`` (or a readable default), booleans yes/no, none ``-``."""
    if value is None or value == "":
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, dict):
        return ", ".join(f"{k}: {cell(v, fmt)}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return f"{len(value)} items"
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    if isinstance(value, int) and fmt.endswith("f"):
        return str(value)
    if isinstance(value, int | float) and fmt:
        try:
            return format(value, fmt)
        except (ValueError, TypeError):
            return str(value)
    if isinstance(value, float):
        a = abs(value)
        return (
            f"{value:.0f}" if a >= 100 else f"{value:.1f}" if a >= 10 else f"{value:.2f}" if a >= 1 else f"{value:.3f}"
        )
    return str(value).replace("|", "\\|").replace("\n", " ")


def meets_cell(meets: object) -> str:
    return "-" if meets is None else ("yes" if meets else "**NO**")


def used_columns(job: Job, rows: Sequence[dict]) -> list[Column]:
    """The job's columns that some row has; a format this page does not know: the rows' scalar keys."""
    cols = [c for c in job.columns if any(c.key in r for r in rows)]
    if cols or not rows:
        return cols
    keys = [k for k, v in rows[0].items() if k not in ("goal", "meets_goal") and isinstance(v, str | int | float)]
    return [Column(k, k) for k in keys[:8]]


def area_table(job: Job, outcome: Outcome) -> str:
    """The area's section: what it measures, the command, and its rows with their goals."""
    rows, why = job_rows(job, outcome)
    lines = [f"## {job.area}", ""]
    if job.what:
        lines += [job.what[0].upper() + job.what[1:] + ".", ""]
    lines.append(f"`{outcome.command}`" + (f", {outcome.extra['load']}" if outcome.extra.get("load") else ""))
    took = f", {outcome.duration_s:.0f} s" if outcome.duration_s is not None else ""
    if outcome.rc not in (None, 0):
        lines[-1] += f" (exit status {outcome.rc}{took})"
    elif took:
        lines[-1] += f" ({took[2:]})"
    lines.append("")
    if why:
        lines += ["| result |", "|---|", f"| **failed**: {cell(why)} |", ""]
        return "\n".join(lines)
    cols = used_columns(job, rows)
    head = [c.head for c in cols] + ["goal", "meets"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [cell(r.get(c.key), c.fmt) for c in cols] + [cell(r.get("goal")), meets_cell(r.get("meets_goal"))]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines + [""])


def tally(rows: Sequence[dict]) -> tuple[int, int]:
    """(rows meeting their goal, rows with a goal)."""
    judged = [r for r in rows if r.get("meets_goal") is not None]
    return sum(bool(r["meets_goal"]) for r in judged), len(judged)


def value_range(rows: Sequence[dict], key: str, fmt: str) -> str | None:
    """``lo-hi`` (or the one value) of ``key``'s finite numbers in ``rows``; None without any."""
    vals = [r[key] for r in rows if isinstance(r.get(key), int | float) and not isinstance(r.get(key), bool)]
    vals = [v for v in vals if math.isfinite(v)]
    if not vals:
        return None
    lo, hi = cell(min(vals), fmt), cell(max(vals), fmt)
    return lo if lo == hi else f"{lo} to {hi}"


def headline(job: Job, rows: Sequence[dict]) -> str:
    """The job's headline figures over its rows with a verdict (else those with a goal, else all
    rows): a figure reported without a verdict, as a short soak's memory slope, stays out of it."""
    judged = [r for r in rows if r.get("meets_goal") is not None] or [r for r in rows if r.get("goal")] or list(rows)
    parts = [c.head.format(v) for c in job.headline if (v := value_range(judged, c.key, c.fmt)) is not None]
    return "; ".join(parts) or "-"


def goals(rows: Sequence[dict]) -> str:
    """The distinct goal texts of ``rows``, in order."""
    return "; ".join(dict.fromkeys(str(r["goal"]) for r in rows if r.get("goal"))) or "-"


def summary_table(outcomes: dict[str, Outcome], link: str) -> str:
    """The README's block: per area its headline figures, goals, how many rows meet them, the command."""
    lines = ["| area | figure | goal | rows meeting it | command |", "|---|---|---|---|---|"]
    for job in JOBS:
        if job.name not in outcomes:
            continue
        o = outcomes[job.name]
        rows, why = job_rows(job, o)
        ok, n = tally(rows)
        area = f"[{job.area}]({link}#{anchor(job.area)})"
        if why:
            lines.append(f"| {area} | failed: {cell(why)[:100]} | - | - | `{o.command}` |")
            continue
        met = f"{ok}/{n}" if n else "-"
        lines.append(f"| {area} | {headline(job, rows)} | {cell(goals(rows))} | {met} | `{o.command}` |")
    return "\n".join(lines)


def anchor(title: str) -> str:
    """GitHub's anchor of a ``##`` title."""
    return re.sub(r"[^a-z0-9 _-]", "", title.lower()).replace(" ", "-")


def header(machine: dict, version: str, date: str, quick: bool) -> str:
    kind = "quick run (`--quick`: fewer scenes, faults and repeats; a short soak)" if quick else "full run"
    return "\n".join(
        [
            "# Results",
            "",
            "Generated by `shared-attention report`; do not edit by hand. Each table names the command that",
            "produced its rows; each row stands beside its goal.",
            "",
            f"- machine: {machine.get('cores', '?')} cores, {machine.get('cpu', '?')}; "
            f"GL renderer: {machine.get('gl_renderer', '?')}",
            f"- date: {date}",
            f"- version: shared-attention {version}",
            f"- {kind}",
            "",
        ]
    )


def render_page(
    outcomes: dict[str, Outcome], machine: dict, version: str, date: str, quick: bool, plots: dict[str, str]
) -> str:
    """The whole page; ``plots``: caption -> image path relative to the page."""
    parts = [header(machine, version, date, quick)]
    if plots:
        parts.append("## Plots\n")
        parts += [f"![{caption}]({path})\n\n*{caption}*\n" for caption, path in plots.items()]
    parts += [area_table(job, outcomes[job.name]) for job in JOBS if job.name in outcomes]
    return "\n".join(parts).rstrip() + "\n"


def replace_block(text: str, block: str) -> str | None:
    """``text`` with what lies between the results markers replaced by ``block``; None without markers."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        return None
    return text[: i + len(BEGIN)] + "\n" + block.strip() + "\n" + text[j:]


# --- the machine ----------------------------------------------------------------------------------

GL_PROBE = (
    "import os; os.environ.setdefault('PYOPENGL_PLATFORM', 'egl')\n"
    "from shared_attention.scene.gl import pyrender\n"
    "r = pyrender().OffscreenRenderer(8, 8)\n"
    "from OpenGL.GL import GL_RENDERER, GL_VERSION, glGetString\n"
    "print(glGetString(GL_RENDERER).decode(), '/ OpenGL', glGetString(GL_VERSION).decode())\n"
    "r.delete()\n"
)


def cpu_model(cpuinfo: str) -> str:
    """The ``model name`` of /proc/cpuinfo's text (ARM: ``Hardware`` or ``CPU part``)."""
    for key in ("model name", "Hardware", "Processor", "CPU part"):
        m = re.search(rf"^{key}\s*:\s*(.+)$", cpuinfo, re.M)
        if m:
            return m.group(1).strip()
    return "unknown CPU"


def machine_info() -> dict:
    try:
        cpu = cpu_model(Path("/proc/cpuinfo").read_text())
    except OSError:
        cpu = "unknown CPU"
    try:
        gl = subprocess.run([sys.executable, "-c", GL_PROBE], capture_output=True, text=True, timeout=60)
        renderer = gl.stdout.strip() or f"none ({last_line(gl.stderr)})"
    except (OSError, subprocess.TimeoutExpired) as e:
        renderer = f"none ({e})"
    return {"cores": os.cpu_count(), "cpu": cpu, "gl_renderer": renderer}


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("shared-attention")
    except PackageNotFoundError:
        return "unknown"


# --- running the commands -------------------------------------------------------------------------


def last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1][:WHY_CHARS] if lines else ""


def display(argv: Sequence[str], json_path: str) -> str:
    """The command line as a reader would type it (the JSON file named by its file name)."""
    shown = [a if a != json_path else Path(json_path).name for a in argv]
    return "shared-attention " + shlex.join(shown)


def job_command(job: Job, argv: Sequence[str], json_path: str) -> str:
    """The job's command line as a reader would type it, its environment in front."""
    env = " ".join(f"{k}={shlex.quote(v)}" for k, v in job.env)
    return (env + " " if env else "") + display(argv, json_path)


#: what a busy process runs: one core's worth of work, nothing else
BUSY_CODE = "while True: pass"


def start_load(load: Load) -> list[subprocess.Popen]:
    """``load.busy`` processes that keep a core busy each, at ``load.niceness()``."""
    niceness = load.niceness()
    return [
        subprocess.Popen(
            [sys.executable, "-c", BUSY_CODE],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            preexec_fn=lambda: os.setpriority(os.PRIO_PROCESS, 0, niceness),
        )
        for _ in range(load.busy)
    ]


def stop_load(procs: Sequence[subprocess.Popen]) -> None:
    for proc in procs:
        proc.kill()
        proc.wait(10)


def run_job(job: Job, quick: bool, save: Path, say) -> Outcome:
    json_path = save / f"{job.name}.json"
    json_path.unlink(missing_ok=True)
    argv = job.argv(quick, str(json_path))
    base = [sys.executable, "-m", "shared_attention.cli"]
    out = Outcome(job.name, job_command(job, argv, str(json_path)))
    if job.load is not None:
        out.extra["load"] = job.load.words()
    say(f"[report] {job.name}: {out.command}" + (f" ({out.extra['load']})" if job.load else ""))
    log = save / f"{job.name}.log"
    t0 = time.monotonic()
    timeout_s = job.quick_timeout_s if quick else job.timeout_s
    env = {**os.environ, **dict(job.env)}
    busy = start_load(job.load) if job.load is not None else []
    try:
        with log.open("w") as f:
            proc = subprocess.Popen([*base, *argv], stdout=f, stderr=subprocess.STDOUT, start_new_session=True, env=env)
            try:
                out.rc = proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                stop_process_group(proc)
                out.error = f"did not finish within {timeout_s:g} s"
            except KeyboardInterrupt:
                stop_process_group(proc)
                raise
    finally:
        stop_load(busy)
    out.duration_s = round(time.monotonic() - t0, 1)
    try:
        out.data = parse_json_output(json_path.read_text())
    except (OSError, ValueError) as e:
        why = out.error or f"exit status {out.rc}: {last_line(log.read_text(errors='replace')) or e}"
        out.error = why
    say(f"[report] {job.name}: exit {out.rc} in {out.duration_s:g} s" + (f" ({out.error})" if out.error else ""))
    return out


def stop_process_group(proc: subprocess.Popen) -> None:
    """SIGTERM to the command's group (its session), SIGKILL after ``STOP_GRACE_S``."""
    for sig, wait_s in ((signal.SIGTERM, STOP_GRACE_S), (signal.SIGKILL, 10.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


def read_saved(folder: Path, names: Sequence[str]) -> tuple[dict[str, Outcome], dict]:
    """The outcomes saved in ``folder`` (its manifest, and each command's JSON), and the manifest."""
    manifest_path = folder / MANIFEST
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    quick = bool(manifest.get("quick"))
    outcomes = {}
    for job in JOBS:
        if job.name not in names:
            continue
        saved = (manifest.get("runs") or {}).get(job.name, {})
        path = folder / f"{job.name}.json"
        if not saved and not path.is_file():
            continue
        o = Outcome(
            job.name,
            saved.get("command") or job_command(job, job.argv(quick, str(path)), str(path)),
            rc=saved.get("rc"),
            duration_s=saved.get("duration_s"),
            error=saved.get("error"),
            extra={"load": saved["load"]} if saved.get("load") else {},
        )
        if path.is_file():
            try:
                o.data = parse_json_output(path.read_text())
            except (OSError, ValueError) as e:
                o.error = o.error or f"{path.name}: {e}"
        outcomes[job.name] = o
    return outcomes, manifest


def kept_runs(folder: Path, quick: bool) -> dict:
    """The runs a folder's manifest holds from an earlier report of the same kind (quick or full):
    ``--only`` runs some again and keeps the rest."""
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        return {}
    return dict(manifest.get("runs") or {}) if bool(manifest.get("quick")) == quick else {}


def draw_plots(outcomes: dict[str, Outcome], img_dir: Path, page_dir: Path, say) -> dict[str, str]:
    """Every plot the outcomes allow: caption -> path relative to the page. A plot that cannot be
    drawn is left out with a line on stderr."""
    from shared_attention.evaluation import report_plots as rp

    wanted = []
    ev = outcomes.get("eval")
    if ev is not None and ev.data is not None:
        runs = [r for r in plain_rows(ev.data) if r.get("latency_samples_ms")]
        wanted.append(("latency", "The loop's latency per run, marker frame -> head target", rp.latency_plot, runs))
        scene = rp.timeline_run(plain_rows(ev.data))
        if scene is not None:
            caption = f"Attention against the truth over time: {scene.get('scenario')} seed {scene.get('seed', 0)}"
            wanted.append(("attention", caption, rp.attention_plot, scene))
    soak = outcomes.get("soak")
    if soak is not None and isinstance(soak.data, dict) and soak.data.get("components"):
        wanted.append(("soak", "The soak's memory and processor share over time", rp.soak_plot, soak.data))
    plots = {}
    for stem, caption, draw, data in wanted:
        try:
            path = draw(data, img_dir / f"{stem}.png")
        except (ValueError, KeyError, TypeError) as e:
            print(f"[report] no {stem} plot: {e}", file=sys.stderr)
            continue
        plots[caption] = os.path.relpath(path, page_dir)
        say(f"[report] plot {path}")
    return plots


def write_page(
    outcomes: dict[str, Outcome], machine: dict, quick: bool, out: Path, date: str, readme: Path | None, say
) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    plots = draw_plots(outcomes, out.parent / "img", out.parent, say)
    out.write_text(render_page(outcomes, machine, package_version(), date, quick, plots))
    say(f"[report] wrote {out}")
    if readme is not None and readme.is_file():
        link = os.path.relpath(out, readme.parent)
        new = replace_block(readme.read_text(), summary_table(outcomes, link))
        if new is not None:
            readme.write_text(new)
            say(f"[report] updated the results block of {readme}")


def main(argv: list[str] | None = None) -> int:
    try:
        from shared_attention.runtime.cli_args import CommandParser
    except ImportError:  # an older tree: argparse's own parser
        CommandParser = argparse.ArgumentParser
    p = CommandParser(prog="shared-attention report", description=SUMMARY)
    p.add_argument("--quick", action="store_true", help="fewer scenes, faults and repeats, a short soak (< 10 min)")
    p.add_argument("--from", dest="source", type=Path, default=None, metavar="DIR", help="render from saved JSON")
    p.add_argument("--save", type=Path, default=Path("runs/report"), metavar="DIR", help="where the JSON goes")
    p.add_argument("--out", type=Path, default=Path("docs/RESULTS.md"), metavar="FILE", help="the page to write")
    p.add_argument("--only", default=None, metavar="NAMES", help=f"comma-separated, of {', '.join(JOB_NAMES)}")
    p.add_argument("--readme", type=Path, default=README, help="the README whose results block is rewritten")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    a = p.parse_args(argv)
    names = [n.strip() for n in a.only.split(",")] if a.only else list(JOB_NAMES)
    bad = [n for n in names if n not in JOB_NAMES]
    if bad:
        p.error(f"--only: no job named {', '.join(bad)} (jobs: {', '.join(JOB_NAMES)})")
    say = (lambda *m: None) if a.quiet else (lambda *m: print(*m, file=sys.stderr, flush=True))
    if a.source is not None:
        if not a.source.is_dir():
            p.error(f"--from {a.source}: not a directory")
        outcomes, manifest = read_saved(a.source, names)
        if not outcomes:
            p.error(f"--from {a.source}: no saved results ({', '.join(f'{n}.json' for n in names)})")
        machine = manifest.get("machine") or machine_info()
        date = manifest.get("date") or dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
        write_page(outcomes, machine, bool(manifest.get("quick")), a.out, date, a.readme, say)
        return 0
    a.save.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    machine = machine_info()
    date = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    kept = kept_runs(a.save, a.quick) if a.only else {}
    ran = 0
    outcomes: dict[str, Outcome] = {}
    for job in JOBS:
        if job.name not in names or (a.quick and job.full_only and not a.only):
            continue  # the loaded runs and their quiet twin: the full report's
        outcomes[job.name] = run_job(job, a.quick, a.save, say)
        ran += 1
        manifest = {
            "quick": a.quick,
            "date": date,
            "machine": machine,
            "runs": {**kept, **{n: o.manifest() for n, o in outcomes.items()}},
        }
        (a.save / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    if kept:  # --only: the page has the other areas' saved results too
        outcomes = read_saved(a.save, JOB_NAMES)[0]
    write_page(outcomes, machine, a.quick, a.out, date, a.readme, say)
    say(f"[report] {ran} commands in {time.monotonic() - t0:.0f} s; JSON in {a.save}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
