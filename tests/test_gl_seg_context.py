"""scene/gl_seg.py: a render uploads the meshes new to the GL context (it skips pyrender's context
walk only while the scene's meshes are the ones already there)."""

from __future__ import annotations

import numpy as np
import trimesh
from shared_attention.modules.geo.mental_rotation import MentalRotation, id_colour
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.scene.gl import pyrender
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import make_T


def test_a_mesh_added_between_renders_is_uploaded_and_drawn() -> None:
    k = load_knowledge("face_to_face")
    world = WorldModel(k)
    mr = MentalRotation(list(world.elements.values()))
    person = k.persons[0]
    T_eyes = person.T_world_head_nominal() @ make_T(p=np.asarray(person.p_head_eyes, dtype=float))
    view = eye_view(person.name, person.T_world_head_nominal(), person.p_head_eyes, person.fov_deg, 160, 120)
    own_head = {(world.person_ids[person.name], "head")}
    before = mr.render_ids(view, None, own_head)
    again = mr.render_ids(view, None, own_head)  # the same meshes: no context walk, the same image
    assert np.array_equal(before, again)
    new_id = 4000  # a box 0.5 m ahead of the eyes, in a mesh the context has never seen
    node = mr.scene.add(
        pyrender().Mesh.from_trimesh(trimesh.creation.box((0.1, 0.1, 0.1)), smooth=False),
        pose=T_eyes @ make_T(p=np.array([0.5, 0.0, 0.0])),
    )
    mr.nodes[(new_id, "static")] = node
    mr._colour[node] = id_colour(new_id)
    after = mr.render_ids(view, None, own_head)
    assert np.count_nonzero(after == new_id) > 50
    assert np.array_equal(after, mr.render_ids(view, None, own_head, pyrender_pass=True))
    mr.scene.remove_node(node)
    del mr.nodes[(new_id, "static")]
    assert np.array_equal(mr.render_ids(view, None, own_head), before)
