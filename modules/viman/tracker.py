"""Temporal filtering of object poses in the world: an innovation-adaptive low-pass that smooths
detection noise on a still object and follows an object that moves (a jump beyond the gate resets
the track); an object not seen keeps its last pose, with its age and a decaying confidence."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from shared_attention.modules.viman.tag_pose import rotation_angle_rad
from shared_attention.scene.transforms import make_T


@dataclass
class Track:
    object_id: int
    name: str
    T_world_object: np.ndarray
    last_seen_ns: int
    confidence_seen: float
    tags_seen: int
    updates: int = 1

    def age_s(self, now_ns: int) -> float:
        return max(0.0, (now_ns - self.last_seen_ns) / 1e9)


@dataclass(frozen=True)
class TrackerSettings:
    """``alpha_min``: weight of a new measurement on a still object; the weight grows to 1 as the
    innovation reaches the gate (``gate_m``, ``gate_deg``); past it the track jumps to the
    measurement. ``tau_s``: confidence time constant once an object is out of sight."""

    alpha_min: float = 0.35
    gate_m: float = 0.02
    gate_deg: float = 6.0
    tau_s: float = 2.0


def measurement_quality(rms_px: float, stereo: bool) -> float:
    """How much one fit is worth (0..1): low reprojection error, stereo better than mono."""
    q = float(np.clip(1.25 - rms_px / 4.0, 0.2, 1.0))
    return q if stereo else 0.8 * q


def slerp(R0: np.ndarray, R1: np.ndarray, alpha: float) -> np.ndarray:
    """The rotation ``alpha`` of the way from ``R0`` to ``R1`` along the shortest arc (``R1`` at 1)."""
    if alpha >= 1.0:
        return R1.copy()
    rvec = cv2.Rodrigues(np.ascontiguousarray(R0.T @ R1))[0]
    return R0 @ cv2.Rodrigues(alpha * rvec)[0]


class Tracker:
    def __init__(self, settings: TrackerSettings | None = None):
        self.settings = settings or TrackerSettings()
        self.tracks: dict[int, Track] = {}

    def update(
        self, stamp_ns: int, object_id: int, name: str, T_world_object: np.ndarray, quality: float, tags_seen: int
    ) -> Track:
        s = self.settings
        tr = self.tracks.get(object_id)
        if tr is None or stamp_ns < tr.last_seen_ns - int(1e9):
            tr = Track(object_id, name, T_world_object.copy(), stamp_ns, quality, tags_seen)
            self.tracks[object_id] = tr
            return tr
        d_m = float(np.linalg.norm(T_world_object[:3, 3] - tr.T_world_object[:3, 3]))
        d_rad = rotation_angle_rad(tr.T_world_object[:3, :3], T_world_object[:3, :3])
        r = max(d_m / s.gate_m, d_rad / np.radians(s.gate_deg))
        if r >= 1.0 or tr.age_s(stamp_ns) > s.tau_s:
            alpha = 1.0  # moved (or long unseen): follow at once
        else:
            alpha = s.alpha_min + (1.0 - s.alpha_min) * r**2
        p = tr.T_world_object[:3, 3] + alpha * (T_world_object[:3, 3] - tr.T_world_object[:3, 3])
        R = slerp(tr.T_world_object[:3, :3], T_world_object[:3, :3], alpha)
        decayed = self.confidence(tr, stamp_ns)
        tr.T_world_object = make_T(R, p)
        tr.confidence_seen = min(1.0, max(quality, decayed + 0.5 * quality))
        tr.last_seen_ns = max(tr.last_seen_ns, stamp_ns)
        tr.tags_seen = tags_seen
        tr.updates += 1
        return tr

    def confidence(self, tr: Track, now_ns: int) -> float:
        return float(tr.confidence_seen * np.exp(-tr.age_s(now_ns) / self.settings.tau_s))

    def snapshot(self, now_ns: int) -> list[tuple[Track, float]]:
        """Every track with its confidence at ``now_ns``."""
        return [(t, self.confidence(t, now_ns)) for _, t in sorted(self.tracks.items())]
