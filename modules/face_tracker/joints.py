"""The neck's angles at an image's stamp, from the joint states received (linear between the two
around it, held for up to ``max_gap_s`` past the newest), so a head camera is placed where it was."""

from __future__ import annotations

import bisect
from collections import deque

import numpy as np


class NeckAt:
    def __init__(self, horizon_s: float = 2.0, max_gap_s: float = 0.1):
        self.horizon_ns, self.max_gap_ns = int(horizon_s * 1e9), int(max_gap_s * 1e9)
        self._t: deque[int] = deque()
        self._q: deque[np.ndarray] = deque()

    def add(self, stamp_ns: int, pan_tilt_rad: np.ndarray) -> None:
        q = np.asarray(pan_tilt_rad, float)
        if q.shape != (2,) or not np.all(np.isfinite(q)):
            raise ValueError(f"neck angles must be two finite numbers, got {q.tolist()}")
        if self._t and stamp_ns <= self._t[-1]:
            return  # late or repeated: the history only moves forward
        self._t.append(int(stamp_ns))
        self._q.append(q)
        while self._t[-1] - self._t[0] > self.horizon_ns:
            self._t.popleft()
            self._q.popleft()

    def at(self, stamp_ns: int) -> np.ndarray:
        """(pan, tilt) rad at ``stamp_ns``; ``LookupError`` saying why when it is not known."""
        if not self._t:
            raise LookupError("no joint state received yet")
        t = self._t
        if stamp_ns >= t[-1]:
            if stamp_ns - t[-1] > self.max_gap_ns:
                raise LookupError(f"newest joint state is {(stamp_ns - t[-1]) / 1e9:.3f} s older than the image")
            return self._q[-1].copy()
        if stamp_ns < t[0]:
            raise LookupError("image older than the joint history")
        i = bisect.bisect_right(t, stamp_ns)
        w = (stamp_ns - t[i - 1]) / (t[i] - t[i - 1])
        return (1.0 - w) * self._q[i - 1] + w * self._q[i]
