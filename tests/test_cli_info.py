"""``isohypse info`` prints what the reader sees, and fails in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from isohypse.cli import main


def test_info_text(real_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    main(["info", str(real_data / "galveston-bay-adcirc/fort.14")])
    out = capsys.readouterr().out
    assert "format     adcirc" in out
    assert "vertices   12,024" in out and "triangles  23,653" in out
    assert "elevation  -23.674 .. 24.820 m" in out
    assert "EPSG:32615" in out and "lon/lat    -95.23243 .. -94.31988 E" in out
    assert "fields     (none)" in out


def test_info_json_with_fields(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "s.ply"
    p.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nproperty float salinity\nelement face 1\n"
        "property list uchar int vertex_indices\nend_header\n0 0 1 30\n1 0 2 31\n0 1 3 35\n3 0 1 2\n"
    )
    main(["info", "--json", str(p)])
    d = json.loads(capsys.readouterr().out)
    assert d["format"] == "ply" and d["vertices"] == 3 and d["faces"] == 1
    assert d["fields"] == {"salinity": {"min": 30.0, "max": 35.0}}
    assert d["bounds"] == [[0, 0, 1], [1, 1, 3]]
    assert d["crs"] == {"kind": "local"}


def test_info_elevation_up(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "fort.14"
    p.write_text("g\n1 3\n1 0 0 5\n2 10 0 6\n3 0 10 7\n1 3 1 2 3\n")
    main(["info", "--json", "--elevation-up", str(p)])
    assert json.loads(capsys.readouterr().out)["elevation"]["min"] == 5.0
    main(["info", "--json", str(p)])
    assert json.loads(capsys.readouterr().out)["elevation"]["max"] == -5.0


def test_info_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "x.unknown"
    p.write_bytes(b"\x00\x01\x02garbage")
    with pytest.raises(SystemExit) as exc:
        main(["info", str(p)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err == "isohypse: error: x.unknown: format not recognised by name or content\n"
