"""The ``isohypse`` command line: ``build``, ``info``, ``serve``, ``render``, ``export``, ``contours``, ``share``.

Subcommands load lazily (click's lazy-group pattern) so that ``isohypse
build`` does not import the web stack and ``isohypse serve`` does not import
the renderer until it needs them. Every :class:`IsohypseError` ends the
program with its one-line message and exit code 2, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import click

from ..errors import IsohypseError

# name -> "module:attribute" of a click.Command
COMMANDS = {
    "build": "isohypse.cli.build:build",
    "info": "isohypse.cli.info:info",
    "serve": "isohypse.cli.serve:serve",
    "render": "isohypse.cli.render:render",
    "export": "isohypse.cli.export:export",
    "share": "isohypse.cli.share:share",
    "annotations": "isohypse.cli.annotations:annotations_group",
    "contours": "isohypse.cli.contours:contours",
}


class LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        command = getattr(importlib.import_module(module_name), attr)
        assert isinstance(command, click.Command)
        return command


@click.group(cls=LazyGroup)
@click.version_option(package_name="isohypse")
def cli() -> None:
    """Elevation and bathymetry meshes as 3D Tiles, drawn like a topographic map."""


def main(argv: list[str] | None = None) -> None:
    try:
        cli.main(args=argv, standalone_mode=False)
    except IsohypseError as exc:
        click.echo(f"isohypse: error: {exc}", err=True)
        sys.exit(2)
    except MemoryError as exc:
        # Past this machine's memory or a ulimit: one line, not a traceback.
        click.echo(f"isohypse: error: out of memory{f': {exc}' if str(exc) else ''}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("isohypse: aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(2 if isinstance(exc, click.UsageError) else exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)


if __name__ == "__main__":
    main()
