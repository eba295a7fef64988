"""GEO's view reuse: a view's last render stands while nothing drawn moved by a pixel, and only then."""

from __future__ import annotations

import pytest
from shared_attention.bench.geo_inputs import FACE_TO_FACE_OBJECTS, head_looking_at, object_poses
from shared_attention.interfaces.messages import JointState
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.perspective import assess
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.view_reuse import REUSE_PX, ViewReuse
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import make_T, rot_z


@pytest.fixture(scope="module")
def engine():
    k = load_knowledge("face_to_face")
    eng = GeoEngine(k, 320, 240)
    eng.on_objects(object_poses(k, FACE_TO_FACE_OBJECTS))
    eng.on_joint_state(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0]))
    eng.on_head_pose(head_looking_at(k, "alice", FACE_TO_FACE_OBJECTS["cup"], 1), 1)
    yield eng
    eng.mr.close()


def _view(eng, yaw_rad: float = 0.0, shift_m: float = 0.0):
    """Alice's view, her head turned by ``yaw_rad`` about the world's z and moved ``shift_m`` along y."""
    w = eng.world
    T = w.heads["alice"].T_world_head.copy()
    T[:3, :3] = rot_z(yaw_rad) @ T[:3, :3]
    T[1, 3] += shift_m
    p = eng.knowledge.person("alice")
    return eye_view("alice", T, w.p_head_eyes("alice"), p.fov_deg, eng.width, eng.height), w.person_ids["alice"]


def _pixel_rad(view) -> float:
    return 1.0 / max(view.K[0, 0], view.K[1, 1])


def _counts(a) -> dict[int, tuple[int, int]]:
    return {e.element_id: (e.pr_visible, e.pr_desired) for e in a.elements}


def test_a_view_within_the_tolerance_is_reused_and_angles_are_fresh(engine):
    reuse = ViewReuse()
    v0, viewer = _view(engine)
    a0 = reuse.assess(engine.world, engine.mr, v0, viewer)
    renders = engine.mr.renders
    small = 0.4 * REUSE_PX * _pixel_rad(v0)
    v1, _ = _view(engine, yaw_rad=small)
    a1 = reuse.assess(engine.world, engine.mr, v1, viewer)
    assert engine.mr.renders == renders and reuse.reused == 1 and a1.renders == 0
    assert _counts(a1) == _counts(a0)
    fresh = {e.element_id: e.angle_rad for e in assess(engine.world, engine.mr, v1, viewer).elements}
    assert {e.element_id: e.angle_rad for e in a1.elements} == pytest.approx(fresh, abs=1e-12)
    # a fresh render differs by edge pixels only: under a pixel of motion, at most one a pixel of the
    # outline (a square's, 4 sqrt(n), for an element of n pixels)
    fresh_counts = _counts(assess(engine.world, engine.mr, v1, viewer))
    for eid, (vis, des) in _counts(a0).items():
        assert abs(fresh_counts[eid][0] - vis) <= 4 * vis**0.5 + 3
        assert abs(fresh_counts[eid][1] - des) <= 4 * des**0.5 + 3


def test_drift_is_measured_from_the_render_not_the_last_reuse(engine):
    reuse = ViewReuse()
    v0, viewer = _view(engine)
    reuse.assess(engine.world, engine.mr, v0, viewer)
    step = 0.4 * REUSE_PX * _pixel_rad(v0)
    for i, rendered in ((1, 1), (2, 1), (3, 2)):  # 0.4, 0.8 of the tolerance: reused; 1.2: rendered
        reuse.assess(engine.world, engine.mr, _view(engine, yaw_rad=i * step)[0], viewer)
        assert reuse.rendered == rendered


def test_a_turn_past_the_tolerance_renders(engine):
    reuse = ViewReuse()
    v0, viewer = _view(engine)
    reuse.assess(engine.world, engine.mr, v0, viewer)
    renders = engine.mr.renders
    reuse.assess(engine.world, engine.mr, _view(engine, yaw_rad=2 * REUSE_PX * _pixel_rad(v0))[0], viewer)
    assert engine.mr.renders == renders + 1 and reuse.reused == 0


def test_a_step_of_the_eyes_counts_by_the_nearest_part(engine):
    """The same translation is nothing for far parts but moves the table in front of the eyes."""
    reuse = ViewReuse()
    v0, viewer = _view(engine)
    reuse.assess(engine.world, engine.mr, v0, viewer)
    reuse.assess(engine.world, engine.mr, _view(engine, shift_m=1e-5)[0], viewer)
    assert reuse.reused == 1
    reuse.assess(engine.world, engine.mr, _view(engine, shift_m=5e-3)[0], viewer)
    assert reuse.rendered == 2


