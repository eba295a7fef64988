"""ROS4HRI faces to declared persons: a codel with no I/O.

Each ``/humans/faces/tracked`` list comes with the faces it names, resolved in the world (the shell looks
``face_<id>`` and ``gaze_<id>`` up in its tf buffer). A face id is a track (hri_face_detect keeps an id while
it follows a face): once given to a person it stays that person's while it is listed. A new id goes to the
person whose predicted sellion (the last pose, else the seat's nominal head) is nearest, within a gate, by
the optimal assignment of scene/seat_match.py, never by its place in the list; a face near no one is unknown.

A face frame that moves more than ``max_jump_m`` since its previous sample (a detector swapping two faces,
a depth estimate gone wrong) is a counted reject with its reason and updates nobody. A person whose face is
not listed, or whose face frame is older than ``max_age_s`` at the list's stamp, or cannot be resolved, keeps
the last pose, stale, with that reason; present while seen within ``lost_after_s``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shared_attention.scene.rep155 import face_from_head, head_from_face
from shared_attention.scene.seat_match import GATE_M, assign

#: a face frame that moves farther than this between two samples is rejected (m; 15 m/s at 30 Hz)
MAX_JUMP_M = 0.5
#: a listed face whose frame is older than this at the list's stamp is stale (s)
MAX_AGE_S = 0.25
#: a person not seen for this long is lost (s)
LOST_AFTER_S = 0.5


@dataclass(frozen=True)
class Face:
    """One listed face: its frame's stamp, its face and gaze frames in the world (None where they could
    not be resolved), and why it cannot be used ("" when it can)."""

    face_id: str
    stamp_ns: int
    T_world_face: np.ndarray | None
    T_world_gaze: np.ndarray | None = None
    reason: str = ""


@dataclass(frozen=True)
class Reject:
    """A face sample refused: ``kind`` (``face_jump``) and the reason, for the component's counters."""

    kind: str
    detail: str


@dataclass
class Track:
    """A person: the face id that is theirs now, the last usable pose, and why it is stale when it is."""

    person: str
    p_head_eyes: np.ndarray
    T_nominal_face: np.ndarray
    face_id: str | None = None
    T_world_head: np.ndarray | None = None
    gaze_origin_m: np.ndarray | None = None
    gaze_dir: np.ndarray | None = None
    last_seen_ns: int = 0
    reason: str = "never seen"
    tracked: bool = False
    since_ns: int = 0

    def predicted_face_m(self) -> np.ndarray:
        return self.T_nominal_face[:3, 3] if self.gaze_origin_m is None else self.gaze_origin_m


@dataclass(frozen=True)
class PersonOutput:
    """What the shell publishes for one person after a list: the pose (the last usable one if stale)."""

    person: str
    face_id: str
    T_world_head: np.ndarray
    gaze_origin_m: np.ndarray
    gaze_dir: np.ndarray
    stale: bool
    age_s: float
    reason: str


@dataclass
class Update:
    """One list's result: the outputs, whether presence changed, the rejects, the unknown faces."""

    outputs: list[PersonOutput] = field(default_factory=list)
    changed: bool = False
    rejects: list[Reject] = field(default_factory=list)
    unknown_faces: int = 0


