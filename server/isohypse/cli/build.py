"""``isohypse build INPUT -o OUT``: build a tileset and print what it measured."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from typing import Any

import click


def _summary_lines(s: dict[str, Any]) -> list[str]:
    return [
        f"vertices            {s['vertices']:,}",
        f"triangles           {s['triangles']:,}",
        f"levels              {s['levels']}",
        f"tiles               {s['tiles']}",
        f"bytes on disk       {s['bytes']:,}",
        f"bytes/leaf triangle {s['bytes_per_leaf_triangle']:.3f} (all levels {s['bytes_per_leaf_triangle_all_levels']:.3f})",
        f"max leaf error      {s['max_leaf_error_m'] * 1000:.3f} mm vertical, {s['max_leaf_horizontal_error_m'] * 100:.2f} cm horizontal",
        f"seconds             {s['seconds']:.2f}",
    ]


class Terminated(SystemExit):
    """SIGTERM, raised in the main thread so the build cleans up as on Ctrl-C."""


def _on_sigterm(signum: int, _frame: Any) -> None:
    # Exit status 128 + 15, as a shell reports a process ended by SIGTERM.
    raise Terminated(128 + signum)


@click.command("build")
@click.argument("input_path", metavar="INPUT", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder (replaced when complete).")
@click.option("--sea-level", type=float, default=None, help="Sea level (m) recorded in the tileset.")
@click.option("--elevation-up", is_flag=True, help="Read depth-positive formats' values as elevation as is.")
@click.option("--workers", type=click.IntRange(1, 64), default=min(4, os.cpu_count() or 1), show_default=True, help="Processes for tile work.")
@click.option("--memory-mb", type=click.IntRange(64), default=None,
              help="Memory the build may take (MiB): an input whose header says it needs more is "
                   "refused at once, and the process is limited to it (RLIMIT_AS) [no limit].")
def build(input_path: Path, out: Path, sea_level: float | None, elevation_up: bool, workers: int,
          memory_mb: int | None) -> None:
    """Build INPUT (a mesh, grid or raster) into a 3D Tiles tileset at OUT."""
    from ..public import limited_build

    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=1000, unit="", bar_format="{l_bar}{bar}| {elapsed}", leave=False, file=sys.stderr)

    def progress(fraction: float, stage: str) -> None:
        if bar is not None:
            bar.set_description_str(stage)
            bar.update(max(0, int(fraction * 1000) - bar.n))

    # build() removes its temporary folder and shuts its pool down on any
    # exception; SIGTERM (kill, timeout, systemd) becomes one, like SIGINT.
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        summary = limited_build(input_path, out, memory_mb=memory_mb, setting="--memory-mb",
                                sea_level=sea_level, elevation_up=elevation_up, workers=workers,
                                progress=progress)
    except Terminated:
        click.echo("isohypse: terminated; nothing was written", err=True)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        if bar is not None:
            bar.close()
    click.echo(f"built {out}")
    for line in _summary_lines(summary.to_dict()):
        click.echo("  " + line)
