"""An object's extents come from its parts' vertices without building its mesh (scene/objects.py):
the same box as the mesh's, for every built-in scene's objects and for turned parts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from shared_attention.scene.objects import ObjectModel, Part
from shared_attention.scene.scenario import BUILTIN_DIR, load_knowledge
from shared_attention.scene.transforms import make_T


def _mesh_extents(obj: ObjectModel) -> np.ndarray:
    return obj.mesh().bounding_box.extents


@pytest.mark.parametrize("scene", sorted(p.stem for p in BUILTIN_DIR.glob("*.yaml")))
def test_every_built_in_object_s_extents_are_its_mesh_s(scene):
    for obj in load_knowledge(scene).objects:
        assert np.allclose(obj.extents_m, _mesh_extents(obj), atol=1e-12), (scene, obj.name)


def test_turned_and_shifted_parts_keep_the_mesh_s_extents():
    rng = np.random.default_rng(3)
    for k in range(20):
        R1, R2 = Rotation.random(2, random_state=k).as_matrix()
        parts = (
            Part("cylinder", np.array([0.08, 0.08, 0.12]), make_T(R1, rng.normal(size=3) * 0.1)),
            Part("box", rng.uniform(0.01, 0.3, size=3), make_T(R2, rng.normal(size=3) * 0.1)),
        )
        obj = ObjectModel(k + 1, "thing", parts, (0.5, 0.5, 0.5))
        assert np.allclose(obj.extents_m, _mesh_extents(obj), atol=1e-12)


def test_an_unknown_part_shape_is_refused():
    with pytest.raises(ValueError, match="unknown part shape 'cone'"):
        Part("cone", np.array([1.0, 1.0, 1.0])).vertices()
