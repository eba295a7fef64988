"""Mental rotation: one pyrender renderer drawing GEO's world model from any view as an id image.

The id image (the paper's MatP) holds, per pixel, the id of the element seen there (0: nothing).
Ids travel over two colour channels (R = id & 255, G = id >> 8) through ``RenderFlags.SEG``,
which is exact and aliasing-free. Every element is one node per part group: its static parts
merged into one mesh (one draw), each moving part (a head, an object) its own node whose pose the
world model updates. Create ONE ``MentalRotation`` per process (an ``OffscreenRenderer`` costs
about 250 ms and cannot share meshes with another); ``twin()`` gives a second scene over the same
meshes, with poses of its own, for work in another thread (the renderer uploads meshes per set of
meshes drawn: twins alternate at no cost, two separate scenes would upload all at each switch).
"""

from __future__ import annotations

import numpy as np
import trimesh
from shared_attention.modules.geo.elements import Element
from shared_attention.modules.geo.view import View
from shared_attention.scene.gl import GL_LOCK, pyrender, release_context, shared_renderer
from shared_attention.scene.gl_seg import render_seg

_FLIP_YZ = np.diag([1.0, -1.0, -1.0, 1.0])  # optical frame -> GL camera frame (looks along -Z)


def id_colour(element_id: int) -> tuple[int, int, int]:
    if not 0 < element_id < 65536:
        raise ValueError(f"element id {element_id} is outside 1..65535")
    return (element_id & 255, element_id >> 8, 0)


class MentalRotation:
    """Holds the pyrender scene of the elements and renders id images of any subset of them."""

    def __init__(self, elements: list[Element], width: int = 320, height: int = 240):
        pr = pyrender()
        self._pr = pr
        self.scene = pr.Scene(bg_color=np.zeros(4), ambient_light=np.ones(3))
        self.nodes: dict[tuple[int, str], object] = {}  # (element_id, part group) -> node
        self._colour: dict[object, tuple[int, int, int]] = {}
        self.elements = {e.element_id: e for e in elements}
        for e in elements:
            static = [p.mesh.copy().apply_transform(p.T_world_part) for p in e.parts if not p.moving]
            groups: list[tuple[str, trimesh.Trimesh]] = []
            if static:
                groups.append(("static", static[0] if len(static) == 1 else trimesh.util.concatenate(static)))
            moving: dict[str, list[trimesh.Trimesh]] = {}
            for p in e.parts:
                if p.moving:
                    moving.setdefault(p.moving, []).append(p.mesh)
            groups += [(g, ms[0] if len(ms) == 1 else trimesh.util.concatenate(ms)) for g, ms in moving.items()]
            for gname, mesh in groups:
                node = self.scene.add(pr.Mesh.from_trimesh(mesh, smooth=False), name=f"{e.name}/{gname}")
                self.nodes[(e.element_id, gname)] = node
                self._colour[node] = id_colour(e.element_id)
        self._cam = pr.IntrinsicsCamera(fx=1.0, fy=1.0, cx=0.0, cy=0.0, znear=0.02, zfar=50.0)
        self._cam_node = self.scene.add(self._cam, pose=np.eye(4))
        with GL_LOCK:  # creating the renderer leaves its context current in this thread: release it,
            self.renderer = shared_renderer(width, height)  # or a task thread cannot render (EGL_BAD_ACCESS)
            release_context(self.renderer)
        self.renders = 0
        self.silhouette_cache = None  # perspective.py's SilhouetteCache, made on first use
        self._placed: dict[tuple[int, str], bytes] = {}  # the pose last given to each moving node

    def twin(self) -> MentalRotation:
        """Another scene of the same meshes (shared, uploaded once) and nodes of its own."""
        pr = self._pr
        t = object.__new__(MentalRotation)
        t._pr, t.elements, t.renderer, t.renders = pr, self.elements, self.renderer, 0
        t.scene = pr.Scene(bg_color=np.zeros(4), ambient_light=np.ones(3))
        t.nodes, t._colour = {}, {}
        t.silhouette_cache = None  # its own: its nodes move on their own
        t._placed = {}
        for key, node in self.nodes.items():
            n = t.scene.add(node.mesh, name=node.name, pose=node.matrix)
            t.nodes[key] = n
            t._colour[n] = self._colour[node]
        t._cam = pr.IntrinsicsCamera(fx=1.0, fy=1.0, cx=0.0, cy=0.0, znear=0.02, zfar=50.0)
        t._cam_node = t.scene.add(t._cam, pose=np.eye(4))
        return t

    def set_pose(self, element_id: int, group: str, T_world_part: np.ndarray) -> None:
        """Place a moving part group; a pose the node already has is not set again (pyrender's
        ``set_pose`` walks its scene graph: GEO places every part before each of its views)."""
        key = (element_id, group)
        placed = T_world_part.tobytes()
        if self._placed.get(key) != placed:
            self.scene.set_pose(self.nodes[key], T_world_part)
            self._placed[key] = placed

    def node_keys(self, element_id: int) -> list[tuple[int, str]]:
        return [k for k in self.nodes if k[0] == element_id]

    def render_ids(
        self,
        view: View,
        include: set[int] | None = None,
        exclude: set[tuple[int, str]] = frozenset(),
        pyrender_pass: bool = False,
    ) -> np.ndarray:
        """The id image (height, width) uint16 of ``view``; only elements in ``include`` (all when
        None), leaving out the part groups in ``exclude`` (a person's own head in their view).
        ``pyrender_pass``: drawn by pyrender's own forward pass instead of the lean one
        (scene/gl_seg.py), the same image at twice the cost: the reference of tests and benches."""
        seg = {
            node: self._colour[node]
            for key, node in self.nodes.items()
            if (include is None or key[0] in include) and key not in exclude
        }
        K = view.K
        with GL_LOCK:  # one renderer per process, usable from any thread; the camera set under it
            self._cam.fx, self._cam.fy, self._cam.cx, self._cam.cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
            self._cam.znear, self._cam.zfar = view.znear_m, view.zfar_m
            self.scene.set_pose(self._cam_node, view.T_world_optical @ _FLIP_YZ)
            r = shared_renderer(view.width, view.height, samples=1)  # no multisample buffer to resolve
            try:
                if pyrender_pass:
                    colour, _ = r.render(self.scene, flags=self._pr.RenderFlags.SEG, seg_node_map=seg)
                    ids = colour[:, :, 0].astype(np.uint16) | (colour[:, :, 1].astype(np.uint16) << 8)
                else:
                    ids = render_seg(r, self.scene, seg, ids=True)  # one uint16 image
            finally:
                release_context(r)
        self.renders += 1
        return ids

    def close(self) -> None:
        """Forget the scene (the process's renderer stays, for the next ``MentalRotation``)."""
        self.scene = None
