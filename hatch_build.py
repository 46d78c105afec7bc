"""Hatch build hook: a wheel carries the files the package reads at run time.

The shared shaders and the parameter schema (``shaders/``), the annotation
facts (``schema/``), the built web app (``web/dist``, from ``npm run
build``) and the notebook widget's module (``web/dist-widget``) go into
``isohypse/_data/``, where ``isohypse.resources`` finds them
in an installed package. An editable install reads them from the checkout,
so nothing is added there (and a fresh clone installs before the web app is
built).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

DATA = {"shaders": "shaders", "schema": "schema", "web/dist": "web", "web/dist-widget": "widget"}


class CustomBuildHook(BuildHookInterface):  # type: ignore[type-arg]
    """Adds ``isohypse/_data/*`` to a standard wheel."""

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if version != "standard":
            return
        root = Path(self.root)
        for source, name in DATA.items():
            if not (root / source).is_dir():
                raise FileNotFoundError(f"{source} is missing: run 'npm run build' before building a wheel")
            build_data["force_include"][str(root / source)] = f"isohypse/_data/{name}"
