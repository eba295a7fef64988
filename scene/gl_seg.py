"""A segmentation render drawn without pyrender's per-primitive bookkeeping: GEO's id images.

pyrender 0.1.45's forward pass sets the camera's uniforms, looks the shader program up and sets
the same culling, blending and polygon state again for every primitive, through PyOpenGL's checked
wrappers. For an id image none of that changes between primitives: one program, one camera, one
state. ``render_seg`` draws pyrender's own uploaded primitives with pyrender's own segmentation
program, in pyrender's order (``Renderer._sorted_mesh_nodes``: solid nodes furthest first), with
the camera set once and each primitive costing a colour, a pose and a draw. The image is pyrender's
to the bit (tests/test_gl_seg.py). With the kept uniform locations (scene/gl_uniforms.py) a
320x240 id image of ten objects takes half the CPU time of pyrender's pass.
The order is pyrender's, found without its cost: only the nodes drawn are ordered, each
mesh's transparency is kept (pyrender asks every primitive's material, every render), distances
on floats. With ``ids=True`` the two id channels are read back as one 16-bit image (R the low byte,
G the high one: GL_RG read as little-endian uint16), not as colour to be recombined.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
from shared_attention.scene.gl import pyrender, read_rg16


def draw_order(scene, drawn) -> list:
    """The nodes of ``drawn`` in pyrender's order (``Renderer._sorted_mesh_nodes``: solid meshes,
    then transparent ones, each furthest from the camera first, a stable sort of
    ``scene.mesh_nodes``), each mesh's transparency asked once and kept on it."""
    cx, cy, cz = scene.get_pose(scene.main_camera_node)[:3, 3].tolist()
    solid, clear = [], []
    for node in scene.mesh_nodes:
        if node not in drawn:
            continue
        mesh = node.mesh
        transparent = getattr(mesh, "_sa_transparent", None)
        if transparent is None:
            transparent = mesh._sa_transparent = bool(mesh.is_transparent)
        x, y, z = scene.get_pose(node)[:3, 3].tolist()
        (clear if transparent else solid).append((-math.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2), node))
    solid.sort(key=lambda dn: dn[0])
    clear.sort(key=lambda dn: dn[0])
    return [n for _, n in solid] + [n for _, n in clear]


#: the GL calls of ``draw_primitive`` and pyrender's points mode, imported at its first call (after
#: the platform is chosen), not at each primitive of a render
_DRAW_GL: tuple | None = None


def draw_primitive(inner, primitive) -> None:
    """Draw ``primitive`` (its vertex array and program bound) as pyrender does: instanced over its
    poses, points at the renderer's point size."""
    global _DRAW_GL
    if _DRAW_GL is None:
        from OpenGL.GL import GL_PROGRAM_POINT_SIZE, GL_UNSIGNED_INT, glDisable, glEnable, glPointSize
        from OpenGL.raw.GL.VERSION import GL_3_1 as gl31

        points_mode = pyrender().constants.GLTF.POINTS  # (``pyrender()`` sets the platform up: ~35 us a call)
        _DRAW_GL = (GL_PROGRAM_POINT_SIZE, GL_UNSIGNED_INT, glDisable, glEnable, glPointSize, gl31, points_mode)
    point_size_flag, unsigned_int, gl_disable, gl_enable, gl_point_size, gl31, points_mode = _DRAW_GL
    points = primitive.mode == points_mode
    count = 1 if primitive.poses is None else len(primitive.poses)
    if points:
        gl_enable(point_size_flag)
        gl_point_size(inner.point_size)
    if primitive.indices is not None:
        gl31.glDrawElementsInstanced(primitive.mode, primitive.indices.size, unsigned_int, ctypes.c_void_p(0), count)
    else:
        gl31.glDrawArraysInstanced(primitive.mode, 0, len(primitive.positions), count)
    if points:
        gl_disable(point_size_flag)


