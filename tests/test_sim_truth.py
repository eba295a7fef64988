"""The truth decides attention from the true geometry: Watch by one ray per pixel centre checked on
constructed scenes where it is known analytically, the paper's rules (cone, mu, ties, dwell,
hysteresis) on the truth's own clock, and every author's ``expect`` of the built-in scenarios."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh
from shared_attention.scene.scenario import builtin_names
from shared_attention.scene.transforms import invert, make_T, rot_z, transform_points
from shared_attention.sim.expect import expected_at, statements
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.raycast import RayMesh, first_hits, hit_distances, ray_triangles
from shared_attention.sim.truth import (
    Element,
    EyeCamera,
    SceneMeshes,
    TruthOracle,
    box_mesh,
    element_watches,
    truth_timeline,
)
from shared_attention.sim.truth_attention import DwellAttention, DwellRules, instant_choice
from shared_attention.sim.world import load_scenario, parse_scenario


def _segment_hits_box(p0: np.ndarray, p1: np.ndarray, T_world_box: np.ndarray, size: np.ndarray) -> np.ndarray:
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


def _play(name):
    sc = load_scenario(name)
    ts = sc.world.truth
    return sc, WorldPlayer(sc.knowledge, sc.world), TruthOracle(sc.knowledge, ts.mu, ts.width, ts.height, ts.dwell_s)


# --- visibility on constructed scenes --------------------------------------------------------------

EYE = make_T(p=np.array([0.0, 0.0, 3.0]))  # a head at 3 m looking along world +x


def _el(name: str, size, p, target: bool = True, kind: str = "object") -> Element:
    T = make_T(p=np.asarray(p, dtype=float))
    return Element(name, kind, (box_mesh(np.asarray(size, dtype=float), T),), target, T[:3, 3].copy())


def _cam(fov_deg: float = 40.0) -> EyeCamera:
    return EyeCamera.at_eyes(EYE, np.zeros(3), fov_deg, 320, 240)


def _by_name(watches):
    return {w.name: w for w in watches}


def test_square_in_full_view_has_watch_one_and_the_pixels_it_should():
    w = _by_name(element_watches(_cam(), [_el("sq", [0.002, 0.2, 0.2], [1.0, 0.0, 3.0])]))["sq"]
    f = 160.0 / np.tan(np.radians(20.0))
    side_px = 0.2 * f / 0.999  # the front face, 1 mm nearer than the centre
    assert w.watch == 1.0 and abs(w.pr_desired - side_px**2) < 2 * side_px
    assert w.angle_rad == pytest.approx(0.0, abs=1e-9)


def test_square_half_covered_by_a_nearer_one_has_watch_half():
    far = _el("far", [0.002, 0.2, 0.2], [1.0, 0.0, 3.0])
    # at 0.5 m, 0.06 m from the centre leftwards (world +y): covers exactly the left half of the far one
    near = _el("near", [0.002, 0.06, 0.2], [0.5, 0.03, 3.0], target=False)
    w = _by_name(element_watches(_cam(), [far, near]))
    assert w["far"].watch == 0.5  # pixel centres never fall on the image's centre column
    assert w["far"].pr_visible * 2 == w["far"].pr_desired and "near" not in w
    quarter = _el("quarter", [0.002, 0.05, 0.05], [0.5, 0.025, 3.025], target=False)  # top-left quarter
    assert _by_name(element_watches(_cam(), [far, quarter]))["far"].watch == pytest.approx(0.75, abs=1e-3)


def test_hidden_behind_an_obstacle_is_zero_and_out_of_view_is_not_weighed():
    far = _el("far", [0.002, 0.2, 0.2], [1.5, 0.0, 3.0])
    wall = _el("wall", [0.01, 1.0, 1.0], [0.8, 0.0, 3.0], target=False, kind="obstacle")
    behind = _el("behind", [0.1, 0.1, 0.1], [-1.0, 0.0, 3.0])
    aside = _el("aside", [0.1, 0.1, 0.1], [0.3, 1.0, 3.0])  # 73 deg off the axis: outside the 40 deg view
    w = _by_name(element_watches(_cam(), [far, wall, behind, aside]))
    assert w["far"].watch == 0.0 and w["far"].pr_desired > 1000
    assert "behind" not in w and "aside" not in w
    assert "far" not in _by_name(element_watches(_cam(), [far], max_angle_rad=-1.0))


def _watches_by_every_ray(cam: EyeCamera, elements: list[Element]) -> dict[str, tuple[int, int]]:
    """The definition, by brute force: every pixel's ray against every part of every element."""
    cols, rows = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    dirs = cam.rays(np.stack([cols.ravel(), rows.ravel()], axis=1))
    parts = [m for el in elements for m in el.parts]
    owner = np.array([i for i, el in enumerate(elements) for _ in el.parts])
    t = hit_distances(cam.p_eye, dirs, parts)
    first = np.where(np.isfinite(t.min(axis=0)), owner[np.argmin(t, axis=0)], -1)
    out = {}
    for i, el in enumerate(elements):
        alone = np.isfinite(t[owner == i].min(axis=0))
        out[el.name] = (int((alone & (first == i)).sum()), int(alone.sum()))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_watch_is_every_pixels_ray_on_random_scenes_and_boxes_around_the_eye(seed):
    """element_watches casts only the rays that can matter; the counts are those of every ray: boxes
    in front, behind and around the eye (a floor and arms reach behind it), compound elements,
    occluders that are not targets, and an icosphere head."""
    rng = np.random.default_rng(seed)
    els = []
    for k in range(8):
        p = np.array([rng.uniform(0.4, 2.5), rng.uniform(-0.8, 0.8), 3.0 + rng.uniform(-0.6, 0.6)])
        parts = [box_mesh(rng.uniform(0.03, 0.4, 3), make_T(rot_z(rng.uniform(-1, 1)), p + rng.uniform(-0.1, 0.1, 3)))]
        if k % 3 == 0:
            parts.append(box_mesh(rng.uniform(0.03, 0.2, 3), make_T(p=p + [0.0, 0.1, 0.1])))
        els.append(Element(f"e{k}", "object", tuple(parts), k % 4 != 3, p))
    floor = box_mesh(np.array([6.0, 6.0, 0.02]), make_T(p=np.array([0.0, 0.0, 2.2])))  # under the eye, behind it too
    arm = box_mesh(np.array([1.2, 0.08, 0.08]), make_T(p=np.array([0.1, -0.25, 2.75])))  # from behind the eye forward
    els.append(Element("floor", "obstacle", (floor,), False, np.array([0.0, 0.0, 2.2])))
    els.append(Element("arm", "person", (arm,), True, np.array([0.1, -0.25, 2.75])))
    head = RayMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=2, radius=0.12))
    els.append(
        Element(
            "head", "person", (head.transformed(make_T(p=np.array([1.2, 0.3, 3.1]))),), True, np.array([1.2, 0.3, 3.1])
        )
    )
    cam = _cam(70.0)
    got = {w.name: (w.pr_visible, w.pr_desired) for w in element_watches(cam, els)}
    want = _watches_by_every_ray(cam, els)
    assert got, "nothing in view"
    for name, counts in got.items():
        assert counts == want[name], name
    for el in els:  # an element left out reaches no pixel
        if el.target and el.name not in got:
            assert want[el.name][1] == 0, el.name
    assert got["arm"][1] > 0 and sum(v for v, _ in got.values()) > 1000


