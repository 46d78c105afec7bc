"""Writes tests/vectors/shading_core.json from the Python twins.

Run by hand after a deliberate change of the shading core
(``.venv/bin/python tests/vectors/make_shading_core.py``); the TypeScript
tests then check that ``web/src/core`` computes the same, and the Python
tests that nothing changed unnoticed. Facts that must hold whatever the
implementation (B = 1 for the icosahedron, ...) are asserted separately in
both test suites.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from isohypse.shading import levels, lut, tiers, uniforms
from isohypse.shading.params import default_mapping_kind, default_params, merge_params

OUT = Path(__file__).with_name("shading_core.json")

META: dict[str, Any] = {
    "bounds": [[760000, 3240000, -22.4], [800000, 3280000, 8.2]],
    "elevation": {"min": -22.4, "max": 8.2},
    "seaLevel": 0,
    "histogram": {"edges": [-22.4, -15, -8, -4, -2, 0, 2, 8.2], "counts": [5, 20, 100, 400, 900, 300, 40]},
    "fields": [{"name": "salinity", "min": 0, "max": 35, "histogram": {"edges": [0, 10, 20, 35], "counts": [1, 5, 2]}}],
}

PATCHES: dict[str, dict[str, Any]] = {
    "default": {},
    "atan": {"mapping": {"kind": "atan", "power": 0.5, "scale": 0.25}},
    "histogram": {"mapping": {"kind": "histogram", "power": 1.0, "scale": 1.0}},
    "histogram-power": {"mapping": {"kind": "histogram", "power": 2.0, "scale": 1.0}, "seaLevel": -3.0},
    "linear-power": {"mapping": {"kind": "linear", "power": 0.5, "scale": 1.0}, "seaLevel": 1.5},
    "field": {"field": "salinity", "pivot": 12.0, "mapping": {"kind": "histogram", "power": 1.0, "scale": 1.0}},
    "manual-tiers": {
        "baseInterval": 2.0,
        "tiers": [None, {"enabled": False}, {"interval": 0.25, "offset": 0.1, "halfThickness": 3.0}],
    },
    "contours-off": {"contours": False},
    "absolute": {"mapping": {"kind": "absolute", "power": 1.0, "scale": 0.25}, "seaLevel": 2.0},
    "absolute-field": {"field": "salinity", "mapping": {"kind": "absolute", "power": 1.0, "scale": 0.25}},
    "visible-base": {"baseInterval": "visible"},
}

VALUES = [-22.4, -10.0, -1.0, -1e-6, 0.0, 1e-6, 0.7, 4.0, 8.2, 30.0]

#: (lo, hi, previous) of the "visible" base interval: hysteresis kept and left, both sides of a decade.
VISIBLE = [(0, 350, None), (0, 350, 100.0), (0, 90, 100.0), (0, 60, 100.0), (0, 1200, 100.0),
           (0, 1600, 100.0), (-3, 4, 1.0), (-3, 4, 10.0), (5, 5, 10.0), (0, 14.9, 1.0), (0, 15, 1.0)]

#: A 5 x 5 vertex grid (stored positions, glTF y up) with a ridge, and orthographic clip matrices
#: (column-major, stored -> clip) seeing all of it, its x < 0.3 strip, and none of it.
CELL_POSITIONS = [c for j in range(5) for i in range(5) for c in (i / 4, 0.1 + 0.2 * i + 0.01 * ((i * 7 + j * 3) % 5), j / 4)]
CELL_INDEX = [v for j in range(4) for i in range(4)
              for v in (j * 5 + i, j * 5 + i + 1, (j + 1) * 5 + i + 1, j * 5 + i, (j + 1) * 5 + i + 1, (j + 1) * 5 + i)]
CELL_CLIPS = [
    [2, 0, 0, 0, 0, 0, -1, 0, 0, 2, 0, 0, -1, -1, 0.5, 1],
    [10, 0, 0, 0, 0, 0, -1, 0, 0, 2, 0, 0, -2, -1, 0.5, 1],
    [2, 0, 0, 0, 0, 0, -1, 0, 0, 2, 0, 0, -5, -1, 0.5, 1],
]

#: 3D Tiles boxes (centre, three half-axes) and sets of them.
BOXES = [[10, 20, -474.5, 1188, 0, 0, 0, 982, 0, 0, 0, 4560.5], [0, 0, 5, 3, 1, 0, -1, 3, 0.5, 0, -0.5, 2]]


def params_for(name: str) -> dict[str, Any]:
    return merge_params(default_params(META), PATCHES[name])


def main() -> None:
    cases: list[dict[str, Any]] = []
    for lo, hi in [(-1.618, 1.618), (-22.4, 8.2), (0, 1000), (0, 999.9), (0, 0), (0, 0.05), (5, 3), (-4000, 10)]:
        cases.append({"fn": "autoBaseInterval", "args": [lo, hi], "result": tiers.auto_base_interval(lo, hi)})
    hist = {"edges": [0, 1], "counts": [1]}
    for lo, hi, sea, h in [(-22.4, 8.2, 0, hist), (300, 400, 0, hist), (300, 400, 0, None), (-50, -1, 0, hist),
                           (0, 10, 0, hist), (5, 10, 6, hist)]:
        m = {"bounds": [[0, 0, lo], [1, 1, hi]], "elevation": {"min": lo, "max": hi}, "seaLevel": sea, "histogram": h}
        cases.append({"fn": "defaultMappingKind", "args": [m], "result": default_mapping_kind(m)})
        feet = {**m, "units": "ft"}
        cases.append({"fn": "defaultMappingKind", "args": [feet], "result": default_mapping_kind(feet)})
    for lo, hi, prev in VISIBLE:
        cases.append({"fn": "visibleBaseInterval", "args": [lo, hi, prev],
                      "result": tiers.visible_base_interval(lo, hi, prev)})
    for box in BOXES:
        cases.append({"fn": "boxHeightRange", "args": [box], "result": list(levels.box_height_range(box))})
    cases.append({"fn": "visibleHeightRange", "args": [BOXES], "result": list(levels.visible_height_range(BOXES) or [])})
    cells = levels.height_cells(CELL_POSITIONS, CELL_INDEX, 4)
    cases.append({"fn": "heightCells", "args": [CELL_POSITIONS, CELL_INDEX, 4],
                  "result": [cells.x0, cells.z0, cells.dx, cells.dz, cells.ymin.tolist(), cells.ymax.tolist(),
                             cells.rise.tolist(), cells.area.tolist()]})
    for clip in CELL_CLIPS:
        rng = levels.visible_cell_range(cells, np.asarray(clip).reshape(4, 4).T, 30.0, -20.0)
        cases.append({"fn": "visibleCellRange", "args": [clip], "result": list(rng) if rng else None})
        sl, wt = levels.visible_cell_slopes(cells, np.asarray(clip).reshape(4, 4).T, 30.0, 1200.0, 800.0)
        cases.append({"fn": "visibleCellSlopes", "args": [clip], "result": [sl.tolist(), wt.tolist()]})
    for sl, wt in [([], []), ([0.0, 0.0], [0.0, 0.0]), ([0.3, 0.1, 0.2], [1.0, 1.0, 1.0]),
                   ([0.3, 0.1, 0.2, 0.1], [5.0, 1.0, 1.0, 2.0]), ([0.5, 0.05], [1.0, 3.0])]:
        cases.append({"fn": "viewSlope", "args": [sl, wt], "result": levels.view_slope(sl, wt)})
    for name in PATCHES:
        p = params_for(name)
        m = lut.make_mapping(p, META)
        resolved = tiers.resolve_tiers(p, META)
        # with a visible range's interval of 1: used only where baseInterval is "visible"
        cases.append({"fn": "resolveTiersVisible", "params": name, "args": [1.0],
                      "result": [tiers.base_interval_source(p, 1.0), tiers.resolve_tiers(p, META, 1.0)]})
        cases.append({"fn": "resolveTiers", "params": name, "result": resolved})
        cases.append({"fn": "mapping", "params": name, "result": {
            "kind": m.kind, "scales": list(m.scales), "domain": [m.domain.min, m.domain.max, m.domain.zero],
            "samples": m.samples,
            "t": [lut.value_to_t(m, v) for v in VALUES],
            "inverse": [lut.t_to_value(m, t) for t in (0.05, 0.3, 0.5, 0.62, 0.97)],
            "bandEdges": lut.band_edges(m),
            "ticks": lut.tick_candidates(m),
            "fieldTicks": lut.tick_candidates(m, 8, m.domain.zero),
        }})
        for e in (0.0, 0.02, 0.3, 2.6, 4.0):
            cases.append({"fn": "drawableTiers", "params": name, "args": [e], "result": tiers.drawable_tiers(resolved, e)})
            cases.append({"fn": "visibleTiers", "params": name, "args": [e], "result": tiers.visible_tiers(resolved, e)})
        for cam, tile in [
            ({"projection": "map", "viewportHeight": 800, "orthoHeight": 44000, "exaggeration": 50}, {"geometricError": 0.8, "distance": 1, "slope": 0.001}),
            ({"projection": "map", "viewportHeight": 800, "orthoHeight": 400, "exaggeration": 1}, {"geometricError": 0.3, "distance": 1, "slope": 0.01}),
            ({"projection": "3d", "viewportHeight": 600, "fovDeg": 45, "exaggeration": 2}, {"geometricError": 0.05, "distance": 350, "slope": 0.2}),
            ({"projection": "3d", "viewportHeight": 600, "fovDeg": 45, "exaggeration": 2}, {"geometricError": 0.0, "distance": 50, "slope": 0.2}),
        ]:
            cases.append({"fn": "refinementError", "params": name, "args": [cam, tile],
                          "result": [levels.refinement_error(cam, tile, resolved, p),
                                     levels.needs_refinement(cam, tile, resolved, p),
                                     levels.allowed_vertical_error(cam, tile, resolved, p)]})
        view = [0.8, -0.36, 0.48, 0, 0.6, 0.48, -0.64, 0, 0, 0.8, 0.6, 0, -10, 20, -3000, 1]
        proj = [1.2, 0, 0, 0, 0, 2.4, 0, 0, 0, 0, -1.002, -1, 0, 0, -2.002, 0]
        fu = uniforms.frame_uniforms(p, META, proj, view, (1280, 800))
        tu = uniforms.tile_uniforms(p, META, {"hScale": 30.6, "hOffset": -22.4, "geometricError": 0.25,
                                              "fields": [[35.0, 0.0]]}, view)
        cases.append({"fn": "uniforms", "params": name, "args": [proj, view, [1280, 800]], "result": {"frame": fu, "tile": tu}})
    # Infinity is not JSON: the allowed error without a showing tier is written as null.
    def clean(x: Any) -> Any:
        if isinstance(x, float) and math.isinf(x):
            return None
        if isinstance(x, list):
            return [clean(v) for v in x]
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        return x
    OUT.write_text(json.dumps({"comment": __doc__.splitlines()[0], "meta": META, "patches": PATCHES,
                               "values": VALUES, "cases": clean(cases)}, indent=None) + "\n")


if __name__ == "__main__":
    main()
