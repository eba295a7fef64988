"""Which observed point is which cap marker, for markers that come unlabelled, in any order, with strays.

Three ways, cheapest first: by label (``by_labels``); by prediction from the last pose (``by_prediction``,
nearest point within a gate, each point used once); and from nothing but the cap's inter-marker
distances (``by_distances``, an interpretation tree grown a marker at a time over every partial
assignment at once: marker k is given a point whose distances to the points already given agree
with the model within ``tol_m``, or is declared missing; the largest consistent assignment wins, ties
broken by the distance error). An assignment is an int array (N,) of point indices, -1 for a marker
not seen.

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
    e = predicted[:, None, :] - points[None, :, :]
    d2 = np.einsum("nmi,nmi->nm", e, e)  # squared distances: the same order, no square roots
    gate2 = gate_m * gate_m
    near = np.argmin(d2, axis=1)
    ok = d2[np.arange(n), near] < gate2
    hits = near[ok]
    if len(set(hits.tolist())) == len(hits):  # no conflicts: the common case
        assign[ok] = hits
        return assign
    order = np.argsort(d2, axis=None)
    used = np.zeros(len(points), dtype=bool)
    for flat in order:
        i, j = divmod(int(flat), len(points))
        if d2[i, j] >= gate2:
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
    stops after ``max_nodes`` tree nodes (a few points: keeps that many partial assignments a
    marker) so that a cloud of strays cannot stall the tracker; a marker's candidates are the
    neighbours (k-d tree, within the cap's span) of a point already given, so no array is M x M.
    """
    m = len(points)
    if m < min_markers or m > MAX_SEARCH_POINTS:
        return []
    points = np.asarray(points, dtype=float)
    found = _assignments(model_dist, points, tol_m, max_nodes, min_markers)
    if not len(found):
        return []
    count, err = np.sum(found >= 0, axis=1), _distance_errors(model_dist, points, found)
    order = np.lexsort((err, -count))  # stable: equal keys keep the depth-first order
    return list(found[order[:max_solutions]])


def _distance_errors(model_dist: np.ndarray, points: np.ndarray, found: np.ndarray) -> np.ndarray:
    """Per assignment (K, N): the sum of squared differences between the given points' distances and
    the model's."""
    q = points[np.maximum(found, 0)]  # (K, N, 3)
    e = np.linalg.norm(q[:, :, None, :] - q[:, None, :, :], axis=3)
    both = (found >= 0)[:, :, None] & (found >= 0)[:, None, :]
    both &= np.triu(np.ones(both.shape[1:], dtype=bool), 1)
    return np.sum(np.where(both, (e - model_dist) ** 2, 0.0), axis=(1, 2))


def _assignments(
    model_dist: np.ndarray, points: np.ndarray, tol_m: float, max_states: int, min_markers: int
) -> np.ndarray:
    """The interpretation tree, a level (a marker) at a time over every partial assignment at once:
    marker k is given each point whose distances to the points already given agree with the model
    within ``tol_m``, or is declared missing. Keeps every assignment of the largest size (>=
    ``min_markers``) or one fewer, in depth-first order (lowest point first, missing last); at most
    ``max_states`` partial assignments a level. A few numpy calls a marker, not a Python call a node."""
    n, m = len(model_dist), len(points)
    candidates = _pair_table if m <= DENSE_MAX_POINTS else _neighbour_lists
    grow = candidates(model_dist, points, tol_m)
    states = np.zeros((1, 0), dtype=int)
    for k in range(n):
        s_idx, j_idx = grow(states, k)
        grown = np.concatenate([states[s_idx], j_idx[:, None]], axis=1)
        missed = np.concatenate([states, np.full((len(states), 1), -1)], axis=1)
        states = np.concatenate([grown, missed])
        count = np.sum(states >= 0, axis=1)
        floor = max(min_markers, int(count.max(initial=0)) - 1)  # the best so far can only grow
        states = states[count + (n - k - 1) >= floor][:max_states]
    count = np.sum(states >= 0, axis=1)
    states = states[count >= max(min_markers, int(count.max(initial=0)) - 1)]
    return states[np.lexsort(np.where(states < 0, m, states).T[::-1])]


def _pair_table(model_dist: np.ndarray, points: np.ndarray, tol_m: float):
    """Candidates from every pair's distance (a few points: a search near the last pose)."""
    d_pts = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    # fits[i, k, j, l]: point l can be marker k when marker i is point j (never the same point)
    fits = np.abs(d_pts[None, None] - model_dist[:, :, None, None]) < tol_m
    np.einsum("ikjj->ikj", fits)[...] = False

    def grow(states: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        ok = np.ones((len(states), len(points)), dtype=bool)
        for i in range(k):
            given = states[:, i]
            ok &= fits[i, k][np.maximum(given, 0)] | (given < 0)[:, None]
        return np.nonzero(ok)

    return grow


def _neighbour_lists(model_dist: np.ndarray, points: np.ndarray, tol_m: float):
    """Candidates among a k-d tree's neighbours of the first point given (a whole cloud: no M x M)."""
    m = len(points)
    start, nbr, nbr_d = _neighbours(points, float(np.max(model_dist)) + tol_m)

    def grow(states: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        given = states >= 0
        anyone = given.any(axis=1) if k else np.zeros(len(states), dtype=bool)
        empty = np.flatnonzero(~anyone)  # nothing given yet: every point
        s_all, j_all = np.repeat(empty, m), np.tile(np.arange(m), len(empty))
        led = np.flatnonzero(anyone)
        i0 = np.argmax(given[led], axis=1) if k else np.zeros(0, dtype=int)
        j0 = states[led, i0]
        lo, hi = start[j0], start[j0 + 1]
        length = hi - lo
        s_nb = np.repeat(led, length)
        flat = np.repeat(lo - np.cumsum(length) + length, length) + np.arange(int(length.sum()))
        j_nb = nbr[flat]
        keep = np.abs(nbr_d[flat] - model_dist[np.repeat(i0, length), k]) < tol_m
        s_nb, j_nb = s_nb[keep], j_nb[keep]
        for i in range(k):
            if not len(s_nb):
                break
            other = states[s_nb, i]
            d = np.linalg.norm(points[j_nb] - points[np.maximum(other, 0)], axis=1)
            ok = (other < 0) | ((np.abs(d - model_dist[i, k]) < tol_m) & (other != j_nb))
            s_nb, j_nb = s_nb[ok], j_nb[ok]
        s_idx, j_idx = np.concatenate([s_all, s_nb]), np.concatenate([j_all, j_nb])
        order = np.lexsort((j_idx, s_idx))
        return s_idx[order], j_idx[order]

    return grow
