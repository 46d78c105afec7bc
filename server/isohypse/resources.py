"""Where the files the package reads at run time live.

An installed wheel carries them as package data under ``isohypse/_data/``
(``hatch_build.py`` puts them there), read through ``importlib.resources``;
an editable install or a checkout reads them from the repository: the
shared GLSL and the parameter schema (``shaders/``), the annotation facts
(``schema/``) and the built web app (``web/dist``).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: Repository layout, relative to the checkout's root, of each kind of data.
_CHECKOUT = {"shaders": Path("shaders"), "schema": Path("schema"), "web": Path("web") / "dist"}
_ROOT = Path(__file__).resolve().parents[2]


def data_dir(name: str) -> Path:
    """The folder of ``name`` (``shaders``, ``schema`` or ``web``).

    Package data when the package was installed from a wheel, else the
    checkout's folder (which may not exist yet for ``web`` before
    ``npm run build``).
    """
    if name not in _CHECKOUT:
        raise KeyError(f"no package data '{name}'")
    packaged = resources.files("isohypse") / "_data" / name
    if packaged.is_dir():
        # Wheels are installed unpacked: the traversable is a real folder.
        return Path(str(packaged))
    return _ROOT / _CHECKOUT[name]
