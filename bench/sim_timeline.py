"""``shared-attention bench sim_timeline``: the simulator's world state over a day's timeline.

The simulator asks the world's state (every person's head and hands, every object) for each marker
frame (120 Hz), image pair and truth step: about 190 times a second. A soak repeats the scenario's
timeline for hours, so its plan holds thousands of gaze segments; the state's cost must not grow
with the time into the session (a lookup must not scan the whole plan, nor hands and objects
compose every move since the start). Prints the cost of one ``WorldPlayer.state(t)`` at
several times into a repeated timeline, and its ratio to the first.

    shared-attention bench sim_timeline [--scenario face_to_face] [--duration 3600] [--calls 400]
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from shared_attention.evaluation.soak import repeated_scenario
from shared_attention.runtime.cli_args import CommandParser
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import load_scenario


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench sim_timeline",
        description="The simulator's world state over a day's timeline: the cost of a state call.",
    )
    p.add_argument("--scenario", default="face_to_face", help="the scenario whose timeline repeats")
    p.add_argument("--duration", type=float, default=3600.0, help="seconds of repeated timeline")
    p.add_argument("--calls", type=int, default=400, help="state calls per time")
    a = p.parse_args(argv)
    if not (a.duration > 0 and a.calls > 0):
        p.error("--duration and --calls must be positive")
    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario(repeated_scenario(a.scenario, Path(tmp), a.duration))
    player = WorldPlayer(sc.knowledge, sc.world)
    print(
        f"{a.scenario} repeated for {a.duration:g} s: {len(player.segments)} gaze segments, "
        f"{len(sc.world.hand_moves)} hand moves, {len(sc.world.object_moves)} object moves"
    )
    print(f"{'t_s':>8} {'state_us':>9} {'ratio':>6}")
    first = None
    for t in (10.0, a.duration * 0.25, a.duration * 0.5, a.duration - 10.0):
        for i in range(20):
            player.state(t + i * 0.008)  # warm
        t0 = time.perf_counter()
        for i in range(a.calls):
            player.state(t + i * 0.008)
        us = (time.perf_counter() - t0) / a.calls * 1e6
        first = first or us
        print(f"{t:8.0f} {us:9.1f} {us / first:6.2f}")
    return 0
