"""scene/gl_poses.py: pyrender's world pose of a node, with the product skipped for a child of the
world, equals pyrender's own for every node, nested or not, and refuses a node not in the scene."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from shared_attention.scene.gl import pyrender
from shared_attention.scene.transforms import make_T, rot_x, rot_z


def test_world_pose_of_every_node_as_pyrender_computes_it():
    pr = pyrender()
    original = pr.Scene._sa_original_get_pose
    assert pr.Scene.get_pose is not original  # installed by scene.gl.pyrender()
    rng = np.random.default_rng(2)
    scene = pr.Scene()
    mesh = pr.Mesh.from_trimesh(trimesh.creation.box((0.1, 0.2, 0.3)))
    roots, nested = [], []
    for k in range(6):
        T = make_T(rot_z(rng.uniform(0, 6)) @ rot_x(rng.uniform(0, 6)), rng.uniform(-2, 2, 3))
        root = scene.add(mesh, pose=T)
        roots.append(root)
        child = pr.Node(mesh=mesh, matrix=make_T(rot_x(0.3 * k), rng.uniform(-1, 1, 3)))
        scene.add_node(child, parent_node=root)
        nested.append(child)
    for _ in range(2):  # the first ask fills pyrender's path cache, the second takes the short way
        for node in roots + nested:
            ours, theirs = scene.get_pose(node), original(scene, node)
            assert ours.dtype == np.float64 and np.array_equal(ours, theirs)
            ours[0, 3] += 1.0  # a copy: the caller may change it
            assert np.array_equal(scene.get_pose(node), theirs)
    T_new = make_T(rot_z(1.0), np.array([0.5, -0.2, 1.0]))
    scene.set_pose(roots[0], T_new)
    assert np.array_equal(scene.get_pose(roots[0]), T_new)
    assert np.array_equal(scene.get_pose(nested[0]), original(scene, nested[0]))
    scene.remove_node(roots[1])
    with pytest.raises(ValueError):
        scene.get_pose(roots[1])
    with pytest.raises(ValueError):
        scene.get_pose(nested[1])
