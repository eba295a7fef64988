"""scene/gl_seg.py: GEO's id render is pyrender's segmentation render to the bit, over many views
at three sizes of several scenes (a crowded one too), with a quarter of the parts left out."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.bench.geo import crowded
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import make_T, rot_y, rot_z


@pytest.mark.parametrize(("scenario", "objects"), [("face_to_face", 0), ("occluded_cup", 0), ("face_to_face", 30)])
def test_id_images_equal_pyrenders(scenario: str, objects: int) -> None:
    k = load_knowledge(scenario)
    poses = {}
    if objects:
        k, poses = crowded(k, objects)
    world = WorldModel(k)
    for oid, T in poses.items():
        world.set_object(oid, T, 0)
    mr = MentalRotation(list(world.elements.values()))
    person = k.persons[0]
    viewer = world.person_ids[person.name]
    T_head = person.T_world_head_nominal()
    rng = np.random.default_rng(3)
    compared = 0
    for i in range(8):
        T = T_head @ make_T(rot_z(rng.uniform(-0.6, 0.6)) @ rot_y(rng.uniform(-0.3, 0.4)))
        w, h = [(320, 240), (160, 120), (640, 480)][i % 3]
        view = eye_view(person.name, T, person.p_head_eyes, person.fov_deg, w, h)
        keys = list(mr.nodes)
        left_out = {keys[j] for j in rng.choice(len(keys), size=len(keys) // 4, replace=False)} | {(viewer, "head")}
        ours = mr.render_ids(view, None, left_out)  # scene/gl_seg.py
        assert ours.shape == (h, w)
        assert np.array_equal(ours, mr.render_ids(view, None, left_out, pyrender_pass=True))
        compared += len(np.unique(ours)) > 2
    assert compared >= 4  # most views show the table and something on it


def _person_view() -> tuple[MentalRotation, object, set]:
    """face_to_face's renderer, its person's view at the nominal head pose, that person's head."""
    k = load_knowledge("face_to_face")
    world = WorldModel(k)
    mr = MentalRotation(list(world.elements.values()))
    person = k.persons[0]
    view = eye_view(person.name, person.T_world_head_nominal(), person.p_head_eyes, person.fov_deg, 320, 240)
    return mr, view, {(world.person_ids[person.name], "head")}


def test_render_ids_goes_through_it_and_leaves_the_context_free() -> None:
    mr, view, own_head = _person_view()
    ids = mr.render_ids(view, None, own_head)
    assert len(np.unique(ids)) >= 3
    assert np.array_equal(ids, mr.render_ids(view, None, own_head, pyrender_pass=True))
    from OpenGL.EGL import eglGetCurrentContext

    assert not eglGetCurrentContext()  # another thread may render next


def test_an_odd_sized_crop_reads_back_without_row_padding() -> None:
    """The id image is read as 16-bit words (GL_RG): a crop 161 px wide has rows of 322 bytes,
    which the default pack alignment of 4 would pad."""
    mr, view, own_head = _person_view()
    for r0, r1, c0, c1 in ((40, 203, 17, 178), (0, 1, 0, 1), (100, 177, 3, 320)):
        crop = view.crop(r0, r1, c0, c1)
        ids = mr.render_ids(crop, None, own_head)
        assert ids.shape == (r1 - r0, c1 - c0)
        assert np.array_equal(ids, mr.render_ids(crop, None, own_head, pyrender_pass=True))
        assert np.array_equal(ids, mr.render_ids(view, None, own_head)[r0:r1, c0:c1])
