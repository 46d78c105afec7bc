"""Engines and schema migrations for SQLite (default) and PostgreSQL.

Everything that can go wrong with the database URL or the database itself
(no driver, unreachable, not a database, another program's tables, a schema
revision this version does not know) is raised as one
:class:`~isohypse.errors.InvalidParameter` or
:class:`~isohypse.errors.DatabaseUnavailable` line that names the database
with its password hidden (:func:`redact_url`), never as a driver traceback.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, inspect, text
from sqlalchemy import exc as sa_exc
from sqlalchemy.engine import URL, make_url

from ..errors import DatabaseUnavailable, InvalidParameter

MIGRATIONS = Path(__file__).resolve().parent / "migrations"

#: Seconds a PostgreSQL connection attempt may take (libpq's default is to wait
#: for the operating system's TCP timeout, minutes on a silent network).
CONNECT_TIMEOUT_S = 10

#: URL query parameters whose values are secrets, hidden like the password.
_SECRET_KEYS = re.compile(r"pass|secret|token|key", re.IGNORECASE)


def redact_url(url: str | URL) -> str:
    """``url`` as it may be shown: the password (and secret query values) as ``***``.

    Works on strings that are not valid URLs too (a malformed URL is exactly
    the one an operator must be told about): whatever sits between the first
    ``:`` of the user part and the last ``@`` is hidden.
    """
    try:
        parsed = url if isinstance(url, URL) else make_url(url)
        query = {k: ("***" if _SECRET_KEYS.search(k) else v) for k, v in parsed.query.items()}
        shown = parsed.set(query=query).render_as_string(hide_password=True)
        return shown.replace("%2A%2A%2A", "***")
    except (sa_exc.ArgumentError, ValueError, TypeError):
        pass
    raw = str(url)
    at = raw.rfind("@")
    if at < 0:
        return raw
    start = raw.find("://") + 3 if "://" in raw[:at] else 0
    colon = raw.find(":", start, at)
    return raw if colon < 0 else raw[: colon + 1] + "***" + raw[at:]


def describe(url: str | URL) -> str:
    """How the database at ``url`` is named in messages: a SQLite file's path, else the URL."""
    with contextlib.suppress(sa_exc.ArgumentError, ValueError, TypeError):
        parsed = url if isinstance(url, URL) else make_url(url)
        if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
            return f"database file {parsed.database}"
    return f"database {redact_url(url)}"


def _one_line(exc: BaseException, url: str | URL) -> str:
    """The driver's own message, on one line, without the password (if any) in it."""
    orig = getattr(exc, "orig", None) or exc
    message = " ".join(str(orig).split()) or type(orig).__name__
    with contextlib.suppress(sa_exc.ArgumentError, ValueError, TypeError):
        password = (url if isinstance(url, URL) else make_url(url)).password
        if password:
            message = message.replace(str(password), "***")
    return message[:300]


def parse_url(url: str) -> URL:
    """``url`` parsed, or one line saying why it is not a database URL (password hidden)."""
    try:
        return make_url(url)
    except (sa_exc.ArgumentError, ValueError) as exc:
        raise InvalidParameter(
            f"invalid database URL {redact_url(url)}: {_one_line(exc, url)} "
            "(expected e.g. postgresql+psycopg://user:password@host/db or sqlite:///path)"
        ) from None


def make_engine(url: str, *, pool: bool = True, read_only: bool = False) -> Engine:
    """An engine for ``url``, tuned for several processes writing at once.

    Parameters
    ----------
    url : str
        SQLAlchemy URL (``sqlite:///path`` or ``postgresql+psycopg://...``).
    pool : bool
        False for short-lived users (worker processes): no pooled connections.
    read_only : bool
        For the start-up checks: a SQLite file is opened read-only and without
        the WAL pragma (which would write a header into a 0-byte file), so
        looking at a database never changes it. No effect on PostgreSQL.

    Raises
    ------
    InvalidParameter
        The URL is malformed, names no known database, or its driver is not
        installed (one line, password hidden).
    """
    parsed = parse_url(url)
    kwargs: dict[str, Any] = {"future": True}
    sqlite = parsed.get_backend_name() == "sqlite"
    if sqlite and read_only and parsed.database not in (None, "", ":memory:"):
        return _read_only_sqlite(parsed)
    if sqlite:
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        # Routes run in a thread pool; SQLite's own lock plus busy_timeout
        # serialise writers across the server and its worker processes.
        kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30}
    else:
        kwargs["pool_pre_ping"] = True
        # libpq drivers (the dialect's default is psycopg2); the name is read
        # from the URL, loading no dialect, so an unknown one fails below
        libpq = parsed.drivername in ("postgresql", "postgresql+psycopg", "postgresql+psycopg2")
        if libpq and "connect_timeout" not in parsed.query:
            kwargs["connect_args"] = {"connect_timeout": CONNECT_TIMEOUT_S}
    if not pool:
        from sqlalchemy.pool import NullPool

        kwargs["poolclass"] = NullPool
    try:
        engine = create_engine(parsed, **kwargs)
    except sa_exc.NoSuchModuleError:
        raise InvalidParameter(
            f"invalid database URL {redact_url(parsed)}: no database dialect "
            f"{parsed.drivername!r} (use postgresql+psycopg://... or sqlite:///...)"
        ) from None
    except ImportError as exc:
        raise InvalidParameter(
            f"the driver for {redact_url(parsed)} is not installed ({exc}); "
            "use postgresql+psycopg://... or sqlite:///..."
        ) from None
    if sqlite:

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn: Any, _record: Any) -> None:
            cur = dbapi_conn.cursor()
            # WAL lets the server read while a worker writes progress.
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=NORMAL")
            # marks, replies, views and keys go with their dataset (ON DELETE CASCADE)
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.close()

    return engine


