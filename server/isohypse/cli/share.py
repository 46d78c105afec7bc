"""``isohypse share DATASET``: a share link, for operators who hold the data directory.

The link carries its key in the URL fragment (browsers never send it), so
it can be mailed as it is; the key is printed this once.
"""

from __future__ import annotations

import re
from pathlib import Path

import click

from ..errors import InvalidParameter, NotFound

_DURATION = re.compile(r"^\s*(\d+)\s*([smhd])\s*$")
_SECONDS = {"s": 1, "m": 60, "h": 3600, "d": 86400}


def parse_duration(text: str) -> int:
    """``"7d"``, ``"12h"``, ``"30m"`` or ``"90s"`` in seconds, else :class:`InvalidParameter`."""
    m = _DURATION.match(text)
    if m is None:
        raise InvalidParameter(f"--expires-in must be a number and s, m, h or d (e.g. 7d), got {text!r}")
    return int(m.group(1)) * _SECONDS[m.group(2)]


@click.command("share")
@click.argument("dataset_id")
@click.option("--edit", "edit", is_flag=True, help="The link may also add and change marks, replies and views.")
@click.option("--label", required=True, help="Who or what the link is for (shown to the owner).")
@click.option("--expires-in", "expires_in", default=None, help="Lifetime, e.g. 7d, 12h (default: until revoked).")
@click.option("--base-url", default=None,
              help="Where people open the service [http://ISOHYPSE_HOST:ISOHYPSE_PORT].")
@click.option("--data-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="The service's data directory [ISOHYPSE_DATA_DIR, ./data].")
@click.option("--database-url", default=None, help="SQLAlchemy URL [ISOHYPSE_DATABASE_URL].")
def share(dataset_id: str, edit: bool, label: str, expires_in: str | None, base_url: str | None,
          data_dir: Path | None, database_url: str | None) -> None:
    """Print a new share link to DATASET_ID (view only unless --edit)."""
    from ..settings import load_settings
    from ..store import open_stores
    from ..store.files import check_id

    settings = load_settings(data_dir=data_dir, database_url=database_url)
    check_id(dataset_id)
    seconds = parse_duration(expires_in) if expires_in else None
    if not (settings.data_dir.is_dir() or settings.database_url):
        raise InvalidParameter(f"no data directory at {settings.data_dir}")
    stores = open_stores(settings, run_migrations=True, pool=False)
    try:
        if stores.datasets.get(dataset_id) is None:
            raise NotFound(f"no dataset {dataset_id!r}")
        record, key = stores.shares.create(dataset_id, role="edit" if edit else "view",
                                           label=label, expires_in_s=seconds)
    finally:
        stores.close()
    base = (base_url or f"http://{settings.host}:{settings.port}").rstrip("/")
    click.echo(f"{base}/view/{dataset_id}#key={key}")
    until = f", until {record.expires_at}" if record.expires_at else ""
    click.echo(f"isohypse: {record.role} link {record.id} ({record.label}{until}); revoke it in "
               f"the start page's Share dialog or DELETE /api/datasets/{dataset_id}/shares/{record.id}",
               err=True)
