"""Request bodies of marks, replies and saved views, checked against ``schema/annotations.json``.

Routes read the raw body and call :func:`parse_body`, so a malformed or
oversize body becomes one :class:`~isohypse.errors.InvalidParameter` line
(422) through the service's error table rather than FastAPI's list of
validation errors. GeoJSON import and the CLI build :class:`MarkIn` the same
way, so every path into the database passes the same checks.
"""

from __future__ import annotations

import json
import math
import re
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator

from ..errors import InvalidParameter, LimitExceeded
from .facts import load_facts

FACTS = load_facts()
LIMITS = FACTS.limits
ID_RE = re.compile(r"^[0-9a-f]{32}$")
#: Serialised size of a mark's free ``properties`` (QGIS attribute tables are small).
MAX_PROPERTIES_BYTES = 64 * 1024
#: Ids a saved view may list.
MAX_VIEW_MARKS = 10_000
#: Body of one mark, reply or view: 5,000 vertices of three long numbers and a note fit.
MAX_BODY_BYTES = 1 << 20


def _text(value: Any) -> Any:
    # PostgreSQL text cannot hold NUL; refuse it for every backend alike.
    if isinstance(value, str) and "\x00" in value:
        raise ValueError("must not contain NUL characters")
    return value


Text = Annotated[str, BeforeValidator(_text)]


