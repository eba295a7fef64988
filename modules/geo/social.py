"""Social gaze relations between the persons and the robot, from each person's attention.

A codel over one GEO cycle's decisions: who attends what (and of which kind), and whose face the
robot looks at. Relations (started and ended as events, each with the time it began):

- ``mutual_gaze`` (person P): P attends the robot while the robot looks at P's face;
- ``people_gazing`` (A, B): person A attends person B (ROS4HRI's /humans/interactions/gazing);
- ``joint_attention`` (persons, object): two or more persons attend the same object. A person who
  joins or leaves the group ends the relation and starts one with the new group.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Relation:
    relation: str  # mutual_gaze, people_gazing, joint_attention
    persons: tuple[str, ...]
    target: str = ""


@dataclass(frozen=True)
class RelationEvent:
    relation: Relation
    kind: str  # start or end
    stamp_ns: int
    since_ns: int


def relations_now(attended: dict[str, tuple[str, str]], robot_looks_at: str) -> set[Relation]:
    """The relations that hold: ``attended`` maps a person to ``(target name, target kind)`` ("" when
    none); ``robot_looks_at`` names the person whose face the robot looks at ("" when none)."""
    out: set[Relation] = set()
    by_object: dict[str, list[str]] = {}
    for person, (name, kind) in attended.items():
        if kind == "robot" and robot_looks_at == person:
            out.add(Relation("mutual_gaze", (person,), "robot"))
        elif kind == "person" and name and name != person:
            out.add(Relation("people_gazing", (person, name), name))
        elif kind == "object" and name:
            by_object.setdefault(name, []).append(person)
    for name, persons in by_object.items():
        if len(persons) >= 2:
            out.add(Relation("joint_attention", tuple(sorted(persons)), name))
    return out


class SocialState:
    """The relations over time; ``update`` returns the events of one cycle (ends first)."""

    def __init__(self) -> None:
        self.active: dict[Relation, int] = {}  # relation -> since_ns

    def update(self, stamp_ns: int, attended: dict[str, tuple[str, str]], robot_looks_at: str) -> list[RelationEvent]:
        now = relations_now(attended, robot_looks_at)
        events = [
            RelationEvent(r, "end", stamp_ns, since)
            for r, since in sorted(self.active.items(), key=_key)
            if r not in now
        ]
        for r in [r for r in self.active if r not in now]:
            del self.active[r]
        for r in sorted(now - set(self.active), key=lambda r: (r.relation, r.persons, r.target)):
            self.active[r] = stamp_ns
            events.append(RelationEvent(r, "start", stamp_ns, stamp_ns))
        return events


def _key(item: tuple[Relation, int]) -> tuple:
    r = item[0]
    return (r.relation, r.persons, r.target)


def face_looked_at(T_world_view: np.ndarray, faces_world: dict[str, np.ndarray], cone_half_rad: float) -> str:
    """The person whose face (head centre, world m) is closest to the robot's line of sight (the
    view frame's Z axis) and within ``cone_half_rad`` of it; "" when none."""
    best, best_angle = "", cone_half_rad
    (_, _, ax, ox), (_, _, ay, oy), (_, _, az, oz) = T_world_view[:3].tolist()  # on Python floats: a
    a = math.sqrt(ax * ax + ay * ay + az * az)  # few persons a cycle, where numpy's calls cost more
    for person, p in faces_world.items():
        x, y, z = np.asarray(p, dtype=float).tolist()
        dx, dy, dz = x - ox, y - oy, z - oz
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n < 1e-6:
            continue
        angle = math.acos(max(-1.0, min(1.0, (ax * dx + ay * dy + az * dz) / a / n)))
        if angle <= best_angle:
            best, best_angle = person, angle
    return best