def test_a_box_reaching_behind_the_eye_is_cut_at_the_image_plane_not_given_the_whole_image():
    cam = _cam(60.0)
    floor = np.array([[-3.0, -30.0, 2.0], [60.0, 30.0, 2.02]])  # 1 m under the eye, in front of and behind it
    u0, u1, v0, v1 = cam.rect(floor)
    assert (u0, u1, v1) == (0, 320, 240) and 120 < v0 < 130  # the lower half: below the horizon
    around = np.array([[-0.1, -0.1, 2.9], [0.1, 0.1, 3.1]])  # the eye inside: every ray
    assert cam.rect(around) == (0, 320, 0, 240)
    assert cam.rect(np.array([[-2.0, -0.1, 2.9], [-1.0, 0.1, 3.1]])) is None  # behind the eye


def test_pixels_are_rays_through_pixel_centres():
    cam = _cam(90.0)  # f = 160 px
    d = cam.rays(np.array([[159, 119], [160, 120], [0, 0]]))
    p = d / d[:, :1]  # world: x forward, y left, z up
    assert np.allclose(p[0], [1.0, 0.5 / 160.0, 0.5 / 160.0]) and np.allclose(p[1], [1.0, -0.5 / 160, -0.5 / 160])
    assert np.allclose(p[2], [1.0, 159.5 / 160.0, 119.5 / 160.0])


