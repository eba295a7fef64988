"""Hand clusters among the points the cap did not take: a rigid cluster of 3 markers per hand.

Each marker of a cluster is known by its two distances to the others (the knowledge's layout,
``p_hand_cluster``, refuses layouts whose distances are within 4 mm). A hand's candidates are the
free points within ``gate_m`` of where its centre last was (the knowledge's posture at the start;
``reacquire_m`` once it has not been seen for ``reacquire_s``), away from the head; every ordered
triple whose three distances match the layout's within ``tol_m`` is fitted onto the layout with
the one Kabsch (``scene.rigid.kabsch``), and the triple with the smallest rms wins if that rms is
under ``max_rms_m`` and, while the hand is tracked, its fit turns the hand by at most
``max_turn_deg`` from the last one (three loose points can match three distances by chance).
Two hands never share a point. A hand with fewer than 3 markers seen keeps its last fit for
``hold_s`` (its age grows).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import permutations

import numpy as np
from shared_attention.scene.rigid import kabsch


@dataclass(frozen=True)
class HandFit:
    T_world_hand: np.ndarray  # 4x4: the hand frame (centre of the hand) in the world
    rms_m: float
    points: tuple[int, int, int]  # indices of the cloud's points, in layout order


@dataclass
class HandClusterTracker:
    sides: tuple[str, ...]
    layout_hand_m: np.ndarray  # (3, 3) the cluster's markers in the hand frame
    start_T_world_hand: dict[str, np.ndarray]
    gate_m: float = 0.12
    reacquire_m: float = 0.40
    reacquire_s: float = 0.3
    head_clear_m: float = 0.16
    tol_m: float = 0.006
    max_rms_m: float = 0.004
    hold_s: float = 0.5
    max_turn_deg: float = 45.0
    last: dict[str, np.ndarray] = field(default_factory=dict)
    seen_ns: dict[str, int] = field(default_factory=dict)
    rms_m: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.layout_hand_m = np.asarray(self.layout_hand_m, dtype=float)
        if self.layout_hand_m.shape != (3, 3):
            raise ValueError(f"a hand cluster has 3 markers (3, 3), got {self.layout_hand_m.shape}")
        self._d = np.linalg.norm(self.layout_hand_m[:, None] - self.layout_hand_m[None], axis=2)
        self.last = {s: np.asarray(self.start_T_world_hand[s], dtype=float).copy() for s in self.sides}

    def fit(self, p_world: np.ndarray, candidates: np.ndarray, R_near: np.ndarray | None = None) -> HandFit | None:
        """The best fit of the layout on three of ``candidates`` (indices into ``p_world``); with
        ``R_near``, only fits within ``max_turn_deg`` of that orientation."""
        min_cos = np.cos(np.radians(self.max_turn_deg))
        best: HandFit | None = None
        if len(candidates) < 3:
            return None
        pts = p_world[candidates]
        d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        L = self._d
        for i, j, k in permutations(range(len(candidates)), 3):
            if (
                abs(d[i, j] - L[0, 1]) > self.tol_m
                or abs(d[i, k] - L[0, 2]) > self.tol_m
                or abs(d[j, k] - L[1, 2]) > self.tol_m
            ):
                continue
            obs = pts[[i, j, k]]
            R, t = kabsch(self.layout_hand_m, obs)
            if R_near is not None and (np.trace(R_near.T @ R) - 1.0) / 2.0 < min_cos:
                continue
            rms = float(np.sqrt(np.mean(np.sum((self.layout_hand_m @ R.T + t - obs) ** 2, axis=1))))
            if rms <= self.max_rms_m and (best is None or rms < best.rms_m):
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = R, t
                best = HandFit(T, rms, (int(candidates[i]), int(candidates[j]), int(candidates[k])))
        return best

    def step(
        self, stamp_ns: int, p_world: np.ndarray, free: np.ndarray, p_head_m: np.ndarray | None
    ) -> dict[str, tuple[np.ndarray, float]]:
        """``p_world`` (N, 3), ``free`` (N,) the points no cap took (the hands' points are marked
        taken on return) -> side: (T_world_hand, age s)."""
        p_world = np.asarray(p_world, dtype=float).reshape(-1, 3)
        clear = np.ones(len(p_world), dtype=bool)
        if len(p_world) and p_head_m is not None:
            clear = np.linalg.norm(p_world - p_head_m, axis=1) > self.head_clear_m
        for side in self.sides:
            if not len(p_world):
                break
            lost = stamp_ns - self.seen_ns.get(side, -(2**62)) > self.reacquire_s * 1e9
            gate = self.reacquire_m if lost else self.gate_m
            near = np.nonzero(free & clear & (np.linalg.norm(p_world - self.last[side][:3, 3], axis=1) <= gate))[0]
            f = self.fit(p_world, near, None if lost else self.last[side][:3, :3])
            if f is None:
                continue
            free[list(f.points)] = False
            self.last[side], self.seen_ns[side], self.rms_m[side] = f.T_world_hand, stamp_ns, f.rms_m
        out = {}
        for side in self.sides:
            if side in self.seen_ns:
                age = max(0.0, (stamp_ns - self.seen_ns[side]) * 1e-9)
                if age <= self.hold_s:
                    out[side] = (self.last[side].copy(), age)
        return out
