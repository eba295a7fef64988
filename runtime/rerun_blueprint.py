"""What makes a session's rerun viewer open ready: the default layout (blueprint), the world's
up axis, segmentation labels, and nanosecond-exact stamps on the ``time`` timeline.

The blueprint is built from the scenario's knowledge (the persons' names) and shipped once per
session by the launcher (``write_blueprint_rrd``); ``ViewCoordinates`` goes with every process's
stream (``log_world_conventions``). Entity paths are those of docs/ARCHITECTURE.md.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

TIMELINE = "time"

#: colours of the element kinds in segmentation images (RGB)
KIND_COLOURS: dict[str, tuple[int, int, int]] = {
    "object": (230, 160, 30),
    "obstacle": (120, 100, 80),
    "person": (60, 140, 230),
    "robot": (150, 150, 150),
}
#: the desired-vs-visible mask of one candidate (modules/geo/rerun_log.py): 1 hidden, 2 visible
MASK_CLASSES: tuple[tuple[int, str, tuple[int, int, int]], ...] = (
    (0, "background", (0, 0, 0)),
    (1, "hidden", (200, 60, 60)),
    (2, "visible", (60, 200, 60)),
)


#: the state of a lane while nothing is attended
NO_ATTENTION = "none"
#: the two lanes of a person's "attention vs truth" timeline: the simulator's truth, GEO's attention
ATTENTION_SOURCES = ("truth", "geo")


def set_time_ns(stream: rr.RecordingStream, stamp_ns: int) -> None:
    """Put ``stamp_ns`` on the ``time`` timeline exactly (a float of seconds loses ~240 ns today)."""
    stream.set_time(TIMELINE, timestamp=np.datetime64(int(stamp_ns), "ns"))


def log_world_conventions(stream: rr.RecordingStream) -> None:
    """The world frame is right-handed, Z up (docs/ARCHITECTURE.md)."""
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)


def element_colour(element_id: int, kind: str) -> tuple[int, int, int]:
    """A distinct colour per element, in the hue family of its kind."""
    base = np.array(KIND_COLOURS.get(kind, (200, 200, 200)), dtype=float)
    shade = 0.65 + 0.35 * (((element_id * 37) % 11) / 10.0)
    return tuple(int(c) for c in np.clip(base * shade, 0, 255))


def element_annotations(elements: Iterable[tuple[int, str, str]]) -> rr.AnnotationContext:
    """An ``AnnotationContext`` naming every element id ``(element_id, name, kind)`` of an id image;
    id 0 is the background."""
    classes = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0))]
    classes += [
        rr.AnnotationInfo(id=int(i), label=f"{name} ({kind})", color=element_colour(int(i), kind))
        for i, name, kind in elements
    ]
    return rr.AnnotationContext(classes)


def mask_annotations() -> rr.AnnotationContext:
    return rr.AnnotationContext([rr.AnnotationInfo(id=i, label=n, color=c) for i, n, c in MASK_CLASSES])


def attention_path(person: str, source: str) -> str:
    """The entity of one lane of ``person``'s attention timeline (``source``: truth or geo)."""
    if source not in ATTENTION_SOURCES:
        raise ValueError(f"attention source must be one of {ATTENTION_SOURCES}, got {source!r}")
    return f"attention/{person}/{source}"


def state_colour(name: str) -> tuple[int, int, int]:
    """One colour per element name, the same in every process (a CRC of the name, not Python's
    per-process ``hash``): the truth's lane and GEO's agree where their colours do."""
    if name == NO_ATTENTION:
        return (90, 90, 90)
    h = zlib.crc32(name.encode())
    hue = (h % 360) / 360.0
    rgb = np.clip(np.abs(((hue * 6.0 + np.array([0.0, 4.0, 2.0])) % 6.0) - 3.0) - 1.0, 0.0, 1.0)
    return tuple(int(40 + 190 * c) for c in rgb)


def attention_states(names: Iterable[str]) -> rr.StateConfiguration:
    """The labels and colours of a lane's states: every element name that may be attended, and none."""
    values = [NO_ATTENTION, *sorted({str(n) for n in names} - {NO_ATTENTION})]
    colours = [0xFF | (r << 24) | (g << 16) | (b << 8) for r, g, b in map(state_colour, values)]
    return rr.StateConfiguration(values=values, labels=values, colors=colours)


class AttentionLanes:
    """Each (person, source)'s last state: a ``StateChange`` goes out when the attended name changes,
    so the timeline is one coloured span per attended element, named, not an id on a y axis."""

    def __init__(self) -> None:
        self.last: dict[tuple[str, str], str] = {}

    def log(self, stream: rr.RecordingStream, person: str, source: str, name: str | None) -> bool:
        """Log ``name`` (None: nothing attended) at the stream's current time if it changed."""
        state = name or NO_ATTENTION
        if self.last.get((person, source)) == state:
            return False
        self.last[(person, source)] = state
        stream.log(attention_path(person, source), rr.StateChange(state=state))
        return True


def session_blueprint(persons: Sequence[str]) -> rrb.Blueprint:
    """The default layout: the 3D world, the robot's left camera with its tags, each person's view
    with the attentional cone, the Watch series, and attention against the truth as a state timeline
    (one lane for the truth, one for GEO, each span named by the attended element)."""
    person_views = [
        rrb.Spatial2DView(origin=f"geo/{p}/human_view", name=f"{p}'s view + attentional cone") for p in persons
    ]
    series = [rrb.TimeSeriesView(origin=f"geo/{p}/watch", name=f"{p}: Watch") for p in persons]
    series += [rrb.StateTimelineView(origin=f"attention/{p}", name=f"{p}: attention vs truth") for p in persons]
    top = rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name="world (Z up)"),
        rrb.Vertical(rrb.Spatial2DView(origin="viman/left", name="robot left camera + tags"), *person_views),
        column_shares=[3, 2],
    )
    bottom = rrb.Horizontal(*series, rrb.TextLogView(origin="events", name="attention events"))
    return rrb.Blueprint(rrb.Vertical(top, bottom, row_shares=[3, 2]), collapse_panels=False)


def write_blueprint_rrd(
    path: Path, application_id: str, recording_id: str, persons: Sequence[str], viewer_url: str | None = None
) -> Path:
    """A one-off ``.rrd`` carrying the session's blueprint and world conventions, merged with the
    processes' files at the end of a launch; also sent to a live viewer at ``viewer_url``."""
    stream = rr.RecordingStream(application_id, recording_id=recording_id)
    stream.save(str(path), default_blueprint=session_blueprint(persons))
    log_world_conventions(stream)
    stream.flush()
    stream.disconnect()
    if viewer_url:
        live = rr.RecordingStream(application_id, recording_id=recording_id)
        live.set_sinks(rr.GrpcSink(viewer_url), default_blueprint=session_blueprint(persons))
        log_world_conventions(live)
        live.flush(timeout_sec=5.0)
    return path