def test_raycast_matches_analytic_box():
    rng = np.random.default_rng(0)
    size = np.array([0.3, 0.2, 0.1])
    T = make_T(trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3], np.array([1.0, 0.2, 0.1]))
    m = trimesh.creation.box(extents=size, transform=T)
    origin = np.array([0.0, 0.0, 0.0])
    targets = T[:3, 3] + rng.uniform(-0.15, 0.15, size=(500, 3))
    d = targets - origin
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    idx, t = first_hits(origin, d, [m])
    idx_ray, t_ray = first_hits(origin, d, [box_mesh(size, T)])  # the oracle's own box: the same hits
    assert np.array_equal(idx_ray, idx) and np.allclose(t_ray[idx == 0], t[idx == 0])
    expected = _segment_hits_box(origin, origin + d * 10.0, T, size)
    assert np.array_equal(idx == 0, expected)
    assert 50 < expected.sum() < 450
    hit_pts = origin + d[idx == 0] * t[idx == 0][:, None]
    local = np.abs(transform_points(invert(T), hit_pts))
    assert np.allclose(np.max(local / (size / 2), axis=1), 1.0, atol=1e-6)
    assert np.isinf(ray_triangles(origin[None], np.array([[0.0, 0.0, -1.0]]), m.triangles)).all()
    assert isinstance(RayMesh.from_trimesh(m), RayMesh)


# --- the rules over time ---------------------------------------------------------------------------

RULES = DwellRules(mu=0.5, cone_deg=30.0, dwell_s=0.4)
DEG = np.pi / 180.0


def _run(att: DwellAttention, seq):
    return [att.update(t, seen) for t, seen in seq]


def test_instant_takes_the_visible_candidate_closest_to_the_line_of_sight():
    seen = {"a": (1.0, 1 * DEG), "b": (1.0, 5 * DEG), "c": (0.4, 0.1 * DEG), "d": (1.0, 16 * DEG)}
    assert instant_choice(seen, RULES) == "a"  # c is hidden (Watch < mu), d outside the 15 deg half cone
    assert instant_choice({"d": (1.0, 16 * DEG)}, RULES) == ""


def test_a_glance_shorter_than_the_dwell_gives_nothing():
    att = DwellAttention(RULES)
    ticks = np.arange(0.0, 2.0, 0.1)
    out = _run(att, [(t, {"a": (1.0, 2 * DEG)} if 0.5 <= t < 0.8 else {}) for t in ticks])
    assert set(out) == {""}
    att.reset()
    out = _run(att, [(t, {"a": (1.0, 2 * DEG)} if t >= 0.5 else {}) for t in ticks])
    assert out[int(round(0.8 / 0.1))] == "" and out[int(round(0.9 / 0.1))] == "a"  # 0.4 s after 0.5 s


def test_hysteresis_release_and_switch_margin():
    att = DwellAttention(RULES)
    seq = [(t / 10, {"a": (1.0, 2 * DEG)}) for t in range(10)]
    seq += [(1.0, {"a": (0.47, 2 * DEG)}), (1.1, {"a": (1.0, 16 * DEG)})]  # within the margins: held
    seq += [(1.2, {}), (1.3, {}), (1.4, {"a": (1.0, 2 * DEG)})]  # a drop-out of 0.2 s < release 0.25 s
    out = _run(att, seq)
    assert out[-5:] == ["a"] * 5
    # b closer by 1 deg does not take over, by 3 deg it does (b's streak is already long)
    out = _run(att, [(1.5 + k / 10, {"a": (1.0, 2 * DEG), "b": (1.0, 1 * DEG)}) for k in range(6)])
    assert set(out) == {"a"}
    assert att.update(2.2, {"a": (1.0, 4 * DEG), "b": (1.0, 0.5 * DEG)}) == "b"
    assert att.update(2.3, {"b": (0.2, 0.5 * DEG)}) == "b"  # below mu - margin: streak kept until release
    assert att.update(2.6, {}) == ""


