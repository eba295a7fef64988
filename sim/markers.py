"""Cap markers as a motion-capture system reports them: noisy, with dropouts, unlabelled, shuffled.

``MarkerSynth.frame(T_world_head)`` places the cap model's markers with the true head pose, adds
isotropic Gaussian noise (``noise_mm``, per axis), drops each marker with probability
``dropout``, adds ``strays`` spurious points near the head (reflections), and shuffles the order.
Hand markers (one per hand the knowledge names in ``wrist_markers``, three per hand in
``hand_clusters``) join the unlabelled cloud.
Also returns the labelled positions (for NatNet's marker set; dropped ones as None).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shared_attention.scene.person import PersonModel, Posture


@dataclass(frozen=True)
class MarkerSample:
    unlabelled_m: np.ndarray  # (K, 3) shuffled, noisy, without dropped markers, with strays
    labelled_m: list[np.ndarray | None]  # per cap marker in model order; None when dropped
    labels: tuple[str, ...]
    strays_m: np.ndarray | None = None  # (S, 3) the spurious points among unlabelled_m
    wrists_m: np.ndarray | None = (
        None  # (W, 3) the hand markers (wrists, clusters) among unlabelled_m (no Motive asset)
    )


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
        """One frame; with ``posture``, the person's hand markers (knowledge ``wrist_markers`` and
        ``hand_clusters``) come in the same unlabelled cloud, with the same noise and dropout."""
        labels = self.person.marker_labels
        if occluded:
            return MarkerSample(np.zeros((0, 3)), [None] * len(labels), labels)
        p = self.person.markers_world(T_world_head)
        p = p + self.rng.normal(0.0, self.noise_m, size=p.shape) if self.noise_m > 0 else p
        keep = self.rng.random(len(p)) >= self.dropout
        labelled = [p[i] if keep[i] else None for i in range(len(p))]
        pts = p[keep]
        wrists = np.zeros((0, 3))
        if posture is not None and (self.person.wrist_markers or self.person.hand_clusters):
            w = np.vstack(list(self.person.hand_markers_world(posture).values()))
            w = w + self.rng.normal(0.0, self.noise_m, size=w.shape) if self.noise_m > 0 else w
            wrists = w[self.rng.random(len(w)) >= self.dropout]
            pts = np.vstack([pts, wrists])
        strays = np.zeros((0, 3))
        if self.strays:
            centre = T_world_head[:3, 3]
            strays = centre + self.rng.uniform(-0.3, 0.3, size=(self.strays, 3))
            pts = np.vstack([pts, strays])
        return MarkerSample(pts[self.rng.permutation(len(pts))], labelled, labels, strays, wrists)


def _to_streamed(up_axis: str) -> np.ndarray:
    """Rotation from our Z-up world (X, Y, Z up) to the streamed frame. Motive's Y up (its default):
    X the same, Y up (our Z), Z toward the viewer (our -Y); right-handed both ways."""
    if up_axis == "z":
        return np.eye(3)
    if up_axis == "y":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    raise ValueError(f"NatNet up axis must be 'y' or 'z', got {up_axis!r}")


def natnet_model(person: PersonModel, rigid_body_id: int = 1, up_axis: str = "y", cap: str = "rigid-body"):
    """NatNet model definitions of a person's cap. ``cap="rigid-body"``: a marker set and a rigid body
    (head frame; its marker layout in the streamed axes), as Motive sends an asset; ``"markers"``: no
    asset (the cap's markers stream unlabelled)."""
    return natnet_models([person], up_axis, cap, first_id=rigid_body_id)


def natnet_models(persons: list[PersonModel], up_axis: str = "y", cap: str = "rigid-body", first_id: int = 1):
    """NatNet model definitions of every person's cap: with ``cap="rigid-body"`` one marker set
    ``cap_<name>`` and one rigid body (id ``first_id + k``, in the persons' order) each."""
    from shared_attention.sim import natnet_packets as nn

    if cap == "markers":
        return nn.model_definitions([], [])
    R = _to_streamed(up_axis)
    sets, bodies = [], []
    for k, person in enumerate(persons):
        pts = [tuple(float(x) for x in R @ p) for p in person.p_head_markers]
        sets.append((f"cap_{person.name}", list(person.marker_labels)))
        bodies.append(nn.RigidBodyDef(f"cap_{person.name}", first_id + k, pts))
    return nn.model_definitions(sets, bodies)


def natnet_frame(
    frame_number: int,
    sample: MarkerSample,
    person: PersonModel,
    T_world_head: np.ndarray,
    stamp_ticks: int,
    t_s: float,
    rigid_body_id: int = 1,
    up_axis: str = "y",
    cap: str = "rigid-body",
):
    """A NatNet frame as Motive sends it, in the streamed axes (Y up by default).

    ``cap="rigid-body"`` (the cap is a Motive asset): the cap's marker set (dropped markers at the
    origin, as Motive sends occluded ones), its rigid body (the true pose), the labelled list with the
    cap's markers under the rigid body's model id and the strays and wrist markers under model id 0, and the legacy
    "other markers" list holding the cap's own markers (as in real Motive frames). ``cap="markers"``
    (no asset): every point unlabelled, model id 0 in the labelled list and in "other markers".
    ``stamp_ticks`` is the mid-exposure tick of the server's clock.
    """
    return natnet_frame_persons(
        frame_number, [(person, sample, T_world_head)], stamp_ticks, t_s, up_axis, cap, first_id=rigid_body_id
    )


def natnet_frame_persons(
    frame_number: int,
    entries: list[tuple[PersonModel, MarkerSample, np.ndarray]],
    stamp_ticks: int,
    t_s: float,
    up_axis: str = "y",
    cap: str = "rigid-body",
    first_id: int = 1,
    cloud_m: np.ndarray | None = None,
):
    """One NatNet frame of several persons' caps ``(person, sample, T_world_head)``, as
    ``natnet_frame`` lays out one: with ``cap="rigid-body"`` a marker set and a rigid body per
    person (ids as ``natnet_models``), each cap's markers under its body's model id, every loose
    point (strays, wrists) under model id 0; with ``cap="markers"`` the one unlabelled cloud
    (``cloud_m``, the same points as the Zenoh frame, or the samples' points in order)."""
    from shared_attention.scene.transforms import pose_from_T
    from shared_attention.sim import natnet_packets as nn

    R = _to_streamed(up_axis)

    def v(p) -> tuple[float, float, float]:
        q = R @ np.asarray(p, dtype=float)
        return (float(q[0]), float(q[1]), float(q[2]))

    if cap == "markers":
        cloud = cloud_m if cloud_m is not None else np.vstack([s.unlabelled_m for _, s, _ in entries])
        pts = [v(p) for p in cloud]
        lab = [(i + 1, p, False) for i, p in enumerate(pts)]  # model id 0: unlabelled
        return nn.Frame(frame_number, [], pts, [], lab, t_s, stamp_ticks)
    M = np.eye(4)
    M[:3, :3] = R
    sets, others, bodies, lab, loose = [], [], [], [], []
    for k, (person, sample, T_world_head) in enumerate(entries):
        rb_id = first_id + k
        labelled = [v(p) if p is not None else (0.0, 0.0, 0.0) for p in sample.labelled_m]
        seen = [p for p in sample.labelled_m if p is not None]
        valid = len(seen) >= 3
        err = 0.0
        if valid:
            model = person.markers_world(T_world_head)
            err = float(
                np.mean([np.linalg.norm(p - model[i]) for i, p in enumerate(sample.labelled_m) if p is not None])
            )
        pos, quat = pose_from_T(M @ T_world_head @ M.T)
        if valid:
            bodies.append(nn.RigidBodyFrame(rb_id, pos, quat, err, valid))
        lab += [((rb_id << 16) | (i + 1), labelled[i], sample.labelled_m[i] is None) for i in range(len(labelled))]
        # what belongs to no asset (strays, wrist markers) streams unlabelled: model id 0
        loose += [v(p) for extra in (sample.strays_m, sample.wrists_m) if extra is not None for p in extra]
        others += [labelled[i] for i in range(len(labelled)) if sample.labelled_m[i] is not None]
        sets.append((f"cap_{person.name}", labelled))
    n_cap = sum(len(s.labelled_m) for _, s, _ in entries)
    lab += [(n_cap + 1 + k, p, False) for k, p in enumerate(loose)]
    return nn.Frame(frame_number, sets, others, bodies, lab, t_s, stamp_ticks)
