"""Which observed point is which cap marker, for markers that come unlabelled, in any order, with strays.

Three ways, cheapest first: by label (``by_labels``); by prediction from the last pose (``by_prediction``,
nearest point within a gate, each point used once); and from nothing but the cap's inter-marker
distances (``by_distances``, an interpretation tree over a k-d tree's neighbours: marker k is given a
point whose distances to the points already given agree with the model within ``tol_m``, or is
declared missing; the largest consistent assignment wins, ties broken by the distance error). An
assignment is an int array (N,) of point indices, -1 for a marker not seen.

The search by distances visits only pairs of points within the cap's span (k-d tree), so its cost
grows with the cloud's size and local density, never with its square; a frame with more than
``MAX_SEARCH_POINTS`` points is still refused before any work (the caller counts it), which bounds
a lost person's search in a flood; labels and prediction cost O(N M) and take any frame the message
allows (``interfaces.messages.MAX_MARKERS``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

#: the most points ``by_distances`` searches (a lab's cloud is 50-300 markers: a few people's caps,
#: hands, objects and strays)
MAX_SEARCH_POINTS = 1024
#: up to this many points ``by_distances`` tests candidates on a table of every pair's distances
#: (a search near the last pose: a few dozen points); above it, on a k-d tree's neighbours
DENSE_MAX_POINTS = 48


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


def _neighbours(points: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every point's neighbours within ``radius_m``, as CSR ``(start (M+1,), index, distance_m)``.

    A k-d tree gives only the pairs a cap can span, so the cost grows with the cloud's size and its
    local density, never with its square (3000 markers spread over a room stay cheap).
    """
    m = len(points)
    pairs = cKDTree(points).query_pairs(radius_m, output_type="ndarray")
    a = np.concatenate([pairs[:, 0], pairs[:, 1]])
    b = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.argsort(a, kind="stable")
    a, b = a[order], b[order]
    d = np.linalg.norm(points[a] - points[b], axis=1)
    return np.searchsorted(a, np.arange(m + 1)), b, d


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
    stops after ``max_nodes`` tree nodes so that a cloud of strays cannot stall the tracker; a marker's
    candidates are the neighbours (k-d tree, within the cap's span) of a point already given, so no
    array is M x M.
    """
    n, m = len(model_dist), len(points)
    if m < min_markers or m > MAX_SEARCH_POINTS:
        return []
    points = np.asarray(points, dtype=float)
    if m <= DENSE_MAX_POINTS:  # few points (a search near the last pose): every pair's distance at once
        d_pts = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
        # fits[i][k][j]: the points that can be marker k when marker i is point j
        fits = np.abs(d_pts[None, None] - model_dist[:, :, None, None]) < tol_m
        np.einsum("ikjj->ikj", fits)[...] = False  # a point is never two markers
    else:
        fits = None
        start, nbr, nbr_d = _neighbours(points, float(np.max(model_dist)) + tol_m)
    best_count = [min_markers]
    sols: list[tuple[int, float, np.ndarray]] = []
    assign = np.full(n, -1, dtype=int)
    nodes = [0]
    free = np.ones(m, dtype=bool)

    def record(count: int) -> None:
        got = np.flatnonzero(assign >= 0)
        q = points[assign[got]]
        e = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=2)
        iu = np.triu_indices(len(got), 1)
        err = float(np.sum((e[iu] - model_dist[np.ix_(got, got)][iu]) ** 2))
        if count > best_count[0]:
            best_count[0] = count
            sols[:] = [x for x in sols if x[0] >= count - 1]
        sols.append((count, err, assign.copy()))

    def candidates(k: int) -> np.ndarray:
        given = np.flatnonzero(assign[:k] >= 0)
        if len(given) == 0:
            return np.flatnonzero(free)
        if fits is not None:
            ok = free.copy()
            for i in given:
                ok &= fits[i, k, assign[i]]
            return np.flatnonzero(ok)
        i0 = given[0]
        j0 = assign[i0]
        s, t = start[j0], start[j0 + 1]
        cand = nbr[s:t][np.abs(nbr_d[s:t] - model_dist[i0, k]) < tol_m]
        cand = cand[free[cand]]
        for i in given[1:]:
            if len(cand) == 0:
                break
            dist = np.linalg.norm(points[cand] - points[assign[i]], axis=1)
            cand = cand[np.abs(dist - model_dist[i, k]) < tol_m]
        return cand

    def dfs(k: int, count: int) -> None:
        nodes[0] += 1
        if nodes[0] > max_nodes:
            return
        if k == n:
            if count >= max(min_markers, best_count[0] - 1):
                record(count)
            return
        if count + (n - k) < max(min_markers, best_count[0] - 1):
            return  # cannot reach a recorded size any more
        for j in candidates(k):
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