def test_the_margins_hold_but_never_hand_the_attention_to_a_neighbour_leaving_the_cone():
    att = DwellAttention(RULES)
    _run(att, [(t / 10, {"a": (1.0, 1 * DEG), "b": (0.8, 10 * DEG)}) for t in range(10)])
    assert att.attended == "a"
    # a sweeps out of view; b, dwelt, at 16 deg is held by the margin only: it is not adopted
    out = _run(att, [(1.0, {"b": (0.8, 16 * DEG)}), (1.1, {"b": (0.8, 16.5 * DEG)}), (1.3, {}), (1.4, {})])
    assert out == ["a", "a", "", ""]
    att.reset()
    _run(att, [(t / 10, {"a": (1.0, 1 * DEG), "b": (0.8, 10 * DEG)}) for t in range(10)])
    assert att.update(1.0, {"b": (0.8, 12 * DEG)}) == "b"  # strictly inside the cone, it takes over


def test_a_streak_is_earned_strictly_only_the_attended_is_held_by_the_margins():
    att = DwellAttention(RULES)
    seq = [(t / 10, {"a": (0.51 if t == 1 else 0.48, 2 * DEG)}) for t in range(30)]
    assert set(_run(att, seq)) == {""}  # one sample above mu, then 0.48 (within the margin): no dwell


def test_dwell_starts_over_when_the_timeline_goes_back():
    att = DwellAttention(RULES)
    _run(att, [(t / 10, {"a": (1.0, 0.0)}) for t in range(10)])
    assert att.attended == "a" and att.update(0.0, {"a": (1.0, 0.0)}) == ""


# --- the built-in scenarios ------------------------------------------------------------------------


@pytest.mark.parametrize("name", builtin_names())
def test_the_truth_agrees_with_every_expect_of_every_builtin_scenario(name):
    sc, player, oracle = _play(name)
    stmts = statements(player, sc.world.truth.dwell_s)
    assert stmts, f"{name} states nothing about attention"
    ticks = truth_timeline(oracle, player)
    checked = 0
    for k in ticks:
        want = expected_at(stmts, sc.world.person, k.t_s)
        if want is not None:
            checked += 1
            assert k.attended == want, (name, k.t_s, k.attended, want, k.watches)
    assert checked >= 10


def test_occluded_cup_is_never_attended_and_the_toolbox_takes_it():
    sc, player, oracle = _play("occluded_cup")
    ticks = truth_timeline(oracle, player)
    assert all(k.attended != "cup" and k.instant != "cup" for k in ticks)
    cup = next(g for g in sc.world.gazes if g.target == "cup")
    k = ticks[int(round((cup.at_s + 2.0) / 0.1))]
    assert k.attended == "toolbox" and k.looking_at == "cup"
    assert {w.name: w.watch for w in k.watches}["cup"] == 0.0


def test_the_moving_hand_lowers_the_laptops_watch():
    sc, player, oracle = _play("hand_occlusion")
    st = player.state(7.0)  # the left hand raised in front of the laptop
    w = _by_name(oracle.see(st, sc.world.pan_rad, sc.world.tilt_rad))["laptop"]
    assert 0.6 < w.watch < 0.67  # the issue measured 0.634 (GEO, with the knowledge's posture: 0.759)
    rest = _by_name(
        oracle.see(replace(st, posture=sc.knowledge.person("alice").posture), sc.world.pan_rad, sc.world.tilt_rad)
    )["laptop"]
    assert rest.watch > w.watch + 0.05
    sc, player, oracle = _play("moving_hand")
    ticks = truth_timeline(oracle, player)
    assert {k.attended for k in ticks if 6.5 <= k.t_s <= 9.0} == {""}  # most of it covered: none


def test_a_gaze_at_a_point_next_to_an_object_attends_the_object():
    """The old truth said none for any gaze at a point; the geometry says the box."""
    sc = load_scenario("tie_break")
    text = open(sc.file).read().replace("look_at: box_a, offset_deg: [1.0, 0.0]", "look_at: [0.78, 0.041, 0.80]")
    sc2 = parse_scenario(text)
    player = WorldPlayer(sc2.knowledge, sc2.world)
    ticks = truth_timeline(TruthOracle(sc2.knowledge), player)
    assert ticks[50].looking_at == "point" and ticks[50].attended == "box_a"


def test_an_object_slid_away_ends_its_attention_without_any_gaze_change():
    sc, player, oracle = _play("occluder_leaves")
    ticks = truth_timeline(oracle, player)
    phases = {k.phase for k in ticks if 3.0 <= k.t_s <= 13.0}
    assert len(phases) == 1  # one gaze holds throughout
    assert ticks[50].attended == "laptop" and ticks[110].attended == "bottle"


