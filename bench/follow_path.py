"""``shared-attention bench follow_path``: the follow path with and without attention_behaviour.

Back to back in one invocation, on the real multi-process system (evaluation.session.run_once),
alternating the order in each pair (A B, then B A, ...):

- ``without``: sim, mocap_client, viman, geo, head_ctrl: main's path, GEO's head target straight
  to head_ctrl (head_ctrl has no selector and follows GEO's latest);
- ``with``: the same plus attention_behaviour, in ``follow``: head_ctrl follows GEO's head target
  of the person attention_behaviour selects (modules/head_ctrl/selector.py).

Per run: marker frame -> head target as head_ctrl's port receives it, for the targets it followed
(head_ctrl's ``follow_latency``), and marker frame -> GEO's publication (the eval's latency, from
the monitor); then the growth ``with - without`` of the median and the p95 over the pooled runs,
against a budget of 1 ms. Run it alone on a quiet machine.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
from shared_attention.runtime.registry import LAUNCH_ORDER

VARIANTS = {
    "without": ",".join(c for c in LAUNCH_ORDER if c != "attention_behaviour"),
    "with": ",".join(LAUNCH_ORDER),
}
#: The issue's budget: the follow path grows by at most this much, at the median and at p95.
BUDGET_MS = 1.0


def _head_ctrl_latency(live) -> dict:
    st = live.client.call("head_ctrl", "follow_latency", {"reset": False})
    src = live.client.state("head_ctrl")
    return {
        "port_count": st["count"],
        "port_median_ms": st["median_ms"],
        "port_p95_ms": st["p95_ms"],
        "head_ctrl_source": (src.info.get("source", "?") if src is not None else "?"),
    }


def run(scenario: str, duration_s: float, pairs: int, out: Path, startup_timeout_s: float = 180.0) -> list[dict]:
    from shared_attention.evaluation.session import run_once

    rows = []
    for i in range(pairs):
        order = ("without", "with") if i % 2 == 0 else ("with", "without")
        for variant in order:
            s = run_once(
                scenario,
                duration=duration_s,
                out=out,
                components=VARIANTS[variant],
                before_end=_head_ctrl_latency,
                startup_timeout_s=startup_timeout_s,
            )
            rows.append(
                {
                    "pair": i,
                    "variant": variant,
                    "run_dir": s.get("run_dir"),
                    "phase_accuracy": s.get("phase_accuracy"),
                    "geo_median_ms": s.get("latency_median_ms"),
                    "geo_p95_ms": s.get("latency_p95_ms"),
                    **{k: s.get(k) for k in ("port_count", "port_median_ms", "port_p95_ms", "head_ctrl_source")},
                }
            )
            print(_line(rows[-1]), flush=True)
    return rows


def _f(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def _line(r: dict) -> str:
    return (
        f"| {r['pair']} | {r['variant']} | {r['port_count']} | {_f(r['port_median_ms'])} | {_f(r['port_p95_ms'])} "
        f"| {_f(r['geo_median_ms'])} | {_f(r['geo_p95_ms'])} | {r['head_ctrl_source']} | {_f(r['phase_accuracy'])} |"
    )


HEAD = (
    "| pair | variant | targets followed | head_ctrl port median ms | port p95 ms | GEO publish median ms "
    "| GEO p95 ms | head_ctrl source | phase acc |\n|---|---|---|---|---|---|---|---|---|"
)


def verdict(rows: list[dict]) -> list[str]:
    """The growth with - without: of the per-run medians and p95s, averaged over the pairs."""
    lines = []
    for key, what in (("port_median_ms", "median"), ("port_p95_ms", "p95"), ("geo_median_ms", "GEO median")):
        a = [r[key] for r in rows if r["variant"] == "without" and r[key] is not None]
        b = [r[key] for r in rows if r["variant"] == "with" and r[key] is not None]
        if not a or not b:
            lines.append(f"{what}: not measured")
            continue
        d = float(np.mean(b) - np.mean(a))
        ok = "meets" if d <= BUDGET_MS else "MISSES"
        lines.append(
            f"{what}: without {np.mean(a):.2f} ms, with {np.mean(b):.2f} ms: growth {d:+.2f} ms "
            f"(budget {BUDGET_MS:g} ms: {ok})"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench follow_path",
        description="The follow path with and without attention_behaviour, on the real system.",
    )
    p.add_argument("--scenario", default="face_to_face", help="the scenario to launch (default face_to_face)")
    p.add_argument("--duration", type=float, default=30.0, help="seconds per run")
    p.add_argument("--pairs", type=int, default=2, help="pairs of runs (without, with), order alternating")
    p.add_argument("--out", type=Path, default=Path("runs/bench-follow-path"), help="where run directories go")
    add_json_argument(p, "the rows and the verdict")
    p.add_argument("--startup-timeout", type=float, default=180.0, help="seconds for the components to come up")
    args = p.parse_args(argv)
    if args.pairs < 1 or args.duration <= 0:
        p.error("--pairs must be >= 1 and --duration > 0")
    with JsonOut(args.json) as out:
        print(HEAD, flush=True)
        rows = run(args.scenario, args.duration, args.pairs, args.out, args.startup_timeout)
        lines = verdict(rows)
        print("\n".join(lines))
        out.write({"rows": rows, "verdict": lines})
    return 0


if __name__ == "__main__":
    sys.exit(main())
