"""The simulator's colour render drawn without pyrender's per-primitive bookkeeping.

pyrender 0.1.45's forward pass looks every primitive's shader program up again (a dictionary of
defines built and sorted each time), binds it, sets the camera's uniforms, the material's and the
same culling, blending and polygon state for every primitive, through PyOpenGL's checked wrappers:
about two thirds of the CPU time of the simulator's 640x480 ``RenderFlags.FLAT`` images (the
rasteriser the rest). ``render_flat`` draws pyrender's own uploaded primitives with pyrender's own
programs in pyrender's order (solid nodes furthest first, scene/gl_seg.py's ``draw_order``): each
program bound and given the camera once a render, a node's pose and a material's factors once a
program (uniforms keep their values in a program), each primitive its textures and a draw, the
state set only when a material changes it. The image is pyrender's to
the bit (tests/test_sim_camera_render.py compares them).
"""

from __future__ import annotations

from shared_attention.scene.gl import pyrender
from shared_attention.scene.gl_seg import draw_order, draw_primitive

#: per renderer (id of pyrender's ``Renderer``): its program of a primitive, by what chooses it (the
#: primitive's buffers, its material's textures and kind), asked of pyrender once
_PROGRAMS: dict[int, dict[tuple, object]] = {}


def _state_key(material) -> tuple:
    """What of a material sets GL state in pyrender's ``_bind_and_draw_primitive`` (no flip or
    all-wireframe flag in a FLAT render)."""
    return (material.alphaMode == "BLEND", bool(material.wireframe), bool(material.doubleSided))


def render_flat(offscreen, scene):
    """The colour image (H, W, 3) uint8 of ``scene`` as ``offscreen.render(scene, RenderFlags.FLAT)``
    draws it (lights, shadows and normals play no part in a FLAT render). Hold
    ``scene.gl.GL_LOCK`` around the call."""
    pr = pyrender()
    from OpenGL.GL import (
        GL_BACK,
        GL_BLEND,
        GL_COLOR_BUFFER_BIT,
        GL_CULL_FACE,
        GL_DEPTH_BUFFER_BIT,
        GL_FILL,
        GL_FRONT_AND_BACK,
        GL_LINE,
        GL_MULTISAMPLE,
        GL_ONE,
        GL_ONE_MINUS_SRC_ALPHA,
        GL_PROGRAM_POINT_SIZE,
        GL_SRC_ALPHA,
        GL_TEXTURE0,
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
    from OpenGL.raw.GL.VERSION import GL_1_1 as gl11
    from OpenGL.raw.GL.VERSION import GL_1_3 as gl13
    from OpenGL.raw.GL.VERSION import GL_3_0 as gl3

    flags = pr.RenderFlags.FLAT | pr.RenderFlags.OFFSCREEN
    tex = pr.constants.TexFlags
    textures = (
        (tex.NORMAL, "normalTexture", "material.normal_texture"),
        (tex.OCCLUSION, "occlusionTexture", "material.occlusion_texture"),
        (tex.EMISSIVE, "emissiveTexture", "material.emissive_texture"),
        (tex.BASE_COLOR, "baseColorTexture", "material.base_color_texture"),
        (tex.METALLIC_ROUGHNESS, "metallicRoughnessTexture", "material.metallic_roughness_texture"),
        (tex.DIFFUSE, "diffuseTexture", "material.diffuse_texture"),
        (tex.SPECULAR_GLOSSINESS, "specularGlossinessTexture", "material.specular_glossiness_texture"),
    )
    inner = offscreen._renderer
    offscreen._platform.make_current()
    inner.viewport_width, inner.viewport_height = offscreen.viewport_width, offscreen.viewport_height
    inner.point_size = offscreen.point_size
    if scene.meshes != inner._meshes or scene.lights:
        inner._update_context(scene, flags)  # meshes and textures new to the context are uploaded
    inner._configure_forward_pass_viewport(flags)
    glClearColor(*scene.bg_color)
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT)
    glEnable(GL_MULTISAMPLE)
    glDisable(GL_PROGRAM_POINT_SIZE)
    V, P = inner._get_camera_matrices(scene)
    cam_pos = scene.get_pose(scene.main_camera_node)[:3, 3]
    program, state = None, None
    programs = _PROGRAMS.setdefault(id(inner), {})  # pyrender's program of a primitive: by what chooses it
    given: dict[int, tuple] = {}  # per program (id): the pose and the material its uniforms hold now
    for node in draw_order(scene, scene.mesh_nodes):
        mesh = node.mesh
        if not mesh.is_visible:
            continue
        pose = scene.get_pose(node)
        for primitive in mesh.primitives:
            material = primitive.material
            key = (primitive.buf_flags, material.tex_flags, type(material))
            p = programs.get(key)
            if p is None or p._program_id is None:  # none yet, or taken out of the context
                p = programs[key] = inner._get_primitive_program(
                    primitive, flags, pr.constants.ProgramFlags.USE_MATERIAL
                )
            if p is not program:
                program = p
                program._bind()
                if id(program) not in given:
                    program.set_uniform("V", V)
                    program.set_uniform("P", P)
                    program.set_uniform("cam_pos", cam_pos)
                    given[id(program)] = (None, None)
            held_node, held_material = given[id(program)]
            if held_node is not node:
                program.set_uniform("M", pose)
            gl3.glBindVertexArray(primitive._vaid)
            unit = 0
            tf = material.tex_flags
            for bit, attr, uniform in textures:
                if tf & bit:
                    gl13.glActiveTexture(GL_TEXTURE0 + unit)
                    texture = getattr(material, attr)
                    gl11.glBindTexture(texture.tex_type, texture._texid)
                    program.set_uniform(uniform, unit)
                    unit += 1
            if held_material is not material:  # the factors of one material object, set once a render
                program.set_uniform("material.emissive_factor", material.emissiveFactor)
                if isinstance(material, pr.MetallicRoughnessMaterial):
                    program.set_uniform("material.base_color_factor", material.baseColorFactor)
                    program.set_uniform("material.metallic_factor", material.metallicFactor)
                    program.set_uniform("material.roughness_factor", material.roughnessFactor)
                elif isinstance(material, pr.SpecularGlossinessMaterial):
                    program.set_uniform("material.diffuse_factor", material.diffuseFactor)
                    program.set_uniform("material.specular_factor", material.specularFactor)
                    program.set_uniform("material.glossiness_factor", material.glossinessFactor)
            given[id(program)] = (node, material)
            s = _state_key(material)
            if s != state:
                state = s
                blend, wireframe, double_sided = s
                glEnable(GL_BLEND)
                if blend:
                    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA)
                else:
                    glBlendFunc(GL_ONE, GL_ZERO)
                glPolygonMode(GL_FRONT_AND_BACK, GL_LINE if wireframe else GL_FILL)
                if double_sided:
                    glDisable(GL_CULL_FACE)
                else:
                    glEnable(GL_CULL_FACE)
                    glCullFace(GL_BACK)
            draw_primitive(inner, primitive)
            gl3.glBindVertexArray(0)
    if program is not None:
        program._unbind()
    glFlush()
    image, _ = inner._read_main_framebuffer(scene, flags)
    inner._latest_znear = scene.main_camera_node.camera.znear
    inner._latest_zfar = scene.main_camera_node.camera.zfar
    offscreen._platform.make_uncurrent()
    return image
