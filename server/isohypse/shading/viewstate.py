"""The view-state encoding, version 1 (``docs/view-state.md``).

Twin of ``web/src/core/viewState.ts``: same strings out of the encoder, same
states (or the same one-line reasons) out of the decoder, tested on
``tests/vectors/view_state.json``. Used by ``thumbnail.png?view=`` and
``isohypse render --view``.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Callable
from decimal import Decimal
from typing import Any

from isohypse.errors import InvalidParameter

from .lut import LUT_PRESETS, LUT_SIZE
from .params import Params, View

VERSION = "v1"
MAX_LENGTH = 4000
MAX_NAME = 200


class ViewStateError(InvalidParameter):
    """Malformed view state; the message is the one-line reason."""


# ------------------------------------------------------------------ numbers


def format_number(x: float) -> str:
    """JavaScript's ``String(x)`` with ``e+`` written ``e`` and ``-0`` as ``0``.

    Both languages produce the shortest decimal that round-trips; only the
    layout differs, and this reproduces ECMAScript's Number::toString layout.
    """
    x = float(x)
    if not math.isfinite(x):
        raise ViewStateError(f"cannot encode the number {x}")
    if x == 0:
        return "0"
    sign, digits, exp = Decimal(repr(x)).as_tuple()
    assert isinstance(exp, int)
    s = "".join(map(str, digits))
    stripped = s.rstrip("0")
    exp += len(s) - len(stripped)
    s = stripped
    k = len(s)
    n = k + exp  # value = 0.s * 10^n
    if k <= n <= 21:
        out = s + "0" * (n - k)
    elif 0 < n <= 21:
        out = s[:n] + "." + s[n:]
    elif -6 < n <= 0:
        out = "0." + "0" * (-n) + s
    else:
        e = n - 1
        out = s[0] + ("." + s[1:] if k > 1 else "") + "e" + ("-" if e < 0 else "") + str(abs(e))
    return ("-" if sign else "") + out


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


# ------------------------------------------------------------------ encode

_HEXCOLOUR = re.compile(r"^#?([0-9a-fA-F]{6})$")
_MAPPING_CODE = {"linear": "l", "atan": "a", "histogram": "h"}
_FADING_CODE = {"paper": "p", "screen": "s"}


def _bool(b: bool) -> str:
    return "1" if b else "0"


def _auto(x: float | None) -> str:
    return "a" if x is None else format_number(x)


def _colour(h: str) -> str:
    m = _HEXCOLOUR.match(h)
    if m is None:
        raise ViewStateError(f"cannot encode the colour '{h}'")
    return m.group(1).lower()


def _normalise_heading(h: float) -> float:
    # JavaScript's ((h % 360) + 360) % 360: fmod keeps the dividend's sign like JS %.
    r = round_to(math.fmod(math.fmod(h, 360.0) + 360.0, 360.0), 2)
    if r >= 360:
        r -= 360
    return r


def encode_view_state(view: View, params: Params) -> str:
    """Encode a view and its parameters (every key, camera rounded)."""
    n = format_number
    p = params
    entries: list[tuple[str, list[str]]] = [
        ("p", ["m" if view["projection"] == "map" else "3"]),
        ("t", [n(round_to(x, 3)) for x in view["target"]]),
        ("d", [n(round_to(view["distance"], 3))]),
        ("h", [n(_normalise_heading(view["heading"]))]),
        ("i", [n(round_to(view["tilt"], 2))]),
        ("s", [n(p["seaLevel"])]),
        ("x", [n(p["exaggeration"])]),
        ("f", [escape_name(p["field"] or ""), _auto(p["pivot"])]),
        ("m", [_MAPPING_CODE[p["mapping"]["kind"]], n(p["mapping"]["power"]), n(p["mapping"]["scale"])]),
        (
            "l",
            [escape_name(p["lut"]["preset"]), "s" if p["lut"]["stepped"] else "c"]
            + [_colour(c) for c in (p["lut"].get("colors") or [])],
        ),
        ("b", [_auto(p["baseInterval"])]),
        ("c", [_bool(p["contours"])]),
    ]
    for i, t in enumerate(p["tiers"]):
        entries.append(
            (
                str(i + 1),
                [_bool(t["enabled"]), _auto(t["interval"]), _auto(t["offset"]), _colour(t["color"]),
                 _auto(t["halfThickness"])],
            )
        )
    entries += [
        ("o", [n(p["smoothing"])]),
        ("g", [n(p["gradientExponent"])]),
        ("v", [_FADING_CODE[p["fading"]["mode"]], n(p["fading"]["v0"]), n(p["fading"]["k"])]),
        ("n", [_bool(p["density"]["enabled"]), n(p["density"]["minPx"]), n(p["density"]["maxPx"])]),
        ("w", [n(p["water"]["shininess"]), n(p["water"]["specular"])]),
        ("e", [n(p["land"]["shininess"]), n(p["land"]["specular"])]),
        ("a", [n(p["light"]["azimuth"]), n(p["light"]["elevation"]), n(p["light"]["ambient"])]),
        ("q", [n(p["opacity"])]),
    ]
    return ";".join([VERSION] + [f"{k}:{','.join(v)}" for k, v in entries])


# ------------------------------------------------------------------ decode

State = dict[str, Any]


def _count(key: str, values: list[str], *allowed: int) -> None:
    if len(values) not in allowed:
        raise ViewStateError(
            f"{key}: expected {' or '.join(map(str, allowed))} values, got {len(values)}"
        )


def _num(key: str, s: str, check: Callable[[float], bool] | None = None, what: str = "") -> float:
    x = _parse_number(key, s)
    if check is not None and not check(x):
        raise ViewStateError(f"{key}: {s} is out of range ({what})")
    return x


def _auto_num(
    key: str, s: str, check: Callable[[float], bool] | None = None, what: str = ""
) -> float | None:
    return None if s == "a" else _num(key, s, check, what)


def _flag(key: str, s: str) -> bool:
    if s not in ("0", "1"):
        raise ViewStateError(f"{key}: expected 0 or 1, got '{s}'")
    return s == "1"


def _hex(key: str, s: str) -> str:
    if not re.match(r"^[0-9a-fA-F]{6}$", s):
        raise ViewStateError(f"{key}: malformed colour '{s}'")
    return "#" + s.lower()


def _choice(key: str, s: str, table: dict[str, Any]) -> Any:
    if s not in table:
        raise ViewStateError(f"{key}: unknown value '{s}' (one of {', '.join(table)})")
    return table[s]


def _positive(x: float) -> bool:
    return x > 0


def _non_negative(x: float) -> bool:
    return x >= 0


def _unit(x: float) -> bool:
    return 0 <= x <= 1


def _read(key: str, v: list[str], st: State) -> None:
    view, p = st["view"], st["params"]
    if key == "p":
        _count(key, v, 1)
        view["projection"] = _choice(key, v[0], {"m": "map", "3": "3d"})
    elif key == "t":
        _count(key, v, 3)
        view["target"] = [_num(key, v[0]), _num(key, v[1]), _num(key, v[2])]
    elif key == "d":
        _count(key, v, 1)
        view["distance"] = _num(key, v[0], _positive, "> 0")
    elif key == "h":
        _count(key, v, 1)
        view["heading"] = _normalise_heading(_num(key, v[0]))
    elif key == "i":
        _count(key, v, 1)
        view["tilt"] = _num(key, v[0], lambda x: 0 <= x <= 90, "0..90")
    elif key == "s":
        _count(key, v, 1)
        p["seaLevel"] = _num(key, v[0])
    elif key == "x":
        _count(key, v, 1)
        p["exaggeration"] = _num(key, v[0], lambda x: 0 < x <= 1000, "> 0, <= 1000")
    elif key == "f":
        _count(key, v, 1, 2)
        name = _unescape_name(key, v[0])
        p["field"] = name or None
        p["pivot"] = _auto_num(key, v[1]) if len(v) > 1 else None
    elif key == "m":
        _count(key, v, 3)
        p["mapping"] = {
            "kind": _choice(key, v[0], {"l": "linear", "a": "atan", "h": "histogram"}),
            "power": _num(key, v[1], lambda x: 0 < x <= 100, "> 0, <= 100"),
            "scale": _num(key, v[2], _positive, "> 0"),
        }
    elif key == "l":
        _count(key, v, 2, 2 + LUT_SIZE)
        preset = _unescape_name(key, v[0])
        if preset not in LUT_PRESETS:
            raise ViewStateError(f"{key}: unknown LUT preset '{preset}'")
        p["lut"] = {
            "preset": preset,
            "stepped": _choice(key, v[1], {"s": True, "c": False}),
            "colors": [_hex(key, c) for c in v[2:]] if len(v) > 2 else None,
        }
    elif key == "b":
        _count(key, v, 1)
        p["baseInterval"] = _auto_num(key, v[0], _positive, "> 0")
    elif key == "c":
        _count(key, v, 1)
        p["contours"] = _flag(key, v[0])
    elif key in ("1", "2", "3", "4", "5"):
        _count(key, v, 5)
        p["tiers"][int(key) - 1] = {
            "enabled": _flag(key, v[0]),
            "interval": _auto_num(key, v[1], _positive, "> 0"),
            "offset": _auto_num(key, v[2]),
            "color": _hex(key, v[3]),
            "halfThickness": _auto_num(key, v[4], _positive, "> 0"),
        }
    elif key == "o":
        _count(key, v, 1)
        p["smoothing"] = _num(key, v[0], _non_negative, ">= 0")
    elif key == "g":
        _count(key, v, 1)
        p["gradientExponent"] = _num(key, v[0], lambda x: 0 <= x <= 64, "0..64")
    elif key == "v":
        _count(key, v, 3)
        p["fading"] = {
            "mode": _choice(key, v[0], {"p": "paper", "s": "screen"}),
            "v0": _num(key, v[1], _positive, "> 0"),
            "k": _num(key, v[2], lambda x: 0 <= x <= 4, "0..4"),
        }
    elif key == "n":
        _count(key, v, 3)
        min_px = _num(key, v[1], _non_negative, ">= 0")
        max_px = _num(key, v[2], lambda x: x >= min_px, ">= minPx")
        p["density"] = {"enabled": _flag(key, v[0]), "minPx": min_px, "maxPx": max_px}
    elif key in ("w", "e"):
        _count(key, v, 2)
        p["water" if key == "w" else "land"] = {
            "shininess": _num(key, v[0], _non_negative, ">= 0"),
            "specular": _num(key, v[1], _non_negative, ">= 0"),
        }
    elif key == "a":
        _count(key, v, 3)
        p["light"] = {
            "azimuth": _num(key, v[0]),
            "elevation": _num(key, v[1], lambda x: -90 <= x <= 90, "-90..90"),
            "ambient": _num(key, v[2], _unit, "0..1"),
        }
    elif key == "q":
        _count(key, v, 1)
        p["opacity"] = _num(key, v[0], _unit, "0..1")
    else:
        raise ViewStateError(f"unknown key '{key[:40]}'")


_KEY = re.compile(r"^[A-Za-z0-9]+$")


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
        if not _KEY.match(key) or key not in _KEYS:
            raise ViewStateError(f"unknown key '{key[:40]}'")
        if key in seen:
            raise ViewStateError(f"repeated key '{key}'")
        seen.add(key)
        _read(key, entry[colon + 1 :].split(","), state)
    if state["view"]["projection"] == "map":
        state["view"]["tilt"] = 0.0
    return state


_KEYS = frozenset(["p", "t", "d", "h", "i", "s", "x", "f", "m", "l", "b", "c", "1", "2", "3", "4", "5", "o", "g", "v", "n", "w", "e", "a", "q"])
