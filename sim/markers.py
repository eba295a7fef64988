"""Cap markers as a motion-capture system reports them: noisy, with dropouts, unlabelled, shuffled.

``MarkerSynth.frame(T_world_head)`` places the cap model's markers with the true head pose, adds
isotropic Gaussian noise (``noise_mm``, per axis), drops each marker with probability
``dropout``, adds ``strays`` spurious points near the head (reflections), and shuffles the order.
Wrist markers (one per hand the knowledge names in ``wrist_markers``) join the unlabelled cloud.
Also returns the labelled positions (for NatNet's marker set; dropped ones as None).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scene.person import PersonModel, Posture


@dataclass(frozen=True)
class MarkerSample:
    unlabelled_m: np.ndarray  # (K, 3) shuffled, noisy, without dropped markers, with strays
    labelled_m: list[np.ndarray | None]  # per cap marker in model order; None when dropped
    labels: tuple[str, ...]


class MarkerSynth:
    def __init__(
        self, person: PersonModel, noise_mm: float = 0.5, dropout: float = 0.0, strays: int = 0, seed: int = 0
    ):
        if noise_mm < 0.0 or not 0.0 <= dropout <= 1.0 or strays < 0:
            raise ValueError(
                f"marker noise {noise_mm} mm must be >= 0, dropout {dropout} in [0, 1], strays {strays} >= 0"
            )
        self.person, self.noise_m, self.dropout, self.strays = person, noise_mm / 1000.0, dropout, strays
        self.rng = np.random.default_rng(seed)

    def frame(self, T_world_head: np.ndarray, occluded: bool = False, posture: Posture | None = None) -> MarkerSample:
        """One frame; with ``posture``, the person's wrist markers (knowledge ``wrist_markers``) come
        in the same unlabelled cloud, with the same noise and dropout."""
        labels = self.person.marker_labels
        if occluded:
            return MarkerSample(np.zeros((0, 3)), [None] * len(labels), labels)
        p = self.person.markers_world(T_world_head)
        p = p + self.rng.normal(0.0, self.noise_m, size=p.shape) if self.noise_m > 0 else p
        keep = self.rng.random(len(p)) >= self.dropout
        labelled = [p[i] if keep[i] else None for i in range(len(p))]
        pts = p[keep]
        if posture is not None and self.person.wrist_markers:
            w = np.array(list(self.person.wrist_markers_world(posture).values()))
            w = w + self.rng.normal(0.0, self.noise_m, size=w.shape) if self.noise_m > 0 else w
            pts = np.vstack([pts, w[self.rng.random(len(w)) >= self.dropout]])
        if self.strays:
            centre = T_world_head[:3, 3]
            pts = np.vstack([pts, centre + self.rng.uniform(-0.3, 0.3, size=(self.strays, 3))])
        return MarkerSample(pts[self.rng.permutation(len(pts))], labelled, labels)


def natnet_model(person: PersonModel, rigid_body_id: int = 1):
    """NatNet model definitions of a person's cap: a marker set and a rigid body (head frame)."""
    from sim import natnet_packets as nn

    pts = [tuple(float(x) for x in p) for p in person.p_head_markers]
    return nn.model_definitions(
        [(f"cap_{person.name}", list(person.marker_labels))],
        [nn.RigidBodyDef(f"cap_{person.name}", rigid_body_id, pts)],
    )


def natnet_frame(
    frame_number: int,
    sample: MarkerSample,
    person: PersonModel,
    T_world_head: np.ndarray,
    stamp_ns: int,
    t_s: float,
    rigid_body_id: int = 1,
):
    """A NatNet frame: the cap's marker set (dropped markers at the origin, as Motive sends
    occluded ones), the unlabelled point cloud, the cap's rigid body and its labelled markers."""
    from scene.transforms import pose_from_T
    from sim import natnet_packets as nn

    labelled = [
        (float(p[0]), float(p[1]), float(p[2])) if p is not None else (0.0, 0.0, 0.0)
        for p in sample.labelled_m
    ]
    seen = [p for p in sample.labelled_m if p is not None]
    valid = len(seen) >= 3
    err = 0.0
    if valid:
        model = person.markers_world(T_world_head)
        err = float(
            np.mean([np.linalg.norm(p - model[i]) for i, p in enumerate(sample.labelled_m) if p is not None])
        )
    pos, quat = pose_from_T(T_world_head)
    rb = nn.RigidBodyFrame(rigid_body_id, pos, quat, err, valid)
    lab = [
        ((rigid_body_id << 16) | (i + 1), labelled[i], sample.labelled_m[i] is None)
        for i in range(len(labelled))
    ]
    return nn.Frame(
        frame_number,
        [(f"cap_{person.name}", labelled)],
        [tuple(float(x) for x in p) for p in sample.unlabelled_m],
        [rb] if valid else [],
        lab,
        t_s,
        stamp_ns,
    )
