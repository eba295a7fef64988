"""``shared-attention check``: the regression guard (CI runs it: ``make guard``).

Runs ``bench geo --quick`` and ``bench runtime --quick`` and fails (exit 1) when a ratio
exceeds its goal by more than ``--slack`` (30 %): each runtime case, ours over raw (goal 2x).
GEO's full assessment over one render (1.3x, the moving-head case) is measured and reported but
advisory (``ADVISORY``): it sits near this machine's floor, where another process's burst moves
it more than a regression would, and it is no goal of its own. Ratios, not absolute
times: they hold on a shared machine, where absolute times do not. Wall time, as the goals are
latencies (GEO's assessment overlaps its render with a helper thread: its CPU time does not
fall). A ratio over its limit is measured again, up to ``--tries`` times in all, and fails only
when every try is over it: a regression shows in each run, another process's burst on the
machine in one.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable

from shared_attention.bench import geo, runtime
from shared_attention.runtime.cli_args import CommandParser

#: A measured row: (name, ratio or None when it could not be taken, the goal's limit).
Row = tuple[str, float | None, float]
#: the rows reported and never failed, whatever ``--advisory`` adds (by name prefix)
ADVISORY = ("geo",)


def over(rows: Iterable[Row], slack: float) -> list[str]:
    """The rows (name, ratio, goal limit) whose ratio exceeds ``limit * (1 + slack)``."""
    return [
        f"{name}: {ratio:.2f}x > {limit:g}x + {slack:.0%}"
        for name, ratio, limit in rows
        if ratio is not None and ratio > limit * (1.0 + slack)
    ]


def best_of(
    measure: Callable[[], list[Row]],
    slack: float,
    tries: int,
    report=print,
    enforced: Callable[[str], bool] = lambda name: True,
) -> list[Row]:
    """``measure()`` again while an ``enforced`` row is over its limit, at most ``tries`` times in
    all; each row's lowest ratio (a slow try of the machine's does not fail a figure another try
    met)."""
    best: dict[str, Row] = {}
    for attempt in range(1, tries + 1):
        for name, ratio, limit in measure():
            report(f"try {attempt}  {name:<40} {'-' if ratio is None else f'{ratio:.2f}x':>6}  goal <= {limit:g}x")
            kept = best.get(name)
            if kept is None or (ratio is not None and (kept[1] is None or ratio < kept[1])):
                best[name] = (name, ratio, limit)
        if not over([r for r in best.values() if enforced(r[0])], slack):
            break
    return list(best.values())


def measure() -> list[Row]:
    rows: list[Row] = [
        (f"geo {r['resolution']} {r['objects']} objects", r["ours_over_single"], geo.GOAL_OVER_SINGLE.limit)
        for r in geo.run(25, ((320, 240),), (10,))
    ]
    ns = argparse.Namespace(
        count=400,
        large_count=100,
        burst=3000,
        large_burst=500,
        window=64,
        large_bytes=100_000,
        rounds=5,
        run_dir=None,
    )
    rows += [(f"runtime {r.case} {r.payload}", r.ratio, runtime.GOAL_RATIO.limit) for r in runtime.run(ns)]
    return rows


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention check",
        description="The regression guard: fail when a benchmark ratio exceeds its goal by more than the slack.",
        epilog="the rows: each runtime case, ours over raw (goal 2x), and GEO's assessment over one render "
        "(1.3x, advisory: reported, never failed); a row over its limit is measured again, up to --tries times",
    )
    p.add_argument("--slack", type=float, default=0.3, help="how far over the goal a ratio may be (0.3: 30 %%)")
    p.add_argument("--tries", type=int, default=3, help="measurements at most, while a ratio is over its limit")
    p.add_argument(
        "--advisory",
        action="append",
        default=[],
        metavar="PREFIX",
        help=f"rows whose name starts with PREFIX are measured and reported, never failed "
        f"(always: {', '.join(ADVISORY)})",
    )
    args = p.parse_args(argv)
    if args.tries < 1:
        p.error("--tries must be >= 1")

    advisory = (*ADVISORY, *args.advisory)

    def enforced(name: str) -> bool:
        return not any(name.startswith(a) for a in advisory)

    rows = best_of(measure, args.slack, args.tries, enforced=enforced)
    for name, ratio, limit in rows:
        print(
            f"best   {name:<40} {'-' if ratio is None else f'{ratio:.2f}x':>6}  limit {limit * (1 + args.slack):.2f}x"
        )
    bad = over([r for r in rows if enforced(r[0])], args.slack)
    for line in over([r for r in rows if not enforced(r[0])], args.slack):
        print(f"ADVISORY (not failed) {line}", file=sys.stderr)
    for line in bad:
        print(f"REGRESSION {line}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
