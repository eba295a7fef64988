"""The last guard before a joint command leaves: range, speed and acceleration, per tick.

The planner already keeps every move inside the limits; this guard makes that a guarantee for
what is actually sent, whatever happens upstream (a plan from a stale state, a tick that came
late). It works on the discrete command sequence, so the finite differences that a test or the
robot sees are bounded: ``|p_k - p_{k-1}| / dt_k <= v_max`` and the change of that velocity over
the mean of two intervals ``<= a_max``. Near the range ends it brakes so that it can always stop
inside the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shared_attention.modules.head_ctrl.trajectory import JointBounds

#: the room ahead, as a multiple of the bound on the braking distance, beyond which the guard need
#: not compute the stoppable speeds (the bound holds exactly; the margin covers their rounding)
FAR_MARGIN = 1.01


@dataclass
class LimitGuard:
    """Per-joint state of the last command sent (position and finite-difference velocity)."""

    bounds: list[JointBounds]
    p: np.ndarray | None = None
    v: np.ndarray | None = None
    dt_prev: float | None = None

    def reset(self, p: np.ndarray, v: np.ndarray | None = None) -> None:
        self.p = np.array([np.clip(x, b.lo_rad, b.hi_rad) for x, b in zip(p, self.bounds, strict=True)])
        v0 = np.zeros(len(self.bounds)) if v is None else np.asarray(v, dtype=float)
        self.v = np.array(
            [np.clip(x, -b.velocity_rad_s, b.velocity_rad_s) for x, b in zip(v0, self.bounds, strict=True)]
        )
        self.dt_prev = None

    def step(self, p_wanted, dt: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """The position to send now for ``p_wanted``, its velocity, and whether it was limited.
        Plain floats inside: a 2-joint step on numpy scalars cost several times as much."""
        if self.p is None or self.v is None:
            self.reset(p_wanted)
            return self.p.copy(), self.v.copy(), False
        dt = max(float(dt), 1e-6)
        dv_dt = 0.5 * (dt + (self.dt_prev if self.dt_prev is not None else dt))
        p_out, v_out = [], []
        limited = False
        for b, p_last, v_last, want in zip(self.bounds, self.p.tolist(), self.v.tolist(), p_wanted, strict=True):
            want = float(want)
            v = (want - p_last) / dt
            a, dv = b.acceleration_rad_s2, b.acceleration_rad_s2 * dv_dt
            room = b.hi_rad - p_last if v >= 0.0 else p_last - b.lo_rad  # ahead of the motion
            if room >= FAR_MARGIN * (dt * abs(v) + v * v / (2.0 * a)) + 1e-12:
                # far from the edge ahead: the speed stoppable there exceeds v (``braking_distance``
                # is at most dt v + v^2 / 2a), the one behind bounds the other sign: speed alone
                v = min(max(v, -b.velocity_rad_s), b.velocity_rad_s)
            else:
                # the fastest speed from which the discrete sequence can still stop inside the range
                v_hi = _stoppable(max(b.hi_rad - p_last, 0.0), a, dt)
                v_lo = _stoppable(max(p_last - b.lo_rad, 0.0), a, dt)
                v = min(max(v, -min(b.velocity_rad_s, v_lo)), min(b.velocity_rad_s, v_hi))
            v = min(max(v, v_last - dv), v_last + dv)  # acceleration wins over braking
            p = min(max(p_last + v * dt, b.lo_rad), b.hi_rad)
            v_out.append((p - p_last) / dt)
            p_out.append(p)
            limited = limited or abs(p - want) > 1e-9
        self.p, self.v, self.dt_prev = np.array(p_out), np.array(v_out), dt
        return self.p.copy(), self.v.copy(), limited


def braking_distance(v: float, a: float, dt: float) -> float:
    """Distance covered by one tick at ``v`` and then braking by ``a dt`` per tick down to 0."""
    n = int(v // (a * dt))
    return dt * (v + n * v - a * dt * n * (n + 1) / 2.0)


def _stoppable(room: float, a: float, dt: float) -> float:
    """Largest speed v such that one tick at v and then braking by ``a dt`` per tick (v - a dt,
    v - 2 a dt, ... down to 0) stays within ``room``.

    ``braking_distance`` is continuous and piecewise linear in v, with kinks at the multiples of
    ``c = a dt`` where it is ``dt c n (n + 1) / 2``: find the piece, then solve it (closed form: it
    runs four times a tick at 100 Hz, where a bisection cost half of the tick)."""
    if room <= 0.0:
        return 0.0
    c = a * dt
    if c <= 0.0:
        return room / dt
    x = room / (dt * c)  # the kinks at n (n + 1) / 2 in these units
    n = max(int((math.sqrt(1.0 + 8.0 * x) - 1.0) / 2.0), 0)
    while (n + 1) * (n + 2) / 2.0 <= x:  # the square root's rounding, at a kink
        n += 1
    while n > 0 and n * (n + 1) / 2.0 > x:
        n -= 1
    v = (room / dt + c * n * (n + 1) / 2.0) / (n + 1)
    while v > 0.0 and braking_distance(v, a, dt) > room:  # never a hair over the room
        v = math.nextafter(v, 0.0)
    return v
