"""What GEO shows in rerun: the person's rendered view with its id image, the visible and desired
masks of the candidates, Watch per element as time series, the attentional cone and object in the
3D world, the attention events in the text log. ``rec`` is a ``rerun.RecordingStream``."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import trimesh
from shared_attention.modules.geo.engine import GeoEngine, PersonCycle
from shared_attention.scene.transforms import transform_points


def cone_lines(half_rad: float, length_m: float = 1.2, n: int = 16) -> list[np.ndarray]:
    """Line strips drawing a cone in its own frame (apex at the origin, axis +z, a view's optical
    frame): n // 8 spaced generatrices and the rim circle."""
    r = length_m * np.tan(half_rad)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = np.column_stack([r * np.cos(a), r * np.sin(a), np.full(n, length_m)])
    apex = np.zeros(3)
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


#: The cone's pose and the attentional object's box go out every this many cycles (10 Hz of
#: GEO's 30), and at every attention event: they were a fifth of the assess thread's time at 30 Hz.
SCENE_EVERY = 3
#: An unchanged attentional object's box goes out again after this long (stamps), so that a
#: recording's segment opened alone shows it within a second.
BOX_EVERY_NS = 1_000_000_000


#: The cone's pose goes out again when its line of sight turned by more than this, or its apex
#: moved by more than ``CONE_STEP_M`` (its rim, 1.2 m away, moves by about a centimetre), and at
#: least every ``BOX_EVERY_NS``: a fixating person's head trembles by tenths of a degree a frame.
CONE_STEP_RAD = math.radians(0.5)
CONE_STEP_M = 0.005


def _cone_moved(T_last: np.ndarray | None, T: np.ndarray) -> bool:
    if T_last is None:
        return True
    c = (float(np.trace(T_last[:3, :3].T @ T[:3, :3])) - 1.0) / 2.0
    turned = math.acos(max(-1.0, min(1.0, c)))
    return turned > CONE_STEP_RAD or float(np.linalg.norm(T[:3, 3] - T_last[:3, 3])) > CONE_STEP_M


@dataclass
class LogMemo:
    """What went out last for one person, so that only changes go out again: each element's Watch,
    the cone's and the view's static drawings (their keys: what they were drawn from), the
    attentional object's box and its stamp. Statics are logged again in every segment of the
    recording (runtime/recording.py, ``StaticMemoStream``)."""

    watch: dict[str, float] = field(default_factory=dict)
    cone: tuple | None = None
    view: tuple | None = None
    box: tuple | None = None
    box_ns: int = 0
    box_key: tuple | None = None  # the attentional object's part poses that ``box_drawn`` was drawn from
    box_drawn: tuple | None = None  # (box, lo, hi)
    cone_T: np.ndarray | None = None  # the cone's pose last logged, and its stamp
    cone_ns: int = 0
    images: tuple | None = None  # (id image's id, candidates) last logged, the image itself, its stamp
    images_of: np.ndarray | None = None
    images_ns: int = 0


