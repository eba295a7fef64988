"""pyrender's ``Scene.get_pose`` without its matrix product for a child of the world (installed
by ``scene.gl.pyrender``).

pyrender 0.1.45 asks for a node's world pose about twice a node a render (the sort of the nodes
by distance, then the draw), each time ``np.eye(4)`` multiplied by every matrix on the node's path
to the world. Every node of our scenes hangs from the world, so its pose is its own matrix: this
returns a copy of it (the same values; a zero's sign aside, which no draw sees) and leaves any
deeper node to pyrender. tests/test_gl_poses.py compares the two; the bit-exact image tests
(tests/test_gl_seg.py, tests/test_gl_uniforms.py) run through it.
"""

from __future__ import annotations

import numpy as np


def install(scene_cls) -> None:
    """Replace ``scene_cls.get_pose`` (pyrender's ``Scene``); idempotent."""
    if getattr(scene_cls, "_sa_fast_poses", False):
        return
    original = scene_cls.get_pose

    def get_pose(self, node):
        path = self._path_cache.get(node)  # pyrender's own, emptied when a node is added or removed
        if path is not None and len(path) == 2 and node in self.nodes:
            return np.asarray(node.matrix, dtype=float)  # a copy of its matrix: its pose in the world
        return original(self, node)

    get_pose.__doc__ = original.__doc__
    scene_cls.get_pose = get_pose
    scene_cls._sa_fast_poses = True
    scene_cls._sa_original_get_pose = original
