"""Length units a file states, their factor to metres, and what a reader did with them.

Grids say their units in many ways: CF/COARDS ``units`` strings (``"m"``,
``"km"``, ``"US_survey_foot"``), GMT ``long_name`` strings with the unit in
brackets (``"Topography [km]"``), GeoTIFF EPSG unit codes (``9001`` metre,
``9002`` foot, ``9003`` US survey foot, ``9036`` kilometre) and GDAL's band
``UNITTYPE``. Readers convert to metres and record a :func:`units_note` per
axis in ``meta["units"]`` so that ``isohypse info`` can say which units were
found and what was done.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

US_FOOT = 1200.0 / 3937.0


@dataclass(frozen=True)
class Length:
    """A length unit: short display name and its size in metres."""

    name: str
    metres: float


METRE = Length("m", 1.0)

# Spellings seen in CF/UDUNITS, GMT and GDAL files, lower case, "_"/"-" as spaces.
_SPELLINGS: tuple[tuple[Length, tuple[str, ...]], ...] = (
    (METRE, ("m", "meter", "meters", "metre", "metres")),
    (Length("km", 1000.0), ("km", "kilometer", "kilometers", "kilometre", "kilometres")),
    (Length("dm", 0.1), ("dm", "decimeter", "decimeters", "decimetre", "decimetres")),
    (Length("cm", 0.01), ("cm", "centimeter", "centimeters", "centimetre", "centimetres")),
    (Length("mm", 0.001), ("mm", "millimeter", "millimeters", "millimetre", "millimetres")),
    (Length("ft", 0.3048), ("ft", "foot", "feet", "international foot", "international feet",
                            "intl foot", "foot international", "ft international")),
    (Length("US survey ft", US_FOOT), ("us survey foot", "us survey feet", "us survey ft",
                                       "survey foot", "survey feet", "ftus", "us ft", "us foot",
                                       "us feet", "foot us", "feet us", "ft us")),
    (Length("fathom", 1.8288), ("fathom", "fathoms")),
)  # fmt: skip
_NAMES: dict[str, Length] = {s: unit for unit, names in _SPELLINGS for s in names}

# GeoTIFF unit codes (EPSG): the ones DEMs use; others are looked up in PROJ's database.
EPSG_UNITS: dict[int, Length] = {
    9001: METRE,
    9002: Length("ft", 0.3048),
    9003: Length("US survey ft", US_FOOT),
    9036: Length("km", 1000.0),
    1025: Length("mm", 0.001),
    1033: Length("cm", 0.01),
    9014: Length("fathom", 1.8288),
}

_BRACKET = re.compile(r"[\[(]\s*([^\])]+?)\s*[\])]\s*$")
# Words after a unit that only say what it is measured from ("m above sea level").
_QUALIFIERS = ("above", "below", "asl", "amsl", "msl", "navd", "elevation", "height", "depth")


def parse_length(text: str | None) -> Length | None:
    """The length unit a units string names, or None.

    Parameters
    ----------
    text : str or None
        ``"m"``, ``"Meters"``, ``"km"``, ``"US_survey_foot"``, ``"ft (US)"``,
        ``"m above mean sea level"``, ...

    Returns
    -------
    Length or None
        None for empty strings and for anything that is not a length
        (``"degrees_east"``, ``"K"``, ``"mGal"``).
    """
    if text is None:
        return None
    low = " ".join(re.sub(r"[_\-./]", " ", str(text).strip().lower()).split())
    if not low:
        return None
    if low in _NAMES:
        return _NAMES[low]
    bare = " ".join(re.sub(r"[()\[\],]", " ", low).split())
    if bare in _NAMES:
        return _NAMES[bare]
    words = bare.split()
    # "m above sea level", "meters NAVD88": a unit followed by a datum phrase.
    for n in (3, 2, 1):
        head = " ".join(words[:n])
        rest = words[n:]
        if head in _NAMES and len(words) > n and any(rest[0].startswith(q) for q in _QUALIFIERS):
            return _NAMES[head]
    return None


def bracketed_unit(text: str | None) -> Length | None:
    """The unit in a GMT-style ``"long name [unit]"`` string, or None."""
    if not text:
        return None
    m = _BRACKET.search(str(text))
    return parse_length(m.group(1)) if m else None


def epsg_length(code: int) -> Length | None:
    """An EPSG linear unit code as a Length (PROJ's database for uncommon codes)."""
    if code in EPSG_UNITS:
        return EPSG_UNITS[code]
    if code <= 0 or code == 32767:  # 32767: user-defined, i.e. not stated by code
        return None
    try:
        from pyproj.database import get_units_map

        for unit in get_units_map(auth_name="EPSG", category="linear").values():
            if unit.code == str(code):
                return Length(unit.proj_short_name or unit.name, float(unit.conv_factor))
    except Exception:  # no PROJ database: the code stays unknown
        return None
    return None


def units_note(
    unit: Length | None, source: str | None, *, stated: str | None = None, assumed: str = "metres"
) -> dict[str, Any]:
    """What a reader found for one axis and did with it (``meta["units"][axis]``).

    Parameters
    ----------
    unit : Length or None
        The unit applied (None: none stated, or not a length).
    source : str or None
        Where it was found (``"NetCDF 'units'"``, ``"GeoTIFF VerticalUnitsGeoKey"``).
    stated : str, optional
        The text as the file gives it, when it is not a length unit.
    assumed : str
        What the values were taken as when no unit applies.

    Returns
    -------
    dict
        ``unit`` (name or None), ``source``, ``to_metres`` (factor applied)
        and ``text``, the sentence ``isohypse info`` prints.
    """
    if unit is None:
        if stated:
            text = f"{stated!r} (from {source}) is not a known length unit; values read as {assumed}"
        else:
            text = f"not stated; read as {assumed}"
        return {"unit": None, "source": source, "stated": stated, "to_metres": 1.0, "text": text}
    text = f"{unit.name} (from {source})"
    if unit.metres != 1.0:
        text += ", converted to metres"
    return {"unit": unit.name, "source": source, "to_metres": unit.metres, "text": text}
