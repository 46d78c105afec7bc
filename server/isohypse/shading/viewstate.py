"""The view-state encoding, version 1 (``docs/view-state.md``).

Twin of ``web/src/core/viewState.ts``: same strings out of the encoder, same
states (or the same one-line reasons) out of the decoder, tested on
``tests/vectors/view_state.json``. The keys, their values, ranges and codes
are those of ``shaders/params.json`` (``schema.py``). Used by ``thumbnail.png?view=`` and
``isohypse render --view``.
"""

from __future__ import annotations

import copy
import math
import re
from typing import Any

from isohypse.errors import InvalidParameter

from .lut import LUT_PRESETS
from .params import Params, View
from .schema import Spec, get_at, in_range, js_string, keys, range_text, set_at, spec

VERSION = "v1"
MAX_LENGTH = 4000
MAX_NAME = 200


class ViewStateError(InvalidParameter):
    """Malformed view state; the message is the one-line reason."""


# ------------------------------------------------------------------ numbers


def format_number(x: float) -> str:
    """JavaScript's ``String(x)`` with ``e+`` written ``e`` and ``-0`` as ``0``."""
    x = float(x)
    if not math.isfinite(x):
        raise ViewStateError(f"cannot encode the number {x}")
    return js_string(x)


def round_to(x: float, n: int) -> float:
    """``floor(x * 10^n + 0.5) / 10^n`` with the same float64 steps as the TS twin."""
    f = math.pow(10, n)
    r = math.floor(x * f + 0.5) / f
    return 0.0 if r == 0 else float(r)


_NUMBER = re.compile(r"^-?\d+(\.\d+)?(e-?\d+)?$")


def _parse_number(key: str, s: str) -> float:
    if not _NUMBER.match(s):
        raise ViewStateError(f"{key}: malformed number '{s}'")
    x = float(s)
    if not math.isfinite(x):
        raise ViewStateError(f"{key}: number out of range '{s}'")
    return 0.0 if x == 0 else x


# ------------------------------------------------------------------ strings

_PLAIN = re.compile(r"^[A-Za-z0-9._-]$")
_ESCAPED = re.compile(r"^([A-Za-z0-9._-]|%[0-9A-Fa-f]{2})*$")


def escape_name(s: str) -> str:
    """Every UTF-8 byte outside ``A-Z a-z 0-9 . _ -`` as ``%XX``."""
    out = []
    for ch in s:
        if _PLAIN.match(ch):
            out.append(ch)
        else:
            out.extend(f"%{b:02X}" for b in ch.encode("utf-8"))
    return "".join(out)


def _unescape_name(key: str, s: str) -> str:
    if not _ESCAPED.match(s):
        raise ViewStateError(f"{key}: malformed name '{s}'")
    data = bytearray()
    i = 0
    while i < len(s):
        if s[i] == "%":
            data.append(int(s[i + 1 : i + 3], 16))
            i += 3
        else:
            data.append(ord(s[i]))
            i += 1
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ViewStateError(f"{key}: name is not UTF-8") from None
    if len(text) > MAX_NAME:
        raise ViewStateError(f"{key}: name longer than {MAX_NAME} characters")
    return text


# ------------------------------------------------------------------ slots

_HEXCOLOUR = re.compile(r"^#?([0-9a-fA-F]{6})$")
#: The named lists the schema's ``oneOf`` refers to.
REGISTRIES = {"lutPresets": list(LUT_PRESETS)}

State = dict[str, Any]


def _colour(h: str) -> str:
    m = _HEXCOLOUR.match(h)
    if m is None:
        raise ViewStateError(f"cannot encode the colour '{h}'")
    return m.group(1).lower()


def _wrap(x: float, m: float, n: int) -> float:
    # JavaScript's ((x % m) + m) % m: fmod keeps the dividend's sign like JS %.
    r = round_to(math.fmod(math.fmod(x, m) + m, m), n)
    if r >= m:
        r -= m
    return r


def _encode_number(s: Spec, x: float) -> str:
    if "wrap" in s:
        return format_number(_wrap(float(x), float(s["wrap"]), int(s.get("round", 0))))
    return format_number(round_to(float(x), int(s["round"])) if "round" in s else x)


def _encode_slot(path: str, value: Any) -> list[str]:
    s = spec(path)
    for word, v in (s.get("special") or {}).items():
        if v == value and type(v) is type(value):
            return [word]
    kind = s["type"]
    if kind == "number":
        return [_encode_number(s, x) for x in (value if "size" in s else [value])]
    if kind == "bool":
        return ["1" if value else "0"]
    if kind == "enum":
        for v in s["values"]:
            if v["value"] == value and type(v["value"]) is type(value):
                return [v["code"]]
        raise ViewStateError(f"cannot encode {path} '{value}'")
    if kind == "name":
        return [escape_name(value or "")]
    if value is None:
        return []
    return [_colour(c) for c in value] if "size" in s else [_colour(value)]


