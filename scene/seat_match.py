"""Faces to declared persons by where they sit: an optimal assignment of observed heads to the persons'
predicted heads (the last track, else the seat's nominal head), within a gate, never by order in the
image. Shared by the person sources that see faces (face_tracker, ros4hri_persons)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

#: a face farther than this from a person's predicted head is not that person's (m)
GATE_M = 0.35


def assign(predicted_m: np.ndarray, observed_m: np.ndarray, gate_m: float = GATE_M) -> dict[int, int]:
    """``{observation: person}`` minimising the summed distance between observed (M, 3) and predicted
    (N, 3) head positions, pairs beyond ``gate_m`` left out.

    >>> assign(np.array([[0.0, 0.0, 1.2], [1.0, 0.0, 1.2]]), np.array([[1.05, 0.0, 1.2], [0.0, 0.1, 1.2]]))
    {0: 1, 1: 0}
    """
    predicted_m = np.asarray(predicted_m, dtype=float).reshape(-1, 3)
    observed_m = np.asarray(observed_m, dtype=float).reshape(-1, 3)
    if len(predicted_m) == 0 or len(observed_m) == 0:
        return {}
    d = np.linalg.norm(observed_m[:, None, :] - predicted_m[None, :, :], axis=2)
    big = 1e6
    rows, cols = linear_sum_assignment(np.where(d <= gate_m, d, big))
    return {int(r): int(c) for r, c in zip(rows, cols, strict=True) if d[r, c] <= gate_m}
