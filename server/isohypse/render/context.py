"""A headless OpenGL context: moderngl on EGL (Mesa llvmpipe, or the GPU where one exists).

The terrain shaders are GLSL ES 3.00 and are compiled here *unchanged*,
``#version 300 es`` line included: desktop OpenGL 4.3+ accepts ES 3.00
shaders (``GL_ARB_ES3_compatibility``, which llvmpipe and the GPU drivers
offer). Only where a driver lacks it is the ``#version`` line swapped for
``#version 330`` (the one difference contract 5 allows).
"""

from __future__ import annotations

import re
from typing import Any

import moderngl

from ..errors import Unavailable

ES_VERSION = "#version 300 es"
DESKTOP_VERSION = "#version 330"  # what a desktop core context compiles
_DIRS = re.compile(r"(?<![\w.])/(?:[^\s/()'\"]+/)+")


class RendererUnavailable(Unavailable, RuntimeError):
    """No OpenGL 3.3 context can be made on this machine (a server fault, not the request's).

    An :class:`~isohypse.errors.Unavailable`: the API answers it 503 with the
    one line, the CLI prints it with exit code 2.
    """


def create_context(device_index: int | None = None) -> moderngl.Context:
    """A standalone EGL context, current in the calling thread.

    Parameters
    ----------
    device_index : int, optional
        EGL device (``GLCONTEXT_DEVICE_INDEX`` otherwise; 0 by default).
    """
    kwargs: dict[str, Any] = {"backend": "egl", "require": 330}
    if device_index is not None:
        kwargs["device_index"] = device_index
    try:
        ctx = moderngl.create_standalone_context(**kwargs)
    except Exception as exc:  # glcontext raises bare Exceptions
        # Its text may name a library by path ("/usr/lib/.../libEGL.so.1 not
        # loaded"): the answer keeps the file's name only, no server path.
        reason = _DIRS.sub("", " ".join(str(exc).split()))[:160]
        raise RendererUnavailable(
            f"no EGL OpenGL context ({reason}); install libegl1 libgl1-mesa-dri libegl-mesa0"
        ) from None
    return ctx


def describe(ctx: moderngl.Context) -> dict[str, str]:
    """Renderer, version and vendor strings (what BENCHMARKS.md names)."""
    info = ctx.info
    return {
        "renderer": str(info.get("GL_RENDERER", "")),
        "version": str(info.get("GL_VERSION", "")),
        "vendor": str(info.get("GL_VENDOR", "")),
    }


def supports_es3_shaders(ctx: moderngl.Context) -> bool:
    """Whether GLSL ES 3.00 sources compile as they are."""
    return "GL_ARB_ES3_compatibility" in ctx.extensions or ctx.version_code >= 430
