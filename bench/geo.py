"""``shared-attention bench geo``: the cost of perspective taking, side by side in one run.

For each resolution (160x120, 320x240, 640x480) and object count (10, 50) on the face_to_face
table: one segmentation render of the person's view (``single``), the paper's naive method (one
render of everything plus one render per element alone) and ours (``perspective.py``, method
``fast``), each the median of ``--repeat`` runs, plus ours / single and ours' rate in Hz.

Two cases for ours: the head still (the same view every call: each element's silhouette comes
from the cache, only the render, the counts and the union with the visible pixels are redone)
and the head moving (each call a new view, turned by up to 1 deg: every silhouette is projected
again, the case of a live person); ``single`` is timed on the same views in each case. The goal
(``ours / single``) is taken on the moving case. ``single`` is GEO's own lean segmentation pass
(scene/gl_seg.py); ``pyrender single`` is pyrender's forward pass drawing the same image (the
render the goal was first set against, here with the uniform locations kept, scene/gl_uniforms.py,
as every pyrender pass in this process), and ``moving/pyrender`` ours over it: information, the
goal stays on ``single``. Wall time is the latency GEO sees; ``--cpu`` times the process's CPU
time instead, on a machine shared with other jobs the figure that leaves their preemption out.
"""

from __future__ import annotations

import dataclasses
import itertools
import sys
import time
from functools import partial

import numpy as np
from shared_attention.bench.timing import Goal, goal_cells, goal_fields, interleaved_medians_ms, write_json_rows
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.perspective import assess
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.runtime.cli_args import CommandParser, add_json_argument
from shared_attention.scene.objects import ObjectModel, Part
from shared_attention.scene.scenario import Knowledge, load_knowledge
from shared_attention.scene.transforms import look_rotation, make_T, rot_z

RESOLUTIONS = ((160, 120), (320, 240), (640, 480))
COUNTS = (10, 50)
#: The goal: a full assessment costs at most 1.3x one segmentation render (the design asked 2x).
GOAL_OVER_SINGLE = Goal(1.3, unit="x")
#: The moving case's views: the head turned about the vertical by up to this (deg), a new view each call.
MOVING_DEG = 1.0


def crowded(knowledge: Knowledge, n: int, seed: int = 0) -> tuple[Knowledge, dict[int, np.ndarray]]:
    """``knowledge`` with ``n`` boxes and cylinders on its table, and their poses (ids 1..n)."""
    if not 1 <= n <= 99:
        raise ValueError(f"object count {n} is outside 1..99")
    rng = np.random.default_rng(seed)
    table = next(o for o in knowledge.obstacles if o.name == "table")
    size = table.parts[0].size_m
    centre = table.T_world_obstacle[:3, 3]
    top = centre[2] + size[2] / 2.0
    cols = int(np.ceil(np.sqrt(n * size[1] / size[0])))
    rows = int(np.ceil(n / cols))
    objects, poses = [], {}
    for i in range(n):
        r, c = divmod(i, cols)
        h = float(rng.uniform(0.05, 0.15))
        w = float(rng.uniform(0.04, min(0.08, 0.8 * size[0] / rows)))
        shape = "box" if i % 2 == 0 else "cylinder"
        objects.append(
            ObjectModel(i + 1, f"obj{i + 1:02d}", (Part(shape, np.array([w, w, h])),), tuple(rng.uniform(0.1, 0.9, 3)))
        )
        x = centre[0] - size[0] / 2.0 + (r + 0.5) * size[0] / rows
        y = centre[1] - size[1] / 2.0 + (c + 0.5) * size[1] / cols
        poses[i + 1] = make_T(rot_z(float(rng.uniform(0, np.pi))), np.array([x, y, top + h / 2.0]))
    return dataclasses.replace(knowledge, objects=tuple(objects)), poses


def _cycling(fn, views):
    """A call of ``fn`` on the next of ``views`` each time."""
    return lambda: fn(next(views))


def _assess_in(world, mr, viewer, view):
    return assess(world, mr, view, viewer, "fast")


