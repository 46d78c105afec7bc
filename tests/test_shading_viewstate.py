"""View-state v1 in Python on the vectors the TypeScript twin is tested on."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest

from isohypse.errors import InvalidParameter
from isohypse.shading.params import default_params, default_view, merge_params
from isohypse.shading.schema import ParamError, validate_params
from isohypse.shading.viewstate import (
    REGISTRIES,
    ViewStateError,
    decode_view_state,
    encode_view_state,
    format_number,
    round_to,
)

VECTORS = json.loads((Path(__file__).parent / "vectors" / "view_state.json").read_text(encoding="utf-8"))
DEFAULTS = VECTORS["defaults"]


def close(actual: Any, expected: Any, path: str = "") -> None:
    """Equal, numbers to 1e-12 relative (libm differences across languages)."""
    if isinstance(expected, bool) or expected is None or isinstance(expected, str):
        assert actual == expected, path
    elif isinstance(expected, int | float):
        assert isinstance(actual, int | float) and not isinstance(actual, bool), path
        assert math.isclose(actual, expected, rel_tol=1e-12, abs_tol=1e-12), f"{path}: {actual} vs {expected}"
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), path
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            close(a, e, f"{path}[{i}]")
    else:
        assert sorted(actual) == sorted(expected), path
        for k, e in expected.items():
            close(actual[k], e, f"{path}.{k}")


def test_defaults_match_the_vectors() -> None:
    close(default_params(VECTORS["meta"]), DEFAULTS["params"], "params")
    close(default_view(VECTORS["meta"]), DEFAULTS["view"], "view")


@pytest.mark.parametrize("case", VECTORS["roundtrip"], ids=lambda c: c["name"])
def test_encode_writes_the_canonical_string(case: dict[str, Any]) -> None:
    assert encode_view_state(case["view"], case["params"]) == case["encoded"]


@pytest.mark.parametrize("case", VECTORS["roundtrip"], ids=lambda c: c["name"])
def test_round_trip(case: dict[str, Any]) -> None:
    d = decode_view_state(case["encoded"], DEFAULTS)
    close(d["params"], case["params"], "params")
    close(d["view"], case["decodedView"], "view")
    assert encode_view_state(d["view"], d["params"]) == case["encoded"]


@pytest.mark.parametrize("case", VECTORS["decode"], ids=lambda c: c["name"])
def test_decode(case: dict[str, Any]) -> None:
    d = decode_view_state(case["input"], DEFAULTS)
    close(d["view"], case["view"], "view")
    close(d["params"], case["params"], "params")


@pytest.mark.parametrize("case", VECTORS["invalid"], ids=lambda c: c["name"])
def test_invalid_is_rejected_with_the_same_reason(case: dict[str, Any]) -> None:
    with pytest.raises(ViewStateError) as info:
        decode_view_state(case["input"], DEFAULTS)
    assert str(info.value) == case["reason"]
    # The service maps InvalidParameter to 422.
    assert isinstance(info.value, InvalidParameter)


def test_decode_leaves_the_defaults_alone() -> None:
    before = copy.deepcopy(DEFAULTS)
    decode_view_state("v1;1:0,1,1,000000,1;t:1,2,3", DEFAULTS)
    assert before == DEFAULTS


def test_every_key_in_order() -> None:
    keys = [e.split(":")[0] for e in VECTORS["roundtrip"][0]["encoded"].split(";")[1:]]
    assert " ".join(keys) == "p t d h i s x f m l b c 1 2 3 4 5 o g v n w e a q"


def test_numbers_follow_javascript() -> None:
    assert format_number(1e21) == "1e21"
    assert format_number(-0.0) == "0"
    assert format_number(1.5e-7) == "1.5e-7"
    assert format_number(123456789012345680000.0) == "123456789012345680000"
    assert format_number(0.000001) == "0.000001"
    assert format_number(100.0) == "100"
    with pytest.raises(ViewStateError):
        format_number(math.nan)


def test_rounding_is_half_up_in_float64() -> None:
    assert round_to(2.5, 0) == 3
    assert round_to(-2.5, 0) == -2
    assert round_to(1.0005, 3) == 1.001
    assert round_to(0.285, 2) == 0.28
    assert round_to(781234.56789, 3) == 781234.568


@pytest.mark.parametrize("case", VECTORS["validate"], ids=lambda c: c["name"])
def test_validate_params_gives_the_same_reasons(case: dict[str, Any]) -> None:
    params = merge_params(DEFAULTS["params"], case["patch"])
    registries = REGISTRIES
    if case["reason"] is None:
        validate_params(params, registries)
    else:
        with pytest.raises(ParamError) as info:
            validate_params(params, registries)
        assert str(info.value) == case["reason"]
