"""``isohypse serve``: the web app, the API and the tiles in one process."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.option("--host", default=None, help="Interface to listen on [ISOHYPSE_HOST, 127.0.0.1].")
@click.option("--port", type=int, default=None, help="Port [ISOHYPSE_PORT, 8000].")
@click.option("--data-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Uploads, tiles and the SQLite database [ISOHYPSE_DATA_DIR, ./data].")
@click.option("--database-url", default=None,
              help="SQLAlchemy URL, e.g. postgresql+psycopg://u:p@host/db "
                   "[ISOHYPSE_DATABASE_URL, SQLite in the data dir].")
@click.option("--max-upload-mb", type=int, default=None,
              help="Largest upload in MiB [ISOHYPSE_MAX_UPLOAD_MB, 2048].")
@click.option("--thumbnail-cache-mb", type=int, default=None,
              help="MiB all cached thumbnails may take, least recently used out first; 0: none "
                   "[ISOHYPSE_THUMBNAIL_CACHE_MB, 1024].")
@click.option("--workers", type=int, default=None,
              help="Conversion worker processes [ISOHYPSE_WORKERS, 1].")
@click.option("--no-demo", "no_demo", is_flag=True, default=False,
              help="Do not build the demo datasets at the first start [ISOHYPSE_DEMO=false].")
@click.option("--admin-token", default=None,
              help="Operator token that sees and manages every dataset (at least 16 characters; "
                   "prefer the environment, a flag shows in the process list) "
                   "[ISOHYPSE_ADMIN_TOKEN, none].")
@click.option("--public", "public", is_flag=True, default=False,
              help="Everything open to everyone: for one user on their own machine "
                   "[ISOHYPSE_PUBLIC=true; default private: datasets need a key].")
@click.option("--trusted-user-header", default=None,
              help="Header a single sign-on proxy sets to the user's name; authors are taken "
                   "from it [ISOHYPSE_TRUSTED_USER_HEADER, off].")
def serve(
    host: str | None,
    port: int | None,
    data_dir: Path | None,
    database_url: str | None,
    max_upload_mb: int | None,
    thumbnail_cache_mb: int | None,
    workers: int | None,
    no_demo: bool,
    admin_token: str | None,
    public: bool,
    trusted_user_header: str | None,
) -> None:
    """Serve the start page, the viewer, the API and the tiles."""
    import logging

    from ..settings import load_settings
    from ..store.startup import check_stores

    settings = load_settings(
        host=host,
        port=port,
        data_dir=data_dir,
        database_url=database_url,
        max_upload_mb=max_upload_mb,
        thumbnail_cache_mb=thumbnail_cache_mb,
        workers=workers,
        demo=False if no_demo else None,
        admin_token=admin_token,
        public=True if public else None,
        trusted_user_header=trusted_user_header,
    )
    # Before the web stack loads: a database it cannot use is one line and exit 2.
    for line in check_stores(settings):
        click.echo(f"isohypse: {line}", err=True)

    import uvicorn

    from ..api import create_app

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    mode = "public: everything open" if settings.public else "private: datasets need a key"
    click.echo(f"isohypse: serving http://{settings.host}:{settings.port}/ "
               f"(data in {settings.data_dir}; {mode})", err=True)
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level="info",
        access_log=False,
        timeout_graceful_shutdown=3,
    )
