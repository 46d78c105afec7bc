"""The parameter schema, ``shaders/params.json``: every shading parameter once.

Twin of ``web/src/core/paramSchema.ts``. Type, default, range, enum codes,
view-state slots, uniform codes and panel labels of every parameter are read
from the one data file; defaults (``params.py``), validation, both codecs
(``viewstate.py``) and the key table of ``docs/view-state.md`` are driven by
it. A state is ``{"view": View, "params": Params}``; a path ``view.*``
addresses the view, any other the parameters, ``tiers[].x`` a tier's ``x``.
"""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from decimal import Decimal
from functools import cache
from typing import Any

from isohypse.errors import InvalidParameter

from .includes import SHADERS_DIR

Spec = dict[str, Any]
Registries = Mapping[str, Sequence[str]]
Derivations = Mapping[str, Callable[[dict[str, Any], int | None], Any]]
State = dict[str, Any]


class ParamError(InvalidParameter):
    """A value that breaks the schema; the message is the one-line reason."""


@cache
def schema() -> dict[str, Any]:
    """The parsed ``shaders/params.json``."""
    data: dict[str, Any] = json.loads((SHADERS_DIR / "params.json").read_text(encoding="utf-8"))
    return data


def parameters() -> dict[str, Spec]:
    """Parameter path -> specification."""
    p: dict[str, Spec] = schema()["parameters"]
    return p


def keys() -> list[dict[str, Any]]:
    """The view-state keys in encoding order."""
    k: list[dict[str, Any]] = schema()["viewState"]
    return k


def spec(path: str) -> Spec:
    """The specification of ``path`` (``KeyError`` for a path the schema lacks)."""
    try:
        return parameters()[path]
    except KeyError:
        raise KeyError(f"no parameter '{path}' in shaders/params.json") from None


def enum_entry(path: str, value: Any) -> dict[str, Any]:
    """The enum entry of ``value`` for ``path``."""
    for v in spec(path).get("values", []):
        if v["value"] == value and type(v["value"]) is type(value):
            return dict(v)
    raise ParamError(f"{path}: unknown value '{value}'")


def uniform_code(path: str, value: Any) -> int:
    """The shader's code of an enum value."""
    return int(enum_entry(path, value)["uniform"])


def _short(path: str) -> str:
    return path.rsplit(".", 1)[-1]


def js_string(x: float) -> str:
    """JavaScript's ``String(x)`` of a number, ``e+`` written ``e``, ``-0`` as ``0``.

    Both languages produce the shortest decimal that round-trips; only the
    layout differs, and this reproduces ECMAScript's Number::toString layout.
    """
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "Infinity" if x > 0 else "-Infinity"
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


