"""GEO's world model: the static environment from the scenario's knowledge, the persons' heads
(and, where the knowledge gives wrist markers, their hands) from the mocap client, the robot's
neck from its joint state, the dynamic objects from ViMan only.

An object enters the model when ViMan first reports it, is updated on every report and is kept
(at its last pose) when unseen. Every input is validated here and refused with a
``GeoInputError`` that says what and where; the model is unchanged by a refused input.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from shared_attention.modules.geo.elements import Element, ElementPart, build_elements
from shared_attention.scene.person import Posture
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import checked_transform, make_T, transform_points

SCENE_MARGIN_M = 3.0  # how far outside the static scene's bounds a pose may be before it is refused
MAX_REACH_M = 1.0  # a wrist marker farther than this from its shoulder is not that person's


class GeoInputError(ValueError):
    """An input that GEO refuses (NaN, far outside the scene, unknown name or id)."""


@dataclass
class HeadState:
    """A person's head pose and where its eyes are in the head frame (from the mocap client's
    ``gaze_origin_m``, else the knowledge's person model)."""

    T_world_head: np.ndarray
    stamp_ns: int
    stale: bool = False
    p_head_eyes: np.ndarray | None = None


@dataclass
class ObjectState:
    T_world_object: np.ndarray
    last_seen_ns: int
    confidence: float