# ------------------------------------------------------------------ encode


def encode_view_state(view: View, params: Params) -> str:
    """Encode a view and its parameters (every key of the schema, camera rounded)."""
    state = {"view": view, "params": params}
    entries = []
    for k in keys():
        values = [x for path in k["values"] for x in _encode_slot(path, get_at(state, path, k.get("tier")))]
        entries.append(f"{k['key']}:{','.join(values)}")
    return ";".join([VERSION, *entries])


# ------------------------------------------------------------------ decode


def _num(key: str, text: str, s: Spec, state: State, tier: int | None) -> float:
    x = _parse_number(key, text)
    if not in_range(s, x, state, tier):
        raise ViewStateError(f"{key}: {text} is out of range ({range_text(s) or ''})")
    return _wrap(x, float(s["wrap"]), int(s.get("round", 0))) if "wrap" in s else x


def _hex(key: str, text: str) -> str:
    if not re.match(r"^[0-9a-fA-F]{6}$", text):
        raise ViewStateError(f"{key}: malformed colour '{text}'")
    return "#" + text.lower()


def _decode_slot(key: str, path: str, strs: list[str], state: State, tier: int | None) -> Any:
    s = spec(path)
    if not strs:
        return None  # an optional slot left out
    special = s.get("special") or {}
    if strs[0] in special:
        return special[strs[0]]
    kind = s["type"]
    if kind == "number":
        xs = [_num(key, x, s, state, tier) for x in strs]
        return xs if "size" in s else xs[0]
    if kind == "bool":
        if strs[0] not in ("0", "1"):
            raise ViewStateError(f"{key}: expected 0 or 1, got '{strs[0]}'")
        return strs[0] == "1"
    if kind == "enum":
        for v in s["values"]:
            if v["code"] == strs[0]:
                return v["value"]
        codes = ", ".join(v["code"] for v in s["values"])
        raise ViewStateError(f"{key}: unknown value '{strs[0]}' (one of {codes})")
    if kind == "name":
        name = _unescape_name(key, strs[0])
        if "oneOf" in s and name not in REGISTRIES.get(s["oneOf"], ()):
            raise ViewStateError(f"{key}: unknown {s['doc']} '{name}'")
        return s["emptyIs"] if name == "" and "emptyIs" in s else name
    cs = [_hex(key, c) for c in strs]
    return cs if "size" in s else cs[0]


def _read(k: dict[str, Any], values: list[str], state: State) -> None:
    widths = [int(spec(path).get("size", 1)) for path in k["values"]]
    n = len(k["values"])
    allowed = [sum(widths[:r]) for r in range(int(k.get("required", n)), n + 1)]
    if len(values) not in allowed:
        raise ViewStateError(f"{k['key']}: expected {' or '.join(map(str, allowed))} values, got {len(values)}")
    at = 0
    tier = k.get("tier")
    for path, w in zip(k["values"], widths, strict=True):
        set_at(state, path, _decode_slot(k["key"], path, values[at : at + w], state, tier), tier)
        at += w


_KEY = re.compile(r"^[A-Za-z0-9]+$")
_BY_KEY = {k["key"]: k for k in keys()}


def decode_view_state(text: str, defaults: State) -> State:
    """Decode a view state; missing keys keep ``defaults`` (``{"view", "params"}``).

    Raises
    ------
    ViewStateError
        With a one-line reason if the state is malformed.
    """
    s = text[1:] if text.startswith("#") else text
    if len(s) > MAX_LENGTH:
        raise ViewStateError(f"view state longer than {MAX_LENGTH} characters")
    entries = s.split(";")
    if entries[0] != VERSION:
        if re.match(r"^v\d+$", entries[0]):
            raise ViewStateError(f"unsupported view-state version '{entries[0]}'")
        raise ViewStateError(f"view state must start with '{VERSION}'")
    state: State = {"view": copy.deepcopy(defaults["view"]), "params": copy.deepcopy(defaults["params"])}
    seen: set[str] = set()
    for entry in entries[1:]:
        colon = entry.find(":")
        if colon <= 0:
            raise ViewStateError(f"malformed entry '{entry[:40]}' (expected key:values)")
        key = entry[:colon]
        k = _BY_KEY.get(key) if _KEY.match(key) else None
        if k is None:
            raise ViewStateError(f"unknown key '{key[:40]}'")
        if key in seen:
            raise ViewStateError(f"repeated key '{key}'")
        seen.add(key)
        _read(k, entry[colon + 1 :].split(","), state)
    if state["view"]["projection"] == "map":
        state["view"]["tilt"] = 0.0
    return state
