"""The parameter schema (shaders/params.json) drives defaults, codes, uniforms and the docs."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

from isohypse.shading import schema
from isohypse.shading.params import default_params, default_view
from isohypse.shading.uniforms import uniform_map

ROOT = Path(__file__).resolve().parents[1]
VECTORS = json.loads((ROOT / "tests" / "vectors" / "view_state.json").read_text(encoding="utf-8"))


def _leaves(o: Any, prefix: str = "") -> list[str]:
    if not isinstance(o, dict):
        return [prefix.rstrip(".")]
    out: list[str] = []
    for k, v in o.items():
        if k == "tiers":
            out += _leaves(v[0], f"{prefix}tiers[].")
        elif k in ("colors", "target"):
            out.append(f"{prefix}{k}")
        else:
            out += _leaves(v, f"{prefix}{k}.")
    return out


def test_schema_describes_exactly_the_parameters_and_the_view() -> None:
    meta = VECTORS["meta"]
    found = _leaves(default_params(meta)) + _leaves(default_view(meta), "view.")
    assert sorted(found) == sorted(schema.parameters())


def test_every_uniform_the_schema_names_is_in_the_program() -> None:
    program = uniform_map()["uniforms"]
    for path, s in schema.parameters().items():
        if "uniform" in s:
            assert s["uniform"] in program, path
        for v in s.get("values", []):
            if "uniform" in v:
                assert isinstance(v["uniform"], int), path


def test_enum_codes_are_distinct_and_uniform_codes_found() -> None:
    for path, s in schema.parameters().items():
        codes = [v["code"] for v in s.get("values", [])]
        assert len(set(codes)) == len(codes), path
    assert schema.uniform_code("fading.mode", "map") == 2
    with pytest.raises(schema.ParamError):
        schema.uniform_code("fading.mode", "cubic")


def test_every_number_is_bounded_on_both_sides() -> None:
    # A finite but extreme value (t:-1e308,...) must be refused by the decoder,
    # not overflow the encoder's rounding or a float32 uniform.
    for path, s in schema.parameters().items():
        if s["type"] == "number" and "wrap" not in s:
            assert ("gt" in s or "ge" in s) and "le" in s, path
            assert isinstance(s["le"], (int, float)) and abs(s["le"]) <= 1e9, path


def test_ranges_are_stated_as_the_reasons_state_them() -> None:
    assert schema.range_text(schema.spec("exaggeration")) == "> 0, <= 1000"
    assert schema.range_text(schema.spec("view.tilt")) == "0..90"
    assert schema.range_text(schema.spec("density.maxPx")) == "minPx..1000000"
    assert schema.range_text(schema.spec("seaLevel")) == "-1000000000..1000000000"
    with pytest.raises(KeyError, match="no parameter"):
        schema.spec("no.such")


def test_direct_uniforms_follow_the_parameters() -> None:
    p = default_params(VECTORS["meta"])
    p["opacity"] = 0.25
    p["fading"]["k"] = 1.5
    got = schema.direct_uniforms(p)
    assert got["u_opacity"] == 0.25 and got["u_fadeK"] == 1.5


def test_docs_table_is_made_from_the_schema() -> None:
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import params_docs
    finally:
        sys.path.pop(0)
    text = (ROOT / "docs" / "view-state.md").read_text(encoding="utf-8")
    assert params_docs.rewrite(text) == text, "docs/view-state.md is stale: run scripts/params_docs.py"
    assert "`z` absolute" in text and "`m` map (bounded weights)" in text
