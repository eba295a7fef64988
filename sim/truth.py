"""Ground truth of the attentional object, from the simulator's own geometry (ray casts, sim/raycast.py).

Independent of GEO's renderer. A grid of ``rays x rays`` rays from the person's eyes covers the
looked-at object's bounding sphere (uniform on a tangent plane, like the pixels of a camera
aimed at it). ``desired`` = rays that meet the object alone; ``visible`` = those of them whose
first hit in the whole scene (objects, fixed obstacles, the person's body and hands, the robot;
not the person's own head, which holds the eyes) is the object; ``watch = visible / desired``.

The rule (docs/SCENARIOS.md):
1. during a gaze shift, or while looking at something that is not an object: none;
2. else the looked-at object when ``watch >= mu``;
3. else the element that hides most of its hidden rays: that object when it is an object (the
   paper's Fig. 11: the toolbox hides the cup -> the toolbox), none when it is a fixed obstacle,
   a part of a person or the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from scene.meshes import box, obstacle_mesh, person_body_meshes, person_head_mesh
from scene.scenario import Knowledge
from sim.player import WorldState
from sim.raycast import first_hits


@dataclass(frozen=True)
class Truth:
    attended: str  # an object name, "" for none
    looking_at: str
    phase: int
    watch: float  # visible fraction of the looked-at object (1.0 when not an object)
    occluder: str  # the element hiding most of it ("" when none)
    reason: str  # "shift", "no object", "visible", "hidden by object", "hidden by <kind>"


def ray_grid(eye: np.ndarray, centre: np.ndarray, radius_m: float, n: int) -> np.ndarray:
    """Unit directions of an ``n x n`` grid from ``eye`` covering a sphere (centre, radius)."""
    axis = centre - eye
    dist = float(np.linalg.norm(axis))
    axis = axis / dist
    half = np.tan(np.arcsin(min(0.999, radius_m / dist)))
    b1 = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(b1) < 1e-6:
        b1 = np.cross(axis, [0.0, 1.0, 0.0])
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(axis, b1)
    u = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    uu, vv = np.meshgrid(u * half, u * half)
    d = axis + uu.reshape(-1, 1) * b1 + vv.reshape(-1, 1) * b2
    return d / np.linalg.norm(d, axis=1, keepdims=True)


class SceneMeshes:
    """The scene's meshes as ``(name, kind, world mesh)``, kind: object, obstacle, person, robot.
    The fixed ones (obstacles, robot body, idle persons) are built once."""

    def __init__(self, knowledge: Knowledge):
        self.knowledge = knowledge
        self.object_meshes = {o.name: o.mesh() for o in knowledge.objects}
        self.fixed = [(ob.name, "obstacle", obstacle_mesh(ob)) for ob in knowledge.obstacles]
        robot = knowledge.robot
        self.fixed += [(f"{robot.name}.{part}", "robot", box(ext, T)) for part, ext, T in robot.body_boxes()]
        self.idle: dict[str, list[tuple[str, str, trimesh.Trimesh]]] = {}
        for p in knowledge.persons:
            parts = [
                (f"{p.name}.{part}", "person", m) for part, m in person_body_meshes(p, p.posture).items()
            ]
            parts.append((f"{p.name}.head", "person", person_head_mesh(p, p.T_world_head_nominal())))
            self.idle[p.name] = parts

    def elements(
        self,
        state: WorldState,
        pan_rad: float,
        tilt_rad: float,
        with_own_head: bool = False,
        with_robot_head: bool = True,
    ) -> list[tuple[str, str, trimesh.Trimesh]]:
        """Every element in ``state``; the acting person's head only when ``with_own_head`` (the
        person's eyes are inside it, so it is left out of the person's own view), the robot's
        head only when ``with_robot_head`` (its cameras are inside it)."""
        out = []
        for name, m in self.object_meshes.items():
            out.append((name, "object", m.copy().apply_transform(state.T_world_objects[name])))
        out += self.fixed
        if with_robot_head:
            ext, T = self.knowledge.robot.head_box(pan_rad, tilt_rad)
            out.append((f"{self.knowledge.robot.name}.head", "robot", box(ext, T)))
        for p in self.knowledge.persons:
            if p.name != state.person:
                out += self.idle[p.name]
                continue
            for part, m in person_body_meshes(p, state.posture).items():
                out.append((f"{p.name}.{part}", "person", m))
            if with_own_head:
                out.append((f"{p.name}.head", "person", person_head_mesh(p, state.T_world_head)))
        return out


class TruthOracle:
    """Decides the true attentional object of the acting person in a ``WorldState``."""

    def __init__(self, knowledge: Knowledge, mu: float = 0.5, rays: int = 32):
        self.knowledge, self.mu, self.rays = knowledge, mu, rays
        self._meshes = SceneMeshes(knowledge)

    def visibility(
        self, state: WorldState, target: str, pan_rad: float = 0.0, tilt_rad: float = 0.0
    ) -> tuple[float, dict[str, int], int]:
        """(watch, hidden rays per occluder, desired rays) of object ``target`` from the eyes."""
        person = self.knowledge.person(state.person)
        eye = person.eyes_world(state.T_world_head)
        elements = self._meshes.elements(state, pan_rad, tilt_rad)
        index = next(i for i, (name, kind, _) in enumerate(elements) if name == target and kind == "object")
        tmesh = elements[index][2]
        sphere_c = tmesh.bounding_sphere.primitive.center
        sphere_r = tmesh.bounding_sphere.primitive.radius
        dirs = ray_grid(eye, sphere_c, sphere_r, self.rays)
        desired = first_hits(eye, dirs, [tmesh])[0] >= 0
        n_desired = int(desired.sum())
        if n_desired == 0:
            return 0.0, {}, 0
        hit = first_hits(eye, dirs[desired], [m for _, _, m in elements])[0]
        visible = int((hit == index).sum())
        hidden: dict[str, int] = {}
        for i in hit[(hit != index) & (hit >= 0)]:
            hidden[elements[i][0]] = hidden.get(elements[i][0], 0) + 1
        return visible / n_desired, hidden, n_desired

    def assess(self, state: WorldState, pan_rad: float = 0.0, tilt_rad: float = 0.0) -> Truth:
        object_names = {o.name for o in self.knowledge.objects}
        if state.shifting:
            return Truth("", state.looking_at, state.phase, 1.0, "", "shift")
        if state.looking_at not in object_names:
            return Truth("", state.looking_at, state.phase, 1.0, "", "no object")
        watch, hidden, _ = self.visibility(state, state.looking_at, pan_rad, tilt_rad)
        if watch >= self.mu:
            return Truth(state.looking_at, state.looking_at, state.phase, watch, "", "visible")
        occluder = max(hidden, key=hidden.get) if hidden else ""
        if occluder in object_names:
            return Truth(occluder, state.looking_at, state.phase, watch, occluder, "hidden by object")
        kind = {name: kind for name, kind, _ in self._meshes.elements(state, pan_rad, tilt_rad)}.get(
            occluder, "nothing"
        )
        return Truth("", state.looking_at, state.phase, watch, occluder, f"hidden by {kind}")
