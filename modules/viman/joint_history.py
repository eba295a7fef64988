"""The neck's joint state over the last seconds, interpolated at an image's timestamp, so that a
camera that moves with the head is placed in the world where it was when the image was taken."""

from __future__ import annotations

import bisect
from collections import deque

import numpy as np
from shared_attention.scene.joints import joint_positions


class JointHistory:
    """Samples ``(stamp_ns, positions)`` of the named joints, kept for ``horizon_s``."""

    def __init__(self, names: tuple[str, ...] = ("pan", "tilt"), horizon_s: float = 3.0, max_gap_s: float = 0.1):
        self.names = tuple(names)
        self.horizon_ns = int(horizon_s * 1e9)
        self.max_gap_ns = int(max_gap_s * 1e9)
        self._t: deque[int] = deque()
        self._q: deque[np.ndarray] = deque()

    def __len__(self) -> int:
        return len(self._t)

    def add(self, stamp_ns: int, names: list[str], positions_rad: list[float]) -> None:
        """Add one sample; raises ``ValueError`` when a joint is missing or the lengths differ."""
        q = joint_positions(names, positions_rad, self.names)
        if not np.all(np.isfinite(q)):
            raise ValueError("joint positions not finite")
        if self._t and stamp_ns <= self._t[-1]:
            if stamp_ns == self._t[-1]:
                self._q[-1] = q
                return
            i = bisect.bisect_left(self._t, stamp_ns)  # out of order: insert in place
            self._t.insert(i, stamp_ns)
            self._q.insert(i, q)
        else:
            self._t.append(stamp_ns)
            self._q.append(q)
        while self._t and self._t[-1] - self._t[0] > self.horizon_ns:
            self._t.popleft()
            self._q.popleft()

    def at(self, stamp_ns: int) -> np.ndarray:
        """Joint positions at ``stamp_ns``: linear between the samples around it, extrapolated by
        up to ``max_gap_s`` past the newest; raises ``LookupError`` (saying how far) otherwise."""
        if not self._t:
            raise LookupError("no joint state received yet")
        t = self._t
        if stamp_ns >= t[-1]:
            gap = stamp_ns - t[-1]
            if gap > self.max_gap_ns:
                raise LookupError(f"newest joint state is {gap / 1e9:.3f} s older than the image")
            if len(t) >= 2 and t[-1] > t[-2]:
                v = (self._q[-1] - self._q[-2]) / (t[-1] - t[-2])
                return self._q[-1] + v * gap
            return self._q[-1].copy()
        if stamp_ns < t[0]:
            gap = t[0] - stamp_ns
            if gap > self.max_gap_ns:
                raise LookupError(f"image is {gap / 1e9:.3f} s older than the joint history")
            return self._q[0].copy()
        i = bisect.bisect_right(t, stamp_ns)
        t0, t1 = t[i - 1], t[i]
        if t1 - t0 > 2 * self.max_gap_ns:
            raise LookupError(f"joint state has a {(t1 - t0) / 1e9:.3f} s gap at the image's time")
        w = (stamp_ns - t0) / (t1 - t0)
        return (1.0 - w) * self._q[i - 1] + w * self._q[i]
