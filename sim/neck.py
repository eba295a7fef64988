"""The neck plant: two joints tracking position set-points under velocity and acceleration limits.

Each joint is a double integrator. Per step, the velocity it wants is the command's feed-forward
velocity plus a proportional term, capped by the velocity limit and by the speed from which it
can still stop at the set-point (sqrt(2 a d)); the velocity then moves toward it by at most
``a dt``. Positions stay inside the joint limits (velocity zeroed at a limit). A short history of
states gives the joint angles at any recent instant (for a camera image's timestamp).
"""

from __future__ import annotations

from collections import deque

import numpy as np
from shared_attention.scene.robot import JOINT_NAMES, NeckLimits


class NeckPlant:
    def __init__(
        self,
        limits: NeckLimits,
        pan_rad: float,
        tilt_rad: float,
        gain_per_s: float = 12.0,
        history: int = 256,
    ):
        self.limits = limits
        self.gain = gain_per_s
        self.q = np.array(limits.clamp(pan_rad, tilt_rad), dtype=float)
        self.v = np.zeros(2)
        self.q_cmd = self.q.copy()
        self.v_ff = np.zeros(2)
        self.lo = np.array([limits.pan_rad[0], limits.tilt_rad[0]])
        self.hi = np.array([limits.pan_rad[1], limits.tilt_rad[1]])
        self.clamped_commands = 0
        self._history: deque[tuple[int, np.ndarray]] = deque(maxlen=history)

    def command(self, names: list[str], position_rad: list[float], velocity_rad_s: list[float]) -> str | None:
        """Take a set-point; returns an error text (and changes nothing) when it is malformed.
        Targets outside the limits are clamped to them (and counted)."""
        if len(names) != len(position_rad) or (velocity_rad_s and len(velocity_rad_s) != len(names)):
            return (
                f"names ({len(names)}), positions ({len(position_rad)}) and velocities "
                f"({len(velocity_rad_s)}) differ in length"
            )
        unknown = [n for n in names if n not in JOINT_NAMES]
        if unknown:
            return f"unknown joints {unknown} (known: {', '.join(JOINT_NAMES)})"
        for i, n in enumerate(names):
            j = JOINT_NAMES.index(n)
            target = float(position_rad[i])
            clamped = float(np.clip(target, self.lo[j], self.hi[j]))
            if clamped != target:
                self.clamped_commands += 1
            self.q_cmd[j] = clamped
            self.v_ff[j] = float(velocity_rad_s[i]) if velocity_rad_s else 0.0
        return None

    def step(self, dt_s: float, stamp_ns: int | None = None) -> None:
        vmax, amax = self.limits.velocity_rad_s, self.limits.acceleration_rad_s2
        err = self.q_cmd - self.q
        v_stop = np.sqrt(2.0 * amax * np.abs(err)) * np.sign(err)
        v_want = np.clip(self.v_ff + self.gain * err, -vmax, vmax)
        v_want = np.where(np.abs(v_want) > np.abs(v_stop), v_stop, v_want)
        dv = np.clip(v_want - self.v, -amax * dt_s, amax * dt_s)
        v_new = self.v + dv
        q_new = self.q + 0.5 * (self.v + v_new) * dt_s
        at_limit = (q_new <= self.lo) | (q_new >= self.hi)
        self.q = np.clip(q_new, self.lo, self.hi)
        self.v = np.where(at_limit, 0.0, v_new)
        if stamp_ns is not None:
            self._history.append((stamp_ns, self.q.copy()))

    def position_at(self, stamp_ns: int) -> np.ndarray:
        """Joint angles at ``stamp_ns``, interpolated in the history (the ends are held)."""
        h = self._history
        if not h:
            return self.q.copy()
        if stamp_ns <= h[0][0]:
            return h[0][1].copy()
        if stamp_ns >= h[-1][0]:
            return h[-1][1].copy()
        stamps = np.fromiter((s for s, _ in h), dtype=np.int64, count=len(h))
        i = int(np.searchsorted(stamps, stamp_ns))
        (s0, q0), (s1, q1) = h[i - 1], h[i]
        w = (stamp_ns - s0) / max(1, s1 - s0)
        return q0 + w * (q1 - q0)
