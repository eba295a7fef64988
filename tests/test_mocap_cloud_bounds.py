"""A marker cloud cannot freeze the tracker: identification by distances refuses clouds
over ``MAX_SEARCH_POINTS`` before any work; labels and prediction stay linear in the points."""

from __future__ import annotations

import time

import numpy as np
from shared_attention.modules.mocap_client.cap_model import from_person
from shared_attention.modules.mocap_client.identify import MAX_SEARCH_POINTS, by_distances
from shared_attention.modules.mocap_client.tracker import MultiTracker
from shared_attention.scene.scenario import load_knowledge

KNOW = load_knowledge("face_to_face")
PERSON = KNOW.persons[0]
CAP = from_person(PERSON)
T0 = PERSON.T_world_head_nominal()


def cap_markers(T: np.ndarray) -> np.ndarray:
    return CAP.p_head_markers @ T[:3, :3].T + T[:3, 3]


def test_by_distances_refuses_a_big_cloud_before_any_work():
    rng = np.random.default_rng(0)
    cloud = np.vstack([cap_markers(T0), rng.uniform(-1, 2, (2995, 3))])
    t0 = time.process_time()
    assert by_distances(CAP.distances(), cloud, 0.004) == []
    assert time.process_time() - t0 < 0.05  # (a 3000-point search built 180 MB of masks)
    small = np.vstack([cap_markers(T0), rng.uniform(-1, 2, (MAX_SEARCH_POINTS - 5, 3))])
    assert by_distances(CAP.distances(), small, 0.004)  # at the limit it still searches


def test_a_tracked_head_survives_three_3000_marker_frames():
    rng = np.random.default_rng(1)
    tracker = MultiTracker([CAP])
    stamp = 1_000_000_000
    for _ in range(5):  # acquire on clean frames
        stamp += 8_333_333
        tracker.step(stamp, cap_markers(T0))
    t0 = time.process_time()
    for _ in range(3):
        stamp += 8_333_333
        cloud = np.vstack([cap_markers(T0), rng.uniform((-1, -2, 0), (3, 2, 2.5), (2995, 3))])
        out = tracker.step(stamp, cloud[rng.permutation(len(cloud))])
        assert out and not out[0].stale and out[0].markers_used == CAP.n  # found by prediction
    assert time.process_time() - t0 < 1.0  # was 4.4 s frozen
    lost = MultiTracker([CAP])  # nothing to predict from: the search is refused and counted
    out = lost.step(stamp, rng.uniform(-1, 2, (3000, 3)))
    assert lost.trackers[PERSON.name].refused == 1


def test_the_pair_table_and_the_kd_tree_give_the_same_labellings(monkeypatch):
    """by_distances on a few points tests candidates on every pair's distance, on many on a k-d
    tree's neighbours: the same assignments, in the same order, either way."""
    from shared_attention.modules.mocap_client import identify

    rng = np.random.default_rng(5)
    model = rng.uniform(-0.08, 0.08, (5, 3))
    dist = np.linalg.norm(model[:, None] - model[None], axis=2)
    clouds = []
    for _ in range(40):
        pts = np.vstack([model + rng.normal(0, 0.001, (5, 3)), rng.uniform(-0.15, 0.15, (rng.integers(0, 30), 3))])
        pts = pts[rng.permutation(len(pts))][: len(pts) - rng.integers(0, 3)]
        clouds.append(pts)
    dense = [identify.by_distances(dist, p, 0.008) for p in clouds]
    monkeypatch.setattr(identify, "DENSE_MAX_POINTS", 0)
    tree = [identify.by_distances(dist, p, 0.008) for p in clouds]
    assert sum(len(d) for d in dense) > 40
    for a, b in zip(dense, tree, strict=True):
        assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
