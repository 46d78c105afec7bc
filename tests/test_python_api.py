"""The Python API (``import isohypse``): its examples run, it is typed, cheap to import, and the CLI's own path."""

from __future__ import annotations

import doctest
import importlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import isohypse
import isohypse.public
from conftest import REPO
from isohypse.errors import InvalidParameter

HILL = "ncols 4\nnrows 4\nxllcorner 0\nyllcorner 0\ncellsize 10\n1 2 2 1\n2 5 6 2\n2 6 7 2\n1 2 2 1\n"


@pytest.fixture(scope="module")
def hill(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("api")
    (folder / "hill.asc").write_text(HILL)
    isohypse.build(folder / "hill.asc", folder / "hill")
    return folder


@pytest.mark.parametrize("module", ["isohypse.public", "isohypse.export"])
def test_docstring_examples_run(module: str) -> None:
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS, verbose=False)
    assert result.attempted >= 4 and result.failed == 0, result


def test_import_is_cheap_and_names_load_on_use() -> None:
    probe = ("import sys, isohypse; heavy = sorted(m for m in ('numpy', 'isohypse.public', 'PIL', 'click') "
             "if m in sys.modules); isohypse.read; print(heavy, 'isohypse.public' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=True)
    assert r.stdout.split() == ["[]", "True"]


def test_public_functions_survive_their_namesake_submodules() -> None:
    importlib.import_module("isohypse.build")
    importlib.import_module("isohypse.render.service")
    importlib.import_module("isohypse.export.glb")
    assert isohypse.build is isohypse.public.build
    assert isohypse.render is isohypse.public.render
    assert isohypse.export is isohypse.public.export
    assert {"read", "build", "render", "export", "describe", "Surface"} <= set(dir(isohypse))
    with pytest.raises(AttributeError):
        _ = isohypse.nothing_here  # type: ignore[attr-defined]


def test_api_is_typed_strictly() -> None:
    files = ["server/isohypse/__init__.py", "server/isohypse/public.py", "server/isohypse/export",
             "server/isohypse/notebook.py",
             "server/isohypse/cli/export.py", "server/isohypse/cli/build.py",
             "server/isohypse/cli/render.py", "server/isohypse/cli/info.py"]
    r = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--follow-imports=silent", *files],
                       capture_output=True, text=True, cwd=REPO, timeout=300, check=False)
    assert r.returncode == 0, r.stdout[-3000:]
    assert (REPO / "server" / "isohypse" / "py.typed").is_file()


def test_read_and_describe(hill: Path) -> None:
    s = isohypse.read(hill / "hill.asc")
    assert isinstance(s, isohypse.Surface) and s.n_vertices == 16 and s.n_faces == 18
    d = isohypse.describe(hill / "hill.asc")
    assert d["vertices"] == 16 and d["elevation"]["max"] == 7.0 and d["seconds"] >= 0
    json.dumps(d, default=str)


def test_build_from_a_surface_in_memory(tmp_path: Path) -> None:
    x, y = np.meshgrid(np.arange(5.0) * 10, np.arange(5.0) * 10)
    v = np.c_[x.ravel(), y.ravel(), np.hypot(x - 20, y - 20).ravel() * -0.1]
    f = []
    for r in range(4):
        for c in range(4):
            a = r * 5 + c
            f += [[a, a + 1, a + 6], [a, a + 6, a + 5]]
    s = isohypse.Surface(v, np.array(f), name="bowl")
    summary = isohypse.build(s, tmp_path / "bowl", sea_level=-1.0)
    assert summary.triangles == 32 and summary.max_leaf_error_m <= 0.001
    meta = json.loads((tmp_path / "bowl" / "tileset.json").read_text())["asset"]["extras"]["isohypse"]
    assert meta["name"] == "bowl" and meta["seaLevel"] == -1.0


def test_render_keywords_are_the_view_state_keys(hill: Path) -> None:
    from isohypse.render.tileset import Tileset

    ts = Tileset(hill / "hill")
    by_keywords = isohypse.public.view_state(
        ts, "v1;p:3", {"tilt": 40, "heading": 30.0, "sea_level": 2, "light": {"azimuth": 300},
                      "tiers": [None, {"interval": 0.5}], "mapping": {"kind": "linear"}})
    from isohypse.render.renderer import scene_defaults
    from isohypse.shading.viewstate import decode_view_state

    view, params = scene_defaults(ts)
    state = decode_view_state(by_keywords, {"view": view, "params": params})
    assert state["view"]["projection"] == "3d" and state["view"]["tilt"] == 40
    assert state["params"]["seaLevel"] == 2 and state["params"]["light"]["azimuth"] == 300
    assert state["params"]["tiers"][1]["interval"] == 0.5 and state["params"]["mapping"]["kind"] == "linear"
    a = np.asarray(isohypse.render(hill / "hill", by_keywords, (96, 64)))
    b = np.asarray(isohypse.render(hill / "hill", "v1;p:3", "96x64", tilt=40, heading=30.0, sea_level=2,
                                   light={"azimuth": 300}, tiers=[None, {"interval": 0.5}],
                                   mapping={"kind": "linear"}))
    assert a.shape == (64, 96, 3) and np.array_equal(a, b)


@pytest.mark.parametrize(("kwargs", "reason"), [
    ({"exagération": 2}, "unknown parameter"),
    ({"light": {"azimut": 3}}, "unknown member 'azimut'"),
    ({"tiers": [{"colour": "#000000"}]}, "unknown member 'colour'"),
    ({"exaggeration": 0}, "exaggeration: 0 is out of range"),
    ({"tilt": 120}, "view.tilt: 120 is out of range"),
    ({"mapping": {"kind": "cubic"}}, "unknown value 'cubic'"),
    ({"tiers": [{}] * 6}, "up to five"),
    ({"size": (0, 10)}, "outside 1..4096"),
    ({"size": "big"}, "WIDTHxHEIGHT"),
    ({"view": "v2;p:3"}, "unsupported view-state version"),
    ({"view": "0123456789abcdef0123456789abcdef"}, "saved view"),
])
def test_render_refuses_bad_parameters_in_one_line(hill: Path, kwargs: dict[str, Any], reason: str) -> None:
    with pytest.raises(InvalidParameter, match=reason) as info:
        isohypse.render(hill / "hill", **kwargs)
    assert "\n" not in str(info.value)


def test_render_of_a_surface_file_builds_it_first(hill: Path) -> None:
    img = isohypse.render(hill / "hill.asc", size=(40, 30), transparent=True)
    assert img.mode == "RGBA" and img.size == (40, 30) and img.info["marks"] == 0
    with pytest.raises(InvalidParameter, match="no file or folder"):
        isohypse.render(hill / "missing", size=(40, 30))


def test_the_cli_commands_call_the_api(hill: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from isohypse.cli import main

    calls: list[str] = []
    for name in ("limited_build", "describe", "render", "export"):
        real = getattr(isohypse.public, name)

        def spy(*a: Any, _real: Any = real, _name: str = name, **k: Any) -> Any:
            calls.append(_name)
            return _real(*a, **k)

        monkeypatch.setattr(isohypse.public, name, spy)
    main(["build", str(hill / "hill.asc"), "-o", str(tmp_path / "t")])
    main(["info", str(hill / "hill.asc")])
    main(["render", str(tmp_path / "t"), "-o", str(tmp_path / "t.png"), "--size", "32x24"])
    main(["export", str(tmp_path / "t"), "-o", str(tmp_path / "t.obj")])
    assert calls == ["limited_build", "describe", "render", "export"]
    assert (tmp_path / "t.png").is_file() and (tmp_path / "t.obj").is_file()
