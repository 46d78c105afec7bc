"""The Python twins of the per-vertex shading data against vectors the TypeScript wrote.

``tests/vectors/normals.json`` is written by ``web/test/normals.test.ts``
with ``web/src/three/quantised.ts`` (``smoothNormals``, ``vertexSlopes``,
``storedNormals``, ``storedSlopes``); here ``render/normals.py`` and
``render/glb.py`` must compute the same from the same inputs. Mesh positions
in the file are mesh-local glTF (y up): tileset (X, Y, Z) = glTF (x, -z, y).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isohypse.render.glb import Accessor, GlbTile
from isohypse.render.normals import MAX_SLOPE, max_incident_slope, smooth_normals
from isohypse.tiling.shading import SLOPE_ANGLE, attribute_normals, encode_slopes

VECTORS = json.loads((Path(__file__).parent / "vectors" / "normals.json").read_text("utf-8"))


def tileset_frame(gltf: list[float]) -> np.ndarray:
    g = np.asarray(gltf, dtype=np.float64).reshape(-1, 3)
    return np.column_stack([g[:, 0], -g[:, 2], g[:, 1]])


@pytest.mark.parametrize("case", VECTORS["meshes"], ids=lambda c: c["name"])
def test_smooth_normals_and_slopes_match_the_typescript(case: dict[str, Any]) -> None:
    pos = tileset_frame(case["positions"])
    faces = np.asarray(case["index"], dtype=np.int64).reshape(-1, 3)
    n = smooth_normals(pos, faces)
    s = max_incident_slope(pos, faces)
    expected_n = np.asarray(case["normals"]).reshape(-1, 3)
    expected_s = np.asarray(case["slopes"])
    # float64 sums in another order: the last float32 bit may differ
    assert np.abs(n - expected_n).max() <= 2e-7, (n, expected_n)
    assert np.all(np.abs(s - expected_s) <= 2e-7 * np.maximum(1.0, expected_s)), (s, expected_s)


def test_the_octahedron_keeps_its_lower_faces_facing_down() -> None:
    """The drift that was: a flip to face up turned the lowest vertex's normal up."""
    case = next(c for c in VECTORS["meshes"] if c["name"] == "octahedron")
    n = smooth_normals(tileset_frame(case["positions"]), np.asarray(case["index"]).reshape(-1, 3))
    assert np.allclose(n[3], (0.0, 0.0, -1.0), atol=1e-6)


@pytest.mark.parametrize("case", VECTORS["stored"], ids=lambda c: c["name"])
def test_stored_normals_and_slopes_decode_as_in_the_browser(case: dict[str, Any]) -> None:
    normal = np.asarray(case["normal"], dtype="<i2").reshape(-1, 3)
    slope = np.asarray(case["slope"], dtype="<u2").reshape(-1, 1)
    g = GlbTile(
        position=Accessor(np.zeros((len(slope), 3), dtype="<u2"), True),
        indices=np.zeros((0, 3), dtype=np.uint32),
        scale=np.asarray(case["scale"], dtype=np.float64),
        extras={"slopeAngle": case["slopeAngle"]},
        normal=Accessor(normal, True),
        slope=Accessor(slope, True),
    )
    n, s = g.stored_normals(), g.stored_slopes()
    assert n is not None and s is not None
    assert np.abs(n - np.asarray(case["normals"]).reshape(-1, 3)).max() <= 2e-7
    expected = np.asarray(case["slopes"])
    assert np.all(np.abs(s - expected) <= 2e-7 * np.maximum(1.0, expected))
    assert VECTORS["maxSlope"] == MAX_SLOPE


def test_the_encoding_the_pipeline_writes_is_what_the_decoders_read() -> None:
    """attribute_normals / encode_slopes (the pipeline) invert stored_normals / stored_slopes."""
    rng = np.random.default_rng(5)
    n = rng.normal(size=(200, 3))
    n[:, 2] = np.abs(n[:, 2]) + 0.05
    n /= np.linalg.norm(n, axis=1)[:, None]
    step = np.array([0.0689, 0.0689, 0.00195])
    scale = np.array([step[0], step[2], step[1]]) * 65535.0  # glTF axes, u16 tile
    stored = attribute_normals(n, step)
    slopes = np.r_[0.0, 1e-4, 0.3, 1.0, 10.0, MAX_SLOPE, rng.uniform(0, 3, 50)]
    g = GlbTile(
        position=Accessor(np.zeros((len(slopes), 3), dtype="<u2"), True),
        indices=np.zeros((0, 3), dtype=np.uint32),
        scale=scale,
        extras={"slopeAngle": list(SLOPE_ANGLE)},
        normal=Accessor(stored.astype(np.float32), False),
        slope=Accessor(encode_slopes(slopes).reshape(-1, 1), True),
    )
    back = g.stored_normals()
    assert back is not None and np.abs(back - n).max() < 1e-6
    s = g.stored_slopes()
    assert s is not None
    # half a step of pi/2 / 65535 in angle
    assert np.all(np.abs(np.arctan(s.astype(np.float64)) - np.arctan(slopes)) <= 0.5 * SLOPE_ANGLE[0] / 65535 + 1e-7)