def _show(x: Any) -> str:
    # A value in a reason, as the TypeScript twin's template strings show it.
    return js_string(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


def _bound_text(b: Any) -> str:
    return _short(b["ref"]) if isinstance(b, dict) else js_string(b)


def range_text(s: Spec) -> str | None:
    """The range as reasons state it: ``0..1``, ``> 0, <= 1000``, ``>= minPx``."""
    lo = f"> {_bound_text(s['gt'])}" if "gt" in s else f">= {_bound_text(s['ge'])}" if "ge" in s else None
    if "le" not in s:
        return lo
    if "ge" in s and "gt" not in s:
        return f"{_bound_text(s['ge'])}..{_bound_text(s['le'])}"
    return f"<= {_bound_text(s['le'])}" if lo is None else f"{lo}, <= {_bound_text(s['le'])}"


def _segments(path: str, tier: int | None) -> tuple[str, list[str | int]]:
    parts = path.split(".")
    root = "view" if parts[0] == "view" else "params"
    rest = parts[1:] if root == "view" else parts
    out: list[str | int] = []
    for p in rest:
        if p.endswith("[]"):
            if tier is None:
                raise ValueError(f"{path}: a tier index is needed")
            out += [p[:-2], tier]
        else:
            out.append(p)
    return root, out


def get_at(state: State, path: str, tier: int | None = None) -> Any:
    """The value at ``path`` (``tier`` for ``tiers[].*``)."""
    root, segs = _segments(path, tier)
    o: Any = state.get(root)
    for k in segs:
        if o is None:
            return None
        o = o[k] if isinstance(k, int) else o.get(k)
    return o


def set_at(state: State, path: str, value: Any, tier: int | None = None) -> None:
    """Set the value at ``path``, creating groups on the way."""
    root, segs = _segments(path, tier)
    o: Any = state.setdefault(root, {})
    for k in segs[:-1]:
        if isinstance(k, int):
            o = o[k]
        else:
            if o.get(k) is None:
                o[k] = {}
            o = o[k]
    o[segs[-1]] = value


def _bound(b: Any, state: State, tier: int | None) -> float:
    return float(get_at(state, b["ref"], tier)) if isinstance(b, dict) else float(b)


def in_range(s: Spec, x: float, state: State, tier: int | None = None) -> bool:
    """Whether ``x`` lies in the range of ``s`` (named bounds read from ``state``)."""
    if "gt" in s and not x > _bound(s["gt"], state, tier):
        return False
    if "ge" in s and not x >= _bound(s["ge"], state, tier):
        return False
    return not ("le" in s and not x <= _bound(s["le"], state, tier))


_HEX = re.compile(r"^#[0-9a-f]{6}$")


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and x == x and abs(x) != float("inf")


def problem(path: str, value: Any, state: State, registries: Registries, tier: int | None = None) -> str | None:
    """Why ``value`` is not a valid value of ``path``, or ``None`` if it is."""
    s = spec(path)
    what = path if tier is None else path.replace("[]", f"[{tier}]")
    special = s.get("special") or {}
    if value is None:
        nullable = s.get("nullable") or None in special.values() or ("emptyIs" in s and s["emptyIs"] is None)
        return None if nullable else f"{what}: may not be empty"
    if isinstance(value, str) and value in special.values():
        return None
    kind = s["type"]
    if kind == "number":
        size = s.get("size", 1)
        xs = value if size > 1 else [value]
        if not isinstance(xs, list) or len(xs) != size:
            return f"{what}: expected {size} numbers"
        for x in xs:
            if not _is_number(x):
                return f"{what}: '{_show(x)}' is not a finite number"
            if not in_range(s, float(x), state, tier):
                return f"{what}: {_show(x)} is out of range ({range_text(s) or ''})"
        return None
    if kind == "bool":
        return None if isinstance(value, bool) else f"{what}: expected true or false"
    if kind == "enum":
        codes = [v["value"] for v in s["values"]]
        if any(c == value and type(c) is type(value) for c in codes):
            return None
        return f"{what}: unknown value '{_show(value)}' (one of {', '.join(map(_js_value, codes))})"
    if kind == "name":
        if not isinstance(value, str):
            return f"{what}: expected a name"
        if "oneOf" in s and value not in registries.get(s["oneOf"], ()):
            return f"{what}: unknown name '{value}'"
        return None
    size = s.get("size")
    cs = value if size else [value]
    if not isinstance(cs, list) or len(cs) != (size or 1):
        return f"{what}: expected {size or 1} colours"
    for c in cs:
        if not isinstance(c, str) or not _HEX.match(c):
            return f"{what}: malformed colour '{c}'"
    return None


def _js_value(v: Any) -> str:
    # String(true) in JavaScript is "true".
    return ("true" if v else "false") if isinstance(v, bool) else _show(v)


def param_slots() -> list[tuple[str, int | None]]:
    """Every parameter path of ``Params`` with its tier indices (``view.*`` left out)."""
    out: list[tuple[str, int | None]] = []
    for path in parameters():
        if path.startswith("view."):
            continue
        if "[]" in path:
            out += [(path, i) for i in range(5)]
        else:
            out.append((path, None))
    return out


def validate_params(params: dict[str, Any], registries: Registries) -> None:
    """Raise ``ParamError`` with the first reason ``params`` breaks the schema."""
    state = {"params": params}
    for path, tier in param_slots():
        reason = problem(path, get_at(state, path, tier), state, registries, tier)
        if reason:
            raise ParamError(reason)


def direct_uniforms(params: dict[str, Any]) -> dict[str, float]:
    """The uniforms that take a parameter as it is (``"uniform"`` of a number)."""
    state = {"params": params}
    return {s["uniform"]: float(get_at(state, path)) for path, s in parameters().items() if "uniform" in s}


def default_of(path: str, meta: dict[str, Any], derivations: Derivations, tier: int | None = None) -> Any:
    """The schema's default of ``path`` (``{"derive": name}`` calls ``derivations[name]``)."""
    d = spec(path)["default"]
    if isinstance(d, dict) and "derive" in d:
        return derivations[d["derive"]](meta, tier)
    if isinstance(d, bool) or d is None or isinstance(d, str):
        return d
    if isinstance(d, (int, float)):
        return float(d)
    return copy.deepcopy(d)


def schema_defaults(root: str, meta: dict[str, Any], derivations: Derivations) -> dict[str, Any]:
    """The defaults of every parameter under ``root`` (``"view"`` or ``"params"``)."""
    state: State = {"view": {}, "params": {"tiers": [{} for _ in range(5)]}}
    for path in parameters():
        if (root == "view") != path.startswith("view."):
            continue
        if "[]" in path:
            for i in range(5):
                set_at(state, path, default_of(path, meta, derivations, i), i)
        else:
            set_at(state, path, default_of(path, meta, derivations), None)
    out: dict[str, Any] = state[root]
    return out


def _describe(path: str) -> str:
    s = spec(path)
    kind = s["type"]
    if kind == "enum":
        text = " / ".join(f"`{v['code']}` {v['label']}" for v in s["values"])
    elif kind == "bool":
        text = "`0`/`1`"
    elif kind == "name":
        text = "escaped name" + (", empty: none" if "emptyIs" in s else "")
    elif kind == "colour":
        text = f"{s['size']} colours (optional)" if "size" in s else "colour"
    else:
        text = range_text(s) or "number"
        if s.get("size"):
            text = f"{s['size']} numbers" + (f", each {range_text(s)}" if range_text(s) else "")
    words = [f"`{w}` {'automatic' if v is None else v}" for w, v in (s.get("special") or {}).items()]
    unit = f" ({s['unit']})" if s.get("unit") and s["unit"] != "data" else ""
    return f"{s['doc']}{unit}: " + " or ".join([text, *words])


def docs_table() -> str:
    """The key table of ``docs/view-state.md``, made from the schema."""
    rows = ["| key | values | meaning |", "|---|---|---|"]
    seen_tier = False
    for k in keys():
        if "tier" in k:
            if seen_tier:
                continue
            seen_tier = True
            key = "`1`..`5`"
        else:
            key = f"`{k['key']}`"
        meaning = "; ".join(_describe(p) for p in k["values"])
        cells = [c.replace("|", "\\|") for c in (k["meaning"], meaning)]
        rows.append(f"| {key} | {cells[0]} | {cells[1]} |")
    return "\n".join(rows) + "\n"
