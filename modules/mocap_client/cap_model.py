"""The cap model: where each marker sits in the head frame, and where the eyes are.

Head frame (scene.person): origin at the head centre, X along the gaze when looking straight, Y left,
Z up. The model comes from the scenario (``from_person``), from a recording (``from_static_markers``:
a head frame defined by the markers themselves), from a Motive rigid body's marker definition
(``from_rigid_body``) or from a static calibration looking at a known point (``calibrate_looking_at``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shared_attention.scene.rigid import kabsch

WORLD_UP = np.array([0.0, 0.0, 1.0])


class CapModelError(ValueError):
    """A cap model that cannot be built or used: says what is wrong."""


@dataclass(frozen=True)
class CapModel:
    """Markers ``p_head_markers`` (N, 3) in the head frame with their ``labels``; eyes ``p_head_eyes``."""

    person: str
    labels: tuple[str, ...]
    p_head_markers: np.ndarray
    p_head_eyes: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        p = np.asarray(self.p_head_markers, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
            raise CapModelError(f"cap of {self.person!r}: need (N>=3, 3) marker positions, got {p.shape}")
        if len(self.labels) != p.shape[0]:
            raise CapModelError(f"cap of {self.person!r}: {len(self.labels)} labels for {p.shape[0]} markers")
        if len(set(self.labels)) != len(self.labels):
            raise CapModelError(f"cap of {self.person!r}: duplicated labels {self.labels}")
        if not np.all(np.isfinite(p)):
            raise CapModelError(f"cap of {self.person!r}: marker positions are not finite")
        d = self.distances()
        if np.min(d[np.triu_indices(len(p), 1)]) < 1e-3:
            raise CapModelError(f"cap of {self.person!r}: two markers closer than 1 mm")
        object.__setattr__(self, "p_head_markers", p)
        object.__setattr__(self, "p_head_eyes", np.asarray(self.p_head_eyes, dtype=float).reshape(3))

    @property
    def n(self) -> int:
        return len(self.labels)

    def distances(self) -> np.ndarray:
        """Inter-marker distances (N, N), m: what identifies unlabelled markers."""
        p = np.asarray(self.p_head_markers, dtype=float)
        return np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)

    def min_distance_gap(self) -> float:
        """Smallest difference between two inter-marker distances (m): the identification margin."""
        d = self.distances()[np.triu_indices(self.n, 1)]
        s = np.sort(d)
        return float(np.min(np.diff(s))) if len(s) > 1 else float("inf")

    def to_dict(self) -> dict:
        return {
            "person": self.person,
            "labels": list(self.labels),
            "p_head_markers_m": self.p_head_markers.round(6).tolist(),
            "p_head_eyes_m": self.p_head_eyes.round(6).tolist(),
        }


def from_person(person) -> CapModel:
    """The cap of a scene ``PersonModel`` (the scenario's knowledge)."""
    return CapModel(
        person.name,
        tuple(person.marker_labels),
        np.array(person.p_head_markers, dtype=float),
        np.array(person.p_head_eyes, dtype=float),
    )


def from_rigid_body(
    person: str,
    names: list[str | None],
    p_body_markers: np.ndarray,
    T_head_body: np.ndarray | None = None,
    p_head_eyes: np.ndarray | None = None,
) -> CapModel:
    """A Motive rigid body's marker definition (positions in the body frame) as the cap model.

    ``T_head_body`` places the rigid body's frame in the head frame (identity: the body frame is the
    head frame, as when the rigid body was created with its pivot at the head centre, X forward).
    """
    p = np.asarray(p_body_markers, dtype=float).reshape(-1, 3)
    T = np.eye(4) if T_head_body is None else np.asarray(T_head_body, dtype=float)
    labels = tuple(n if n else f"M{i + 1}" for i, n in enumerate(names))
    eyes = np.zeros(3) if p_head_eyes is None else p_head_eyes
    return CapModel(person, labels, p @ T[:3, :3].T + T[:3, 3], eyes)


def robust_layout(frames: np.ndarray, max_frames: int = 30) -> np.ndarray:
    """The markers' mean layout (N, 3) over the first valid frames, in the first valid frame's place.

    ``frames`` (F, N, 3) world positions, NaN where missing. Each of the first ``max_frames`` frames
    with every marker present is aligned to the first one (Kabsch) and the aligned positions are
    averaged with a per-marker median, so that a walking subject or a glitch does not blur the layout.
    """
    frames = np.asarray(frames, dtype=float)
    if frames.ndim != 3 or frames.shape[2] != 3:
        raise CapModelError(f"frames must be (F, N, 3), got {frames.shape}")
    valid = np.all(np.isfinite(frames), axis=(1, 2))
    idx = np.flatnonzero(valid)[:max_frames]
    if len(idx) == 0:
        raise CapModelError("no frame has every cap marker: cannot build the cap model")
    ref = frames[idx[0]]
    aligned = []
    for i in idx:
        R, t = kabsch(frames[i], ref)
        aligned.append(frames[i] @ R.T + t)
    return np.median(np.array(aligned), axis=0)


def from_static_markers(
    person: str,
    labels: tuple[str, ...],
    p_world_markers: np.ndarray,
    front: tuple[int, ...],
    back: tuple[int, ...],
    up: np.ndarray = WORLD_UP,
    p_head_eyes: np.ndarray | None = None,
) -> tuple[CapModel, np.ndarray]:
    """A head frame defined by the markers themselves, for recordings with no cap model.

    Origin: the centroid of the markers. X: from the mean of the ``back`` markers toward the mean of
    the ``front`` markers, projected on the horizontal plane (the subject is taken to look level at
    calibration). Z: world up. Y = Z x X (left). Returns the model and ``T_world_head`` of that frame.
    """
    p = np.asarray(p_world_markers, dtype=float)
    if not front or not back or set(front) & set(back):
        raise CapModelError(f"front {front} and back {back} markers must be given and distinct")
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    fwd = p[list(front)].mean(axis=0) - p[list(back)].mean(axis=0)
    fwd = fwd - up * (fwd @ up)
    if np.linalg.norm(fwd) < 1e-3:
        raise CapModelError("front and back markers are one above the other: no forward direction")
    x = fwd / np.linalg.norm(fwd)
    y = np.cross(up, x)
    R = np.column_stack([x, y, np.cross(x, y)])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p.mean(axis=0)
    p_head = (p - T[:3, 3]) @ R
    eyes = np.zeros(3) if p_head_eyes is None else p_head_eyes
    return CapModel(person, tuple(labels), p_head, eyes), T


def calibrate_looking_at(
    prior: CapModel,
    T_world_head_fit: np.ndarray,
    p_world_markers: np.ndarray,
    target_world: np.ndarray,
    up: np.ndarray = WORLD_UP,
    iterations: int = 5,
) -> tuple[CapModel, np.ndarray]:
    """Re-seat the cap on the head from a static capture while the person looks at ``target_world``.

    ``T_world_head_fit`` is the head pose fitted with the ``prior`` model and ``p_world_markers`` (N, 3)
    the mean marker positions over the capture (order of ``prior.labels``). The head keeps its origin
    and eyes offset; its X axis is turned to point from the eyes at the target, with Z as close to world
    up as possible (no roll), so a cap worn askew no longer tilts the gaze. Returns the new model and
    the calibrated ``T_world_head``.
    """
    target = np.asarray(target_world, dtype=float).reshape(3)
    T = np.asarray(T_world_head_fit, dtype=float).copy()
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    for _ in range(iterations):
        eyes = T[:3, :3] @ prior.p_head_eyes + T[:3, 3]
        d = target - eyes
        if np.linalg.norm(d) < 0.05:
            raise CapModelError("the calibration target is within 5 cm of the eyes")
        x = d / np.linalg.norm(d)
        y = np.cross(up, x)
        if np.linalg.norm(y) < 1e-6:
            raise CapModelError("the calibration target is straight above or below the eyes")
        y /= np.linalg.norm(y)
        T[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    p = np.asarray(p_world_markers, dtype=float)
    p_head = (p - T[:3, 3]) @ T[:3, :3]
    return CapModel(prior.person, prior.labels, p_head, prior.p_head_eyes), T
