"""Configuration of ``isohypse serve``: environment variables, then flags.

Every setting is read from an ``ISOHYPSE_``-prefixed environment variable
(``ISOHYPSE_PORT=9000``); ``isohypse serve`` flags override them by passing
keyword arguments, which pydantic-settings ranks above the environment. One
:class:`Settings` object is built per process and passed explicitly to
whatever needs it (there is no module-level instance).
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from .errors import InvalidParameter
from .resources import data_dir

#: The built web app (``npm run build``): package data, or ``web/dist`` of the checkout.
DEFAULT_WEB_DIR = data_dir("web")


class Settings(BaseSettings):
    """Settings of the service.

    Attributes
    ----------
    host, port : str, int
        Where the HTTP server listens.
    data_dir : Path
        Root of everything the service writes: uploads, tilesets, caches and
        the SQLite database. Nothing is read or written outside it.
    database_url : str or None
        SQLAlchemy URL. ``None`` means SQLite at ``DATA_DIR/isohypse.db``;
        ``postgresql+psycopg://user:pass@host/db`` uses PostgreSQL.
    max_upload_mb : int
        Largest accepted upload in MiB; larger requests are answered 413.
    thumbnail_cache_mb : int
        Bytes (MiB) all cached thumbnails may take together; the least
        recently used go first, and the cache never writes into the last
        256 MiB (5 % of a small disk) of free space. 0 caches nothing.
    workers : int
        Number of conversion worker processes.
    demo : bool
        Build the demo datasets at the first start of an empty data directory.
    web_dir : Path
        The built web app (``web/dist``) served at ``/``, ``/view/{id}`` and
        ``/assets``.
    admin_token : str or None
        Operator token: sent like a key, it sees and manages every dataset.
    public : bool
        Everything open to everyone (one user on their own machine); off by
        default, when a dataset is visible only with a key for it.
    trusted_user_header : str or None
        Name of a header set by a single sign-on proxy in front of the
        service; when set, authors' names are taken from it (and only from it).
    request_timeout_s : float
        A request's headers must arrive within this many seconds, and its
        body may pause no longer (408, connection closed).
    max_header_kb, max_headers : int
        Largest request header block (KiB: target, names and values) and
        most header lines; more is 431.
    min_free_disk_mb : int
        Uploads are refused (507) while the data directory's disk would keep
        less than this many MiB free.
    allowed_hosts : str or None
        Comma-separated host names served (``*``: any); ``None``: the listen
        host plus ``localhost``, ``127.0.0.1`` and ``::1``. Others get 400
        (DNS rebinding).
    allowed_origins : str or None
        Comma-separated origins (``https://maps.example.org``) that may send
        state-changing requests besides the server's own (``*``: any).
    job_memory_mb : int
        Memory one conversion job may take (MiB), on top of its idle worker:
        inputs estimated above it are refused at upload, and the worker's
        address space is limited to it while the job runs.
    job_timeout_s : int
        CPU seconds one conversion job may use (the worker's ``RLIMIT_CPU``);
        a job also stops after twice this and a minute of wall-clock time.
    max_queued_per_client : int
        Datasets one client (owner key or address) may have queued or
        building at once; more uploads are answered 429.
    """

    model_config = SettingsConfigDict(env_prefix="ISOHYPSE_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    data_dir: Path = Path("data")
    database_url: str | None = None
    max_upload_mb: int = Field(default=2048, ge=1)
    thumbnail_cache_mb: int = Field(default=1024, ge=0)
    workers: int = Field(default=1, ge=1, le=64)
    demo: bool = True
    web_dir: Path = DEFAULT_WEB_DIR
    admin_token: str | None = Field(default=None, repr=False)
    public: bool = False
    trusted_user_header: str | None = None
    request_timeout_s: float = Field(default=30.0, gt=0, le=3600)
    max_header_kb: int = Field(default=64, ge=1, le=1024)
    max_headers: int = Field(default=100, ge=8, le=10_000)
    min_free_disk_mb: int = Field(default=1024, ge=0)
    allowed_hosts: str | None = None
    allowed_origins: str | None = None
    # 6 GiB a job: two workers stay well inside 24 GB beside the server.
    job_memory_mb: int = Field(default=6144, ge=64)
    job_timeout_s: int = Field(default=1800, ge=1)
    max_queued_per_client: int = Field(default=8, ge=1)

    @field_validator("data_dir", "web_dir")
    @classmethod
    def _absolute(cls, value: Path) -> Path:
        return value.expanduser().resolve()

    @field_validator("database_url", "trusted_user_header", "allowed_hosts", "allowed_origins")
    @classmethod
    def _empty_is_default(cls, value: str | None) -> str | None:
        return value or None

    @field_validator("admin_token")
    @classmethod
    def _strong_token(cls, value: str | None) -> str | None:
        if not value:
            return None
        if len(value) < 16:
            raise ValueError("the operator token must have at least 16 characters")
        return value

    @property
    def host_names(self) -> list[str]:
        """The host names served: ``allowed_hosts``, else the listen host and loopback."""
        if self.allowed_hosts is None:
            loopback = ["localhost", "127.0.0.1", "::1"]
            return ([] if self.host in ("0.0.0.0", "::", "") else [self.host]) + loopback
        return [h.strip() for h in self.allowed_hosts.split(",") if h.strip()]

    @property
    def origins(self) -> list[str]:
        """Extra origins allowed to change things (``allowed_origins`` split)."""
        return [o.strip() for o in (self.allowed_origins or "").split(",") if o.strip()]

    @property
    def max_upload_bytes(self) -> int:
        return self.max_upload_mb * 1024 * 1024

    @property
    def min_free_disk_bytes(self) -> int:
        return self.min_free_disk_mb * 1024 * 1024

    @property
    def job_memory_bytes(self) -> int:
        return self.job_memory_mb * 1024 * 1024

    @property
    def resolved_database_url(self) -> str:
        """The SQLAlchemy URL in use (SQLite in the data directory by default)."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{self.data_dir / 'isohypse.db'}"


def load_settings(**overrides: object) -> Settings:
    """Settings from the environment, with ``overrides`` (flags) on top.

    ``None`` values in ``overrides`` mean "flag not given" and are dropped, so
    the environment or the default applies. Invalid values raise
    :class:`InvalidParameter` with one line naming the setting.
    """
    from pydantic import ValidationError

    given = {k: v for k, v in overrides.items() if v is not None}
    try:
        return Settings(**given)  # type: ignore[arg-type]
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or "settings"
        raise InvalidParameter(f"invalid setting {where}: {first.get('msg')}") from None
