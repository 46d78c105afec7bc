"""Writes tests/vectors/readoff.json from the Python twins (``isohypse.readoff``).

Run by hand after a deliberate change of the read-off algorithms
(``.venv/bin/python tests/vectors/make_readoff.py``); ``web/test/readoff.test.ts``
checks that ``web/src/core/measure.ts``/``readoff.ts`` compute the same, and
``tests/test_readoff.py`` that the file is still what Python computes.
Analytic answers are asserted separately in both suites.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from isohypse.readoff import MeshSet, horizontal_error, measure_line, measure_polygon, readoff_error  # noqa: E402
from readoff_support import cone, grid_mesh, pyramid  # noqa: E402

OUT = Path(__file__).with_name("readoff.json")
FAR = (2_600_000.0, 1_200_000.0)


def _meshes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(12)
    bumpy_z = rng.uniform(0, 3, (7, 7))
    out = {
        "pyramid": pyramid(6, 1.0, 2.0),
        "cone": cone(12, 3.0, 4.0, FAR),
        "bumpy": grid_mesh(6, 60.0, lambda u, v: bumpy_z[(v / 10).round().astype(int), (u / 10).round().astype(int)] + 0.05 * u,
                           FAR),
    }
    return out


QUERIES: dict[str, dict[str, Any]] = {
    "pyramid": {"lines": [[[-1.0, 0.0], [1.0, 0.0]], [[-1.5, 0.13], [0.3, 0.2], [1.5, 0.3]], [[0.0, 0.0], [0.0, 0.0]],
                          [[-0.9, -0.2], [0.1, 0.3], [0.1, 0.3], [0.8, -0.6]]],
                "polygons": [([[-2, -2], [2, -2], [2, 2], [-2, 2]], 0.5),
                             ([[-0.37, -0.37], [0.37, -0.37], [0.37, 0.0], [0.0, 0.0], [0.0, 0.37], [-0.37, 0.37]], 0.9),
                             ([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5]], 3.0)]},
    "cone": {"lines": [[[FAR[0] - 3.5, FAR[1]], [FAR[0] + 3.5, FAR[1]]], [[FAR[0] - 1, FAR[1] - 2.5], [FAR[0] + 0.7, FAR[1] + 2.9]]],
             "polygons": [([[FAR[0] - 4, FAR[1] - 4], [FAR[0] + 4, FAR[1] - 4], [FAR[0] + 4, FAR[1] + 4], [FAR[0] - 4, FAR[1] + 4]], 1.0),
                          ([[FAR[0] - 1, FAR[1] - 1], [FAR[0] + 2.2, FAR[1] - 0.3], [FAR[0] + 0.2, FAR[1] + 1.9]], 2.5)]},
    "bumpy": {"lines": [[[FAR[0] + 3.3, FAR[1] + 4.1], [FAR[0] + 41.7, FAR[1] + 55.2], [FAR[0] + 58.0, FAR[1] + 2.0], [FAR[0] + 70, FAR[1] + 30]]],
              "polygons": [([[FAR[0] + 5, FAR[1] + 5], [FAR[0] + 50, FAR[1] + 12], [FAR[0] + 30, FAR[1] + 30], [FAR[0] + 44, FAR[1] + 52],
                             [FAR[0] + 8, FAR[1] + 40]], 1.7)]},
}

BOUNDS: list[dict[str, Any]] = [
    {"extras": {"summary": {"max_leaf_horizontal_error_m": 0.0485}, "quantization": {"step": [0.069, 0.069, 0.002]}},
     "level": 5, "vertical": 0.00097, "slope": 1.2},
    {"extras": {"quantization": {"step": [0.05, 0.07, 0.001]}}, "level": 2, "vertical": 0.4, "slope": 0.3},
    {"extras": {}, "level": 0, "vertical": 1.5, "slope": 10000.0},
]


def main() -> None:
    cases = []
    for name, (pos, tri) in _meshes().items():
        mesh = MeshSet([(pos, tri)])
        q = QUERIES[name]
        cases.append({
            "name": name,
            "positions": pos.ravel().tolist(),
            "triangles": tri.ravel().tolist(),
            "lines": [{"path": p, "result": measure_line(mesh, np.array(p, dtype=np.float64))} for p in q["lines"]],
            "polygons": [{"ring": r, "level": lv, "result": measure_polygon(mesh, np.array(r, dtype=np.float64), lv)}
                         for r, lv in q["polygons"]],
        })
    bounds = [{**b, "horizontal": horizontal_error(b["extras"]),
               "result": readoff_error(b["level"], b["vertical"], horizontal_error(b["extras"]), b["slope"]).to_dict()}
              for b in BOUNDS]
    OUT.write_text(json.dumps({"note": "written by tests/vectors/make_readoff.py", "meshes": cases, "bounds": bounds},
                              indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
