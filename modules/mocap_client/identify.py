"""Which observed point is which cap marker, for markers that come unlabelled, in any order, with strays.

Three ways, cheapest first: by label (``by_labels``); by prediction from the last pose (``by_prediction``,
nearest point within a gate, each point used once); and from nothing but the cap's inter-marker
distances (``by_distances``, an interpretation tree: marker k is given a point whose distances to the
points already given agree with the model within ``tol_m``, or is declared missing; the largest
consistent assignment wins, ties broken by the distance error). An assignment is an int array (N,)
of point indices, -1 for a marker not seen.

The search by distances costs O(M^2) in the M points of a frame (the distance matrix and one
compatibility mask per marker pair), so a frame with more than ``MAX_SEARCH_POINTS`` points is
refused before any work (the caller counts it); labels and prediction cost O(N M) and take any
frame the message allows (``interfaces.messages.MAX_MARKERS``).
"""

from __future__ import annotations

import numpy as np

#: the most points ``by_distances`` searches (a cap has 4-8 markers; a few people and strays fit)
MAX_SEARCH_POINTS = 256


def by_labels(cap_labels: tuple[str, ...], labels: list[str], valid: np.ndarray) -> np.ndarray:
    """Match frame labels to cap labels. ``"alice:C1"`` and ``"Cap_C1"`` style prefixes also match.

    A label seen twice keeps its first valid occurrence. ``valid`` (M,) marks the usable points.
    """
    assign = np.full(len(cap_labels), -1, dtype=int)
    where = {lab: i for i, lab in enumerate(cap_labels)}
    for j, lab in enumerate(labels):
        if not valid[j]:
            continue
        k = where.get(lab)
        if k is None:
            for sep in (":", "_", "/"):
                if sep in lab:
                    k = where.get(lab.rsplit(sep, 1)[1])
                    if k is not None:
                        break
        if k is not None and assign[k] < 0:
            assign[k] = j
    return assign


def by_prediction(predicted: np.ndarray, points: np.ndarray, gate_m: float) -> np.ndarray:
    """Each predicted marker (N, 3) takes the nearest free point within ``gate_m``, closest pairs first."""
    n = len(predicted)
    assign = np.full(n, -1, dtype=int)
    if len(points) == 0:
        return assign
    d = np.linalg.norm(predicted[:, None, :] - points[None, :, :], axis=2)
    near = np.argmin(d, axis=1)
    dn = d[np.arange(n), near]
    if len(set(near[dn < gate_m].tolist())) == int(np.sum(dn < gate_m)):  # no conflicts: the common case
        ok = dn < gate_m
        assign[ok] = near[ok]
        return assign
    order = np.argsort(d, axis=None)
    used = np.zeros(len(points), dtype=bool)
    for flat in order:
        i, j = divmod(int(flat), len(points))
        if d[i, j] >= gate_m:
            break
        if assign[i] < 0 and not used[j]:
            assign[i] = j
            used[j] = True
    return assign


def by_distances(
    model_dist: np.ndarray,
    points: np.ndarray,
    tol_m: float,
    max_nodes: int = 20000,
    max_solutions: int = 16,
    min_markers: int = 3,
) -> list[np.ndarray]:
    """Assignments consistent with the cap's inter-marker distances, the largest first.

    Returns up to ``max_solutions`` assignments with the largest number of markers found (>= 3) or one
    fewer (a stray that happens to fit the distances must not hide the true assignment: the caller's
    rigid fit decides), most markers and best distance agreement first; empty when none. The search
    stops after ``max_nodes`` tree nodes so that
    a cloud of strays cannot stall the tracker.
    """
    n, m = len(model_dist), len(points)
    if m < min_markers or m > MAX_SEARCH_POINTS:
        return []
    e = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    compat = [[None if i == k else (np.abs(e - model_dist[i, k]) < tol_m) for k in range(n)] for i in range(n)]
    best_count = [min_markers]
    sols: list[tuple[int, float, np.ndarray]] = []
    assign = np.full(n, -1, dtype=int)
    nodes = [0]
    free = np.ones(m, dtype=bool)

    def record(count: int) -> None:
        got = np.flatnonzero(assign >= 0)
        err = 0.0
        for a in range(len(got)):
            for b in range(a + 1, len(got)):
                i, k = got[a], got[b]
                err += (e[assign[i], assign[k]] - model_dist[i, k]) ** 2
        if count > best_count[0]:
            best_count[0] = count
            sols[:] = [x for x in sols if x[0] >= count - 1]
        sols.append((count, err, assign.copy()))

    def dfs(k: int, count: int) -> None:
        nodes[0] += 1
        if nodes[0] > max_nodes:
            return
        if k == n:
            if count >= max(min_markers, best_count[0] - 1):
                record(count)
            return
        mask = free.copy()
        for i in range(k):
            if assign[i] >= 0:
                mask &= compat[i][k][assign[i]]
        for j in np.flatnonzero(mask):
            assign[k] = j
            free[j] = False
            dfs(k + 1, count + 1)
            free[j] = True
            assign[k] = -1
            if nodes[0] > max_nodes:
                return
        if count + (n - k - 1) >= best_count[0] - 1:
            dfs(k + 1, count)

    dfs(0, 0)
    sols.sort(key=lambda s: (-s[0], s[1]))
    return [s[2] for s in sols[:max_solutions]]
