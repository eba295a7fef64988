"""``shared-attention bench placement``: GEO's 30 Hz assessment while visible_to's placement search runs.

In one process, as in GEO's component: an assess thread runs the person's perspective taking every
33.3 ms (``modules.geo.perspective.assess`` on the engine's renderer) and records how long each
cycle took and how late it started; meanwhile placement searches run back to back for the cup
that the toolbox hides from alice (occluded_cup). Two modes, each for ``--duration``, back to back:

- ``idle``: no search (the reference);
- ``task``: GEO's ``place`` task: a snapshot, a twin of the renderer's scene, a thread at nice +10
  that sleeps 2 ms between candidates, no engine lock while rendering.

The table gives each mode's cycle duration and start lateness (median, p95, max, ms) and the
searches completed. Run it alone on a quiet machine.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

import numpy as np
from shared_attention.bench.geo_inputs import head_looking_at, object_poses
from shared_attention.modules.geo.component import PLACE_YIELD_S
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.perspective import assess
from shared_attention.modules.geo.visible_to import _person_view, snapshot, visible_to
from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
from shared_attention.runtime.priority import raise_thread_niceness
from shared_attention.scene.scenario import load_knowledge

#: occluded_cup's world: the toolbox hides the cup from alice.
POSITIONS = {"toolbox": [0.73, 0.02, 0.85], "cup": [0.56, 0.02, 0.775], "small_box": [0.70, -0.38, 0.785]}
PERIOD_S = 1 / 30
MODES = ("idle", "task")


def engine() -> GeoEngine:
    k = load_knowledge("occluded_cup")
    eng = GeoEngine(k)
    eng.on_objects(object_poses(k, POSITIONS))
    eng.on_head_pose(head_looking_at(k, "alice", POSITIONS["cup"], 1), 1)
    return eng


def run_mode(eng: GeoEngine, mode: str, seconds: float) -> dict:
    lock = threading.Lock()
    stop = threading.Event()
    twin = eng.mr.twin()
    searches = []

    def search() -> None:
        if mode == "task":
            raise_thread_niceness(10)
        while not stop.is_set():
            t0 = time.monotonic()
            with lock:
                snap = snapshot(eng, twin)
            r = visible_to(snap, "alice", "cup", 0.9, True, 2.0, lambda: time.sleep(PLACE_YIELD_S))
            searches.append((time.monotonic() - t0, r["suggestion"]["tried"] if r["suggestion"] else 0))

    view, viewer = _person_view(eng, "alice")
    dur, late = [], []
    worker = threading.Thread(target=search, daemon=True) if mode != "idle" else None
    if worker:
        worker.start()
    next_t = time.perf_counter() + PERIOD_S
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        delay = next_t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        t0 = time.perf_counter()
        late.append((t0 - next_t) * 1e3)
        with lock:
            assess(eng.world, eng.mr, view, viewer, eng.method)
        dur.append((time.perf_counter() - t0) * 1e3)
        next_t += PERIOD_S
        if next_t < time.perf_counter():  # a missed cycle: the next starts now (as runtime/tasks.py)
            next_t = time.perf_counter()
    stop.set()
    if worker:
        worker.join(10)

    def stats(x):
        return [round(float(np.median(x)), 2), round(float(np.percentile(x, 95)), 2), round(float(np.max(x)), 2)]

    return {
        "mode": mode,
        "cycles": len(dur),
        "duration_ms": stats(dur),
        "late_ms": stats(late),
        "searches": len(searches),
        "search_s_median": round(float(np.median([s for s, _ in searches])), 3) if searches else None,
    }


def table(rows: list[dict]) -> str:
    lines = [
        "| mode | cycles | cycle ms median / p95 / max | start late ms median / p95 / max | searches | search s |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        d, la = r["duration_ms"], r["late_ms"]
        lines.append(
            f"| {r['mode']} | {r['cycles']} | {d[0]} / {d[1]} / {d[2]} | {la[0]} / {la[1]} / {la[2]} "
            f"| {r['searches']} | {r['search_s_median'] if r['search_s_median'] is not None else '-'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench placement",
        description="GEO's 30 Hz assessment while visible_to's placement search runs.",
    )
    p.add_argument("--duration", type=float, default=10.0, help="seconds per mode")
    p.add_argument("--modes", default=",".join(MODES), help=f"comma-separated, of {', '.join(MODES)}")
    add_json_argument(p, "one row per mode")
    args = p.parse_args(argv)
    with JsonOut(args.json) as out:
        return _main(args, p, out)


def _main(args: argparse.Namespace, p: argparse.ArgumentParser, out: JsonOut) -> int:
    modes = [m for m in args.modes.split(",") if m]
    if not modes or any(m not in MODES for m in modes) or args.duration <= 0:
        p.error(f"--modes must name some of {', '.join(MODES)}; --duration > 0")
    eng = engine()
    rows = [run_mode(eng, m, args.duration) for m in modes]
    print(table(rows))
    out.write(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