def run(
    repeat: int, resolutions=RESOLUTIONS, counts=COUNTS, scenario: str = "face_to_face", cpu: bool = False
) -> list[dict]:
    clock = time.process_time_ns if cpu else time.perf_counter_ns
    base = load_knowledge(scenario)
    rows = []
    for n in counts:
        k, poses = crowded(base, n)
        world = WorldModel(k)
        for oid, T in poses.items():
            world.set_object(oid, T, 0)
        person = k.persons[0]
        T_head = person.T_world_head_nominal()
        table = next(o for o in k.obstacles if o.name == "table").T_world_obstacle[:3, 3]
        T_head = make_T(look_rotation(table + np.array([0, 0, 0.1]) - person.eyes_world(T_head)), T_head[:3, 3])
        world.set_head(person.name, T_head, 0)
        viewer = world.person_ids[person.name]
        mr = MentalRotation(list(world.elements.values()))
        include = {e for e in world.elements if world.present(e)}
        for w, h in resolutions:
            view = eye_view(person.name, T_head, person.p_head_eyes, person.fov_deg, w, h)
            moving = [
                eye_view(person.name, T_head @ make_T(rot_z(np.radians(d))), person.p_head_eyes, person.fov_deg, w, h)
                for d in np.linspace(-MOVING_DEG, MOVING_DEG, max(repeat + 2, 32))
            ]  # no view comes twice before the cache of recent views has forgotten it
            exclude = {(viewer, "head")}
            single_fn = partial(mr.render_ids, view, include, exclude)
            ours_fn = partial(assess, world, mr, view, viewer, "fast")
            naive_fn = partial(assess, world, mr, view, viewer, "naive")
            views_s, views_o = itertools.cycle(moving), itertools.cycle(moving)
            single_moving_fn = _cycling(lambda v, f=mr.render_ids, i=include, x=exclude: f(v, i, x), views_s)
            ours_moving_fn = _cycling(partial(_assess_in, world, mr, viewer), views_o)
            views_p = itertools.cycle(moving)
            pyrender_moving_fn = _cycling(
                lambda v, f=mr.render_ids, i=include, x=exclude: f(v, i, x, pyrender_pass=True), views_p
            )
            single, naive, ours, single_m, ours_m, pyrender_m = interleaved_medians_ms(
                [single_fn, naive_fn, ours_fn, single_moving_fn, ours_moving_fn, pyrender_moving_fn],
                repeat,
                clock=clock,
            )
            a = assess(world, mr, view, viewer, "fast")
            b = assess(world, mr, view, viewer, "naive")
            diff = max(
                (abs(x.pr_desired - y.pr_desired) for x, y in zip(a.elements, b.elements, strict=True)),
                default=0,
            )
            rows.append(
                {
                    "resolution": f"{w}x{h}",
                    "objects": n,
                    "single_render_ms": round(single, 3),
                    "naive_ms": round(naive, 3),
                    "ours_still_ms": round(ours, 3),
                    "ours_still_over_single": round(ours / single, 2),
                    "single_moving_ms": round(single_m, 3),
                    "ours_ms": round(ours_m, 3),
                    "ours_over_single": round(ours_m / single_m, 2),
                    "pyrender_single_moving_ms": round(pyrender_m, 3),
                    "ours_over_pyrender_single": round(ours_m / pyrender_m, 2),
                    "ours_hz": round(1000.0 / ours_m, 1),
                    "elements_in_view": len(a.elements),
                    "max_desired_diff_px": int(diff),
                    "clock": "cpu" if cpu else "wall",
                    **goal_fields(GOAL_OVER_SINGLE, ours_m / single_m),
                }
            )
        mr.close()
    return rows


def table(rows: list[dict]) -> str:
    head = (
        "resolution",
        "objects",
        "in view",
        "single ms",
        "naive ms",
        "ours still ms",
        "still/single",
        "single moving ms",
        "ours moving ms",
        "moving/single",
        "pyrender single ms",
        "moving/pyrender",
        "ours Hz",
        "max |d desired| px",
        "goal",
        "meets",
    )
    keys = (
        "resolution",
        "objects",
        "elements_in_view",
        "single_render_ms",
        "naive_ms",
        "ours_still_ms",
        "ours_still_over_single",
        "single_moving_ms",
        "ours_ms",
        "ours_over_single",
        "pyrender_single_moving_ms",
        "ours_over_pyrender_single",
        "ours_hz",
        "max_desired_diff_px",
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r[k]) for k in keys] + list(goal_cells(GOAL_OVER_SINGLE, r["ours_over_single"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench geo",
        description="The cost of perspective taking: GEO's assessment per resolution and object count.",
    )
    add_json_argument(p, "one row per case (instead of the table with '-')")
    p.add_argument("--repeat", type=int, default=40, help="timed runs per case (median)")
    p.add_argument("--quick", action="store_true", help="320x240 with 10 objects only")
    p.add_argument(
        "--persons",
        default=None,
        metavar="N[,M...]",
        help="GEO's whole cycle with N persons at the table (bench/geo_persons.py), e.g. 1,2,3",
    )
    p.add_argument("--cpu", action="store_true", help="time the process's CPU time (all threads), not wall time")
    p.add_argument(
        "--resolution", action="append", default=None, metavar="WxH", help="only this resolution (repeatable)"
    )
    args = p.parse_args(argv)
    if args.persons:
        try:
            counts = [int(x) for x in args.persons.split(",")]
        except ValueError:
            p.error(f"--persons {args.persons!r}: expected comma-separated integers")
        if any(not 1 <= c <= 4 for c in counts):
            p.error(f"--persons {args.persons!r}: each count must be 1 to 4")
        from shared_attention.bench.geo_persons import main as persons_main

        return persons_main(counts, args.repeat)
    if args.repeat < 1:
        p.error("--repeat must be >= 1")
    res = ((320, 240),) if args.quick else RESOLUTIONS
    if args.resolution:
        try:
            res = tuple(tuple(int(x) for x in r.lower().split("x")) for r in args.resolution)
        except ValueError:
            p.error(f"--resolution wants WxH, got {args.resolution}")
    counts = (10,) if args.quick else COUNTS
    rows = run(args.repeat, res, counts, cpu=args.cpu)
    if args.json:
        write_json_rows(rows, args.json)
    if args.json != "-":
        print(f"times: {'CPU time of the process (all threads)' if args.cpu else 'wall'}, medians of {args.repeat}")
        print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