def checked_T(T: np.ndarray, what: str, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    try:
        T = checked_transform(T, what)
    except ValueError as e:
        raise GeoInputError(str(e)) from None
    p = T[:3, 3]
    if np.any(p < lo) or np.any(p > hi):
        raise GeoInputError(
            f"{what}: position {np.round(p, 3).tolist()} m is far outside the scene "
            f"({np.round(lo, 1).tolist()} .. {np.round(hi, 1).tolist()} m)"
        )
    return T


class WorldModel:
    """The state of every element; ``part_poses`` gives what to draw and where."""

    def __init__(self, knowledge: Knowledge, elements: list[Element] | None = None):
        self.knowledge = knowledge
        self.elements = {e.element_id: e for e in (elements or build_elements(knowledge))}
        self.by_name = {(e.kind, e.name): e for e in self.elements.values()}
        self.person_ids = {p.name: self.by_name[("person", p.name)].element_id for p in knowledge.persons}
        self.heads: dict[str, HeadState] = {}
        self.objects: dict[int, ObjectState] = {}
        self.neck_rad = (0.0, 0.0)
        self.neck_stamp_ns = 0
        self.postures: dict[str, Posture] = {p.name: p.posture for p in knowledge.persons}
        self._limb_cache: dict[str, tuple[bytes, dict[str, np.ndarray]]] = {}
        self._robot_head: tuple[tuple[float, float], np.ndarray] | None = None  # (neck_rad, T_world_head)
        self._cogs: dict[int, tuple[object, np.ndarray]] = {}  # element -> (the state it is of, centre)
        static = [
            p.mesh.bounds + p.T_world_part[:3, 3] for e in self.elements.values() for p in e.parts if not p.moving
        ]
        b = np.array(static)
        self.bounds_m = (b[:, 0].min(axis=0) - SCENE_MARGIN_M, b[:, 1].max(axis=0) + SCENE_MARGIN_M)

    # --- inputs -------------------------------------------------------------------------------

    def set_head(
        self,
        person: str,
        T_world_head: np.ndarray,
        stamp_ns: int,
        stale: bool = False,
        p_world_eyes: np.ndarray | None = None,
    ) -> None:
        """The head pose; ``p_world_eyes`` (the mocap client's gaze origin) places the eyes, which
        otherwise sit where the knowledge's person model puts them."""
        if person not in self.person_ids:
            raise GeoInputError(f"head pose: unknown person {person!r} (known: {', '.join(self.person_ids)})")
        T = checked_T(T_world_head, f"head pose of {person!r}", *self.bounds_m)
        eyes = self.knowledge.person(person).p_head_eyes
        if p_world_eyes is not None:
            p = np.asarray(p_world_eyes, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise GeoInputError(f"head pose of {person!r}: gaze origin is not a finite 3-vector")
            eyes = T[:3, :3].T @ (p - T[:3, 3])
            if np.linalg.norm(eyes) > 0.3:
                raise GeoInputError(
                    f"head pose of {person!r}: gaze origin {np.round(p, 3).tolist()} m is "
                    f"{np.linalg.norm(eyes):.2f} m from the head (more than 0.3 m)"
                )
        self.heads[person] = HeadState(T, int(stamp_ns), stale, np.asarray(eyes, dtype=float))

    def p_head_eyes(self, person: str) -> np.ndarray:
        """The eyes in the head frame: the last head pose's, else the person model's."""
        h = self.heads.get(person)
        if h is not None and h.p_head_eyes is not None:
            return h.p_head_eyes
        return np.asarray(self.knowledge.person(person).p_head_eyes, dtype=float)

    def set_object(
        self, object_id: int, T_world_object: np.ndarray, last_seen_ns: int, confidence: float = 1.0
    ) -> None:
        e = self.elements.get(object_id)
        if e is None or e.kind != "object":
            raise GeoInputError(f"objects: id {object_id} is not in the object catalogue")
        if not np.isfinite(confidence) or not 0.0 <= confidence <= 1.0:
            raise GeoInputError(f"objects: {e.name!r} confidence {confidence} is outside [0, 1]")
        T = checked_T(T_world_object, f"objects: {e.name!r}", *self.bounds_m)
        self.objects[object_id] = ObjectState(T, int(last_seen_ns), float(confidence))

    def set_hands(
        self, person: str, p_world_wrists: dict[str, np.ndarray], T_world_hands: dict[str, np.ndarray] | None = None
    ) -> None:
        """A person's wrist markers (world m) and hand clusters' fits (hand frames, world) -> the
        posture GEO's person model follows; a hand the knowledge gives no marker, or one not in
        this message, keeps its last posture."""
        self.postures[person] = self.hands_posture(person, p_world_wrists, T_world_hands)

    def hands_posture(
        self, person: str, p_world_wrists: dict[str, np.ndarray], T_world_hands: dict[str, np.ndarray] | None = None
    ) -> Posture:
        """The posture ``set_hands`` would set, validated, without setting it."""
        if person not in self.person_ids:
            raise GeoInputError(f"hands: unknown person {person!r} (known: {', '.join(self.person_ids)})")
        model = self.knowledge.person(person)
        wrists, hands = {}, {}
        for side, p in p_world_wrists.items():
            if side in model.wrist_markers:
                wrists[side] = self._reach(person, model, side, "wrist", p)
        for side, T in (T_world_hands or {}).items():
            if side not in model.hand_clusters:
                continue
            T = np.asarray(T, dtype=float)
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise GeoInputError(f"hands of {person!r}: {side} hand pose is not a finite 4x4 transform")
            if not np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-3) or np.linalg.det(T[:3, :3]) < 0:
                raise GeoInputError(f"hands of {person!r}: {side} hand pose has no proper rotation")
            self._reach(person, model, side, "hand", T[:3, 3])
            hands[side] = T
        old = self.postures[person]
        if not wrists and not hands:
            return old
        return model.posture_from_wrists(wrists, hands, base=old)

    @staticmethod
    def _reach(person: str, model, side: str, what: str, p) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise GeoInputError(f"hands of {person!r}: {side} {what} {p.tolist()} is not a finite point")
        shoulder = transform_points(model.T_world_seat, model.shoulder_seat_m(side))
        if float(np.linalg.norm(p - shoulder)) > MAX_REACH_M:
            raise GeoInputError(
                f"hands of {person!r}: {side} {what} {np.round(p, 3).tolist()} is more than "
                f"{MAX_REACH_M} m from the shoulder"
            )
        return p

    def _limbs(self, person: str) -> dict[str, np.ndarray]:
        """World poses, scale included, of the unit boxes of a person's arms and hands."""
        posture = self.postures[person]
        key = b"".join(
            np.asarray(v, dtype=float).tobytes()
            for v in (posture.left_hand_m, posture.right_hand_m, posture.left_hand_R, posture.right_hand_R)
            if v is not None
        ) + bytes([posture.left_hand_R is None, posture.right_hand_R is None])
        cached = self._limb_cache.get(person)
        if cached is None or cached[0] != key:
            boxes = self.knowledge.person(person).body_boxes(posture)
            cached = (key, {name: T @ np.diag([*ext, 1.0]) for name, ext, T in boxes})
            self._limb_cache[person] = cached
        return cached[1]

    def set_neck(self, pan_rad: float, tilt_rad: float, stamp_ns: int) -> None:
        if not (np.isfinite(pan_rad) and np.isfinite(tilt_rad)):
            raise GeoInputError("joint state: neck angles are not finite")
        lim = self.knowledge.robot.limits
        if not lim.contains(pan_rad, tilt_rad, tol=0.2):
            raise GeoInputError(f"joint state: pan {pan_rad:.3f} / tilt {tilt_rad:.3f} rad far outside the limits")
        self.neck_rad = (float(pan_rad), float(tilt_rad))
        self.neck_stamp_ns = int(stamp_ns)

    def snapshot(self) -> WorldModel:
        """A copy that later inputs leave as it is (states are replaced whole, never changed in
        place: the dicts are copied, the states shared), for work off the assessment's thread."""
        snap = copy.copy(self)
        snap.heads, snap.objects, snap.postures = dict(self.heads), dict(self.objects), dict(self.postures)
        snap._limb_cache = dict(self._limb_cache)
        snap._cogs = dict(self._cogs)
        return snap

    # --- queries ------------------------------------------------------------------------------

    def element(self, kind: str, name: str) -> Element:
        return self.by_name[(kind, name)]

    def present(self, element_id: int) -> bool:
        e = self.elements[element_id]
        return e.kind != "object" or element_id in self.objects

    def part_pose(self, element_id: int, part: ElementPart) -> np.ndarray | None:
        """The part's world pose, or None when its element or its moving part is not placed yet."""
        e = self.elements[element_id]
        if part.moving == "":
            return part.T_world_part
        if part.moving == "pose":
            s = self.objects.get(element_id)
            return None if s is None else s.T_world_object
        if part.moving == "head":
            h = self.heads.get(e.name)
            return None if h is None else h.T_world_head
        if part.moving == "neck":
            return self._T_world_robot_head()
        if part.moving.endswith(("_arm", "_hand")) and e.kind == "person":
            return self._limbs(e.name)[part.moving]
        raise ValueError(f"unknown moving kind {part.moving!r}")

    def _T_world_robot_head(self) -> np.ndarray:
        """The robot's head at the current neck angles, kept with them (each view of a cycle places
        it and asks its pose again: the forward kinematics once per neck state, not each time)."""
        kept = self._robot_head
        if kept is None or kept[0] != self.neck_rad:
            kept = self._robot_head = (self.neck_rad, self.knowledge.robot.T_world_head(*self.neck_rad))
        return kept[1]

    def part_poses(self, element_id: int) -> list[tuple[ElementPart, np.ndarray]]:
        out = []
        for part in self.elements[element_id].parts:
            T = self.part_pose(element_id, part)
            if T is not None:
                out.append((part, T))
        return out

    def cog_world(self, element_id: int) -> np.ndarray:
        """The element's centre of gravity: an object's frame origin; a person's or the robot's head
        centre (they are looked at in the face); else the parts' bounds' centre. Kept (read-only)
        with the state it comes from, which every input replaces whole: each cycle asks it of every
        person (the social relations, the cone), and most elements hold still."""
        e = self.elements[element_id]
        if e.kind == "object":
            state = self.objects.get(element_id)
        elif e.kind == "person":
            state = (self.heads.get(e.name), self.postures.get(e.name))
        elif e.kind == "robot":
            state = self.neck_rad
        else:  # static
            state = ()
        hit = self._cogs.get(element_id)
        if hit is not None and _same_state(hit[0], state):
            return hit[1]
        p = self._cog_now(element_id)
        p.flags.writeable = False
        self._cogs[element_id] = (state, p)
        return p

    def _cog_now(self, element_id: int) -> np.ndarray:
        e = self.elements[element_id]
        if e.kind == "object":
            s = self.objects.get(element_id)
            if s is None:
                raise GeoInputError(f"{e.name!r} has not been seen yet")
            return (s.T_world_object @ np.append(e.p_local_cog, 1.0))[:3]
        poses = self.part_poses(element_id)
        if e.kind in ("person", "robot"):
            heads = [(p, T) for p, T in poses if p.name == "head"]
            poses = heads or poses
        pts = np.vstack([(T @ np.append(p.centre_m, 1.0))[None, :3] for p, T in poses])
        return pts.mean(axis=0)

    def T_world_eyes_axis(self, person: str) -> np.ndarray:
        return self.heads[person].T_world_head @ make_T(p=self.p_head_eyes(person))


def _same_state(a, b) -> bool:
    """The same input state: the same objects (states are replaced, never changed in place), or
    equal neck angles."""
    if isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b):
        return all(x is y or (isinstance(x, float) and x == y) for x, y in zip(a, b, strict=True))
    return a is b
