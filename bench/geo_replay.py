"""GEO's engine replayed offline on a launch's scoring record: its cost per person-cycle and its decisions.

A launch's run directory keeps, in ``scoring_record.msgpack.gz``, the head poses mocap_client sent,
the neck's joint states and the simulator's truth (the objects' poses). ``replay`` feeds them to a
``GeoEngine`` in their order of arrival, choosing the assessed poses as the component does
(``pose_slots.py``: one a slot and person, 30 Hz or ``cycles_hz`` shared among the persons), and
runs each cycle as the component's task does (``decide``, ``share``, the social relations). It
returns the thread CPU time of each cycle and every decision (each person's attention, its
events, the relations), so that a change meant to keep the decisions can be held against a run
that renders every view (``reuse_px=0``).
"""

from __future__ import annotations

import gzip
import time
from pathlib import Path

import msgspec
import numpy as np
from shared_attention.interfaces.messages import HeadPose, JointState, ObjectPose, ObjectPoses, Pose
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.pose_slots import HeadPoseSlots
from shared_attention.scene.scenario import load_knowledge

#: GEO's defaults (interfaces/components.py): the assess task's period, the cycles a second in all
ASSESS_PERIOD_S = 1.0 / 30.0
CYCLES_HZ = 60.0


def _message(cls, m: dict):
    m = {k: v for k, v in m.items() if k != "schema"}
    return msgspec.convert(m, cls)


def _objects(truth: dict, stamp_ns: int) -> ObjectPoses | None:
    objs = truth.get("objects")
    if not objs:
        return None
    out = []
    for o in objs:
        (p, q) = o["T_world_object"]
        out.append(
            ObjectPose(
                object_id=o["object_id"],
                name=o["name"],
                T_world_object=Pose(tuple(p), tuple(q)),
                last_seen_ns=stamp_ns,
                confidence=1.0,
            )
        )
    return ObjectPoses(stamp_ns=stamp_ns, objects=out)


def load_record(run_dir: Path) -> tuple[str, list[tuple[int, str, object]]]:
    """The scenario's name and the record's inputs ``(receive time ns, kind, message)`` in time order."""
    run_dir = Path(run_dir)
    scenario = msgspec.json.decode((run_dir / "launch.json").read_bytes()).get("scenario")
    rec = msgspec.msgpack.decode(gzip.open(run_dir / "scoring_record.msgpack.gz").read())
    events: list[tuple[int, str, object]] = []
    for t, m in rec["head_poses"]:
        events.append((t, "h", _message(HeadPose, m)))
    for t, m in rec["joints"]:
        events.append((t, "j", _message(JointState, m)))
    last = None
    for t, m in rec["truth"]:  # the objects when they moved (ViMan keeps a still object's fit)
        o = _objects(m, t)
        key = None if o is None else [(x.object_id, x.T_world_object) for x in o.objects]
        if o is not None and key != last:
            events.append((t, "o", o))
            last = key
    events.sort(key=lambda e: e[0])
    return scenario, events


def replay(run_dir: Path, reuse_px: float | None = None, engine: GeoEngine | None = None) -> dict:
    """Every cycle of the record through the engine; ``reuse_px``: the view reuse's tolerance
    (None: the engine's own, 0: a render every cycle)."""
    scenario, events = load_record(run_dir)
    k = load_knowledge(scenario)
    eng = engine or GeoEngine(k)
    if reuse_px is not None:
        eng.views.tolerance_px = reuse_px
    eng.warm_up()
    persons = tuple(p.name for p in k.persons)
    slot_s = max(ASSESS_PERIOD_S, len(persons) / CYCLES_HZ)
    slots = HeadPoseSlots(int(slot_s * 1e9), persons)
    cpu_s, decisions, relations = [], [], []
    for t, kind, m in events:
        if kind == "j":
            eng.on_joint_state(m)
            continue
        if kind == "o":
            eng.on_objects(m)
            continue
        slots.offer(m, t)
        if not slots.due():
            continue
        heads = slots.take()
        t0 = time.thread_time()
        for msg, recv in heads:
            eng.on_head_pose(msg, recv)
        due = [msg.person for msg, _ in sorted(heads, key=lambda mr: mr[1])]
        cycles = eng.decide(t, persons=due)
        social = eng.interactions(cycles, max(c.attention.stamp_ns for c in cycles)) if cycles else []
        for c in cycles:
            eng.share(c)
        cpu_s.append((time.thread_time() - t0, len(cycles)))
        for c in cycles:
            a = c.attention
            decisions.append(
                (a.stamp_ns, a.person, a.element_id, a.shared, tuple((ev.kind, ev.element_id) for ev in c.events))
            )
        relations += [(ev.stamp_ns, ev.relation, ev.kind, tuple(ev.persons), ev.target) for ev in social]
    person_cycles = sum(n for _, n in cpu_s)
    total = sum(s for s, _ in cpu_s)
    return {
        "scenario": scenario,
        "person_cycles": person_cycles,
        "cpu_ms_per_person_cycle": 1e3 * total / max(1, person_cycles),
        "median_cycle_ms": 1e3 * float(np.median([s for s, _ in cpu_s])) if cpu_s else 0.0,
        "reused": eng.views.reused,
        "rendered": eng.views.rendered,
        "decisions": decisions,
        "relations": relations,
    }


def main(argv: list[str] | None = None) -> int:
    from shared_attention.runtime.cli_args import CommandParser

    p = CommandParser(prog="shared-attention bench geo_replay", description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path, help="a launch's run directory (its scoring_record.msgpack.gz)")
    p.add_argument("--compare", action="store_true", help="also replay with a render every cycle and compare")
    args = p.parse_args(argv)
    record = args.run_dir / "scoring_record.msgpack.gz"
    if not record.is_file():
        p.error(f"{record}: no scoring record (a launch's run directory keeps one)")
    try:
        r = replay(args.run_dir)
    except (OSError, EOFError, msgspec.DecodeError, KeyError, ValueError) as e:
        p.error(f"{record}: not a readable scoring record ({type(e).__name__}: {e})")
    print(
        f"{r['scenario']}: {r['person_cycles']} person-cycles, {r['cpu_ms_per_person_cycle']:.2f} ms CPU each, "
        f"views reused {r['reused']}/{r['reused'] + r['rendered']}"
    )
    if args.compare:
        b = replay(args.run_dir, reuse_px=0.0)
        same = b["decisions"] == r["decisions"] and b["relations"] == r["relations"]
        diff = sum(x != y for x, y in zip(b["decisions"], r["decisions"], strict=False))
        n = len(b["decisions"])
        print(
            f"  a render every cycle: {b['cpu_ms_per_person_cycle']:.2f} ms CPU each; "
            f"decisions {'identical' if same else f'DIFFER ({diff} of {n})'}"
        )
        return 0 if same else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
