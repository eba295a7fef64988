"""The scenario's timeline as a pure function of time: ``WorldPlayer.state(t_s) -> WorldState``.

The person's head: the gaze is a pair of world angles (yaw about Z, pitch about Y, positive
down), chosen so that the ray from the eyes along the head's X axis meets the target. A shift to
a new target follows the minimum-jerk profile (0.3 to 0.6 s, longer for larger shifts); on top
comes a small seeded jitter of the angles and of the head centre. Between gaze entries the
person looks at ``rest`` (the robot by default). Hands and objects move with minimum jerk too.

Every acting person (``World.actors``) has a ``PersonPlayer`` of their own: their gaze entries,
their rest, their hands, their own jitter. A person looked at is looked at in the face (their head
centre, which moves only with the sway, so two persons can look at each other). The others sit
still at their nominal head pose and posture. ``WorldState`` is the scene at one instant seen for
one person (``person``, the scenario's acting one by default; ``of(name)`` for another), with
every person's head and hands in ``persons``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace

import numpy as np
from shared_attention.scene.person import PersonModel, Posture
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import make_T, rot_x, rot_y, rot_z, transform_points
from shared_attention.sim.motion import Jitter, min_jerk
from shared_attention.sim.world import Gaze, World


@dataclass(frozen=True)
class PersonState:
    """One person at one instant."""

    person: str
    T_world_head: np.ndarray
    posture: Posture
    looking_at: str  # an object name, a person's name, "robot", "point"; "" for a person who sits still
    p_target: np.ndarray | None  # the looked-at point (world, m); None for a person who sits still
    phase: int  # index in the timeline of the gaze entry in force, -1 while at rest
    shifting: bool  # the head is moving between two targets
    gaze: Gaze | None
    acting: bool = True


@dataclass(frozen=True)
class WorldState:
    """The true world at one instant, seen for ``person`` (``of`` gives another person's)."""

    t_s: float
    T_world_objects: dict[str, np.ndarray]
    person: str
    T_world_head: np.ndarray
    posture: Posture
    looking_at: str  # an object name, a person's name, "robot", "point"
    p_target: np.ndarray  # the looked-at point (world, m)
    phase: int  # index in the timeline of the gaze entry in force, -1 while at rest
    shifting: bool  # the head is moving between two targets
    gaze: Gaze | None
    persons: dict[str, PersonState] = field(default_factory=dict)  # everyone at the table

    def of(self, person: str) -> WorldState:
        """The same instant seen for ``person`` (an acting person: its head, hands and gaze)."""
        if person == self.person:
            return self
        ps = self.persons.get(person)
        if ps is None or not ps.acting:
            raise KeyError(f"{person!r} does not act in this scenario (acting: {', '.join(self.acting)})")
        return replace(
            self,
            person=person,
            T_world_head=ps.T_world_head,
            posture=ps.posture,
            looking_at=ps.looking_at,
            p_target=ps.p_target,
            phase=ps.phase,
            shifting=ps.shifting,
            gaze=ps.gaze,
        )

    @property
    def acting(self) -> tuple[str, ...]:
        return tuple(n for n, ps in self.persons.items() if ps.acting) or (self.person,)


@dataclass
class _Segment:
    start_s: float
    target: str | tuple[float, float, float]
    gaze: Gaze | None
    a0: np.ndarray  # (yaw, pitch) at the start
    shift_s: float
    end_s: float = np.inf  # when the fixation ends (the next segment may start earlier)


def wrap_pi(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def gaze_angles(person: PersonModel, p_head_centre: np.ndarray, p_target: np.ndarray) -> np.ndarray:
    """(yaw, pitch) of the head such that the eyes' ray along the head's X axis passes through
    ``p_target`` (a few fixed-point iterations: the eyes sit off the head's rotation centre). On
    Python floats: the simulator asks this for every person at every marker frame."""
    ex, ey, ez = (float(v) for v in person.p_head_eyes)
    cx, cy, cz = (float(v) for v in p_head_centre)
    tx, ty, tz = (float(v) for v in p_target)
    yaw = pitch = 0.0
    for _ in range(5):
        cp, sp, cw, sw = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
        vx, vz = cp * ex + sp * ez, -sp * ex + cp * ez  # rot_y(pitch) @ eyes
        dx, dy, dz = tx - (cx + cw * vx - sw * ey), ty - (cy + sw * vx + cw * ey), tz - (cz + vz)  # rot_z(yaw)
        yaw = math.atan2(dy, dx)
        pitch = math.atan2(-dz, math.hypot(dx, dy))
    return np.array([yaw, pitch])


def _after_last_done(moves, started: int, t_s: float) -> int:
    """The index after the last of ``moves[:started]`` finished at ``t_s`` (0 if none): from there on
    the moves still shape the pose (a finished move puts it where it goes, whatever came before)."""
    k = started - 1
    while k >= 0 and not (moves[k].duration_s <= 0.0 or (t_s - moves[k].at_s) / moves[k].duration_s >= 1.0):
        k -= 1
    return k + 1


class PersonPlayer:
    """One acting person's timeline: head (gaze plan, jitter, sway) and hands over time."""

    def __init__(self, knowledge: Knowledge, world: World, name: str, k: int = 0, heads=None):
        self.knowledge, self.world = knowledge, world
        self.person = knowledge.person(name)
        self.p_head_centre = transform_points(self.person.T_world_seat, self.person.p_seat_head)
        self._gaze_kept: tuple[tuple[float, ...], np.ndarray] | None = None
        hm = world.head_motion
        base = world.seed * 7919 + 10 * k  # the first actor's streams are the single-person ones
        self._jitter = Jitter(base + 1, 3, np.radians(hm.jitter_deg))
        self._sway = Jitter(base + 2, 3, hm.sway_mm / 1000.0, f_lo_hz=0.1, f_hi_hz=1.0)
        self._p_robot = knowledge.robot.T_world_view(0.0, 0.0)[:3, 3]
        self._persons = {p.name: p for p in knowledge.persons if p.name != self.person.name}
        self._heads = heads if heads is not None else {}  # name -> PersonPlayer of the acting others
        self.rest = world.rest_of(name)
        self.gazes = world.gazes_of(name)
        self.hand_moves = world.hand_moves_of(name)
        self._object_index = {
            o.name: (ms, [m.at_s for m in ms])
            for o in knowledge.objects
            for ms in [sorted((m for m in world.object_moves if m.name == o.name), key=lambda m: m.at_s)]
        }
        # per hand, in time order, with their starts: a day's session has thousands of moves
        self._hand_index = {
            side: (ms, [h.at_s for h in ms])
            for side in ("left", "right")
            for ms in [sorted((h for h in self.hand_moves if h.hand == side), key=lambda h: h.at_s)]
        }
        self.segments = self._plan() if heads is None else []  # WorldPlayer plans once all are built

    # --- the gaze plan ---------------------------------------------------------------------------

    def head_centre(self, t_s: float) -> np.ndarray:
        """The head's centre (world, m): the seat's head point and the sway (the gaze does not move it)."""
        return self.p_head_centre + self._sway(t_s)

    def _target_point(self, target: str | tuple[float, float, float], t_s: float) -> np.ndarray:
        if isinstance(target, tuple):
            return np.array(target)
        if target == "robot":
            return self._p_robot.copy()
        if target in self._heads:  # an acting person's face, where it is now
            return self._heads[target].head_centre(t_s)
        if target in self._persons:
            return self._persons[target].T_world_head_nominal()[:3, 3].copy()
        return self.object_pose(target, t_s)[:3, 3].copy()

    def _target_angles(
        self, target: str | tuple[float, float, float], t_s: float, gaze: Gaze | None = None
    ) -> np.ndarray:
        """(yaw, pitch) toward ``target``, turned by the gaze's ``offset_deg`` (yaw left, pitch down)."""
        a = self._gaze_angles(self._target_point(target, t_s))
        return a + np.radians(gaze.offset_deg) if gaze is not None else a

    def _gaze_angles(self, p_target: np.ndarray) -> np.ndarray:
        """``gaze_angles`` from the head's centre, the last answer kept for its point: a target at rest
        (an object, the rest point) is asked by every marker frame, image and truth step. One tuple
        swapped whole, so that the simulator's threads may share it."""
        key = (*(float(v) for v in self.p_head_centre), *(float(v) for v in p_target))
        kept = self._gaze_kept
        if kept is not None and kept[0] == key:
            return kept[1].copy()
        a = gaze_angles(self.person, self.p_head_centre, p_target)
        self._gaze_kept = (key, a.copy())
        return a

    def _shift_duration(self, a0: np.ndarray, a1: np.ndarray, gaze: Gaze | None) -> float:
        if gaze is not None and gaze.shift_s is not None:
            return gaze.shift_s
        lo, hi = self.world.head_motion.shift_s
        amplitude = float(np.hypot(*wrap_pi(a1 - a0)))
        return lo + (hi - lo) * min(1.0, amplitude / np.radians(60.0))

    def _plan(self) -> list[_Segment]:
        rest = self.rest
        segs = [_Segment(0.0, rest, None, self._target_angles(rest, 0.0), 0.0)]
        for g in self.gazes:
            last = segs[-1]
            if last.gaze is not None and last.end_s < g.at_s:  # back to rest between two gazes
                self._append(segs, last.end_s, rest, None)
            self._append(segs, g.at_s, g.target, g)
            segs[-1].end_s = g.at_s + segs[-1].shift_s + g.hold_s
        last = segs[-1]
        if last.gaze is not None and last.end_s < self.world.duration_s:
            self._append(segs, last.end_s, rest, None)
        return segs

    def respond(self, start_s: float, target: str, hold_s: float, index: int) -> None:
        """A gaze decided at run time (the person responds to the robot): ``target`` from
        ``start_s`` until ``hold_s`` after the shift; script entries that start meanwhile are left
        out, then the script resumes (rest until its next entry). The plan is replaced whole, so
        that a reader in another thread sees the old one or the new one."""
        g = Gaze(index, start_s, target, hold_s, expect=target, person=self.person.name)
        new = [s for s in self.segments if s.start_s <= start_s]
        after = [s for s in self.segments if s.start_s > start_s]
        self._append(new, start_s, target, g)
        end_s = start_s + new[-1].shift_s + hold_s
        new[-1].end_s = end_s
        after = [s for s in after if s.start_s >= end_s]
        if not after or after[0].start_s > end_s:
            self._append(new, end_s, self.rest, None)
        for s in after:
            self._append(new, s.start_s, s.target, s.gaze)
            new[-1].end_s = s.end_s
        self.segments = new

    def _append(self, segs: list[_Segment], start_s: float, target, gaze: Gaze | None) -> None:
        a0 = self._angles(segs[-1], start_s)[0]
        a1 = self._target_angles(target, start_s, gaze)
        segs.append(_Segment(start_s, target, gaze, a0, self._shift_duration(a0, a1, gaze)))

    def _angles(self, seg: _Segment, t_s: float) -> tuple[np.ndarray, bool]:
        tau = (t_s - seg.start_s) / seg.shift_s if seg.shift_s > 0.0 else 1.0
        a1 = self._target_angles(seg.target, t_s, seg.gaze)
        return seg.a0 + min_jerk(tau) * wrap_pi(a1 - seg.a0), tau < 1.0

    @property
    def segments(self) -> list[_Segment]:
        """The gaze plan in time order (replaced whole: a reader sees the old plan or the new one)."""
        return self._plan_index[0]

    @segments.setter
    def segments(self, segs: list[_Segment]) -> None:
        self._plan_index = (segs, [s.start_s for s in segs])  # one assignment: plan and starts together

    def segment_at(self, t_s: float) -> _Segment:
        """The segment in force at ``t_s`` (the first before its start): by bisection, since a day's
        session plans thousands of segments and every marker frame, image and truth step asks."""
        segs, starts = self._plan_index
        return segs[max(bisect.bisect_right(starts, t_s) - 1, 0)]

    # --- state ----------------------------------------------------------------------------------

    def head_pose(self, t_s: float) -> tuple[np.ndarray, _Segment, bool]:
        seg = self.segment_at(t_s)
        (yaw, pitch), shifting = self._angles(seg, t_s)
        j = self._jitter(t_s)
        R = rot_z(yaw + j[0]) @ rot_y(pitch + j[1]) @ rot_x(j[2])
        return make_T(R, self.head_centre(t_s)), seg, shifting

    def object_pose(self, name: str, t_s: float) -> np.ndarray:
        T = self.world.T_world_objects[name]
        moves, starts = self._object_index.get(name, ((), []))
        started = bisect.bisect_right(starts, t_s)
        first = _after_last_done(moves, started, t_s)
        if first > 0:  # a finished move puts the object where it goes, turned about z only
            m = moves[first - 1]
            T = make_T(rot_z(np.arctan2(m.T_world_object[1, 0], m.T_world_object[0, 0])), m.T_world_object[:3, 3])
        for m in moves[first:started]:
            s = 1.0 if m.duration_s <= 0.0 else min_jerk((t_s - m.at_s) / m.duration_s)
            yaw0 = np.arctan2(T[1, 0], T[0, 0])
            yaw1 = np.arctan2(m.T_world_object[1, 0], m.T_world_object[0, 0])
            T = make_T(rot_z(yaw0 + s * wrap_pi(yaw1 - yaw0)), T[:3, 3] + s * (m.T_world_object[:3, 3] - T[:3, 3]))
        return T

    def posture(self, t_s: float) -> Posture:
        hands = {
            "left": self.person.posture.left_hand_m.copy(),
            "right": self.person.posture.right_hand_m.copy(),
        }
        for side, (moves, starts) in self._hand_index.items():
            started = bisect.bisect_right(starts, t_s)
            first = _after_last_done(moves, started, t_s)
            if first > 0:
                hands[side] = moves[first - 1].to_seat_m.copy()  # a finished move ends where it goes
            for h in moves[first:started]:
                p = hands[side]
                hands[side] = p + min_jerk((t_s - h.at_s) / h.duration_s) * (h.to_seat_m - p)
        return Posture(hands["left"], hands["right"])

    def looked_at_point(self, seg: _Segment, t_s: float) -> np.ndarray:
        """The point the gaze rests on: the target, or with ``offset_deg`` the point at the target's
        distance along the turned line of sight."""
        p = self._target_point(seg.target, t_s)
        if seg.gaze is None or not any(seg.gaze.offset_deg):
            return p
        yaw, pitch = self._target_angles(seg.target, t_s, seg.gaze)
        R = rot_z(yaw) @ rot_y(pitch)
        eyes = self.p_head_centre + R @ self.person.p_head_eyes
        return eyes + R[:, 0] * float(np.linalg.norm(p - eyes))

    def person_state(self, t_s: float) -> PersonState:
        T_head, seg, shifting = self.head_pose(t_s)
        target = seg.target
        return PersonState(
            self.person.name,
            T_head,
            self.posture(t_s),
            target if isinstance(target, str) else "point",
            self.looked_at_point(seg, t_s),
            seg.gaze.index if seg.gaze else -1,
            shifting,
            seg.gaze,
        )


class WorldPlayer:
    """Plays a scenario's world part over the knowledge's models; deterministic for the seed.

    ``person``, ``segments``, ``head_pose`` and ``posture`` are the scenario's acting person's
    (``World.person``); ``players`` holds every acting person's ``PersonPlayer``."""

    def __init__(self, knowledge: Knowledge, world: World):
        self.knowledge, self.world = knowledge, world
        self.players: dict[str, PersonPlayer] = {}
        for k, name in enumerate(world.actors):
            self.players[name] = PersonPlayer(knowledge, world, name, k, self.players)
        for pl in self.players.values():  # a gaze at another's face needs that person's player
            pl.segments = pl._plan()
        self.main = self.players[world.person]
        self.person = self.main.person
        self.p_head_centre = self.main.p_head_centre
        self.segments = self.main.segments

    @property
    def acting(self) -> tuple[str, ...]:
        return tuple(self.players)

    def respond(self, start_s: float, target: str, hold_s: float, index: int, person: str | None = None) -> None:
        """``PersonPlayer.respond`` of ``person`` (default: the scenario's acting person)."""
        pl = self.players[person or self.person.name]
        pl.respond(start_s, target, hold_s, index)
        if pl is self.main:
            self.segments = pl.segments

    def head_pose(self, t_s: float, person: str | None = None) -> tuple[np.ndarray, _Segment, bool]:
        return self.players[person or self.person.name].head_pose(t_s)

    def posture(self, t_s: float, person: str | None = None) -> Posture:
        return self.players[person or self.person.name].posture(t_s)

    def object_pose(self, name: str, t_s: float) -> np.ndarray:
        return self.main.object_pose(name, t_s)

    def state(self, t_s: float) -> WorldState:
        persons = {}
        for p in self.knowledge.persons:
            if p.name in self.players:
                persons[p.name] = self.players[p.name].person_state(t_s)
            else:
                persons[p.name] = PersonState(
                    p.name, p.T_world_head_nominal(), p.posture, "", None, -1, False, None, False
                )
        me = persons[self.person.name]
        return WorldState(
            t_s,
            {o.name: self.object_pose(o.name, t_s) for o in self.knowledge.objects},
            me.person,
            me.T_world_head,
            me.posture,
            me.looking_at,
            me.p_target,
            me.phase,
            me.shifting,
            me.gaze,
            persons,
        )

    def heads_at(self, t_s: float) -> dict[str, tuple[np.ndarray, bool]]:
        """Every person's head at ``t_s`` and whether they act: ``state(t_s)``'s, without the objects,
        hands and gazes that a marker frame does not use (120 times a second)."""
        return {
            p.name: (self.players[p.name].head_pose(t_s)[0], True)
            if p.name in self.players
            else (p.T_world_head_nominal(), False)
            for p in self.knowledge.persons
        }

    def T_world_heads(self, state: WorldState) -> dict[str, np.ndarray]:
        """Every person's head: the acting ones' from the state, the others' nominal."""
        if state.persons:
            return {n: ps.T_world_head for n, ps in state.persons.items()}
        return {
            p.name: (state.T_world_head if p.name == state.person else p.T_world_head_nominal())
            for p in self.knowledge.persons
        }

    def postures(self, state: WorldState) -> dict[str, Posture]:
        if state.persons:
            return {n: ps.posture for n, ps in state.persons.items()}
        return {p.name: (state.posture if p.name == state.person else p.posture) for p in self.knowledge.persons}
