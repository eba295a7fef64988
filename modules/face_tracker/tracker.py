"""Faces to declared persons: each face observed in the world is given to the person whose predicted
head (the last track, else the seat's nominal head) is nearest, within a gate, by an optimal
assignment (never by order in the image); a face near no one is unknown. A person without a face
this frame keeps the last pose, stale, with the reason; present while seen within ``lost_after_s``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shared_attention.scene.seat_match import GATE_M, assign  # noqa: F401 (assign: this module's API too)

#: two cameras' heads within this are one face (m)
SAME_FACE_M = 0.15
#: a face turned further than this from its camera is read less well (the mesh reads yaw short of
#: the truth beyond it: bench face_tracker): another camera is looked in, and the more frontal kept
FRONTAL_DEG = 30.0
#: a person not seen for this long is lost (s)
LOST_AFTER_S = 0.5


@dataclass(frozen=True)
class Observation:
    """One face's head pose in the world, its 1-sigma errors, how it was made, and why it is not to
    be trusted ("" when it is: the face was too small or turned away, say)."""

    T_world_head: np.ndarray
    err_deg: float
    err_m: float
    method: str
    camera: str
    reason: str = ""
    yaw_deg: float = 0.0  # the face's yaw from facing its camera, as estimated


@dataclass
class Track:
    """A person's head: the last usable pose and its stamp, and why it is stale when it is."""

    person: str
    T_nominal: np.ndarray
    T_world_head: np.ndarray | None = None
    last_seen_ns: int = 0
    err_deg: float = 0.0
    err_m: float = 0.0
    method: str = ""
    reason: str = "never seen"
    tracked: bool = False
    since_ns: int = 0
    seen: bool = False  # a usable pose was ever had

    def predicted(self) -> np.ndarray:
        return self.T_nominal if self.T_world_head is None else self.T_world_head


@dataclass(frozen=True)
class PersonOutput:
    """What the shell publishes for one person this frame."""

    person: str
    T_world_head: np.ndarray
    err_deg: float
    err_m: float
    method: str
    stale: bool
    age_s: float
    reason: str


def merge_views(observations: list[Observation], same_m: float = SAME_FACE_M) -> list[Observation]:
    """One observation per face: observations from different cameras whose heads lie within
    ``same_m`` are one face, and the most trusted is kept (a usable one before a stale one, then
    one within FRONTAL_DEG of facing its camera, then the most frontal, then the smallest orientation
    error), so that a face seen by two
    cameras is not also an unknown one."""
    kept: list[Observation] = []

    def trust(o: Observation) -> tuple:
        return bool(o.reason), abs(o.yaw_deg) > FRONTAL_DEG, abs(o.yaw_deg), o.err_deg

    for o in sorted(observations, key=trust):
        p = o.T_world_head[:3, 3]
        if not any(k.camera != o.camera and np.linalg.norm(k.T_world_head[:3, 3] - p) <= same_m for k in kept):
            kept.append(o)
    return kept


class FaceTracker:
    """The declared persons' tracks: ``update`` folds one frame's observations in."""

    def __init__(self, nominal: dict[str, np.ndarray], gate_m: float = GATE_M, lost_after_s: float = LOST_AFTER_S):
        self.tracks = {name: Track(name, np.asarray(T, float)) for name, T in nominal.items()}
        self.gate_m = gate_m
        self.lost_after_ns = int(lost_after_s * 1e9)
        self.unknown_faces = 0

    def covered(self, observations: list[Observation]) -> set[str]:
        """The persons a usable observation within FRONTAL_DEG of facing its camera would be given
        to (as ``update`` assigns them): the others are looked for in more cameras."""
        names = list(self.tracks)
        usable = [o for o in observations if not o.reason and abs(o.yaw_deg) <= FRONTAL_DEG]
        pred = np.array([self.tracks[n].predicted()[:3, 3] for n in names]).reshape(-1, 3)
        obs = np.array([o.T_world_head[:3, 3] for o in usable]).reshape(-1, 3)
        return {names[p] for p in assign(pred, obs, self.gate_m).values()}

    def update(self, stamp_ns: int, observations: list[Observation]) -> tuple[list[PersonOutput], bool]:
        """One frame: the outputs of every person seen now or seen before, and whether presence changed."""
        names = list(self.tracks)
        pred = np.array([self.tracks[n].predicted()[:3, 3] for n in names]).reshape(-1, 3)
        obs = np.array([o.T_world_head[:3, 3] for o in observations]).reshape(-1, 3)
        pairs = assign(pred, obs, self.gate_m)
        self.unknown_faces = len(observations) - len(pairs)
        got = {names[p]: observations[o] for o, p in pairs.items()}
        outs, changed = [], False
        for name in names:
            t = self.tracks[name]
            o = got.get(name)
            if o is not None and not o.reason:
                t.T_world_head, t.last_seen_ns, t.err_deg, t.err_m, t.method = (
                    o.T_world_head,
                    int(stamp_ns),
                    o.err_deg,
                    o.err_m,
                    o.method,
                )
                t.reason, t.seen = "", True
            elif o is not None:
                t.reason = o.reason
            elif t.seen:
                t.reason = "lost: no face in view"
            recent = t.seen and stamp_ns - t.last_seen_ns <= self.lost_after_ns
            if recent != t.tracked:
                t.tracked, t.since_ns, changed = recent, int(stamp_ns), True
            if t.T_world_head is None:
                continue
            stale = t.last_seen_ns != stamp_ns
            outs.append(
                PersonOutput(
                    name,
                    t.T_world_head,
                    t.err_deg,
                    t.err_m,
                    t.method,
                    stale,
                    (stamp_ns - t.last_seen_ns) / 1e9,
                    t.reason if stale else "",
                )
            )
        return outs, changed
