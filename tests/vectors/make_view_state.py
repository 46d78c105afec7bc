"""Writes tests/vectors/view_state.json with the Python codec.

Run by hand after a deliberate change of the encoding or the defaults
(``.venv/bin/python tests/vectors/make_view_state.py``); the TypeScript
codec must then produce the same strings and reasons (web/test/viewState.test.ts).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

from isohypse.shading.params import default_params, default_view, merge_params
from isohypse.shading.schema import ParamError, validate_params
from isohypse.shading.viewstate import (
    REGISTRIES,
    ViewStateError,
    decode_view_state,
    encode_view_state,
)

meta = {
    "name": "barataria-like", "units": "m", "origin": [780000, 3260000, 0],
    "bounds": [[760000, 3240000, -22.4], [800000, 3280000, 8.2]],
    "elevation": {"min": -22.4, "max": 8.2}, "seaLevel": 0, "baseInterval": 10,
    "histogram": {"edges": [-22.4, -15, -8, -4, -2, 0, 2, 8.2], "counts": [5, 20, 100, 400, 900, 300, 40]},
    "fields": [{"name": "salinity", "min": 0, "max": 35, "histogram": None}],
}
dp = default_params(meta)
dv = default_view(meta)
defaults = {"view": dv, "params": dp}

def case(name, view, params):
    enc = encode_view_state(view, params)
    dec = decode_view_state(enc, defaults)
    assert encode_view_state(dec["view"], dec["params"]) == enc
    return {"name": name, "view": view, "params": params, "encoded": enc, "decodedView": dec["view"]}

cases = [case("defaults", dv, dp)]
p = copy.deepcopy(dp)
p.update(seaLevel=0.35, exaggeration=20, field="salinity", pivot=17.5, baseInterval=5, smoothing=0.5,
         gradientExponent=2, opacity=0.25, contours=True)
p["mapping"] = {"kind": "atan", "power": 0.6, "scale": 0.3}
p["lut"] = {"preset": "atlas", "stepped": False, "colors": [f"#{i*12:02x}{255-i*12:02x}7f" for i in range(20)]}
p["tiers"][0] = {"enabled": True, "interval": 2, "offset": 0.5, "color": "#ff00aa", "halfThickness": 12.5}
p["tiers"][2] = {"enabled": False, "interval": None, "offset": -0.25, "color": "#00ff00", "halfThickness": None}
p["tiers"][4] = {"enabled": False, "interval": 0.01, "offset": None, "color": "#abcdef", "halfThickness": 0.001}
p["fading"] = {"mode": "screen", "v0": 0.004, "k": 1}
p["density"] = {"enabled": False, "minPx": 2, "maxPx": 10.5}
p["water"] = {"shininess": 120, "specular": 0.9}
p["land"] = {"shininess": 4, "specular": 0}
p["light"] = {"azimuth": 270, "elevation": 30, "ambient": 0.2}
v = {"projection": "3d", "target": [781234.56789, 3261234.0004, -3.21], "distance": 1234.56789, "heading": 123.456, "tilt": 55.554}
cases.append(case("everything changed", v, p))
p2 = copy.deepcopy(dp)
p2.update(field="temp °C/1 ä", seaLevel=-0.000001, pivot=None)
p2["lut"] = {"preset": "gray", "stepped": True, "colors": None}
p2["fading"] = {"mode": "paper", "v0": 1e-7, "k": 0}
p2["mapping"] = {"kind": "histogram", "power": 2.5, "scale": 1e9}  # the largest scale a link carries
v2 = {"projection": "map", "target": [-0.0004, 1e-9, 123456789.1234], "distance": 0.5, "heading": -90, "tilt": 0}
cases.append(case("escaping, tiny and huge numbers, negative heading", v2, p2))
p3 = copy.deepcopy(dp)
p3["mapping"]["kind"] = "absolute"
p3["fading"]["mode"] = "map"
p3["baseInterval"] = "visible"
cases.append(case("absolute tints, map line weights, visible base interval", dv, p3))
v3 = dict(v2, heading=359.999, projection="3d", tilt=90)
cases.append(case("heading wraps to 0, tilt 90", v3, dp))

def dec(name, text):
    d = decode_view_state(text, defaults)
    return {"name": name, "input": text, "view": d["view"], "params": d["params"]}
decodes = [
    dec("version only: the defaults", "v1"),
    dec("leading hash, 3d tilted", "#v1;p:3;i:60"),
    dec("map forces tilt 0", "v1;i:60"),
    dec("one tier off, field by name, manual base", "v1;2:0,a,a,000000,a;f:salinity;b:2.5"),
    dec("upper-case colour and exponent numbers", "v1;1:1,1e1,5e-1,FFAA00,1.5e2;s:-1.25e-3"),
    dec("custom LUT", "v1;l:classic,c," + ",".join(["0a0b0c"] * 20)),
]
invalid_inputs = [
    ("", "empty"), ("v2;p:m", "future version"), ("p:m", "no version"), ("v1;p:x", "bad projection"),
    ("v1;p:m;p:3", "repeated key"), ("v1;zz:1", "unknown key"), ("v1;d:0", "distance 0"), ("v1;d:-5", "negative distance"),
    ("v1;d:1e999", "overflow"), ("v1;d:abc", "not a number"), ("v1;d:+5", "plus sign"), ("v1;d:.5", "leading dot"),
    ("v1;t:1,2", "two target values"), ("v1;i:91", "tilt over 90"), ("v1;1:1,a,a,red,a", "colour name"),
    ("v1;1:2,a,a,ff0000,a", "flag 2"), ("v1;1:1,0,a,ff0000,a", "interval 0"), ("v1;l:nosuch,s", "unknown preset"),
    ("v1;l:classic,s,ff0000", "one LUT colour"), ("v1;m:q,1,1", "unknown mapping"), ("v1;m:l,0,1", "power 0"),
    ("v1;q:1.5", "opacity over 1"), ("v1;n:1,8,4", "min over max"), ("v1;v:p,0,1", "V0 zero"),
    ("v1;f:%ZZ", "bad escape"), ("v1;f:%FF", "not UTF-8"), ("v1;f:a b", "space in name"), ("v1;;p:m", "empty entry"),
    ("v1;p", "no colon"), ("v1;:m", "empty key"), ("v1;x:0", "exaggeration 0"), ("v1;a:0,100,0.5", "light elevation over 90"),
    ("v1;x:2000", "exaggeration over 1000"), ("v1;b:w", "unknown base word"), ("v1;1:1,v,a,ff0000,a", "visible tier interval"),
    ("v1;t:-1e308,1e308,0", "finite but extreme target"), ("v1;d:1e300", "extreme distance"),
    ("v1;s:-1e308", "extreme sea level"), ("v1;m:l,1,1e21", "scale 1e21"), ("v1;1:1,1e300,a,ff0000,a", "extreme interval"),
    ("v1;t:NaN,0,0", "NaN"), ("v1;s:Infinity", "Infinity"), ("v1;toString:1", "prototype key"), ("v1;" + "s:1;" * 1000, "too long"),
]
invalid = []
for text, name in invalid_inputs:
    try:
        decode_view_state(text, defaults)
    except ViewStateError as e:
        invalid.append({"name": name, "input": text, "reason": str(e)})
    else:
        raise SystemExit(f"accepted: {text}")
# setParams and the panel accept exactly what a link can carry: the same reasons in both languages.
validate_patches = [
    ("exaggeration over the link's range", {"exaggeration": 2000}),
    ("power 0", {"mapping": {"power": 0}}),
    ("unknown mapping", {"mapping": {"kind": "cubic"}}),
    ("max under min", {"density": {"minPx": 9}}),
    ("tier interval 0", {"tiers": [None, {"interval": 0}]}),
    ("colour name", {"tiers": [None, None, {"color": "red"}]}),
    ("unknown preset", {"lut": {"preset": "nosuch"}}),
    ("opacity over 1", {"opacity": 1.5}),
    ("twenty colours needed", {"lut": {"colors": ["#000000"]}}),
    ("a string for a number", {"seaLevel": "2"}),
    ("sea level past the link's range", {"seaLevel": 1e308}),
]
validate = []
for name, patch in validate_patches:
    try:
        validate_params(merge_params(dp, patch), REGISTRIES)
    except ParamError as e:
        validate.append({"name": name, "patch": patch, "reason": str(e)})
    else:
        raise SystemExit(f"accepted: {patch}")
for name, patch in [("visible base interval", {"baseInterval": "visible"}), ("custom LUT", {"lut": {"colors": ["#0a0b0c"] * 20}})]:
    validate_params(merge_params(dp, patch), REGISTRIES)
    validate.append({"name": name, "patch": patch, "reason": None})
out = {
    "comment": "View-state v1 vectors (docs/view-state.md), shared by web/test/viewState.test.ts and tests/test_shading_viewstate.py. defaults = defaultView/defaultParams(meta); roundtrip: encode(view, params) == encoded and decode(encoded) gives decodedView and params; decode: decode(input) == {view, params}; invalid: decoding raises with exactly this reason.",
    "meta": meta, "defaults": defaults, "roundtrip": cases, "decode": decodes, "invalid": invalid, "validate": validate,
}
Path(__file__).with_name("view_state.json").write_text(json.dumps(out, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
