"""What GEO shows in rerun: the person's rendered view with its id image, the visible and desired
masks of the candidates, Watch per element as time series, the attentional cone and object in the
3D world, the attention events in the text log. ``rec`` is a ``rerun.RecordingStream``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

from modules.geo.engine import GeoEngine, PersonCycle
from scene.transforms import transform_points


def cone_lines(
    apex: np.ndarray, axis: np.ndarray, half_rad: float, length_m: float = 1.2, n: int = 16
) -> list[np.ndarray]:
    """Line strips drawing a cone: n generatrices and the rim circle."""
    axis = axis / np.linalg.norm(axis)
    u = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(u) < 1e-6:
        u = np.cross(axis, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    r = length_m * np.tan(half_rad)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = apex + length_m * axis + r * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    return [np.array([apex, p]) for p in rim[:: max(1, n // 8)]] + [np.vstack([rim, rim[:1]])]


#: One colour per person, in the knowledge's order (then round again): view, cone, target, lines.
PERSON_COLOURS = ((255, 200, 0), (0, 190, 255), (120, 230, 60), (255, 90, 160), (180, 120, 255))


def person_colour(engine: GeoEngine, person: str) -> list[int]:
    names = [p.name for p in engine.knowledge.persons]
    k = names.index(person) if person in names else 0
    return list(PERSON_COLOURS[k % len(PERSON_COLOURS)])


def log_joint_attention(rec, rr, engine: GeoEngine) -> None:
    """Each active joint attention as lines from every attending person's eyes to the shared object."""
    strips, colours, labels = [], [], []
    by_name = {e.name: e.element_id for e in engine.world.elements.values() if e.kind == "object"}
    for r in engine.social.active:
        if r.relation != "joint_attention" or r.target not in by_name:
            continue
        try:
            p_obj = engine.world.cog_world(by_name[r.target])
        except ValueError:
            continue
        for person in r.persons:
            if person not in engine.world.heads:
                continue
            eyes = engine.world.T_world_eyes_axis(person)[:3, 3]
            strips.append(np.array([eyes, p_obj]))
            colours.append(person_colour(engine, person))
            labels.append(f"{person} -> {r.target}")
    if strips:
        rec.log("world/geo/joint_attention", rr.LineStrips3D(strips, colors=colours, labels=labels))
    else:
        rec.log("world/geo/joint_attention", rr.Clear(recursive=False))


def cone_in_view(K: np.ndarray, half_rad: float, n: int = 48) -> np.ndarray:
    """The attentional cone's rim in the person's view (the view looks along the cone's axis):
    pixel coordinates (n + 1, 2) of the rays at ``half_rad`` from the optical axis, closed."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    t = np.tan(half_rad)
    return np.column_stack([K[0, 2] + K[0, 0] * t * np.cos(a), K[1, 2] + K[1, 1] * t * np.sin(a)])


#: A Watch is logged again when it changed by more than this (a plot of steps: the same curve,
#: a tenth of the log calls of a person who holds still; every element's log call cost ~70 us).
WATCH_LOG_STEP = 0.005


#: The cone and the attentional object's box go out every this many cycles (10 Hz of GEO's 30), and
#: at every attention event: they were a fifth of the assess thread's time at 30 Hz.
SCENE_EVERY = 3


def log_person_cycle(
    rec,
    rr,
    c: PersonCycle,
    engine: GeoEngine,
    images: bool,
    logged: dict[str, float] | None = None,
    scene: bool = True,
    scalar: Callable[[str, float], None] | None = None,
) -> None:
    """One person's cycle: events, each element's Watch (``logged``: the last values logged, name ->
    Watch, updated here: only changes go out; ``scalar(path, value)`` plots a point, by default
    ``rec.log``); with ``scene`` (or an event) the cone and the attentional object; with ``images``
    the id image and the candidates' masks."""
    if scalar is None:
        scalar = lambda path, value: rec.log(path, rr.Scalars([value]))  # noqa: E731
    base = f"geo/{c.person}"
    colour = person_colour(engine, c.person)
    for ev in c.events:
        rec.log(
            "events",
            rr.TextLog(f"{c.person}: attention {ev.kind} {ev.name} (id {ev.element_id})", level="INFO"),
        )
    if c.assessment is None:
        return
    a = c.assessment
    for e in a.elements:
        if e.fixed:
            continue
        w = float(e.watch)
        if logged is not None:
            last = logged.get(e.name)
            if last is not None and abs(w - last) <= WATCH_LOG_STEP and not images:
                continue  # (every images cycle logs them all: a fresh viewer has every curve)
            logged[e.name] = w
        scalar(f"{base}/watch/{e.name}", w)
    view = a.view
    if not (scene or images or c.events):
        return
    rec.log(
        f"world/geo/{c.person}/cone",
        rr.LineStrips3D(
            cone_lines(view.origin_world, view.axis_world, engine.config.cone_half_rad),
            colors=[colour],
        ),
    )
    if c.head_target is not None and c.head_target.valid:
        eid = c.head_target.element_id
        pts = [transform_points(T, trimesh.bounds.corners(p.mesh.bounds)) for p, T in engine.world.part_poses(eid)]
        lo, hi = np.min([x.min(axis=0) for x in pts], axis=0), np.max([x.max(axis=0) for x in pts], axis=0)
        rec.log(
            f"world/geo/{c.person}/attentional_object",
            rr.Boxes3D(
                centers=[(lo + hi) / 2],
                half_sizes=[(hi - lo) / 2 + 0.01],
                colors=[colour],
                labels=[f"{c.person}: {c.head_target.name}"],
            ),
        )
    else:
        rec.log(f"world/geo/{c.person}/attentional_object", rr.Clear(recursive=False))
    if not images:
        return
    rec.log(f"{base}/human_view", rr.Pinhole(image_from_camera=view.K, width=view.width, height=view.height))
    rec.log(f"{base}/human_view/ids", rr.SegmentationImage(a.ids))
    rec.log(
        f"{base}/human_view/cone",
        rr.LineStrips2D([cone_in_view(view.K, engine.config.cone_half_rad)], colors=[colour]),
    )
    ids = {x.element_id for x in c.result.candidates} if c.result else set()
    for e in a.elements:
        got = a.desired(e) if e.element_id in ids else None
        if got is None:
            continue
        (r0, r1, c0, c1), mask = got
        img = np.zeros((view.height, view.width), dtype=np.uint8)
        img[r0:r1, c0:c1][mask] = 1  # desired, hidden
        img[a.ids == e.element_id] = 2  # visible
        rec.log(f"{base}/masks/{e.name}", rr.SegmentationImage(img))
