"""scene/gl_uniforms.py: the kept-location uniform setter draws exactly what pyrender's own does,
on the simulator's lit, textured camera images and on GEO's segmentation renders."""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from shared_attention.modules.geo.mental_rotation import MentalRotation
from shared_attention.modules.geo.view import eye_view
from shared_attention.modules.geo.world_model import WorldModel
from shared_attention.scene.gl import pyrender
from shared_attention.sim.camera_render import StereoRenderer
from shared_attention.sim.world import load_scenario


@contextmanager
def pyrender_setter():
    cls = pyrender().shader_program.ShaderProgram
    fast = cls.set_uniform
    cls.set_uniform = cls._sa_pyrender_set_uniform
    try:
        yield
    finally:
        cls.set_uniform = fast


def test_the_setter_is_installed_and_keeps_locations() -> None:
    cls = pyrender().shader_program.ShaderProgram
    assert cls._sa_fast_uniforms and cls.set_uniform is not cls._sa_pyrender_set_uniform


def test_camera_images_are_the_same_to_the_bit() -> None:
    scenario = load_scenario("face_to_face")
    renderer = StereoRenderer(scenario.knowledge)
    w = scenario.world
    poses = [(w.pan_rad, w.tilt_rad), (w.pan_rad + 0.2, w.tilt_rad - 0.1)]
    fast = [renderer.render_stereo(w.T_world_objects, pan, tilt) for pan, tilt in poses]
    with pyrender_setter():
        slow = [renderer.render_stereo(w.T_world_objects, pan, tilt) for pan, tilt in poses]
    for (fl, fr), (sl, sr) in zip(fast, slow, strict=True):
        assert fl.std() > 5  # a real image: tags, table, lights
        assert np.array_equal(fl, sl) and np.array_equal(fr, sr)


def test_segmentation_renders_are_the_same_to_the_bit() -> None:
    scenario = load_scenario("occluded_cup")
    k = scenario.knowledge
    world = WorldModel(k)
    ids = {e.name: eid for eid, e in world.elements.items() if e.kind == "object"}
    for name, T in scenario.world.T_world_objects.items():
        world.set_object(ids[name], T, 0)
    person = k.persons[0]
    T_head = person.T_world_head_nominal()
    world.set_head(person.name, T_head, 0)
    viewer = world.person_ids[person.name]
    mr = MentalRotation(list(world.elements.values()))
    include = {e for e in world.elements if world.present(e)}
    view = eye_view(person.name, T_head, person.p_head_eyes, person.fov_deg, 320, 240)
    fast = mr.render_ids(view, include, {(viewer, "head")})
    with pyrender_setter():
        slow = mr.render_ids(view, include, {(viewer, "head")})
    assert len(np.unique(fast)) >= 3  # the background, the table and an object at least
    assert np.array_equal(fast, slow)
