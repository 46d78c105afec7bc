"""Persistence behind narrow interfaces: the dataset repository and the file store.

:func:`open_stores` builds both from :class:`~isohypse.settings.Settings`;
the server and each worker process call it for themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..settings import Settings
from .annotations import AnnotationRepository
from .datasets import Dataset, DatasetRepository
from .db import make_engine, migrate, quick_check
from .files import FileStore, LocalFileStore
from .shares import Share, ShareRepository

__all__ = [
    "AnnotationRepository", "Dataset", "DatasetRepository", "FileStore", "LocalFileStore",
    "Share", "ShareRepository", "Stores", "open_stores",
]


@dataclass
class Stores:
    datasets: DatasetRepository
    files: FileStore
    shares: ShareRepository
    annotations: AnnotationRepository

    def close(self) -> None:
        self.datasets.engine.dispose()


def open_stores(settings: Settings, *, run_migrations: bool = False, pool: bool = True) -> Stores:
    """The repository and file store configured by ``settings``.

    ``run_migrations`` checks a SQLite file's pages (``PRAGMA quick_check``)
    and upgrades the schema first (an app does this once at start, unless
    ``isohypse serve`` checked before it listened; the command-line tools
    each time; worker processes never). A database
    that cannot be used raises one :class:`~isohypse.errors.DatabaseUnavailable`
    line; ``isohypse serve`` has checked more before it got here
    (:func:`isohypse.store.startup.check_stores`).
    """
    files = LocalFileStore(settings.data_dir)
    engine = make_engine(settings.resolved_database_url, pool=pool)
    if run_migrations:
        try:
            quick_check(engine)
            migrate(engine)
        except BaseException:
            engine.dispose()
            raise
    return Stores(datasets=DatasetRepository(engine), files=files, shares=ShareRepository(engine),
                  annotations=AnnotationRepository(engine))