def render_seg(offscreen, scene, seg_node_map: dict, ids: bool = False) -> np.ndarray:
    """The colour image (H, W, 3) uint8 of ``scene`` with each node of ``seg_node_map`` flat in
    its (3,) 0..255 colour and every other node left out, as ``offscreen.render(scene,
    RenderFlags.SEG, seg_node_map)`` draws it; with ``ids``, (H, W) uint16 ``R | G << 8``
    instead. Hold ``scene.gl.GL_LOCK`` around the call."""
    pr = pyrender()
    from OpenGL.GL import (
        GL_BACK,
        GL_BLEND,
        GL_COLOR_BUFFER_BIT,
        GL_CULL_FACE,
        GL_DEPTH_BUFFER_BIT,
        GL_FILL,
        GL_FRONT_AND_BACK,
        GL_MULTISAMPLE,
        GL_ONE,
        GL_PROGRAM_POINT_SIZE,
        GL_ZERO,
        glBlendFunc,
        glClear,
        glClearColor,
        glCullFace,
        glDisable,
        glEnable,
        glFlush,
        glPolygonMode,
    )
    from OpenGL.raw.GL.VERSION import GL_3_0 as gl3

    flags = pr.RenderFlags.SEG | pr.RenderFlags.OFFSCREEN
    inner = offscreen._renderer
    offscreen._platform.make_current()
    inner.viewport_width, inner.viewport_height = offscreen.viewport_width, offscreen.viewport_height
    # meshes new to the context are uploaded (once); the same meshes, no lights: nothing to do
    # (pyrender walks every primitive's textures to find that out, ~0.2 ms a render)
    if scene.meshes != inner._meshes or scene.lights or inner._shadow_textures:
        inner._update_context(scene, flags)
    inner._configure_forward_pass_viewport(flags)
    glClearColor(0.0, 0.0, 0.0, 1.0)
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT)
    glDisable(GL_MULTISAMPLE)
    glEnable(GL_CULL_FACE)
    glEnable(GL_BLEND)
    glCullFace(GL_BACK)
    glBlendFunc(GL_ONE, GL_ZERO)
    glPolygonMode(GL_FRONT_AND_BACK, GL_FILL)
    glDisable(GL_PROGRAM_POINT_SIZE)
    V, P = inner._get_camera_matrices(scene)
    cam_pos = scene.get_pose(scene.main_camera_node)[:3, 3]
    program = None
    # pyrender's program of a primitive, by what chooses it: kept on the renderer while its
    # program cache holds them (``Renderer.delete`` clears that cache, and the kept ones with it)
    kept = getattr(inner, "_sa_seg_programs", None)
    if kept is None or kept[0] is not inner._program_cache._program_cache:
        kept = inner._sa_seg_programs = (inner._program_cache._program_cache, {})
    programs: dict[tuple, object] = kept[1]
    for node in draw_order(scene, seg_node_map):  # pyrender's order: solid, then transparent, far first
        mesh = node.mesh
        if not mesh.is_visible:
            continue
        colour = np.asarray(seg_node_map[node], dtype=float) / 255.0
        pose = scene.get_pose(node)
        for primitive in mesh.primitives:
            key = (primitive.buf_flags, primitive.material.tex_flags, type(primitive.material))
            p = programs.get(key)
            if p is None:
                p = programs[key] = inner._get_primitive_program(
                    primitive, flags, pr.constants.ProgramFlags.USE_MATERIAL
                )
            if p is not program:
                program = p
                program._bind()
                program.set_uniform("V", V)
                program.set_uniform("P", P)
                program.set_uniform("cam_pos", cam_pos)
            program.set_uniform("color", colour)
            program.set_uniform("M", pose)
            gl3.glBindVertexArray(primitive._vaid)
            draw_primitive(inner, primitive)
            gl3.glBindVertexArray(0)
    if program is not None:
        program._unbind()
    if ids:  # no glFlush: the read-back rasterises what is pending, in one call without the GIL
        image = read_rg16(inner)
    else:
        glFlush()
        image, _ = inner._read_main_framebuffer(scene, flags)
    offscreen._platform.make_uncurrent()
    return image
