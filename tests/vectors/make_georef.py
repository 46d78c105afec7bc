"""Write tests/vectors/georef.json: the back-map of a georeferenced tileset and
what it gives for some frame positions, for the Python and browser twins
(server/isohypse/tiling/georef.py ``monomials``, web/src/core/georef.ts).

usage: .venv/bin/python tests/vectors/make_georef.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from isohypse.tiling.georef import georeference


def main() -> None:
    rng = np.random.default_rng(11)
    cases = []
    # a 100 km UTM square near Galveston, and a 600 km one in the Alps (higher degree)
    for epsg, x0, y0, size, relief in ((32615, 282000.0, 3197000.0, 1e5, 50.0), (32632, 200000.0, 4800000.0, 6e5, 4000.0)):
        v = np.column_stack([x0 + rng.random(4000) * size, y0 + rng.random(4000) * size, rng.random(4000) * relief])
        origin = np.array([x0, y0, 0.0])
        res = georeference(v, {"kind": "projected", "epsg": epsg}, origin)
        assert res is not None
        geo, f = res
        m = geo.backmap.to_json()
        pick = f[:8]
        xy = geo.backmap.apply(pick)
        cases.append({"epsg": epsg, "map": m, "f": pick.tolist(), "xy": xy.tolist(),
                      "source": (v[:8, :2] - origin[:2]).tolist()})
    out = Path(__file__).with_name("georef.json")
    out.write_text(json.dumps({"cases": cases}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
