"""Wrist markers among the points the cap did not take: one per hand the knowledge names.

Each hand keeps the marker nearest to where its wrist last was (the knowledge's posture at the
start), within ``gate_m``; a hand not seen for ``reacquire_s`` searches a wider ``reacquire_m``.
Points within ``head_clear_m`` of the head centre are left alone (cap markers the cap fit refused,
reflections on the cap). Hands come out for ``hold_s`` after they were last seen.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shared_attention.modules.mocap_client.hand_clusters import HandClusterTracker
from shared_attention.scene.person import PersonModel


@dataclass
class WristTracker:
    sides: tuple[str, ...]
    start_world_m: dict[str, np.ndarray]
    gate_m: float = 0.08
    reacquire_m: float = 0.35
    reacquire_s: float = 0.3
    head_clear_m: float = 0.16
    hold_s: float = 0.5
    last_m: dict[str, np.ndarray] = field(default_factory=dict)
    seen_ns: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.last_m = {s: np.asarray(self.start_world_m[s], dtype=float).copy() for s in self.sides}

    def step(
        self, stamp_ns: int, p_world: np.ndarray, free: np.ndarray, p_head_m: np.ndarray | None
    ) -> dict[str, tuple[np.ndarray, float]]:
        """``p_world`` (N, 3), ``free`` (N,) the points no cap took -> side: (wrist world m, age s)."""
        if len(p_world) and p_head_m is not None:
            free = free & (np.linalg.norm(p_world - p_head_m, axis=1) > self.head_clear_m)
        pairs = []
        for side in self.sides:
            if not len(p_world):
                break
            d = np.linalg.norm(p_world - self.last_m[side], axis=1)
            lost = stamp_ns - self.seen_ns.get(side, -(2**62)) > self.reacquire_s * 1e9
            gate = self.reacquire_m if lost else self.gate_m
            for i in np.nonzero(free & (d <= gate))[0]:
                pairs.append((float(d[i]), side, int(i)))
        taken_side, taken_point = set(), set()
        for _, side, i in sorted(pairs):
            if side in taken_side or i in taken_point:
                continue
            taken_side.add(side)
            taken_point.add(i)
            self.last_m[side] = p_world[i].copy()
            self.seen_ns[side] = stamp_ns
        out = {}
        for side in self.sides:
            if side in self.seen_ns:
                age = max(0.0, (stamp_ns - self.seen_ns[side]) * 1e-9)
                if age <= self.hold_s:
                    out[side] = (self.last_m[side].copy(), age)
        return out


def hand_trackers(persons: list[PersonModel], tracked) -> tuple[dict[str, WristTracker], dict[str, HandClusterTracker]]:
    """Per tracked person (a name in ``tracked``), the wrist tracker and the hand cluster tracker
    their knowledge asks for."""
    wrists = {p.name: WristTracker(p.wrist_markers, p.wrist_markers_world()) for p in persons if p.wrist_markers}
    clusters = {
        p.name: HandClusterTracker(p.hand_clusters, p.p_hand_cluster, p.T_world_hands())
        for p in persons
        if p.hand_clusters
    }
    return (
        {n: t for n, t in wrists.items() if n in tracked},
        {n: t for n, t in clusters.items() if n in tracked},
    )
