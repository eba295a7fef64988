"""``shared-attention bench geo --persons N[,M...]``: GEO's whole cycle with several persons.

face_to_face's table with N persons seated around it (alice at her seat, then bob and carol at the
table's ends, dan beside alice), each looking at an object of their own. One cycle is what the
component runs: ``decide`` (every person's view rendered once and assessed, attention, events) then
``share`` for each person and the social relations; the rate each person gets is the cycle rate.
Median over ``--repeat`` cycles after a warm-up, at 320x240 (``--width/--height``).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from shared_attention.bench.geo_inputs import FACE_TO_FACE_OBJECTS, head_looking_at, object_poses
from shared_attention.bench.timing import Goal, goal_cells
from shared_attention.interfaces.messages import JointState
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.scene.scenario import Knowledge, load_knowledge
from shared_attention.scene.transforms import make_T, rot_z

#: The issue's budget per person: 30 Hz each with two persons, 20 Hz each with three or more.
GOALS_HZ = {1: Goal(30, at_most=False), 2: Goal(30, at_most=False)}
GOAL_MANY_HZ = Goal(20, at_most=False)
SEATS = (
    ("alice", None),
    ("bob", ((0.75, 0.95, 0.0), -90.0)),
    ("carol", ((0.75, -0.95, 0.0), 90.0)),
    ("dan", ((1.55, 0.45, 0.0), 180.0)),
)
LOOKS = ("cup", "toolbox", "small_box", "cup")


def seated(knowledge: Knowledge, n: int) -> Knowledge:
    """``knowledge`` with ``n`` persons (1..4) around its table, copies of its first person."""
    if not 1 <= n <= len(SEATS):
        raise ValueError(f"persons {n} is outside 1..{len(SEATS)}")
    base = knowledge.persons[0]
    persons = []
    for name, seat in SEATS[:n]:
        T = base.T_world_seat if seat is None else make_T(rot_z(np.radians(seat[1])), np.array(seat[0]))
        persons.append(dataclasses.replace(base, name=name, T_world_seat=T))
    return dataclasses.replace(knowledge, persons=tuple(persons))


def run_persons(n: int, repeat: int = 60, width: int = 320, height: int = 240) -> dict:
    k = seated(load_knowledge("face_to_face"), n)
    eng = GeoEngine(k, width, height)
    eng.on_objects(object_poses(k, FACE_TO_FACE_OBJECTS))
    eng.on_joint_state(
        JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0.0, 0.0])
    )
    eng.warm_up()
    times, renders = [], []
    for i in range(repeat + 5):
        t = 10**9 + i * 33_333_333
        for j, p in enumerate(k.persons):
            eng.on_head_pose(head_looking_at(k, p.name, FACE_TO_FACE_OBJECTS[LOOKS[j]], t), t)
        r0 = eng.mr.renders
        t0 = time.perf_counter()
        cycles = eng.decide(t)
        for c in cycles:
            eng.share(c)
        eng.interactions(cycles, t)
        dt = time.perf_counter() - t0
        if i >= 5:
            times.append(dt)
            renders.append(eng.mr.renders - r0)
    ms = float(np.median(times) * 1000)
    att = {c.person: c.attention.name for c in cycles}
    return {
        "persons": n,
        "width": width,
        "height": height,
        "cycle_ms": ms,
        "hz_per_person": 1000.0 / ms,
        "renders_per_cycle": float(np.median(renders)),
        "attention": att,
    }


def main(counts: list[int], repeat: int) -> int:
    print(
        "GEO cycle with several persons (face_to_face table, 320x240, decide + share + relations, "
        f"median of {repeat} cycles)"
    )
    print(f"{'persons':>7} {'cycle_ms':>8} {'Hz/person':>9} {'renders':>7} {'goal':>8} {'meets':>5}  attention")
    for n in counts:
        r = run_persons(n, repeat)
        goal, meets = goal_cells(GOALS_HZ.get(n, GOAL_MANY_HZ), r["hz_per_person"])
        att = ", ".join(f"{p}: {a or '-'}" for p, a in r["attention"].items())
        print(
            f"{n:7d} {r['cycle_ms']:8.1f} {r['hz_per_person']:9.1f} {r['renders_per_cycle']:7.0f} "
            f"{goal:>8} {meets:>5}  {att}"
        )
    return 0