def _position(value: Any) -> list[float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ValueError("each position must be [x, y, z]")
    out = []
    for c in value:
        if isinstance(c, bool) or not isinstance(c, int | float) or not math.isfinite(c):
            raise ValueError("coordinates must be finite numbers")
        out.append(float(c))
    return out


def _positions(value: Any) -> list[list[float]]:
    if not isinstance(value, list):
        raise ValueError("coordinates must be a list of [x, y, z]")
    if len(value) > FACTS.max_vertices:
        raise ValueError(f"at most {FACTS.max_vertices} vertices, got {len(value)}")
    return [_position(p) for p in value]


Positions = Annotated[list[list[float]], BeforeValidator(_positions)]


def check_geometry(kind: str, coordinates: list[list[float]]) -> None:
    """Raise InvalidParameter unless ``coordinates`` fit ``kind`` (vertex counts of the schema)."""
    if kind not in FACTS.kinds:
        raise InvalidParameter(f"kind must be one of {', '.join(FACTS.kinds)}, got {kind[:40]!r}")
    need = FACTS.min_vertices[kind]
    n = len(coordinates)
    if kind == "point" and n != 1:
        raise InvalidParameter(f"a point has exactly 1 vertex, got {n}")
    if n < need:
        raise InvalidParameter(f"a {kind} needs at least {need} vertices, got {n}")
    if n > FACTS.max_vertices:
        raise InvalidParameter(f"at most {FACTS.max_vertices} vertices, got {n}")


def _check_json(value: Any, depth: int = 0) -> None:
    if depth > 16:
        raise ValueError("nested deeper than 16 levels")
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError("numbers must be finite")
    if isinstance(value, dict):
        for v in value.values():
            _check_json(v, depth + 1)
    elif isinstance(value, list):
        for v in value:
            _check_json(v, depth + 1)


def _properties(value: Any) -> Any:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError("properties must be an object")
    _check_json(value)
    if len(json.dumps(value, ensure_ascii=False).encode()) > MAX_PROPERTIES_BYTES:
        raise ValueError(f"properties larger than {MAX_PROPERTIES_BYTES} bytes")
    return value


Properties = Annotated[dict[str, Any], BeforeValidator(_properties)]


def _category(value: Any) -> Any:
    if value is None:
        return FACTS.default_category
    if value not in FACTS.colours:
        raise ValueError(f"must be one of {', '.join(FACTS.colours)}")
    return value


Category = Annotated[str, BeforeValidator(_category)]


def _mark_ids(value: Any) -> Any:
    if value is None:
        return None
    if not isinstance(value, list):
        raise ValueError("marks must be null (all) or a list of mark ids")
    if len(value) > MAX_VIEW_MARKS:
        raise ValueError(f"at most {MAX_VIEW_MARKS} mark ids")
    for v in value:
        if not isinstance(v, str) or not ID_RE.match(v):
            raise ValueError("mark ids are 32 lower-case hex digits")
    return list(dict.fromkeys(value))  # one entry per mark, first order kept


MarkIds = Annotated[list[str] | None, BeforeValidator(_mark_ids)]


def _view_state(value: Any) -> Any:
    from ..shading.params import default_params, default_view
    from ..shading.viewstate import decode_view_state

    if not isinstance(value, str):
        raise ValueError("state must be a view-state string (v1;...)")
    # Syntax only: a stand-in surface gives the defaults the decoder fills in.
    meta: dict[str, Any] = {"bounds": [[0, 0, 0], [1, 1, 1]], "elevation": {"min": 0, "max": 1}}
    try:
        decode_view_state(value, {"view": default_view(meta), "params": default_params(meta)})
    except InvalidParameter as exc:
        raise ValueError(str(exc)) from None
    return value


ViewState = Annotated[str, BeforeValidator(_view_state)]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class MarkIn(_Body):
    """``POST /annotations``: a new mark (also what an imported feature becomes)."""

    kind: str
    coordinates: Positions
    title: Text = Field(max_length=LIMITS["title"])
    note: Text = Field("", max_length=LIMITS["note"])
    category: Category = FACTS.default_category
    properties: Properties = Field(default_factory=dict)

    @model_validator(mode="after")
    def _geometry(self) -> MarkIn:
        try:
            check_geometry(self.kind, self.coordinates)
        except InvalidParameter as exc:
            raise ValueError(str(exc)) from None
        return self


class MarkPatch(_Body):
    """``PATCH /annotations/{aid}``: the fields that change and the version they were edited from."""

    version: int = Field(ge=1)
    kind: str | None = None
    coordinates: Positions | None = None
    title: Text | None = Field(None, max_length=LIMITS["title"])
    note: Text | None = Field(None, max_length=LIMITS["note"])
    category: Category | None = None
    properties: Properties | None = None

    def changes(self) -> dict[str, Any]:
        """The fields the body set (``null`` for an optional field means "unchanged")."""
        return {k: getattr(self, k) for k in self.model_fields_set
                if k != "version" and getattr(self, k) is not None}


class ReplyIn(_Body):
    text: Text = Field(min_length=1, max_length=LIMITS["reply"])


class ViewIn(_Body):
    name: Text = Field(min_length=1, max_length=LIMITS["viewName"])
    state: ViewState
    marks: MarkIds = None


class ViewPatch(_Body):
    version: int = Field(ge=1)
    name: Text | None = Field(None, min_length=1, max_length=LIMITS["viewName"])
    state: ViewState | None = None
    marks: MarkIds = None

    def changes(self) -> dict[str, Any]:
        """Set fields; ``marks: null`` is a change (back to all marks), other nulls are not."""
        out: dict[str, Any] = {}
        for k in self.model_fields_set - {"version"}:
            v = getattr(self, k)
            if v is not None or k == "marks":
                out[k] = v
        return out


M = TypeVar("M", bound=BaseModel)


def one_line(exc: ValidationError) -> str:
    """The first error of ``exc`` as ``field.path: reason``."""
    err = exc.errors(include_url=False)[0]
    where = ".".join(str(p) for p in err.get("loc", ()))
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
    if err.get("type") == "json_invalid":
        return f"body is not valid JSON ({err.get('ctx', {}).get('error', 'malformed')})"
    if where:
        return f"{where}: {msg}"
    # A check of the whole mark (kind against vertex count) speaks for itself.
    return msg if err.get("type") == "value_error" else f"body: {msg}"


def parse_value(model: type[M], value: Any) -> M:
    """``model`` from a decoded JSON value; InvalidParameter with one line if it does not fit."""
    try:
        return model.model_validate(value)
    except ValidationError as exc:
        raise InvalidParameter(one_line(exc)) from None


def parse_body(model: type[M], raw: bytes, limit: int = MAX_BODY_BYTES) -> M:
    """``model`` from a JSON request body of at most ``limit`` bytes.

    Raises
    ------
    LimitExceeded
        The body is larger than ``limit`` (413).
    InvalidParameter
        Malformed JSON or a field that does not fit (422), with one line.
    """
    if len(raw) > limit:
        raise LimitExceeded(f"body larger than {limit} bytes")
    try:
        return model.model_validate_json(raw or b"null")
    except ValidationError as exc:
        raise InvalidParameter(one_line(exc)) from None


def body_schema(model: type[BaseModel]) -> dict[str, Any]:
    """``openapi_extra`` describing ``model`` as the JSON request body (routes read it raw)."""
    return {"requestBody": {"required": True,
                            "content": {"application/json": {"schema": model.model_json_schema()}}}}
