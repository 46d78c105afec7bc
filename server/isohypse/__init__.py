"""Isohypse: elevation and bathymetry meshes as 3D Tiles, drawn like a topographic map.

The Python API (``docs/python-api.md``)::

    import isohypse
    surface = isohypse.read("fort.14")              # any supported mesh, grid or raster
    summary = isohypse.build(surface, "galveston")  # a 3D Tiles tileset
    image = isohypse.render("galveston", "v1;p:3;i:60", size=(800, 600), exaggeration=200)
    isohypse.export("galveston", "galveston.glb")   # one plain mesh, or GeoJSON contours
    isohypse.show("galveston")                      # the viewer in a Jupyter cell

Names are loaded on first use, so ``import isohypse`` stays cheap: the
readers, the tiling pipeline and the renderer are imported only by the
function that needs them.

``isohypse.build``, ``isohypse.render`` and ``isohypse.export`` are the
functions, although submodules of the same names exist (the pipeline, the
server renderer, the exporters): reach those with ``from isohypse.build
import ...`` or ``importlib.import_module("isohypse.build")``, not with
``import isohypse.build as m``.
"""

import sys

# Nothing but sys is imported here (not typing, importlib, types or
# __future__: each would be a large share of this module's import time).
# Type checkers take any name TYPE_CHECKING as true.
TYPE_CHECKING = False

__version__ = "0.1.0"

# public name -> module that defines it
_LAZY = {
    "read": "isohypse.public",
    "describe": "isohypse.public",
    "build": "isohypse.public",
    "render": "isohypse.public",
    "export": "isohypse.public",
    "show": "isohypse.public",
    "Surface": "isohypse.surface",
    "BuildSummary": "isohypse.build",
    "ExportSummary": "isohypse.export",
    "IsohypseError": "isohypse.errors",
}
# Public functions named like a submodule, which the import system would
# otherwise bind over them on the package once the submodule loads.
_SHADOWED = frozenset({"build", "render", "export"})

__all__ = [
    "BuildSummary", "ExportSummary", "IsohypseError", "Surface", "__version__",
    "build", "describe", "export", "read", "render", "show",
]

if TYPE_CHECKING:
    from typing import Any

    from .build import BuildSummary as BuildSummary
    from .errors import IsohypseError as IsohypseError
    from .export import ExportSummary as ExportSummary
    from .public import build as build
    from .public import describe as describe
    from .public import export as export
    from .public import read as read
    from .public import render as render
    from .public import show as show
    from .surface import Surface as Surface


class _Package(type(sys)):  # type: ignore[misc]  # types.ModuleType
    """The ``isohypse`` module: a submodule's import never replaces a public function."""

    def __setattr__(self, name: str, value: "Any") -> None:
        if name in _SHADOWED and isinstance(value, type(sys)):
            return  # still in sys.modules; the package attribute stays the function
        super().__setattr__(name, value)


def __getattr__(name: str) -> "Any":
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'isohypse' has no attribute {name!r}")
    __import__(module)
    value = getattr(sys.modules[module], name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


sys.modules[__name__].__class__ = _Package