def test_scene_meshes_follow_the_hands_and_objects():
    """The oracle caches the moving person's body per posture: a raised hand is a new mesh, a
    repeated posture the same one; objects move with their poses."""
    sc, player, _ = _play("hand_occlusion")
    meshes = SceneMeshes(sc.knowledge)
    states = [player.state(float(t)) for t in np.linspace(0.0, sc.world.duration_s, 40)]
    moved = next(s for s in states if not np.allclose(s.posture.left_hand_m, states[0].posture.left_hand_m))

    def hands(state):
        return {n: m for n, k, m in meshes.elements(state, 0.0, 0.5) if n.endswith("_hand")}

    first, again, other = hands(states[0]), hands(states[0]), hands(moved)
    assert all(first[n] is again[n] for n in first)
    assert any(not np.allclose(first[n].triangles, other[n].triangles) for n in first)
    name = sc.knowledge.objects[0].name
    st = states[0]
    lifted = replace(
        st, T_world_objects={**st.T_world_objects, name: st.T_world_objects[name] @ make_T(rot_z(0.0), [0, 0, 0.1])}
    )
    a = next(m for n, _, m in meshes.elements(st, 0.0, 0.5) if n == name)
    b = next(m for n, _, m in meshes.elements(lifted, 0.0, 0.5) if n == name)
    assert np.allclose(b.bounds - a.bounds, [[0, 0, 0.1], [0, 0, 0.1]])


