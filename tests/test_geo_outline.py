"""GEO's silhouettes from the outline edges alone are those of every feature edge; the world
model's kept centres of gravity follow every input."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from shared_attention.bench.geo_inputs import FACE_TO_FACE_OBJECTS, head_looking_at, object_poses
from shared_attention.interfaces.messages import JointState
from shared_attention.modules.geo import perspective
from shared_attention.modules.geo.elements import ElementPart
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.silhouette import convex_spans
from shared_attention.modules.geo.view import View, eye_view
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import R_BODY_OPTICAL, look_rotation, make_T, rot_x, rot_z


def _views(n: int, seed: int = 0):
    """Cameras on a sphere of 0.4 to 2 m about the origin, each looking near it."""
    rng = np.random.default_rng(seed)
    K = np.array([[160.0, 0, 160], [0, 160.0, 120], [0, 0, 1]])
    for _ in range(n):
        d = rng.normal(size=3)
        eye = d / np.linalg.norm(d) * rng.uniform(0.4, 2.0)
        R = look_rotation(rng.normal(scale=0.05, size=3) - eye) @ R_BODY_OPTICAL
        yield View("v", K, 320, 240, make_T(R, eye))


@pytest.mark.parametrize("scale", [(1.0, 1.0, 1.0), (0.3, 0.05, 0.12)])
def test_outline_edges_give_every_edges_spans(scale):
    """A sphere-like head (many edges) and a box, posed with a scaling transform (a posed arm's
    box): each row's extremes from the outline edges alone are those of every feature edge, and
    the outline is a small share of the edges."""
    for mesh in (trimesh.creation.icosphere(subdivisions=2, radius=0.1), trimesh.creation.box((0.2, 0.1, 0.3))):
        part = ElementPart("p", mesh, True)
        T = make_T(rot_z(0.4) @ rot_x(0.3), np.array([0.02, -0.01, 0.03])) @ np.diag([*scale, 1.0])
        world = part.vertices @ T[:3, :3].T + T[:3, 3]
        kept = []
        for view in _views(40):
            eye = view.T_world_optical[:3, 3]
            if np.min((world - eye) @ view.T_world_optical[:3, 2]) < view.znear_m:
                continue  # across the near plane: every edge is kept there
            p_part_eyes = np.linalg.inv(T[:3, :3]) @ (eye - T[:3, 3])
            keep = perspective._outline_edges(part.edge_planes, np.broadcast_to(p_part_eyes, (len(part.edges), 3)))
            every = convex_spans(world, part.edges, view)
            outline = convex_spans(world, part.edges[keep], view)
            assert every.count > 0
            assert (every.r0, every.lo.tolist(), every.hi.tolist()) == (
                outline.r0,
                outline.lo.tolist(),
                outline.hi.tolist(),
            )
            kept.append(keep.mean())
        assert kept
        if len(mesh.faces) > 100:
            assert np.mean(kept) < 0.3  # the icosphere's outline: a ring of its 480 edges


def _engine(name: str = "three_people") -> GeoEngine:
    k = load_knowledge(name)
    eng = GeoEngine(k, 320, 240)
    eng.on_objects(object_poses(k, FACE_TO_FACE_OBJECTS))
    eng.on_joint_state(JointState(stamp_ns=1, names=["pan", "tilt"], position_rad=[0.0, 0.55], velocity_rad_s=[0, 0]))
    for p in k.persons:
        eng.on_head_pose(head_looking_at(k, p.name, FACE_TO_FACE_OBJECTS["cup"], 1), 1)
    return eng


def test_views_silhouettes_with_and_without_the_outline_are_the_same(monkeypatch):
    """Every element's silhouette in every person's view, turned step by step: the same spans and
    counts with every feature edge as with the outline edges (the table crosses the near plane:
    all of its edges in both)."""
    eng = _engine()
    w = eng.world
    try:
        for person in eng.knowledge.persons:
            for yaw in np.radians([-20.0, -7.0, 0.0, 5.0, 30.0]):
                T = w.heads[person.name].T_world_head.copy()
                T[:3, :3] = rot_z(yaw) @ T[:3, :3]
                view = eye_view(person.name, T, w.p_head_eyes(person.name), person.fov_deg, 320, 240)
                _, _, items = perspective.scene_items(w, eng.mr, w.person_ids[person.name])
                got = perspective._silhouettes(eng.mr, view, items, set())
                with monkeypatch.context() as m:
                    m.setattr(perspective, "_outline_edges", lambda planes, eyes: np.ones(len(planes), dtype=bool))
                    ref = perspective._silhouettes(eng.mr, view, items, set())
                assert got.keys() == ref.keys() and got
                for eid, s in got.items():
                    r = ref[eid]
                    assert s.count == r.count
                    if s.lo is not None:
                        assert np.array_equal(s.lo, r.lo) and np.array_equal(s.hi, r.hi)
                    if s.mask is not None:
                        assert s.rect == r.rect and np.array_equal(s.mask, r.mask)
    finally:
        eng.mr.close()


def test_kept_centres_of_gravity_follow_the_inputs():
    eng = _engine()
    w = eng.world
    try:
        cup = w.element("object", "cup").element_id
        robot = w.element("robot", "robot").element_id
        alice = w.person_ids["alice"]
        first = {e: w.cog_world(e).copy() for e in (cup, robot, alice)}
        assert not w.cog_world(cup).flags.writeable  # shared: read-only
        st = w.objects[cup]
        w.set_object(cup, make_T(p=st.T_world_object[:3, 3] + [0.0, 0.05, 0.0]), 2)
        assert w.cog_world(cup) == pytest.approx(first[cup] + [0.0, 0.05, 0.0])
        eng.on_joint_state(
            JointState(stamp_ns=2, names=["pan", "tilt"], position_rad=[0.3, 0.55], velocity_rad_s=[0, 0])
        )
        assert not np.allclose(w.cog_world(robot), first[robot])
        eng.on_head_pose(head_looking_at(eng.knowledge, "alice", FACE_TO_FACE_OBJECTS["toolbox"], 3), 3)
        T = w.heads["alice"].T_world_head.copy()
        T[2, 3] += 0.1
        w.set_head("alice", T, 4)
        assert w.cog_world(alice)[2] == pytest.approx(first[alice][2] + 0.1, abs=0.02)
        assert w.cog_world(alice) == pytest.approx(w._cog_now(alice))
        assert w.cog_world(robot) == pytest.approx(w._cog_now(robot))
    finally:
        eng.mr.close()


def test_the_inverse_of_a_part_pose_is_numpys():
    """``_inverse_affine``: a part's world-to-part transform, scaled or sheared poses too."""
    from shared_attention.modules.geo.perspective import _inverse_affine

    rng = np.random.default_rng(5)
    for _ in range(200):
        T = np.eye(4)
        T[:3, :3] = rng.normal(size=(3, 3))
        T[:3, 3] = rng.normal(size=3)
        assert np.allclose(_inverse_affine(T), np.linalg.inv(T)[:3], rtol=1e-9, atol=1e-9)
