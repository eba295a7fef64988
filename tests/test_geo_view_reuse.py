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
