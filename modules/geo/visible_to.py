"""Is an object visible to a person from where they are, why not, and where would it be?

``visible_to`` asks whether the person could see the object from where they are: it must lie in
their field of view (within half of it from their current line of sight), and in the view from
their eyes turned to it (the mental rotation renderer, the object's desired mask kept) Watch must
reach mu. Otherwise the reason, checked in this order: ``outside_field_of_view``, ``too_small``
(fewer desired pixels than ``MIN_PIXELS``: too far or too thin to be seen), ``hidden_by:
<element>`` (the element covering most of its hidden pixels).

``suggest_placement`` is perspective placement (the paper's references 19, 20): positions on the
table top on rings around the object, nearest first, within ``reach_m`` of the robot's neck axis;
the object is moved there in the world model, the person's view rendered, and the first where
they would see it (Watch >= mu, in the cone) is the suggestion, within a wall-time budget.

Both work on a ``Snapshot`` (``snapshot``): a copy of the world model and of the attention
settings with a renderer scene of its own, so that GEO runs them off its assessment thread without
its lock; moving the object for a candidate changes only the copy.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from shared_attention.modules.geo.perspective import angle_to_axis, assess
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import GeoInputError
from shared_attention.scene.transforms import look_rotation, make_T

#: Fewer desired pixels than this (at GEO's person view size) is too small to be seen.
MIN_PIXELS = 12
#: Rings of the placement search (m from the object) and positions per ring.
RING_STEP_M = 0.05
RINGS = 10
PER_RING = 12
#: Keep a suggested spot this far inside the table's edge (m).
EDGE_MARGIN_M = 0.05


@dataclass
class Snapshot:
    """What ``visible_to`` reads of a GEO engine (the attributes of the same names), frozen."""

    world: object  # WorldModel
    mr: object  # MentalRotation: not the engine's (its scene's poses are the assessment's)
    knowledge: object
    config: object  # AttentionConfig
    width: int
    height: int
    method: str


def snapshot(engine, mr) -> Snapshot:
    """The engine's state now, with renderer ``mr`` (call it under the lock the engine's inputs take)."""
    return Snapshot(
        engine.world.snapshot(),
        mr,
        engine.knowledge,
        dataclasses.replace(engine.config),
        engine.width,
        engine.height,
        engine.method,
    )


@dataclass
class Seen:
    visible: bool
    watch: float
    in_cone: bool
    angle_deg: float
    pr_desired: int
    reason: str  # "" when visible
    hidden_by: str = ""


def _person_view(engine, person: str, p_look_world=None):
    """The person's view now, or turned (about the head) so that the eyes look at ``p_look_world``."""
    w = engine.world
    if person not in w.person_ids:
        raise GeoInputError(f"unknown person {person!r} (known: {', '.join(w.person_ids)})")
    if person not in w.heads:
        raise GeoInputError(f"no head pose of {person!r} yet")
    model = engine.knowledge.person(person)
    T = w.heads[person].T_world_head
    eyes = w.p_head_eyes(person)
    if p_look_world is not None:
        p_eyes = T[:3, :3] @ eyes + T[:3, 3]
        T = make_T(look_rotation(np.asarray(p_look_world, dtype=float) - p_eyes), T[:3, 3])
    return eye_view(person, T, eyes, model.fov_deg, engine.width, engine.height), w.person_ids[person]


def _in_field_of_view(engine, person: str, p_world) -> tuple[bool, float]:
    view, _ = _person_view(engine, person)
    angle = angle_to_axis(view, p_world)
    return angle <= np.radians(engine.knowledge.person(person).fov_deg) / 2.0, float(np.degrees(angle))


def _object_id(engine, obj: str) -> int:
    try:
        e = engine.world.element("object", obj)
    except KeyError:
        names = sorted(e.name for e in engine.world.elements.values() if e.kind == "object")
        raise GeoInputError(f"unknown object {obj!r} (known: {', '.join(names)})") from None
    if e.element_id not in engine.world.objects:
        raise GeoInputError(f"{obj!r} has not been seen yet")
    return e.element_id


def seen_by(engine, person: str, obj: str) -> Seen:
    eid = _object_id(engine, obj)
    p_obj = engine.world.cog_world(eid)
    in_fov, angle_deg = _in_field_of_view(engine, person, p_obj)
    if not in_fov:
        return Seen(False, 0.0, False, angle_deg, 0, "outside_field_of_view")
    view, viewer = _person_view(engine, person, p_obj)
    a = assess(engine.world, engine.mr, view, viewer, engine.method, masks=True)
    cfg = engine.config
    e = a.get(eid)
    if e is None or e.pr_desired == 0:
        return Seen(False, 0.0, False, angle_deg, 0, "outside_field_of_view")
    in_cone = bool(e.angle_rad <= cfg.cone_half_rad)
    s = Seen(bool(e.watch >= cfg.mu and in_cone), float(e.watch), in_cone, angle_deg, int(e.pr_desired), "")
    if s.visible:
        return s
    if e.pr_desired < MIN_PIXELS:
        s.reason = "too_small"
    else:
        s.hidden_by = _occluder(engine, a, e)
        s.reason = f"hidden_by: {s.hidden_by}"
    return s


