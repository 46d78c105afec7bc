"""``isohypse render INPUT_OR_TILESET -o out.png``: a picture without a browser.

INPUT_OR_TILESET is a built tileset (its folder or its ``tileset.json``) or
any surface ``isohypse build`` reads; a surface is built into a temporary
folder first (removed afterwards). ``--view`` takes the viewer's URL-hash
state (``v1;p:3;i:60``; a leading ``#`` is fine), ``--size`` is ``WxH``.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import click

from ..errors import InvalidParameter

_SIZE = re.compile(r"^\s*(\d{1,5})\s*[xX]\s*(\d{1,5})\s*$")


def parse_size(text: str) -> tuple[int, int]:
    """``"800x600"`` -> (800, 600), each side 1..4096, else :class:`InvalidParameter`."""
    from ..render.renderer import check_size

    m = _SIZE.match(text)
    if m is None:
        raise InvalidParameter(f"--size must be WIDTHxHEIGHT (e.g. 800x600), got {text!r}")
    return check_size(int(m.group(1)), int(m.group(2)))


def _tileset_folder(path: Path) -> Path | None:
    if path.is_dir() and (path / "tileset.json").is_file():
        return path
    if path.is_file() and path.name == "tileset.json":
        return path.parent
    return None


@click.command("render")
@click.argument("source", metavar="INPUT_OR_TILESET", type=click.Path(exists=True, path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="PNG file to write.")
@click.option("--view", "view", default=None, help="View state as in the viewer's URL hash (v1;...).")
@click.option("--size", "size", default="800x600", show_default=True, help="WIDTHxHEIGHT in pixels, at most 4096 each.")
@click.option("--transparent", is_flag=True, help="Keep the background transparent (RGBA) instead of the map paper colour.")
def render(source: Path, out: Path, view: str | None, size: str, transparent: bool) -> None:
    """Render INPUT_OR_TILESET with the viewer's shaders to a PNG."""
    w, h = parse_size(size)
    if out.suffix.lower() != ".png":
        raise InvalidParameter(f"output must be a .png file, got {out.name!r}")
    if not out.parent.resolve().is_dir():
        raise InvalidParameter(f"output folder {out.parent} does not exist")
    from ..render.renderer import VIEWER_BACKGROUND
    from ..render.service import RenderService

    background = None if transparent else VIEWER_BACKGROUND
    folder = _tileset_folder(source)
    with tempfile.TemporaryDirectory(prefix="isohypse-render-") as tmp:
        if folder is None:
            from ..build import build

            folder = Path(tmp) / "tileset"
            build(source, folder)
        with RenderService(workers=1) as svc:
            job = svc.job(folder, w, h, view, background)  # a bad view fails before any GL work
            png = svc.render(job)
    partial = out.with_name(f".{out.name}.partial")
    partial.write_bytes(png)
    partial.replace(out)
    click.echo(f"wrote {out} ({w}x{h}, {len(png):,} bytes)")
