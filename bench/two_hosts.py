"""``shared-attention bench two_hosts``: the system split across two hosts, against one host, on one machine.

Runs ``eval SCENARIO --hosts 2`` (evaluation/run.py, evaluation/hosts.py): a single-host run (the
latency reference), then each variant with the robot's and the workstation's components in two
network namespaces joined by a TCP relay that delays each way by ``--link-delay-ms``, the
workstation's clock ahead by ``--clock-offset-ms``, then a single-host run again. ``base`` must
pass, ``link_down`` must recover, ``no_correction`` (the clock correction off) must fail: that it
does shows the correction is what passes. Needs root (``ip netns``); takes several minutes.

The machine's load average is printed (on stderr) before and after: the latencies depend on it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from shared_attention.evaluation.hosts import VARIANTS
from shared_attention.runtime.cli_args import CommandParser, add_json_argument

SUMMARY = "The system across two network namespaces against one host: latency, clock error, recovery."
DEFAULT_VARIANTS = ("base", "link_down", "no_correction")


def eval_argv(
    scenario: str,
    out: Path,
    link_delay_ms: float,
    clock_offset_ms: float,
    variants: list[str],
    duration_s: float | None,
    json_file: str | None,
) -> list[str]:
    """The ``eval`` arguments of one two-host measurement."""
    argv = [scenario, "--hosts", "2", "--link-delay-ms", f"{link_delay_ms:g}"]
    argv += ["--clock-offset-ms", f"{clock_offset_ms:g}", "--variants", ",".join(variants), "--out", str(out)]
    if duration_s is not None:
        argv += ["--duration", f"{duration_s:g}"]
    if json_file is not None:
        argv += ["--json", json_file]
    return argv


def load_average(path: Path = Path("/proc/loadavg")) -> str:
    """The 1, 5 and 15 minute load averages, as the kernel gives them ('?' where there is none)."""
    try:
        return " ".join(path.read_text().split()[:3])
    except OSError:
        return "?"


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench two_hosts", description=SUMMARY, epilog=__doc__.split("\n\n")[1].replace("``", "")
    )
    p.add_argument("scenario", nargs="?", default="face_to_face", help="the scenario (default face_to_face)")
    p.add_argument("--out", type=Path, default=Path("runs/bench-two-hosts"), help="where run directories go")
    p.add_argument("--link-delay-ms", type=float, default=5.0, help="the relay's delay each way (ms)")
    p.add_argument("--clock-offset-ms", type=float, default=250.0, help="the workstation's clock ahead by (ms)")
    p.add_argument(
        "--variants",
        default=",".join(DEFAULT_VARIANTS),
        help=f"comma-separated, of {', '.join(VARIANTS)} (default: all three)",
    )
    p.add_argument(
        "--duration", type=float, default=None, metavar="S", help="seconds per run (default: the scenario's)"
    )
    add_json_argument(p, "eval's rows (the single-host references and each variant)")
    a = p.parse_args(argv)
    variants = [v for v in a.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad or not variants:
        p.error(f"--variants: each of {', '.join(VARIANTS)}, got {a.variants!r}")
    if a.link_delay_ms < 0 or (a.duration is not None and a.duration <= 0):
        p.error("--link-delay-ms must be >= 0 and --duration > 0")
    from shared_attention.evaluation.run import main as eval_main

    print(f"[two_hosts] load average {load_average()} before", file=sys.stderr, flush=True)
    code = eval_main(eval_argv(a.scenario, a.out, a.link_delay_ms, a.clock_offset_ms, variants, a.duration, a.json))
    print(f"[two_hosts] load average {load_average()} after", file=sys.stderr, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