def _read_only_sqlite(parsed: URL) -> Engine:
    import sqlite3
    from urllib.parse import quote

    from sqlalchemy.pool import NullPool

    target = f"file:{quote(str(Path(str(parsed.database)).resolve()))}?mode=ro"

    def connect() -> sqlite3.Connection:
        return sqlite3.connect(target, uri=True, timeout=30, check_same_thread=False)

    # the URL is kept for messages (describe()); the creator does the opening
    return create_engine(parsed, creator=connect, poolclass=NullPool)


@contextlib.contextmanager
def database_errors(url: str | URL) -> Iterator[None]:
    """Turn the driver's errors inside the block into one :class:`DatabaseUnavailable` line.

    A SQLite file that is not a database or is malformed, a server that
    cannot be reached or refuses the login: the message names the database
    (password hidden), quotes the driver's first words and says what to do.
    """
    try:
        yield
    except sa_exc.DBAPIError as exc:
        what = describe(url)
        reason = _one_line(exc, url)
        # sqlite3 raises DatabaseError proper for a file that is not (or no
        # longer) a database; OperationalError for locks, permissions, paths.
        damaged = isinstance(exc, sa_exc.DatabaseError) and not isinstance(
            exc, sa_exc.OperationalError)
        if damaged and _backend(url) == "sqlite":
            raise DatabaseUnavailable(
                f"the {what} is damaged or not an SQLite database ({reason}): "
                "restore it from a backup, or move it aside to start with an empty database"
            ) from None
        raise DatabaseUnavailable(f"cannot use the {what}: {reason}") from None


def _backend(url: str | URL) -> str | None:
    with contextlib.suppress(sa_exc.ArgumentError, ValueError, TypeError):
        return (url if isinstance(url, URL) else make_url(url)).get_backend_name()
    return None


def quick_check(engine: Engine) -> bool:
    """``PRAGMA quick_check`` of a SQLite file; False for other databases (nothing checked).

    The quick check walks every page's structure (not the index contents, as
    ``integrity_check`` does): linear in the file's size, milliseconds for
    this service's metadata, and it finds the damaged page that would
    otherwise surface later as a 500 on whatever request reads it.

    Raises
    ------
    DatabaseUnavailable
        The file is damaged: one line with SQLite's first findings.
    """
    if engine.url.get_backend_name() != "sqlite" or engine.url.database in (None, "", ":memory:"):
        return False
    with database_errors(engine.url), engine.connect() as conn:
        problems = [str(r[0]) for r in conn.exec_driver_sql("PRAGMA quick_check(3)")]
    if problems != ["ok"]:
        found = "; ".join(" ".join(p.replace("*** in database main ***", "").split())
                          for p in problems)
        raise DatabaseUnavailable(
            f"the {describe(engine.url)} is damaged (quick check: {found[:300]}): restore it "
            "from a backup (the files in the data directory are not touched)")
    return True


def alembic_config(engine: Engine | None = None) -> Any:
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    if engine is not None:
        # ConfigParser interpolates "%": a password holding one must not
        # become a ValueError that prints the whole URL.
        url = engine.url.render_as_string(hide_password=False).replace("%", "%%")
        cfg.set_main_option("sqlalchemy.url", url)
    return cfg


def known_revisions() -> set[str]:
    """The schema revisions of this version's migrations."""
    from alembic.script import ScriptDirectory

    return {rev.revision for rev in ScriptDirectory.from_config(alembic_config()).walk_revisions()}


def check_schema(engine: Engine) -> str | None:
    """The schema revision of the database, after making sure it is Isohypse's.

    Returns None for an empty database. Writes nothing.

    Raises
    ------
    DatabaseUnavailable
        Tables but no schema version in a SQLite file (another program's
        database), Isohypse's table names without a schema version in a
        PostgreSQL database, or a revision this version does not know.
    """
    from .models import Base

    what = describe(engine.url)
    with database_errors(engine.url), engine.connect() as conn:
        tables = set(inspect(conn).get_table_names())
        if "alembic_version" in tables:
            revision = conn.execute(text("SELECT version_num FROM alembic_version")).scalar()
        else:
            revision = None
    if revision is None:
        ours = sorted(tables & set(Base.metadata.tables))
        foreign = sorted(tables) if engine.url.get_backend_name() == "sqlite" else ours
        if foreign:
            raise DatabaseUnavailable(
                f"the {what} is not an Isohypse database (it has tables "
                f"{', '.join(foreign[:5])}{', ...' if len(foreign) > 5 else ''} but no schema "
                "version): point --database-url at a database of its own, or move it aside"
            )
        return None
    if revision not in known_revisions():
        raise DatabaseUnavailable(
            f"the {what} has schema revision {revision!r}, which this version of Isohypse "
            "does not know (written by a newer version, or by another program): "
            "upgrade Isohypse, or restore a backup"
        )
    return str(revision)


def migrate(engine: Engine) -> None:
    """Bring the schema up to the latest Alembic revision (idempotent).

    Raises
    ------
    DatabaseUnavailable
        The database is unreachable, damaged or not Isohypse's (see
        :func:`check_schema`).
    """
    from alembic import command

    check_schema(engine)
    # The migrations run on this connection: the config needs no URL (and
    # so holds no password).
    cfg = alembic_config()
    with database_errors(engine.url), engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "head")