def test_an_object_that_moved_renders_and_the_naive_methods_masks_render(engine):
    reuse = ViewReuse()
    v0, viewer = _view(engine)
    reuse.assess(engine.world, engine.mr, v0, viewer)
    w = engine.world
    cup = w.element("object", "cup").element_id
    st = w.objects[cup]
    try:
        w.set_object(cup, make_T(p=st.T_world_object[:3, 3] + [0.0, 0.01, 0.0]), st.last_seen_ns)
        reuse.assess(w, engine.mr, v0, viewer)
        assert reuse.rendered == 2  # 1 cm at about a metre: more than a pixel of 0.6 deg
    finally:
        w.objects[cup] = st
    reuse.assess(w, engine.mr, v0, viewer)
    assert reuse.rendered == 3  # back: moved again since the last render
    a = reuse.assess(w, engine.mr, v0, viewer, masks=True)
    assert reuse.rendered == 3 and a.renders == 0  # the fast method draws masks from the render's spans
    cup_a = a.get(cup)
    rect, mask = a.desired(cup_a)
    assert mask.sum() >= cup_a.pr_visible
    a = reuse.assess(w, engine.mr, v0, viewer, method="naive", masks=True)
    assert reuse.rendered == 4 and a.renders >= 1


def test_fixed_flags_are_the_world_models_on_reuse(engine):
    reuse = ViewReuse()
    v0, viewer = _view(engine)
    reuse.assess(engine.world, engine.mr, v0, viewer)
    try:
        engine.set_fixed(["cup"])
        a = reuse.assess(engine.world, engine.mr, v0, viewer)
        assert reuse.reused == 1
        assert a.get(engine.world.element("object", "cup").element_id).fixed
    finally:
        engine.set_fixed([])


@pytest.fixture(scope="module")
def three():
    """three_people's persons all looking at the cup."""
    k = load_knowledge("three_people")
    eng = GeoEngine(k, 320, 240)
    eng.on_objects(object_poses(k, FACE_TO_FACE_OBJECTS))
    eng.on_joint_state(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0]))
    for p in k.persons:
        eng.on_head_pose(head_looking_at(k, p.name, FACE_TO_FACE_OBJECTS["cup"], 1), 1)
    yield eng
    eng.mr.close()


def _alice(eng):
    w = eng.world
    p = eng.knowledge.person("alice")
    return eye_view("alice", w.heads["alice"].T_world_head, w.p_head_eyes("alice"), p.fov_deg, 320, 240)


def _moved_head(eng, person: str, dy_m: float):
    """``person``'s head moved along the world's y, in the world model (restored by the caller)."""
    st = eng.world.heads[person]
    T = st.T_world_head.copy()
    T[1, 3] += dy_m
    eng.world.set_head(person, T, st.stamp_ns)
    return st


def test_a_head_that_moved_far_from_the_cone_keeps_the_render_for_the_decision(three):
    """Carol's head, 40 deg off Alice's line of sight, moves by many pixels: the cup she looks at
    keeps the render's pixels (nothing that moved covers or uncovers them); without the cone
    given, the view renders."""
    w, v = three.world, _alice(three)
    viewer, cone = w.person_ids["alice"], three.config.cone_half_rad + three.config.cone_margin_rad
    for given, rendered in ((True, 1), (False, 2)):
        reuse = ViewReuse()
        a0 = reuse.assess(w, three.mr, v, viewer, cone_rad=cone)
        st = _moved_head(three, "carol", 0.03)
        try:
            a1 = reuse.assess(w, three.mr, v, viewer, cone_rad=cone if given else None)
            assert reuse.rendered == rendered and reuse.reused_apart == (1 if given else 0)
            cup = w.element("object", "cup").element_id
            fresh = assess(w, three.mr, v, viewer)
            assert (a1.get(cup).pr_visible, a1.get(cup).pr_desired) == (a0.get(cup).pr_visible, a0.get(cup).pr_desired)
            assert (fresh.get(cup).pr_visible, fresh.get(cup).pr_desired) == (
                a0.get(cup).pr_visible,
                a0.get(cup).pr_desired,
            )
        finally:
            w.heads["carol"] = st


