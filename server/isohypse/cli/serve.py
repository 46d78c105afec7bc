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
@click.option("--request-timeout-s", type=float, default=None,
              help="Headers must arrive within, and a body may pause at most, this many "
                   "seconds (408) [ISOHYPSE_REQUEST_TIMEOUT_S, 30].")
@click.option("--max-header-kb", type=int, default=None,
              help="Largest request header block in KiB (431) [ISOHYPSE_MAX_HEADER_KB, 64].")
@click.option("--max-headers", type=int, default=None,
              help="Most request header lines (431) [ISOHYPSE_MAX_HEADERS, 100].")
@click.option("--min-free-disk-mb", type=int, default=None,
              help="Refuse uploads (507) while the data directory's disk would keep less "
                   "free [ISOHYPSE_MIN_FREE_DISK_MB, 1024].")
@click.option("--allowed-hosts", default=None,
              help="Comma-separated host names served, * for any (DNS rebinding) "
                   "[ISOHYPSE_ALLOWED_HOSTS, the listen host plus localhost].")
@click.option("--allowed-origins", default=None,
              help="Comma-separated origins (https://maps.example.org) that may change things "
                   "besides the server's own [ISOHYPSE_ALLOWED_ORIGINS, none].")
@click.option("--job-memory-mb", type=int, default=None,
              help="Memory one conversion job may take, MiB; larger inputs are refused "
                   "[ISOHYPSE_JOB_MEMORY_MB, 6144].")
@click.option("--job-timeout-s", type=int, default=None,
              help="CPU seconds one conversion job may use [ISOHYPSE_JOB_TIMEOUT_S, 1800].")
@click.option("--max-queued-per-client", type=int, default=None,
              help="Uploads one client may have waiting or building [ISOHYPSE_MAX_QUEUED_PER_CLIENT, 8].")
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
    request_timeout_s: float | None,
    max_header_kb: int | None,
    max_headers: int | None,
    min_free_disk_mb: int | None,
    allowed_hosts: str | None,
    allowed_origins: str | None,
    job_memory_mb: int | None,
    job_timeout_s: int | None,
    max_queued_per_client: int | None,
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
        request_timeout_s=request_timeout_s,
        max_header_kb=max_header_kb,
        max_headers=max_headers,
        min_free_disk_mb=min_free_disk_mb,
        allowed_hosts=allowed_hosts,
        allowed_origins=allowed_origins,
        job_memory_mb=job_memory_mb,
        job_timeout_s=job_timeout_s,
        max_queued_per_client=max_queued_per_client,
    )
    # Before the web stack loads: a database it cannot use is one line and exit 2.
    for line in check_stores(settings):
        click.echo(f"isohypse: {line}", err=True)

    import uvicorn

    from ..api import create_app
    from ..api.limits import bounded_http_protocol

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    mode = "public: everything open" if settings.public else "private: datasets need a key"
    click.echo(f"isohypse: serving http://{settings.host}:{settings.port}/ "
               f"(data in {settings.data_dir}; {mode})", err=True)
    uvicorn.run(
        create_app(settings, stores_checked=True),  # check_stores above checked and migrated
        host=settings.host,
        port=settings.port,
        # uvicorn bounds neither the header block nor the time it takes to arrive
        http=bounded_http_protocol(settings.max_header_kb * 1024, settings.max_headers,
                                   settings.request_timeout_s),
        log_level="info",
        access_log=False,
        timeout_graceful_shutdown=3,
    )
