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