def test_a_moved_element_in_the_cone_or_attended_renders(three):
    w, v = three.world, _alice(three)
    viewer, cone = w.person_ids["alice"], three.config.cone_half_rad + three.config.cone_margin_rad
    cup = w.element("object", "cup").element_id
    carol = w.person_ids["carol"]
    reuse = ViewReuse()
    reuse.assess(w, three.mr, v, viewer, cone_rad=cone)
    st = w.objects[cup]
    try:  # the cup itself, in the cone, moved by 2 cm
        w.set_object(cup, make_T(p=st.T_world_object[:3, 3] + [0.0, 0.02, 0.0]), st.last_seen_ns)
        reuse.assess(w, three.mr, v, viewer, cone_rad=cone)
        assert reuse.rendered == 2 and reuse.reused_apart == 0
    finally:
        w.objects[cup] = st
    reuse.assess(w, three.mr, v, viewer, cone_rad=cone)
    assert reuse.rendered == 3
    st = _moved_head(three, "carol", 0.03)
    try:  # carol's head, out of the cone, is the attended element: her pixels are the decision's
        reuse.assess(w, three.mr, v, viewer, cone_rad=cone, current=carol)
        assert reuse.rendered == 4 and reuse.reused_apart == 0
    finally:
        w.heads["carol"] = st


def test_a_moved_head_before_the_decisions_element_renders(three):
    """Carol's head moves down in front of the floor (its image clipped at the near plane, as the
    floor reaches behind Alice's eyes): were the floor a target (no fixed obstacles), its pixels are
    the decision's and the view renders; fixed, it never attracts and the render stands."""
    w, v = three.world, _alice(three)
    viewer, floor = w.person_ids["alice"], w.element("obstacle", "floor").element_id
    fixed = three.fixed_names()
    try:
        for names, rendered in (([], 2), (fixed, 1)):
            three.set_fixed(names)
            reuse = ViewReuse()
            reuse.assess(w, three.mr, v, viewer, cone_rad=0.3)
            st = w.heads["carol"]
            T = st.T_world_head.copy()
            T[2, 3] -= 0.35
            w.set_head("carol", T, st.stamp_ns)
            try:
                reuse.assess(w, three.mr, v, viewer, cone_rad=0.3, current=floor)
                assert reuse.rendered == rendered
            finally:
                w.heads["carol"] = st
    finally:
        three.set_fixed(fixed)


def test_a_part_across_the_near_plane_has_its_clipped_image_rectangle():
    """``_image_rects`` of a box that reaches behind the eyes: the bounds of what the rasteriser
    draws of it (the box clipped at the near plane), from points sampled on its surface."""
    import numpy as np
    import trimesh
    from shared_attention.modules.geo.view_reuse import _image_rects

    K = np.array([[277.0, 0.0, 160.0], [0.0, 277.0, 120.0], [0.0, 0.0, 1.0]])
    zn = 0.02
    rng = np.random.default_rng(2)
    for _ in range(20):
        box = trimesh.creation.box(rng.uniform(0.05, 0.4, 3))
        box.apply_translation([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1)])
        verts = np.asarray(box.vertices, dtype=float)
        edges = [np.asarray(box.edges_unique)]
        rect = _image_rects(K, np.eye(3), np.zeros(3), zn, verts, np.array([0]), np.array([len(verts)]), edges)[0]
        pts = trimesh.sample.sample_surface(box, 20000, seed=1)[0]
        pts = pts[pts[:, 2] >= zn]
        if not len(pts):
            assert rect[0] == np.inf and rect[2] == -np.inf  # wholly behind: covers nothing
            continue
        u, v = K[0, 0] * pts[:, 0] / pts[:, 2] + K[0, 2], K[1, 1] * pts[:, 1] / pts[:, 2] + K[1, 2]
        assert rect[0] <= u.min() and rect[1] <= v.min() and rect[2] >= u.max() and rect[3] >= v.max()
        span = max(rect[2] - rect[0], rect[3] - rect[1])
        assert max(u.min() - rect[0], v.min() - rect[1], rect[2] - u.max(), rect[3] - v.max()) <= 0.05 * span


def test_an_object_that_left_the_view_renders(engine):
    """A part in the render that is now out of the view frustum changed the image: it renders."""
    reuse = ViewReuse()
    v0, viewer = _view(engine)
    a0 = reuse.assess(engine.world, engine.mr, v0, viewer)
    w = engine.world
    cup = w.element("object", "cup").element_id
    assert a0.get(cup) is not None and a0.get(cup).pr_visible > 0
    st = w.objects[cup]
    try:
        w.set_object(cup, make_T(p=v0.T_world_optical[:3, 3] - 3.0 * v0.T_world_optical[:3, 2]), st.last_seen_ns)
        a1 = reuse.assess(w, engine.mr, v0, viewer)
        assert reuse.rendered == 2 and a1.get(cup) is None
    finally:
        w.objects[cup] = st
