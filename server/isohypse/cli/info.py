"""``isohypse info INPUT``: what a reader sees, without building anything."""

from __future__ import annotations

import json
from typing import Any

import click


def _fmt(v: float) -> str:
    return f"{v:,.3f}" if abs(v) < 1e6 else f"{v:,.1f}"


def format_description(d: dict[str, Any]) -> str:
    """Human-readable lines for :func:`isohypse.readers.describe`'s dict."""
    (x0, y0, z0), (x1, y1, z1) = d["bounds"]
    crs = d["crs"]
    crs_text = crs.get("kind", "local")
    if crs.get("epsg"):
        crs_text += f" EPSG:{crs['epsg']}"
    if crs.get("proj"):
        crs_text += f" ({crs['proj']})"
    lines = [
        f"file       {d['path']}",
        f"name       {d['name']}",
        f"format     {d['format']}",
        f"vertices   {d['vertices']:,}",
        f"triangles  {d['faces']:,}",
        f"x          {_fmt(x0)} .. {_fmt(x1)} {d['units']}  (extent {_fmt(x1 - x0)})",
        f"y          {_fmt(y0)} .. {_fmt(y1)} {d['units']}  (extent {_fmt(y1 - y0)})",
        f"elevation  {_fmt(z0)} .. {_fmt(z1)} {d['units']}  (mean {_fmt(d['elevation']['mean'])})",
        f"crs        {crs_text}",
    ]
    lonlat = d["meta"].get("lonlat_bounds")
    if lonlat:
        (lo0, la0), (lo1, la1) = lonlat
        lines.append(f"lon/lat    {lo0:.5f} .. {lo1:.5f} E, {la0:.5f} .. {la1:.5f} N")
    # What the reader found for the units of each axis and what it did (converted, projected).
    notes = d["meta"].get("units") or {}
    for axis, label in (("xy", "x, y units"), ("z", "z units")):
        if isinstance(notes.get(axis), dict):
            lines.append(f"{label:<10} {notes[axis].get('text', '')}")
    if d["fields"]:
        for k, r in d["fields"].items():
            lines.append(f"field      {k}: {_fmt(r['min'])} .. {_fmt(r['max'])}")
    else:
        lines.append("fields     (none)")
    for k, v in d["meta"].items():
        if k in ("format", "lonlat_bounds", "units"):
            continue
        text = v if isinstance(v, str) else json.dumps(v, default=str)
        lines.append(f"  {k}: {str(text)[:200]}")
    lines.append(f"read in    {d['seconds']:.3f} s")
    return "\n".join(lines)


@click.command()
@click.argument("input_path", metavar="INPUT", type=click.Path(dir_okay=False))
@click.option(
    "--elevation-up", is_flag=True, help="Values are elevation, not depth (ADCIRC, SCHISM, 2DM)."
)
@click.option("--json", "as_json", is_flag=True, help="Print the description as JSON.")
def info(input_path: str, elevation_up: bool, as_json: bool) -> None:
    """Print what the reader sees in INPUT: format, counts, bounds, elevation, fields, CRS."""
    from ..public import describe

    d = describe(input_path, elevation_up=elevation_up)
    if as_json:
        click.echo(json.dumps(d, indent=2, default=str))
    else:
        click.echo(format_description(d))