class FaceMatcher:
    """The declared persons' tracks, fed one ``/humans/faces/tracked`` list at a time (``update``)."""

    def __init__(
        self,
        persons: dict[str, tuple[np.ndarray, np.ndarray]],
        gate_m: float = GATE_M,
        max_jump_m: float = MAX_JUMP_M,
        max_age_s: float = MAX_AGE_S,
        lost_after_s: float = LOST_AFTER_S,
    ):
        """``persons``: name -> (T_world_head_nominal (4, 4), p_head_eyes (3,) m), the knowledge's seats."""
        self.tracks = {
            name: Track(name, np.asarray(eyes, float), face_from_head(np.asarray(T, float), eyes))
            for name, (T, eyes) in persons.items()
        }
        self.gate_m, self.max_jump_m = float(gate_m), float(max_jump_m)
        self.max_age_ns, self.lost_after_ns = int(max_age_s * 1e9), int(lost_after_s * 1e9)
        self._last: dict[str, tuple[np.ndarray, int]] = {}  # face id -> its last accepted sellion and stamp

    def update(self, stamp_ns: int, faces: list[Face]) -> Update:
        """Fold in one list at ``stamp_ns`` (its header stamp) with the faces it names."""
        out = Update()
        usable: dict[str, Face] = {}
        unusable: dict[str, str] = {}
        for f in faces:
            reason = f.reason or self._age_problem(stamp_ns, f) or self._jump_problem(f, out)
            if reason:
                unusable[f.face_id] = reason
            else:
                usable[f.face_id] = f
        listed = {f.face_id for f in faces}
        self._last = {k: v for k, v in self._last.items() if k in listed}
        got: dict[str, Face] = {}
        for t in self.tracks.values():  # a listed id stays its person's
            if t.face_id is None:
                continue
            if t.face_id not in listed:
                t.reason, t.face_id = f"lost: face_{t.face_id} no longer in the tracked list", None
            elif t.face_id in usable:
                got[t.person] = usable.pop(t.face_id)
            else:
                t.reason = unusable[t.face_id]
        free = [t for t in self.tracks.values() if t.face_id is None]
        new = list(usable.values())
        if free and new:
            pairs = assign(
                np.array([t.predicted_face_m() for t in free]),
                np.array([f.T_world_face[:3, 3] for f in new]),
                self.gate_m,
            )
            for o, p in pairs.items():
                free[p].face_id = new[o].face_id
                got[free[p].person] = new[o]
            out.unknown_faces = len(new) - len(pairs)
        else:
            out.unknown_faces = len(new)
        for t in self.tracks.values():
            f = got.get(t.person)
            if f is not None:
                t.T_world_head, t.gaze_origin_m, t.gaze_dir = head_from_face(
                    f.T_world_face, t.p_head_eyes, f.T_world_gaze
                )
                t.last_seen_ns, t.reason = int(f.stamp_ns), ""
                self._last[f.face_id] = (t.gaze_origin_m.copy(), int(f.stamp_ns))
            elif t.face_id is None and t.T_world_head is not None and not t.reason.startswith("lost"):
                t.reason = "lost: no listed face near the seat"
        for f in new:  # unknown faces too: their next sample is checked against this one
            if f.face_id not in self._last:
                self._last[f.face_id] = (f.T_world_face[:3, 3].copy(), int(f.stamp_ns))
        out.changed = self._presence(stamp_ns)
        out.outputs = self._outputs(stamp_ns, got)
        return out

    def idle(self, stamp_ns: int, reason: str) -> Update:
        """No list came: every pose goes stale with ``reason`` (the detector stopped, the link is down)."""
        for t in self.tracks.values():
            if t.T_world_head is not None:
                t.reason = reason
        out = Update(changed=self._presence(stamp_ns))
        out.outputs = self._outputs(stamp_ns, {})
        return out

    def _age_problem(self, stamp_ns: int, f: Face) -> str:
        age_ns = stamp_ns - f.stamp_ns
        if age_ns > self.max_age_ns:
            limit_s = self.max_age_ns / 1e9
            return f"stale: face_{f.face_id} on /tf is {age_ns / 1e9:.2f} s older than its list (limit {limit_s:g} s)"
        return ""

    def _jump_problem(self, f: Face, out: Update) -> str:
        last = self._last.get(f.face_id)
        if last is None or f.T_world_face is None:
            return ""
        jump_m = float(np.linalg.norm(f.T_world_face[:3, 3] - last[0]))
        if jump_m <= self.max_jump_m:
            return ""
        detail = (
            f"face_{f.face_id} jumped {jump_m:.2f} m in one frame "
            f"({(f.stamp_ns - last[1]) / 1e6:.0f} ms; limit {self.max_jump_m:g} m)"
        )
        out.rejects.append(Reject("face_jump", detail))
        return f"rejected: {detail}"

    def _presence(self, stamp_ns: int) -> bool:
        changed = False
        for t in self.tracks.values():
            recent = t.T_world_head is not None and stamp_ns - t.last_seen_ns <= self.lost_after_ns
            if recent != t.tracked:
                t.tracked, t.since_ns, changed = recent, int(stamp_ns), True
        return changed

    def _outputs(self, stamp_ns: int, got: dict[str, Face]) -> list[PersonOutput]:
        outs = []
        for t in self.tracks.values():
            if t.T_world_head is None:
                continue
            stale = t.person not in got
            outs.append(
                PersonOutput(
                    t.person,
                    t.face_id or "",
                    t.T_world_head,
                    t.gaze_origin_m,
                    t.gaze_dir,
                    stale,
                    max(0.0, (stamp_ns - t.last_seen_ns) / 1e9),
                    t.reason if stale else "",
                )
            )
        return outs