@pytest.mark.parametrize(
    "mesh",
    [
        trimesh.creation.box(extents=(0.3, 0.2, 0.1)),
        trimesh.creation.cylinder(radius=0.05, height=0.12, sections=32),
        trimesh.creation.icosphere(subdivisions=2, radius=0.1),
    ],
)
def test_convex_clipping_gives_the_triangles_distances(mesh):
    from shared_attention.sim.raycast import convex_distances

    rng = np.random.default_rng(1)
    T = make_T(trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3], np.array([1.0, 0.1, 0.2]))
    m = RayMesh.from_trimesh(mesh).transformed(T)
    assert m.planes is not None
    origin = np.zeros(3)
    d = T[:3, 3] + rng.uniform(-0.2, 0.2, size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t_tri = ray_triangles(np.broadcast_to(origin, d.shape), d, m.triangles)
    t_cvx = convex_distances(origin, d, m.planes)
    assert np.array_equal(np.isfinite(t_tri), np.isfinite(t_cvx)) and 100 < np.isfinite(t_cvx).sum() < 1900
    assert np.allclose(t_tri[np.isfinite(t_tri)], t_cvx[np.isfinite(t_cvx)], atol=1e-9)


def test_a_non_convex_mesh_keeps_its_triangles():
    a = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    b = trimesh.creation.box(extents=(0.1, 0.1, 0.1), transform=make_T(p=np.array([0.3, 0.0, 0.0])))
    assert RayMesh.from_trimesh(trimesh.util.concatenate([a, b])).planes is None


def test_the_robots_sight_of_the_attended_element_agrees_with_geos_and_says_when_it_is_hidden():
    """random:14's obj4 (a tall box behind a short one, seen from the robot) stays under mu from the
    robot's cameras even when the robot looks straight at it: the truth calls it ``robot_hidden``;
    the truth's robot Watch matches GEO's robot-camera assessment of the same true world; an object
    the robot does not look at gives -1."""
    from shared_attention.modules.geo.engine import GeoEngine
    from shared_attention.modules.head_ctrl.look_at import make_aim, solve_look_at
    from shared_attention.sim.random_scene import random_scenario

    sc = parse_scenario(random_scenario(14, 4), "<random 14>")
    k = sc.knowledge
    st = WorldPlayer(k, sc.world).state(0.0)
    oracle = TruthOracle(k)
    geo = GeoEngine(k)
    for o in k.objects:
        geo.world.set_object(o.object_id, st.T_world_objects[o.name], 1)
    aim = make_aim(k.robot)
    got = {}
    for o in k.objects:
        sol = solve_look_at(k.robot, aim, st.T_world_objects[o.name][:3, 3])
        got[o.name] = oracle.robot_watch(st, sol.pan_rad, sol.tilt_rad, o.name)
        geo.world.set_neck(sol.pan_rad, sol.tilt_rad, 1)
        eid = geo.world.element("object", o.name).element_id
        _, views = geo._shared_now(eid, 1)
        assert got[o.name] == pytest.approx(min(v.get(eid).watch for v in views), abs=0.03), o.name
    assert got["obj4"] < 0.5 and got["obj1"] == pytest.approx(1.0)
    far = solve_look_at(k.robot, aim, st.T_world_objects["obj1"][:3, 3] + [0.0, 1.5, 0.0])
    assert oracle.robot_watch(st, far.pan_rad, far.tilt_rad, "obj1") == -1.0


def test_the_dwell_rules_step_between_ray_casts_so_a_short_attention_is_seen_at_any_tick_phase():
    """random:3 at 1.6-1.7 s: the gaze arrives at obj2 past obj4, whose dwell completes about 30 ms
    before obj2's: obj4 is attended for one 30 Hz step, then obj2 (closer by more than the switch
    margin) takes over, as GEO at 30 Hz does. Ray casts at 12 Hz, whatever their phase, have it
    (``attended_between``: the rules step at 30 Hz with the angles of each instant); without the
    steps most phases of a 12 Hz clock miss it (both obj4 and obj2 are ready at the same tick)."""
    from shared_attention.sim.random_scene import random_scenario

    sc = parse_scenario(random_scenario(3, 4), "<random 3>")
    ts = sc.world.truth

    def sees_obj4(offset_s: float, steps: bool) -> bool:
        oracle = TruthOracle(sc.knowledge, ts.mu, ts.width, ts.height, ts.dwell_s)
        player = WorldPlayer(sc.knowledge, sc.world)
        seen = False
        for k in range(int(2.0 * 12)):
            st = player.state(k / 12 + offset_s)
            x = oracle.tick(st, sc.world.pan_rad, sc.world.tilt_rad, player.state if steps else None)
            seen |= x.attended == "obj4" or "obj4" in x.attended_between
        return seen

    offsets = np.arange(8) / 96.0
    assert all(sees_obj4(o, True) for o in offsets)
    assert sum(sees_obj4(o, False) for o in offsets) <= 3


def test_a_neighbour_the_gaze_sweeps_past_between_two_casts_is_weighed():
    """random:16 at 13.5 s: the gaze leaves obj2 for the robot past obj4 (dwelt: in the cone for
    seconds), which is closer to the line of sight than obj2 by more than the switch margin for a few
    30 Hz steps, both out of the cone by the next cast. The steps weigh every element the cone held
    at one of them (its Watch from the next cast), so every tick phase has obj4, as GEO at 30 Hz;
    weighing only the elements in the cone at the cast, most phases missed it."""
    from shared_attention.sim.random_scene import random_scenario

    sc = parse_scenario(random_scenario(16, 4), "<random 16>")
    ts = sc.world.truth

    def sees_obj4(offset_s: float) -> bool:
        oracle = TruthOracle(sc.knowledge, ts.mu, ts.width, ts.height, ts.dwell_s)
        player = WorldPlayer(sc.knowledge, sc.world)
        seen = False
        for k in range(int(12.5 * 12), int(14.2 * 12)):
            x = oracle.tick(player.state(k / 12 + offset_s), sc.world.pan_rad, sc.world.tilt_rad, player.state)
            seen |= x.attended == "obj4" or "obj4" in x.attended_between
        return seen

    assert all(sees_obj4(o) for o in np.arange(8) / 96.0)


def test_the_expectations_index_answers_as_the_scan_with_overlapping_windows():
    from shared_attention.sim.expect import Expectations, Statement

    rng = np.random.default_rng(3)
    stmts = []
    for k in range(300):
        t0 = float(rng.uniform(0, 100))
        stmts.append(Statement(str(rng.choice(["alice", "bob"])), t0, t0 + float(rng.uniform(0, 8)), f"o{k}", f"w{k}"))
    stmts.sort(key=lambda s: s.from_s)
    index = Expectations(stmts)
    for t in rng.uniform(-5, 110, 3000):
        for person in ("alice", "bob", "carol"):
            assert index.at(person, float(t)) == expected_at(stmts, person, float(t))


def test_segment_at_by_bisection_is_the_plans_segment_in_force():
    from shared_attention.sim.random_scene import random_scenario

    sc = parse_scenario(random_scenario(7, 4), "<random 7>")
    pl = WorldPlayer(sc.knowledge, sc.world).main
    segs = pl.segments

    def scan(t_s: float):
        seg = segs[0]
        for s in segs[1:]:
            if s.start_s > t_s:
                break
            seg = s
        return seg

    ts = [*np.linspace(-1.0, sc.world.duration_s + 1.0, 500), *(s.start_s for s in segs)]
    assert all(pl.segment_at(float(t)) is scan(float(t)) for t in ts)
    pl.respond(3.0, sc.knowledge.objects[0].name, 1.0, 99)  # a new plan: its own starts
    segs = pl.segments
    assert all(pl.segment_at(float(t)) is scan(float(t)) for t in ts)


def test_hands_and_objects_from_their_moves_in_force_are_the_whole_timelines():
    """posture and object_pose start from the last finished move (a day's session has thousands):
    the same poses as composing every move since the start."""
    from shared_attention.scene.transforms import make_T, rot_z
    from shared_attention.sim.motion import min_jerk
    from shared_attention.sim.player import wrap_pi

    def posture_ref(pl, t_s):
        hands = {"left": pl.person.posture.left_hand_m.copy(), "right": pl.person.posture.right_hand_m.copy()}
        for h in pl.hand_moves:
            if t_s >= h.at_s:
                p = hands[h.hand]
                hands[h.hand] = p + min_jerk((t_s - h.at_s) / h.duration_s) * (h.to_seat_m - p)
        return hands

    def object_ref(pl, name, t_s):
        T = pl.world.T_world_objects[name]
        for m in pl.world.object_moves:
            if m.name != name or t_s < m.at_s:
                continue
            s = 1.0 if m.duration_s <= 0.0 else min_jerk((t_s - m.at_s) / m.duration_s)
            yaw0, yaw1 = np.arctan2(T[1, 0], T[0, 0]), np.arctan2(m.T_world_object[1, 0], m.T_world_object[0, 0])
            T = make_T(rot_z(yaw0 + s * wrap_pi(yaw1 - yaw0)), T[:3, 3] + s * (m.T_world_object[:3, 3] - T[:3, 3]))
        return T

    checked = 0
    for name in ("moving_hand", "hand_occlusion", "occluder_leaves"):
        sc = load_scenario(name)
        pl = WorldPlayer(sc.knowledge, sc.world).main
        assert pl.hand_moves or sc.world.object_moves
        times = [*np.linspace(-0.5, sc.world.duration_s + 1.0, 400)]
        times += [m.at_s + d for m in (*pl.hand_moves, *sc.world.object_moves) for d in (0.0, m.duration_s)]
        for t in times:
            got, want = pl.posture(float(t)), posture_ref(pl, float(t))
            np.testing.assert_allclose(got.left_hand_m, want["left"], atol=1e-12)
            np.testing.assert_allclose(got.right_hand_m, want["right"], atol=1e-12)
            for o in sc.knowledge.objects:
                got_T, want_T = pl.object_pose(o.name, float(t)), object_ref(pl, o.name, float(t))
                np.testing.assert_allclose(got_T, want_T, atol=1e-12)
            checked += 1
    assert checked > 1000


def test_a_mesh_moved_by_its_vertices_is_the_mesh_moved_by_its_corners():
    """RayMesh keeps a trimesh's vertices and faces: moving the vertices gives the triangles, bounds
    and planes that moving every triangle's corners gives, to the bit."""
    from shared_attention.scene.transforms import rot_x, rot_y

    head = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    head.apply_scale([0.08, 0.1, 0.12])
    rng = np.random.default_rng(5)
    for m in (head, trimesh.creation.cylinder(radius=0.04, height=0.1, sections=32)):
        fast = RayMesh.from_trimesh(m)
        assert fast.vertices is not None
        corners = RayMesh(fast.triangles, fast.bounds, fast.planes)
        for _ in range(50):
            R = rot_z(rng.uniform(-3, 3)) @ rot_y(rng.uniform(-1, 1)) @ rot_x(rng.uniform(-1, 1))
            T = make_T(R, rng.normal(size=3))
            a, b = fast.transformed(T), corners.transformed(T)
            assert np.array_equal(a.triangles, b.triangles) and np.array_equal(a.bounds, b.bounds)
            assert np.array_equal(a.planes, b.planes)