def _occluder(engine, a, e) -> str:
    """The element drawn over most of the object's desired pixels (the id image, mask's rectangle)."""
    got = a.desired(e)
    if got is None:
        return "?"
    (r0, r1, c0, c1), m = got
    ids = a.ids[r0:r1, c0:c1] if m.shape != a.ids.shape else a.ids
    over = ids[m & (ids != e.element_id)]
    over = over[over > 0]
    if over.size == 0:
        return "?"
    counts = np.bincount(over)
    el = engine.world.elements.get(int(counts.argmax()))
    return el.name if el is not None else "?"


def _table(engine, p_object: np.ndarray):
    """The obstacle top under the object: (z_top, x range, y range), from its parts' world bounds."""
    best = None
    for el in engine.world.elements.values():
        if el.kind != "obstacle":
            continue
        poses = engine.world.part_poses(el.element_id)
        pts = np.vstack([(T[:3, :3] @ p.mesh.vertices.T).T + T[:3, 3] for p, T in poses])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        if lo[0] <= p_object[0] <= hi[0] and lo[1] <= p_object[1] <= hi[1] and hi[2] <= p_object[2] + 0.05:
            if best is None or hi[2] > best[0]:
                best = (float(hi[2]), (lo[0], hi[0]), (lo[1], hi[1]), el.name)
    return best


def suggest_placement(
    engine,
    person: str,
    obj: str,
    reach_m: float,
    budget_s: float = 2.0,
    pause: Callable[[], None] = lambda: None,
) -> dict | None:
    """The nearest table-top spot within the robot's reach where the person would see the object.

    ``engine`` is a ``Snapshot`` (or an engine nothing else uses meanwhile): each candidate moves
    the object in its world model, assesses and puts it back. ``pause()`` runs between candidates
    (a yield of the processor); past ``budget_s`` of wall time the search stops, without a spot."""
    eid = _object_id(engine, obj)
    w = engine.world
    st = w.objects[eid]
    T0 = st.T_world_object.copy()
    table = _table(engine, T0[:3, 3])
    if table is None:
        return None
    z_top, (x0, x1), (y0, y1), table_name = table
    lift = T0[2, 3] - z_top  # the object's frame above the table top stays so
    robot = engine.knowledge.robot
    p_base = robot.T_world_head(0.0, 0.0)[:3, 3]
    cfg = engine.config
    tried = 0
    t0 = time.monotonic()
    for ring in range(1, RINGS + 1):
        r = ring * RING_STEP_M
        for k in range(PER_RING):
            ang = 2 * np.pi * k / PER_RING
            p = T0[:3, 3] + r * np.array([np.cos(ang), np.sin(ang), 0.0])
            p[2] = z_top + lift
            m = EDGE_MARGIN_M
            if not (x0 + m <= p[0] <= x1 - m and y0 + m <= p[1] <= y1 - m):
                continue
            if float(np.linalg.norm((p - p_base)[:2])) > reach_m:
                continue
            if not _in_field_of_view(engine, person, p)[0]:
                continue
            if time.monotonic() - t0 > budget_s:
                return {
                    "p_world": None,
                    "tried": tried,
                    "on": table_name,
                    "why": f"no spot found within the search's budget of {budget_s:g} s ({tried} tried)",
                }
            pause()
            view, viewer = _person_view(engine, person, p)
            T = T0.copy()
            T[:3, 3] = p
            w.objects[eid] = type(st)(T, st.last_seen_ns, st.confidence)
            try:
                a = assess(w, engine.mr, view, viewer, engine.method)
            finally:
                w.objects[eid] = st
            tried += 1
            e = a.get(eid)
            if e is not None and e.watch >= cfg.mu and e.angle_rad <= cfg.cone_half_rad:
                return {
                    "p_world": [float(x) for x in p],
                    "distance_m": float(r),
                    "watch": float(e.watch),
                    "on": table_name,
                    "tried": tried,
                    "search_s": time.monotonic() - t0,
                }
    return {
        "p_world": None,
        "tried": tried,
        "on": table_name,
        "why": f"no spot within {reach_m:g} m of the robot and {RINGS * RING_STEP_M:g} m of the object",
    }


def visible_to(
    engine,
    person: str,
    obj: str,
    reach_m: float = 0.8,
    suggest: bool = True,
    budget_s: float = 2.0,
    pause: Callable[[], None] = lambda: None,
) -> dict:
    """The answer of GEO's ``visible_to`` service, from a ``Snapshot`` (see ``suggest_placement``)."""
    s = seen_by(engine, person, obj)
    eid = _object_id(engine, obj)
    p = engine.world.cog_world(eid)
    out = {
        "person": person,
        "object": obj,
        "visible": s.visible,
        "watch": s.watch,
        "mu": engine.config.mu,
        "in_cone": s.in_cone,
        "angle_deg": s.angle_deg,
        "pr_desired": s.pr_desired,
        "reason": s.reason,
        "hidden_by": s.hidden_by,
        "p_object": [float(x) for x in p],
        "suggestion": None,
    }
    if not s.visible and suggest:
        out["suggestion"] = suggest_placement(engine, person, obj, reach_m, budget_s, pause)
    return out
