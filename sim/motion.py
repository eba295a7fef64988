"""Human-like motion primitives: the minimum-jerk profile and a smooth, seeded jitter.

Both are pure functions of time, so any task of the simulator can sample the world at any instant
and get the same answer (deterministic for a seed, independent of the sampling rate).
"""

from __future__ import annotations

import numpy as np


def min_jerk(tau: float) -> float:
    """The minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau clipped to [0, 1]
    (Flash and Hogan 1985): zero velocity and acceleration at both ends."""
    t = min(max(tau, 0.0), 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


class Jitter:
    """A smooth random signal of ``dims`` channels with a given RMS: a sum of sinusoids with seeded
    frequencies (``f_lo_hz`` to ``f_hi_hz``) and phases. Continuous in t, zero mean."""

    def __init__(self, seed: int, dims: int, rms: float, n_waves: int = 4, f_lo_hz: float = 0.3, f_hi_hz: float = 3.0):
        rng = np.random.default_rng(seed)
        self.freq_hz = rng.uniform(f_lo_hz, f_hi_hz, size=(dims, n_waves))
        self.phase = rng.uniform(0.0, 2.0 * np.pi, size=(dims, n_waves))
        w = rng.uniform(0.5, 1.0, size=(dims, n_waves))
        # the RMS of sum a_k sin(...) is sqrt(sum a_k^2 / 2)
        self.amp = w * (rms / np.sqrt((w**2).sum(axis=1, keepdims=True) / 2.0))

    def __call__(self, t_s: float) -> np.ndarray:
        return (self.amp * np.sin(2.0 * np.pi * self.freq_hz * t_s + self.phase)).sum(axis=1)
