"""``python -m sim.truth_timeline SCENARIO...``: the truth of a scenario, offline, for its author.

Plays the scenario's world (the robot's neck held at its initial angles) through the truth at
10 Hz and prints every change of ``instant`` and ``attended``, the author's statements that the
truth contradicts, and the cost of a tick (median and p95 ms, this machine).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from shared_attention.sim.expect import expected_at, statements
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.truth import TruthOracle
from shared_attention.sim.world import load_scenario


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.truth_timeline", description=__doc__.split("\n\n")[0])
    p.add_argument("scenarios", nargs="+", help="built-in names or YAML files")
    p.add_argument("--period", type=float, default=0.1, help="seconds between ticks")
    args = p.parse_args(argv)
    bad_total = 0
    for name in args.scenarios:
        sc = load_scenario(name)
        ts = sc.world.truth
        player = WorldPlayer(sc.knowledge, sc.world)
        oracle = TruthOracle(sc.knowledge, ts.mu, ts.width, ts.height, ts.dwell_s)
        stmts = statements(player, ts.dwell_s)
        cost, prev, bad = [], {}, 0
        print(f"{sc.name}: t_s [person] instant/attended (looking at)")
        many = len(player.acting) > 1
        for k in range(int(np.floor(sc.world.duration_s / args.period + 1e-9)) + 1):
            st = player.state(k * args.period)
            t0 = time.perf_counter()
            ticks = oracle.ticks(st, sc.world.pan_rad, sc.world.tilt_rad)
            cost.append(time.perf_counter() - t0)
            for who, tick in ticks.items():
                tag = f"{who}: " if many else ""
                if (tick.instant, tick.attended) != prev.get(who):
                    prev[who] = (tick.instant, tick.attended)
                    print(
                        f"  {tick.t_s:6.2f}  {tag}{tick.instant or 'none'}/{tick.attended or 'none'}  "
                        f"({tick.looking_at})"
                    )
                want = expected_at(stmts, who, st.t_s)
                if want is not None and want != tick.attended:
                    bad += 1
                    print(
                        f"  {tick.t_s:6.2f}  {tag}the author expects {want or 'none'}, "
                        f"the truth says {tick.attended or 'none'}"
                    )
        ms = np.array(cost) * 1000.0
        print(
            f"  {len(stmts)} statements, {bad} ticks against them; tick {np.median(ms):.1f} ms median, "
            f"{np.percentile(ms, 95):.1f} ms p95 ({len(ms)} ticks)"
        )
        bad_total += bad
    return 1 if bad_total else 0


if __name__ == "__main__":
    sys.exit(main())
