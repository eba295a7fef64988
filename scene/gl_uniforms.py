"""pyrender's uniform setter without its per-call lookups (installed by ``scene.gl.pyrender``).

pyrender 0.1.45 sets ~75 uniforms a render (the view, the projection and each primitive's pose and
colour). Each ``ShaderProgram.set_uniform`` asks the driver for the uniform's location again and
goes through PyOpenGL's checked wrappers; a name the program does not have raises and is caught.
That was a quarter of the CPU time of GEO's 320x240 segmentation render.
This setter keeps each program's locations, calls PyOpenGL's raw entry points and skips
the values pyrender's own setter would skip (an unknown name, an unsupported type or shape), so the
images are the same to the bit (tests/test_gl_uniforms.py).
"""

from __future__ import annotations

import numpy as np


def install(shader_program_cls) -> None:
    """Replace ``shader_program_cls.set_uniform`` (pyrender's ``ShaderProgram``); idempotent."""
    if getattr(shader_program_cls, "_sa_fast_uniforms", False):
        return
    from OpenGL.raw.GL.VERSION import GL_2_0 as gl2
    from OpenGL.raw.GL.VERSION import GL_3_0 as gl3

    get_location = gl2.glGetUniformLocation
    vectors = {
        "f": (gl2.glUniform1fv, gl2.glUniform2fv, gl2.glUniform3fv, gl2.glUniform4fv),
        "i": (gl2.glUniform1iv, gl2.glUniform2iv, gl2.glUniform3iv, gl2.glUniform4iv),
        "u": (gl3.glUniform1uiv, gl3.glUniform2uiv, gl3.glUniform3uiv, gl3.glUniform4uiv),
    }
    matrices = {(2, 2): gl2.glUniformMatrix2fv, (3, 3): gl2.glUniformMatrix3fv, (4, 4): gl2.glUniformMatrix4fv}
    dtypes = {"f": np.float32, "i": np.int32, "u": np.uint32}

    def set_uniform(self, name: str, value, unsigned: bool = False) -> None:
        cache = self.__dict__.get("_sa_locations")
        if cache is None or cache[0] != self._program_id:  # a program made again has new locations
            cache = self.__dict__["_sa_locations"] = (self._program_id, {})
        loc = cache[1].get(name)
        if loc is None:
            loc = cache[1][name] = int(get_location(self._program_id, name.encode()))
        if loc == -1:
            return  # not in this program (pyrender's setter raises and swallows it)
        if isinstance(value, np.ndarray):
            if value.ndim == 1:
                kind = "u" if unsigned or value.dtype.kind == "u" else "i" if value.dtype.kind == "i" else "f"
                if 1 <= value.shape[0] <= 4:
                    vectors[kind][value.shape[0] - 1](loc, 1, np.ascontiguousarray(value, dtypes[kind]))
            elif value.shape in matrices:
                matrices[value.shape](loc, 1, 1, np.ascontiguousarray(value, np.float32))  # transposed
        elif isinstance(value, float):
            gl2.glUniform1f(loc, value)
        elif isinstance(value, int):  # bool too
            (gl3.glUniform1ui if unsigned else gl2.glUniform1i)(loc, int(value))

    shader_program_cls._sa_pyrender_set_uniform = shader_program_cls.set_uniform
    shader_program_cls.set_uniform = set_uniform
    shader_program_cls._sa_fast_uniforms = True