def log_person_cycle(
    rec,
    rr,
    c: PersonCycle,
    engine: GeoEngine,
    images: bool,
    memo: LogMemo | None = None,
    scene: bool = True,
    scalar: Callable[[str, float], None] | None = None,
) -> None:
    """One person's cycle: events, each element's Watch (``memo``: what went out last, updated
    here: only changes go out; ``scalar(path, value)`` plots a point, by default ``rec.log``); with
    ``scene`` (or an event) the cone's pose and the attentional object; with ``images`` the id
    image and the candidates' masks. The cone and the view's pinhole are drawn once (static) and
    again only when what they are drawn from changes; the cone's pose when it moved (``CONE_STEP_RAD``,
    ``CONE_STEP_M``), the images when the render or the candidates changed, and both at least every
    ``BOX_EVERY_NS`` of stamps (a recording's segment opened alone shows them within a second)."""
    if scalar is None:
        scalar = lambda path, value: rec.log(path, rr.Scalars([value]))  # noqa: E731
    memo = memo if memo is not None else LogMemo()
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
        last = memo.watch.get(e.name)
        if last is not None and abs(w - last) <= WATCH_LOG_STEP and not images:
            continue  # (every images cycle logs them all: a fresh viewer has every curve)
        memo.watch[e.name] = w
        scalar(f"{base}/watch/{e.name}", w)
    view = a.view
    if not (scene or images or c.events):
        return
    half = engine.config.cone_half_rad
    cone = f"world/geo/{c.person}/cone"
    if memo.cone != (half, tuple(colour)):
        rec.log(cone, rr.LineStrips3D(cone_lines(half), colors=[colour]), static=True)
        memo.cone = (half, tuple(colour))
    T = view.T_world_optical
    stamp = c.attention.stamp_ns
    if _cone_moved(memo.cone_T, T) or not 0 <= stamp - memo.cone_ns < BOX_EVERY_NS:
        rec.log(cone, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        memo.cone_T, memo.cone_ns = T, stamp
    _log_attentional_object(rec, rr, c, engine, memo, colour)
    if not images:
        return
    key = (view.K.tobytes(), view.width, view.height, half, tuple(colour))
    if memo.view != key:
        rec.log(
            f"{base}/human_view",
            rr.Pinhole(image_from_camera=view.K, width=view.width, height=view.height),
            static=True,
        )
        rec.log(f"{base}/human_view/cone", rr.LineStrips2D([cone_in_view(view.K, half)], colors=[colour]), static=True)
        memo.view = key
    ids = {x.element_id for x in c.result.candidates} if c.result else set()
    drawn = (id(a.ids), tuple(sorted(ids)))  # a reused view's render (view_reuse.py) is the same image
    if memo.images == drawn and memo.images_of is a.ids and 0 <= stamp - memo.images_ns < BOX_EVERY_NS:
        return
    memo.images, memo.images_of, memo.images_ns = drawn, a.ids, stamp
    rec.log(f"{base}/human_view/ids", rr.SegmentationImage(a.ids))
    for e in a.elements:
        got = a.desired(e) if e.element_id in ids else None
        if got is None:
            continue
        (r0, r1, c0, c1), mask = got
        img = np.zeros((view.height, view.width), dtype=np.uint8)
        img[r0:r1, c0:c1][mask] = 1  # desired, hidden
        img[a.ids == e.element_id] = 2  # visible
        rec.log(f"{base}/masks/{e.name}", rr.SegmentationImage(img))


def _log_attentional_object(rec, rr, c: PersonCycle, engine: GeoEngine, memo: LogMemo, colour: list[int]) -> None:
    """The attentional object's box (its parts' world bounds), or a clear: when it changed, and at
    least every ``BOX_EVERY_NS``."""
    path = f"world/geo/{c.person}/attentional_object"
    stamp = c.attention.stamp_ns
    if c.head_target is not None and c.head_target.valid:
        eid = c.head_target.element_id
        poses = engine.world.part_poses(eid)
        key = (eid, tuple(T.tobytes() for _, T in poses))  # the box again only when a part moved
        if memo.box_key != key:
            pts = [transform_points(T, trimesh.bounds.corners(p.mesh.bounds)) for p, T in poses]
            lo, hi = np.min([x.min(axis=0) for x in pts], axis=0), np.max([x.max(axis=0) for x in pts], axis=0)
            memo.box_key = key
            memo.box_drawn = ((c.head_target.name, tuple(np.round(lo, 3)), tuple(np.round(hi, 3))), lo, hi)
        box, lo, hi = memo.box_drawn
    else:
        box = None
    if box == memo.box and 0 <= stamp - memo.box_ns < BOX_EVERY_NS:
        return
    memo.box, memo.box_ns = box, stamp
    if box is None:
        rec.log(path, rr.Clear(recursive=False))
        return
    rec.log(
        path,
        rr.Boxes3D(
            centers=[(lo + hi) / 2],
            half_sizes=[(hi - lo) / 2 + 0.01],
            colors=[colour],
            labels=[f"{c.person}: {c.head_target.name}"],
        ),
    )
