"""``shared-attention bench guard``: the regression guard of issue 19 (for CI).

Runs ``bench geo --quick --cpu`` and ``bench runtime --quick`` and fails (exit 1) when a ratio
exceeds its goal by more than ``--slack`` (30 %): GEO's full assessment over one render (goal
1.3x, the moving-head case) and each runtime case, ours over raw (goal 2x). Ratios, not absolute
times: they hold on a shared machine, where absolute times do not.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable

from bench import geo, runtime


def over(rows: Iterable[tuple[str, float | None, float]], slack: float) -> list[str]:
    """The rows (name, ratio, goal limit) whose ratio exceeds ``limit * (1 + slack)``."""
    return [
        f"{name}: {ratio:.2f}x > {limit:g}x + {slack:.0%}"
        for name, ratio, limit in rows
        if ratio is not None and ratio > limit * (1.0 + slack)
    ]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="shared-attention bench guard", description=__doc__.splitlines()[0])
    p.add_argument("--slack", type=float, default=0.3, help="how far over the goal a ratio may be (0.3: 30 %%)")
    args = p.parse_args(argv)
    rows = [
        (f"geo {r['resolution']} {r['objects']} objects", r["ours_over_single"], geo.GOAL_OVER_SINGLE.limit)
        for r in geo.run(25, ((320, 240),), (10,), cpu=True)
    ]
    ns = argparse.Namespace(
        count=400, large_count=100, burst=3000, large_burst=500, window=64, large_bytes=100_000, rounds=5, run_dir=None
    )
    rows += [(f"runtime {r.case} {r.payload}", r.ratio, runtime.GOAL_RATIO.limit) for r in runtime.run(ns)]
    for name, ratio, limit in rows:
        print(f"{name:<40} {ratio if ratio is None else round(ratio, 2)!s:>6}  goal <= {limit:g}x")
    bad = over(rows, args.slack)
    for line in bad:
        print(f"REGRESSION {line}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
