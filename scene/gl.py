"""Headless OpenGL for pyrender, set up in one place: EGL (Mesa llvmpipe on CPU machines).

Import pyrender through ``pyrender()`` so that the platform is chosen before PyOpenGL loads and
numpy 2's missing ``np.infty`` (still used by pyrender) is aliased.
"""

from __future__ import annotations

import os

import numpy as np


def pyrender():
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    if not hasattr(np, "infty"):
        np.infty = np.inf  # type: ignore[attr-defined]
    import pyrender as _pyrender

    return _pyrender


# --- the process's one renderer -----------------------------------------------------------------
# Creating an OffscreenRenderer costs ~250 ms, and a second one in the same process cannot draw
# meshes bound to the first one's context: the simulator and GEO (and tests that use both) share
# this one. Hold GL_LOCK while rendering; call release_context() after, so that the next render
# may come from another thread.

import threading  # noqa: E402

GL_LOCK = threading.RLock()
_RENDERER = None


def shared_renderer(width: int, height: int):
    """The process's OffscreenRenderer, resized to ``width`` x ``height``, reading back colour only
    (the depth read and its linearisation cost about a third of a small render here)."""
    global _RENDERER
    with GL_LOCK:
        if _RENDERER is None:
            _RENDERER = pyrender().OffscreenRenderer(width, height)
            inner = _RENDERER._renderer
            needed = ("_main_fb_dims", "_main_fb_ms", "_main_fb", "_read_main_framebuffer")
            if all(hasattr(inner, a) for a in needed):
                inner._read_main_framebuffer = lambda scene, flags: _read_colour_only(inner)
            release_context(_RENDERER)  # created current in this thread; may render from any
        _RENDERER.viewport_width, _RENDERER.viewport_height = width, height
        return _RENDERER


def release_context(renderer=None) -> None:
    """Make the EGL context current nowhere (pyrender makes it current again on its next render)."""
    r = renderer or _RENDERER
    display = getattr(getattr(r, "_platform", None), "_egl_display", None)
    if display is None:
        return
    from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglMakeCurrent

    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)


def _read_colour_only(renderer):
    """pyrender 0.1.45's ``Renderer._read_main_framebuffer`` without the depth read."""
    from OpenGL.GL import (
        GL_COLOR_BUFFER_BIT,
        GL_DRAW_FRAMEBUFFER,
        GL_LINEAR,
        GL_READ_FRAMEBUFFER,
        GL_RGB,
        GL_UNSIGNED_BYTE,
        glBindFramebuffer,
        glBlitFramebuffer,
        glReadPixels,
    )

    width, height = renderer._main_fb_dims[0], renderer._main_fb_dims[1]
    glBindFramebuffer(GL_READ_FRAMEBUFFER, renderer._main_fb_ms)
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, renderer._main_fb)
    glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL_COLOR_BUFFER_BIT, GL_LINEAR)
    glBindFramebuffer(GL_READ_FRAMEBUFFER, renderer._main_fb)
    buf = glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE)
    colour = np.frombuffer(buf, dtype=np.uint8).reshape((height, width, 3))
    return np.ascontiguousarray(colour[::-1]), None
