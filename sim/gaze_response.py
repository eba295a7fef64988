"""The simulated person's response to the robot's referential gaze (a scenario's ``responds_to_gaze``).

``GazeResponder.update`` watches the robot's true line of sight (the neck's true angles): eye
contact (the line of sight within ``EYE_CONTACT_DEG`` of the person's eyes) followed, within
``MEMORY_S``, by a look at an object (within ``OBJECT_DEG`` of its centre, held ``SETTLE_S``) is a
referential gaze. For each one, with the scenario's probability, the person will look at the object
after a latency drawn in ``latency_s`` when the object is visible to them (the caller asks the
truth); otherwise they keep their script or look back at the robot. Pure: no I/O, seeded.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from shared_attention.scene.person import PersonModel
from shared_attention.scene.transforms import make_T, rot_y, rot_z
from shared_attention.sim.player import WorldState, gaze_angles
from shared_attention.sim.truth import TruthOracle, angle_to
from shared_attention.sim.world import RespondsToGaze

EYE_CONTACT_DEG = 8.0
OBJECT_DEG = 6.0
SETTLE_S = 0.15
MEMORY_S = 3.0


@dataclass(frozen=True)
class Response:
    """What the person will do: look at ``target`` from ``start_s`` (scenario time)."""

    cue: str  # the object the robot referred to
    target: str  # the object, or "robot" / "" (keep the script)
    start_s: float
    responds: bool  # the draw said respond
    visible: bool


def _angle_deg(origin: np.ndarray, axis: np.ndarray, p: np.ndarray) -> float:
    d = np.asarray(p, dtype=float) - origin
    c = float(axis @ d / max(float(np.linalg.norm(d)), 1e-9))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


class GazeResponder:
    def __init__(self, cfg: RespondsToGaze, seed: int):
        self.cfg = cfg
        self.rng = np.random.default_rng(seed * 104729 + 17)
        self.eye_contact_s: float | None = None  # last time of eye contact
        self._on: tuple[str, float] | None = None  # object looked at, since
        self._done_for: float | None = None  # the eye contact already answered

    def update(
        self,
        t_s: float,
        p_view: np.ndarray,
        axis_view: np.ndarray,
        p_eyes: np.ndarray,
        objects: dict[str, np.ndarray],
        visible,
    ) -> Response | None:
        """One look at the robot's line of sight; ``visible(name) -> bool`` asks the truth whether
        the person could see the object from where they are. A new referential gaze -> a Response."""
        if _angle_deg(p_view, axis_view, p_eyes) <= EYE_CONTACT_DEG:
            self.eye_contact_s = t_s
            self._on = None
            return None
        near = [(ang, n) for n, p in objects.items() if (ang := _angle_deg(p_view, axis_view, p)) <= OBJECT_DEG]
        if not near:
            self._on = None
            return None
        name = min(near)[1]
        if self._on is None or self._on[0] != name:
            self._on = (name, t_s)
        ec = self.eye_contact_s
        if ec is None or self._done_for == ec or t_s - self._on[1] < SETTLE_S or self._on[1] - ec > MEMORY_S:
            return None
        self._done_for = ec
        lo, hi = self.cfg.latency_s
        start = t_s + float(self.rng.uniform(lo, hi))
        responds = bool(self.rng.random() < self.cfg.probability)
        seen = bool(visible(name))
        if responds and seen:
            return Response(name, name, start, True, True)
        back = "robot" if self.cfg.otherwise == "robot" else ""
        return Response(name, back, start, responds, seen)


def visible_if_looked_at(
    oracle: TruthOracle, person: PersonModel, st: WorldState, name: str, pan_rad: float = 0.0, tilt_rad: float = 0.0
) -> bool:
    """Would the person see the object from where they are in ``st``: within their field of view
    (half of it from the line of sight) and, their head turned to it, the truth's Watch >= mu?"""
    p_obj = st.T_world_objects[name][:3, 3]
    if angle_to(oracle.camera(st), p_obj) > np.radians(person.fov_deg) / 2.0:
        return False
    yaw, pitch = gaze_angles(person, st.T_world_head[:3, 3], p_obj)
    T = make_T(rot_z(yaw) @ rot_y(pitch), st.T_world_head[:3, 3])
    seen = oracle.see(replace(st, T_world_head=T), pan_rad, tilt_rad, oracle.weighed_angle_rad)
    return any(w.name == name and w.watch >= oracle.mu for w in seen)
