"""GEO perspective taking on constructed scenes where Watch is known analytically, and the fast
method against the naive one (one GL render per element) and against GL renders of each part."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.perspective import assess
from shared_attention.modules.geo.silhouette import convex_spans
from shared_attention.modules.geo.view import View
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.scene.objects import ObjectModel, Obstacle, Part
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import R_BODY_OPTICAL, make_T, rot_x, rot_y, rot_z

Z = 3.0  # the test scene floats at this height, above the scenario's robot and person


def _scene(objects: list[tuple[int, str, list, np.ndarray]], walls: list[tuple[str, list, np.ndarray]] = ()):
    """A knowledge with these objects (id, name, parts, pose) and obstacles, and its world model."""
    k = load_knowledge("face_to_face")
    obs = tuple(Obstacle(n, tuple(Part(*p) for p in parts), T, (0.5, 0.5, 0.5)) for n, parts, T in walls)
    objs = tuple(ObjectModel(i, n, tuple(Part(*p) for p in parts), (0.5, 0.5, 0.5)) for i, n, parts, _ in objects)
    k = dataclasses.replace(k, objects=objs, obstacles=k.obstacles + obs)
    w = WorldModel(k)
    for i, _, _, T in objects:
        w.set_object(i, T, 1)
    return w


def _view(width: int = 320, height: int = 240, f: float = 300.0) -> View:
    K = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])
    return View("test", K, width, height, make_T(R_BODY_OPTICAL, np.array([0.0, 0.0, Z])))


def _square(size: float = 0.2, thick: float = 0.002) -> list:
    return [("box", np.array([thick, size, size]))]


@pytest.fixture(scope="module")
def renderer_factory():
    made: list[MentalRotation] = []

    def make(world: WorldModel) -> MentalRotation:
        mr = MentalRotation(list(world.elements.values()))
        made.append(mr)
        return mr

    yield make
    for mr in made:
        mr.close()


def test_square_fully_in_view_watch_is_one(renderer_factory):
    w = _scene([(1, "square", _square(), make_T(p=np.array([1.0, 0.0, Z])))])
    mr = renderer_factory(w)
    for method in ("fast", "naive"):
        a = assess(w, mr, _view(), method=method)
        sq = a.get(1)
        assert sq.watch == 1.0
        # 0.2 m at 1 m with f = 300 px: 60 x 60 pixels (the thin box's front face, ~0.4 % nearer)
        assert abs(sq.pr_desired - 60.12**2) < 2 * 61
        assert sq.pr_hidden == 0


def test_half_covered_square_watch_is_half(renderer_factory):
    far = (1, "far", _square(), make_T(p=np.array([1.0, 0.0, Z])))
    # at 0.5 m, 0.05 m wide from the centre leftwards (world +y is image left): covers x/z in [-0.1, 0]
    near = (2, "near", [("box", np.array([0.002, 0.05, 0.2]))], make_T(p=np.array([0.5, 0.025, Z])))
    w = _scene([far, near])
    mr = renderer_factory(w)
    for method in ("fast", "naive"):
        a = assess(w, mr, _view(), method=method)
        e = a.get(1)
        assert e.watch == pytest.approx(0.5, abs=1.0 / 60.0)  # one pixel column of 60
        assert e.pr_hidden == e.pr_desired - e.pr_visible > 0
        assert a.get(2).watch == 1.0


def test_behind_the_table_watch_is_zero(renderer_factory):
    table = (
        "table",
        [("box", np.array([0.8, 1.2, 0.04]))],
        make_T(rot_y(np.pi / 2), np.array([0.8, 0.0, Z])),
    )
    w = _scene([(1, "hidden", _square(0.15), make_T(p=np.array([1.5, 0.0, Z])))], [table])
    mr = renderer_factory(w)
    for method in ("fast", "naive"):
        a = assess(w, mr, _view(), method=method)
        e = a.get(1)
        assert e.pr_visible == 0 and e.pr_desired > 400 and e.watch == 0.0
        tbl = next(x for x in a.elements if x.name == "table")
        assert tbl.fixed and tbl.watch == 1.0


def test_fast_equals_naive_on_a_cluttered_scene(renderer_factory):
    rng = np.random.default_rng(3)
    objs = []
    for i in range(12):
        shape = ("box", "cylinder")[i % 2]
        size = rng.uniform(0.04, 0.25, 3)
        if shape == "cylinder":
            size[1] = size[0]
        T = make_T(
            rot_z(rng.uniform(0, 6)) @ rot_x(rng.uniform(0, 6)),
            np.array([rng.uniform(0.6, 2.0), rng.uniform(-0.6, 0.6), Z + rng.uniform(-0.4, 0.4)]),
        )
        objs.append((i + 1, f"o{i}", [(shape, size)], T))
    # a compound (two overlapping parts) and one object crossing the near plane
    objs.append(
        (
            20,
            "compound",
            [
                ("box", np.array([0.1, 0.3, 0.05])),
                ("box", np.array([0.05, 0.05, 0.3]), make_T(p=np.array([0.0, 0.1, 0.1]))),
            ],
            make_T(rot_z(0.4), np.array([0.9, 0.2, Z - 0.1])),
        )
    )
    objs.append((21, "across_near_plane", [("box", np.array([0.5, 0.1, 0.1]))], make_T(p=np.array([0.1, -0.1, Z]))))
    w = _scene(objs)
    mr = renderer_factory(w)
    view = _view()
    fast = {e.element_id: e for e in assess(w, mr, view, method="fast").elements}
    naive = {e.element_id: e for e in assess(w, mr, view, method="naive").elements}
    assert set(fast) == set(naive) and len(fast) >= 10
    for eid, e in naive.items():
        assert fast[eid].pr_visible == e.pr_visible
        assert abs(fast[eid].pr_desired - e.pr_desired) <= max(2, 0.005 * e.pr_desired), e.name
    assert assess(w, mr, view, method="fast").renders == 1


def test_desired_masks_drawn_on_demand_are_the_naive_renders(renderer_factory):
    """``Assessment.desired``: each element's mask, a single convex part's drawn from its spans
    when asked, covers the pixels of its render alone (the naive method) and its visible ones."""
    rng = np.random.default_rng(8)
    objs = [
        (
            i + 1,
            f"o{i}",
            [(("box", "cylinder")[i % 2], rng.uniform(0.05, 0.3, 3))],
            make_T(
                rot_z(rng.uniform(0, 6)) @ rot_x(rng.uniform(0, 6)),
                np.array([rng.uniform(0.6, 2.0), rng.uniform(-0.5, 0.5), Z + rng.uniform(-0.3, 0.3)]),
            ),
        )
        for i in range(8)
    ]
    objs.append((21, "across_near_plane", [("box", np.array([0.5, 0.1, 0.1]))], make_T(p=np.array([0.1, -0.1, Z]))))
    w = _scene(objs)
    mr = renderer_factory(w)
    view = _view()
    fast = assess(w, mr, view, method="fast")
    naive = {e.element_id: e for e in assess(w, mr, view, method="naive", masks=True).elements}
    checked = 0
    for e in fast.elements:
        got = fast.desired(e)
        alone = naive[e.element_id].desired_mask | (fast.ids == e.element_id)
        if got is None:
            assert not alone.any()
            continue
        (r0, r1, c0, c1), mask = got
        ours = np.zeros_like(alone)
        ours[r0:r1, c0:c1] = mask
        assert np.count_nonzero(ours != alone) <= max(2, 0.005 * np.count_nonzero(alone)), e.name
        assert fast.desired(e)[1] is mask  # drawn once
        checked += e.kind == "object"
    assert checked >= 6


def test_silhouette_matches_gl_render_of_each_part(renderer_factory):
    rng = np.random.default_rng(11)
    objs = []
    for i in range(8):
        size = rng.uniform(0.03, 0.4, 3)
        T = make_T(
            rot_z(rng.uniform(0, 6)) @ rot_y(rng.uniform(0, 6)),
            np.array([rng.uniform(0.05, 1.5), rng.uniform(-0.5, 0.5), Z + rng.uniform(-0.3, 0.3)]),
        )
        objs.append((i + 1, f"o{i}", [(("box", "cylinder")[i % 2], size)], T))
    w = _scene(objs)
    mr = renderer_factory(w)
    view = _view(160, 120, 120.0)
    assess(w, mr, view)  # places the nodes
    checked = 0
    for i, _, _, T in objs:
        part = w.elements[i].parts[0]
        gl = int(np.count_nonzero(mr.render_ids(view, {i}) == i))
        ours = convex_spans(part.mesh.vertices @ T[:3, :3].T + T[:3, 3], part.edges, view).count
        assert abs(gl - ours) <= max(2, 0.005 * gl), (i, gl, ours)
        checked += gl > 0
    assert checked >= 5


def test_crop_view_renders_the_same_pixels(renderer_factory):
    w = _scene([(1, "square", _square(), make_T(p=np.array([1.0, 0.1, Z + 0.05])))])
    mr = renderer_factory(w)
    view = _view()
    assess(w, mr, view)  # places the nodes
    full = mr.render_ids(view, {1})
    r, c = np.nonzero(full == 1)
    crop = view.crop(r.min(), r.max() + 1, c.min(), c.max() + 1)
    sub = mr.render_ids(crop, {1})
    assert np.array_equal(sub == 1, full[r.min() : r.max() + 1, c.min() : c.max() + 1] == 1)


def test_id_images_hold_only_element_ids_at_sizes_in_turn(renderer_factory):
    """Each size keeps its own framebuffer (scene/gl.py): alternating sizes, as GEO's person and
    robot views do every cycle, give the same id images, holding element ids only."""
    objs = [
        (1, "a", [("box", np.array([0.2, 0.3, 0.3]))], make_T(rot_z(0.4), np.array([1.0, 0.0, Z]))),
        (8, "b", [("cylinder", np.array([0.2, 0.2, 0.4]))], make_T(p=np.array([1.3, 0.12, Z + 0.05]))),
    ]
    w = _scene(objs)
    mr = renderer_factory(w)
    big, small = _view(320, 240, 300.0), _view(160, 120, 150.0)
    assess(w, mr, big)  # places the nodes
    first_big = mr.render_ids(big)
    first_small = mr.render_ids(small)
    assert np.array_equal(mr.render_ids(big), first_big)
    assert np.array_equal(mr.render_ids(small), first_small)
    for img in (first_big, first_small):
        ids = set(np.unique(img).tolist())
        assert {1, 8} <= ids <= {0} | set(w.elements), ids


@pytest.mark.parametrize("masks", [False, True])
def test_cached_silhouettes_follow_a_moved_object_and_a_turned_view(renderer_factory, masks):
    """The silhouette cache gives what a fresh assessment gives, after an object moved
    and after the view turned: only unchanged elements are reused."""
    objects = [
        (1, "near", _square(0.2), make_T(p=np.array([1.0, -0.1, Z]))),
        (2, "far", _square(0.3), make_T(p=np.array([2.0, 0.1, Z]))),
        (3, "side", [("cylinder", np.array([0.1, 0.1, 0.2]))], make_T(p=np.array([1.5, 0.4, Z]))),
    ]
    w = _scene(objects)
    mr = renderer_factory(w)
    view = _view()

    def table(a):
        return {
            e.element_id: (e.pr_visible, e.pr_desired, (a.desired(e) or ((0, 0, 0, 0), None))[0]) for e in a.elements
        }

    first = table(assess(w, mr, view, masks=masks))
    w.set_object(1, make_T(p=np.array([1.0, 0.05, Z])), 2)  # moves over the far square
    turned = View("test", view.K, view.width, view.height, view.T_world_optical @ make_T(rot_y(0.05)))
    for v in (view, turned, view):
        cached = table(assess(w, mr, v, masks=masks))
        mr.silhouette_cache = None  # forget every silhouette
        fresh = table(assess(w, mr, v, masks=masks))
        assert cached == fresh
    assert cached[2] != first[2]  # the far square is covered more now: the test could fail


def test_clipped_segments_fill_the_hull_of_the_clipped_solid():
    """A convex part across the near plane: the row spans of its clipped segments (GEO's batched
    pass) are those of the clipped solid's hull (``convex_spans``), row by row."""
    import trimesh
    from shared_attention.modules.geo.elements import ElementPart
    from shared_attention.modules.geo.silhouette import clipped_segments, edge_spans

    rng = np.random.default_rng(5)
    view = _view()
    T_optical_world, K = view.T_optical_world, view.K
    clipped = 0
    for k in range(120):
        size = rng.uniform(0.03, 0.6, 3)
        if k % 2:
            mesh = trimesh.creation.cylinder(radius=size[0] / 2, height=size[2], sections=24)
        else:
            mesh = trimesh.creation.box(size)
        part = ElementPart("p", mesh, True)
        R = rot_z(rng.uniform(0, 6)) @ rot_y(rng.uniform(0, 6)) @ rot_x(rng.uniform(0, 6))
        T = make_T(R, np.array([rng.uniform(-0.2, 0.4), rng.uniform(-0.3, 0.3), Z + rng.uniform(-0.3, 0.3)]))
        p_world = part.vertices @ T[:3, :3].T + T[:3, 3]
        p_cam = p_world @ T_optical_world[:3, :3].T + T_optical_world[:3, 3]
        clipped += p_cam[:, 2].min() < view.znear_m < p_cam[:, 2].max()
        pts, segments, segment_part = clipped_segments(
            p_cam, part.edges, np.zeros(len(part.edges), dtype=np.int64), view.znear_m
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack([K[0, 0] * pts[:, 0] / pts[:, 2] + K[0, 2], K[1, 1] * pts[:, 1] / pts[:, 2] + K[1, 2]])
        lo, hi = edge_spans(uv, segments, segment_part, 1, view.width, view.height)
        ref = convex_spans(p_world, part.edges, view)
        ref_lo, ref_hi = np.ones(view.height, dtype=np.int64), np.zeros(view.height, dtype=np.int64)
        ref_lo[ref.r0 : ref.r0 + len(ref.lo)], ref_hi[ref.r0 : ref.r0 + len(ref.hi)] = ref.lo, ref.hi
        ours_rows, ref_rows = np.maximum(hi[0] - lo[0] + 1, 0), np.maximum(ref_hi - ref_lo + 1, 0)
        assert np.array_equal(ours_rows, ref_rows), k
        assert np.array_equal(lo[0][ours_rows > 0], ref_lo[ref_rows > 0]), k
    assert clipped >= 60
