"""A wheel carries its shaders, schema and web app: an installed package runs without the checkout."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import REPO

PROBE = """
import json, sys
import isohypse
from isohypse.resources import data_dir
from isohypse.settings import DEFAULT_WEB_DIR
from isohypse.shading.includes import SHADERS_DIR, load_program
from isohypse.shading.params import default_params
from isohypse.annotations.facts import SCHEMA_PATH
vert, frag = load_program()
meta = {"bounds": [[0, 0, 0], [100, 100, 10]]}
print(json.dumps({
    "package": isohypse.__file__, "shaders": str(SHADERS_DIR), "schema": str(SCHEMA_PATH),
    "web": str(DEFAULT_WEB_DIR), "index": (DEFAULT_WEB_DIR / "index.html").is_file(),
    "program": len(vert) > 0 and "isoContours" in frag, "mode": default_params(meta)["fading"]["mode"],
}))
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from this checkout, unpacked as an installer would (pure Python: an unzip)."""
    if shutil.which("uv") is None:
        pytest.fail("uv is not installed: run scripts/setup.sh")
    if not (REPO / "web" / "dist" / "index.html").is_file() or not (REPO / "web" / "dist-widget" / "widget.js").is_file():
        pytest.fail("the web app is not built: run scripts/setup.sh (npm run build)")
    out = tmp_path_factory.mktemp("wheel")
    env = {**os.environ, "UV_PYTHON_DOWNLOADS": "never"}
    r = subprocess.run(["uv", "build", "--wheel", "--offline", "-o", str(out)], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=240, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = out.glob("isohypse-*.whl")
    site = out / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    return site


def test_installed_package_reads_its_own_data(installed: Path, tmp_path: Path) -> None:
    # PYTHONPATH comes before site-packages, so the unpacked wheel shadows the editable checkout.
    env = {**os.environ, "PYTHONPATH": str(installed)}
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout)
    for key in ("package", "shaders", "schema", "web"):
        assert Path(got[key]).is_relative_to(installed), (key, got[key])
    assert got["index"] and got["program"] and got["mode"] in ("paper", "map")


def test_wheel_ships_every_shader_and_schema_file(installed: Path) -> None:
    for source, name in (("shaders", "shaders"), ("schema", "schema")):
        here = sorted(p.relative_to(REPO / source).as_posix() for p in (REPO / source).rglob("*") if p.is_file())
        data = installed / "isohypse" / "_data" / name
        shipped = sorted(p.relative_to(data).as_posix() for p in data.rglob("*") if p.is_file())
        assert shipped == here, source


def test_wheel_marks_the_package_typed(installed: Path) -> None:
    # PEP 561: type checkers read the public API's annotations from an installed wheel.
    assert (installed / "isohypse" / "py.typed").is_file()
    assert (installed / "isohypse" / "public.py").is_file() and (installed / "isohypse" / "export" / "glb.py").is_file()


def test_wheel_ships_the_notebook_widget(installed: Path, tmp_path: Path) -> None:
    probe = "from isohypse.notebook import widget_module; print(widget_module())"
    env = {**os.environ, "PYTHONPATH": str(installed)}
    r = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    shipped = Path(r.stdout.strip())
    assert shipped.is_relative_to(installed) and shipped.stat().st_size > 100_000
