"""Ground truth of attention agrees with the geometry, checked by independent ray casts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from scene.transforms import invert, make_T, transform_points
from sim.player import WorldPlayer
from sim.raycast import first_hits, ray_triangles
from sim.truth import SceneMeshes, TruthOracle, box_mesh
from sim.world import load_scenario


def _segment_hits_box(
    p0: np.ndarray, p1: np.ndarray, T_world_box: np.ndarray, size: np.ndarray
) -> np.ndarray:
    """Analytic slab test: does each segment p0 -> p1[i] cross the box (strictly before p1)?"""
    T = invert(T_world_box)
    a = transform_points(T, p0)
    b = transform_points(T, p1)
    d = b - a
    half = size / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-half - a) / d, (half - a) / d
    tmin = np.nan_to_num(np.minimum(t1, t2), nan=-np.inf).max(axis=1)
    tmax = np.nan_to_num(np.maximum(t1, t2), nan=np.inf).min(axis=1)
    return (tmax >= np.maximum(tmin, 0.0)) & (tmin < 0.999)


def _surface_points(mesh: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return pts


def _fixation_times(sc, gaze, step=0.5):
    return np.arange(gaze.at_s + 0.7, gaze.at_s + 0.6 + gaze.hold_s, step)


def _play(name):
    sc = load_scenario(name)
    return (
        sc,
        WorldPlayer(sc.knowledge, sc.world),
        TruthOracle(sc.knowledge, sc.world.truth.mu, sc.world.truth.rays),
    )


@pytest.mark.parametrize("name", ["face_to_face", "occluded_cup", "laptop", "hand_occlusion"])
def test_expectations_hold_over_every_fixation(name):
    sc, player, oracle = _play(name)
    for g in sc.world.gazes:
        assert g.expect is not None, f"{name}: every built-in gaze states what it expects"
        for t in _fixation_times(sc, g):
            truth = oracle.assess(player.state(float(t)))
            assert truth.attended == g.expect, (name, t, truth)
    # none during a shift
    g = sc.world.gazes[0]
    st = player.state(g.at_s + 0.1)
    assert st.shifting and oracle.assess(st).attended == "" and oracle.assess(st).reason == "shift"


def test_occluded_cup_is_never_attended_and_is_hidden_by_the_toolbox():
    sc, player, oracle = _play("occluded_cup")
    cup_gaze = next(g for g in sc.world.gazes if g.target == "cup")
    for t in np.arange(0.0, sc.world.duration_s, 0.25):
        assert oracle.assess(player.state(float(t))).attended != "cup"
    st = player.state(cup_gaze.at_s + 2.0)
    truth = oracle.assess(st)
    assert truth.attended == "toolbox" and truth.watch == 0.0 and truth.occluder == "toolbox"
    # independent check: every sampled point of the cup's surface is behind the toolbox's box
    eyes = sc.knowledge.person("alice").eyes_world(st.T_world_head)
    cup = sc.knowledge.object("cup")
    pts = _surface_points(cup.mesh().apply_transform(st.T_world_objects["cup"]), 400, seed=1)
    toolbox = sc.knowledge.object("toolbox")
    hidden = _segment_hits_box(eyes, pts, st.T_world_objects["toolbox"], toolbox.parts[0].size_m)
    assert hidden.all(), f"{(~hidden).sum()} cup points seen"
    # ... and the robot's camera sees the cup's tag side (nothing between)
    cam = sc.knowledge.robot.T_world_camera("left", sc.world.pan_rad, sc.world.tilt_rad)[:3, 3]
    front = pts[pts[:, 0] < st.T_world_objects["cup"][0, 3] - 0.02]
    assert len(front) > 10
    assert not _segment_hits_box(cam, front, st.T_world_objects["toolbox"], toolbox.parts[0].size_m).any()


def test_laptop_hides_bottle_and_white_box_from_the_person():
    sc, player, oracle = _play("laptop")
    st = player.state(sc.world.gazes[0].at_s + 2.0)
    assert oracle.assess(st).attended == "laptop"
    eyes = sc.knowledge.person("alice").eyes_world(st.T_world_head)
    laptop = sc.knowledge.object("laptop")
    T_laptop = st.T_world_objects["laptop"]
    for name in ("bottle", "white_box"):
        watch, hidden, desired = oracle.visibility(st, name)
        assert desired > 100 and watch == 0.0 and set(hidden) == {"laptop"}, (name, watch, hidden)
        pts = _surface_points(
            sc.knowledge.object(name).mesh().apply_transform(st.T_world_objects[name]), 300, 2
        )
        behind = np.zeros(len(pts), dtype=bool)
        for part in laptop.parts:  # the screen is a tilted box: test in each part's own frame
            behind |= _segment_hits_box(eyes, pts, T_laptop @ part.T_object_part, part.size_m)
        assert behind.all(), f"{name}: {(~behind).sum()} points seen past the laptop"
    # looking toward the white box attends the laptop that hides it
    wb = next(g for g in sc.world.gazes if g.target == "white_box")
    assert oracle.assess(player.state(wb.at_s + 2.0)).attended == "laptop"


def test_hand_partly_hides_the_laptop():
    sc, player, oracle = _play("hand_occlusion")
    g = sc.world.gazes[0]
    watches = []
    for t in _fixation_times(sc, g):
        truth = oracle.assess(player.state(float(t)))
        assert truth.attended == "laptop"
        watches.append(truth.watch)
        _, hidden, _ = oracle.visibility(player.state(float(t)), "laptop")
        assert "alice.right_hand" in hidden
    assert oracle.mu <= min(watches) and max(watches) < 0.9  # partly covered, still attended
    during = oracle.visibility(player.state(7.0), "laptop")
    assert "alice.left_hand" in during[1]  # the moved hand covers it too


def test_hidden_by_fixed_obstacle_is_none_and_hand_covering_all_is_none():
    sc, player, oracle = _play("face_to_face")
    cup_gaze = next(g for g in sc.world.gazes if g.target == "cup")
    st = player.state(cup_gaze.at_s + 2.0)
    under = dict(st.T_world_objects)
    under["cup"] = make_T(p=np.array([0.75, 0.0, 0.45]))  # on a shelf under the table top
    truth = oracle.assess(replace(st, T_world_objects=under, p_target=under["cup"][:3, 3]))
    assert truth.attended == "" and truth.occluder == "table" and truth.reason == "hidden by obstacle"
    eyes_seat = transform_points(
        invert(sc.knowledge.person("alice").T_world_seat),
        sc.knowledge.person("alice").eyes_world(st.T_world_head),
    )
    cup_seat = transform_points(
        invert(sc.knowledge.person("alice").T_world_seat), st.T_world_objects["cup"][:3, 3]
    )
    hand = eyes_seat + 0.12 * (cup_seat - eyes_seat) / np.linalg.norm(cup_seat - eyes_seat)
    covered = replace(st, posture=replace(st.posture, right_hand_m=hand))
    truth = oracle.assess(covered)
    assert truth.attended == "" and truth.reason == "hidden by person", truth


def test_raycast_matches_analytic_box():
    rng = np.random.default_rng(0)
    size = np.array([0.3, 0.2, 0.1])
    T = make_T(
        trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3], np.array([1.0, 0.2, 0.1])
    )
    m = trimesh.creation.box(extents=size, transform=T)
    origin = np.array([0.0, 0.0, 0.0])
    targets = T[:3, 3] + rng.uniform(-0.15, 0.15, size=(500, 3))
    d = targets - origin
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    idx, t = first_hits(origin, d, [m])
    idx_ray, t_ray = first_hits(origin, d, [box_mesh(size, T)])  # the oracle's own box: the same hits
    assert np.array_equal(idx_ray, idx) and np.allclose(t_ray[idx == 0], t[idx == 0])
    far = origin + d * 10.0
    expected = _segment_hits_box(origin, far, T, size)
    assert np.array_equal(idx == 0, expected)
    assert 50 < expected.sum() < 450
    # the distance is the distance to the box's surface
    hit_pts = origin + d[idx == 0] * t[idx == 0][:, None]
    local = np.abs(transform_points(invert(T), hit_pts))
    assert np.allclose(np.max(local / (size / 2), axis=1), 1.0, atol=1e-6)
    assert np.isinf(ray_triangles(origin[None], np.array([[0.0, 0.0, -1.0]]), m.triangles)).all()


def test_scene_meshes_follow_the_hands_and_objects():
    """The oracle caches the moving person's body per posture: a raised hand is a new mesh, a
    repeated posture the same one; objects move with their poses."""
    sc, player, _ = _play("hand_occlusion")
    meshes = SceneMeshes(sc.knowledge)
    times = np.linspace(0.0, sc.world.duration_s, 40)
    states = [player.state(float(t)) for t in times]
    moved = next(s for s in states if not np.allclose(s.posture.right_hand_m, states[0].posture.right_hand_m)
                 or not np.allclose(s.posture.left_hand_m, states[0].posture.left_hand_m))

    def hands(state):
        return {n: m for n, k, m in meshes.elements(state, 0.0, 0.5) if n.endswith("_hand")}

    first, again, other = hands(states[0]), hands(states[0]), hands(moved)
    assert all(first[n] is again[n] for n in first)
    assert any(not np.allclose(first[n].triangles, other[n].triangles) for n in first)
    name = sc.knowledge.objects[0].name
    st = states[0]
    T = st.T_world_objects[name] @ make_T(p=np.array([0.0, 0.0, 0.1]))
    lifted = replace(st, T_world_objects={**st.T_world_objects, name: T})
    a = next(m for n, _, m in meshes.elements(st, 0.0, 0.5) if n == name)
    b = next(m for n, _, m in meshes.elements(lifted, 0.0, 0.5) if n == name)
    assert np.allclose(b.bounds - a.bounds, [[0, 0, 0.1], [0, 0, 0.1]])
