"""render/camera.py, the twin of web/src/three/camera.ts, on vectors made by the real three.js."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isohypse.render.camera import CameraView, build_camera

VECTORS = json.loads((Path(__file__).parent / "vectors" / "camera.json").read_text(encoding="utf-8"))


def _matrix(elements: list[float]) -> np.ndarray:
    return np.asarray(elements, dtype=np.float64).reshape(4, 4).T  # three.js is column-major


@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: c["name"])
def test_camera_matches_three(case: dict[str, Any]) -> None:
    v = case["view"]
    cam = build_camera(
        CameraView(tuple(v["target"]), v["distance"], v["heading"], v["tilt"], v["projection"]),
        case["width"], case["height"], tuple(case["origin"]), case["extent"], tuple(case["zRange"]),
        case["exaggeration"],
    )
    r = case["result"]
    np.testing.assert_allclose(cam.projection, _matrix(r["projection"]), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cam.view, _matrix(r["view"]), rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(cam.position, r["position"], rtol=1e-12, atol=1e-7)
    # three's matrixWorldInverse is the rigid view times diag(1, 1, E): the exaggeration lives in the camera.
    scale = np.diag([1.0, 1.0, case["exaggeration"], 1.0])
    np.testing.assert_allclose(cam.view @ scale, _matrix(r["worldInverse"]), rtol=1e-9, atol=1e-7)


def test_vectors_cover_both_projections_and_the_lookat_nudge() -> None:
    names = [c["name"] for c in VECTORS["cases"]]
    assert {c["view"]["projection"] for c in VECTORS["cases"]} == {"map", "3d"}
    assert any("nudges" in n for n in names)
