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

from scene.meshes import obstacle_mesh, person_head_mesh
from scene.scenario import Knowledge
from sim.player import WorldState
from sim.raycast import RayMesh, first_hits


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


_UNIT_BOX = RayMesh.from_trimesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)))


def box_mesh(extents_m: np.ndarray, T_world_part: np.ndarray) -> RayMesh:
    """A box of ``extents_m`` centred at ``T_world_part``, as triangles (no trimesh per call)."""
    return RayMesh.from_triangles(
        (_UNIT_BOX.triangles * np.asarray(extents_m)) @ T_world_part[:3, :3].T + T_world_part[:3, 3]
    )


class SceneMeshes:
    """The scene's meshes as ``(name, kind, world RayMesh)``, kind: object, obstacle, person, robot.

    Built for 10 Hz ray casts: the fixed ones (obstacles, robot body, idle persons) once, the
    others moved from prebuilt triangles; the moving person's body is rebuilt only when the
    posture changes."""

    def __init__(self, knowledge: Knowledge):
        self.knowledge = knowledge
        self.object_meshes = {o.name: RayMesh.from_trimesh(o.mesh()) for o in knowledge.objects}
        self.object_spheres = {}  # name -> (centre in the object frame, radius)
        for o in knowledge.objects:
            sphere = o.mesh().bounding_sphere.primitive
            self.object_spheres[o.name] = (np.asarray(sphere.center, dtype=float), float(sphere.radius))
        self.fixed = [(ob.name, "obstacle", RayMesh.from_trimesh(obstacle_mesh(ob))) for ob in knowledge.obstacles]
        robot = knowledge.robot
        self.fixed += [(f"{robot.name}.{part}", "robot", box_mesh(ext, T)) for part, ext, T in robot.body_boxes()]
        self.idle: dict[str, list[tuple[str, str, RayMesh]]] = {}
        self._head_unit = {}  # person -> head triangles in the head frame
        for p in knowledge.persons:
            head = person_head_mesh(p, np.eye(4))
            self._head_unit[p.name] = RayMesh.from_trimesh(head)
            parts = self._body(p, p.posture)
            parts.append((f"{p.name}.head", "person", self._head_unit[p.name].transformed(p.T_world_head_nominal())))
            self.idle[p.name] = parts
        self._posture_cache: tuple[str, bytes, list[tuple[str, str, RayMesh]]] | None = None

    @staticmethod
    def _body(p, posture) -> list[tuple[str, str, RayMesh]]:
        return [(f"{p.name}.{part}", "person", box_mesh(ext, T)) for part, ext, T in p.body_boxes(posture)]

    def _moving_body(self, p, posture) -> list[tuple[str, str, RayMesh]]:
        key = np.concatenate([np.ravel(posture.left_hand_m), np.ravel(posture.right_hand_m)]).tobytes()
        cache = self._posture_cache
        if cache is None or cache[0] != p.name or cache[1] != key:
            cache = (p.name, key, self._body(p, posture))
            self._posture_cache = cache
        return cache[2]

    def object_sphere(self, state: WorldState, name: str) -> tuple[np.ndarray, float]:
        """The bounding sphere (world centre, radius m) of object ``name`` in ``state``."""
        c, r = self.object_spheres[name]
        T = state.T_world_objects[name]
        return T[:3, :3] @ c + T[:3, 3], r

    def elements(
        self,
        state: WorldState,
        pan_rad: float,
        tilt_rad: float,
        with_own_head: bool = False,
        with_robot_head: bool = True,
    ) -> list[tuple[str, str, RayMesh]]:
        """Every element in ``state``; the acting person's head only when ``with_own_head`` (the
        person's eyes are inside it, so it is left out of the person's own view), the robot's
        head only when ``with_robot_head`` (its cameras are inside it)."""
        out = [
            (name, "object", m.transformed(state.T_world_objects[name])) for name, m in self.object_meshes.items()
        ]
        out += self.fixed
        if with_robot_head:
            ext, T = self.knowledge.robot.head_box(pan_rad, tilt_rad)
            out.append((f"{self.knowledge.robot.name}.head", "robot", box_mesh(ext, T)))
        for p in self.knowledge.persons:
            if p.name != state.person:
                out += self.idle[p.name]
                continue
            out += self._moving_body(p, state.posture)
            if with_own_head:
                out.append((f"{p.name}.head", "person", self._head_unit[p.name].transformed(state.T_world_head)))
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
        sphere_c, sphere_r = self._meshes.object_sphere(state, target)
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
