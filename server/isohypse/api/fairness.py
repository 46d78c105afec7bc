"""Queue fairness: how many conversion jobs one client may have waiting.

A client is the owner key it presents (the first of its keys), else its
address: an uploader who holds no key yet is known by where it connects
from. Only a hash of either is stored, in the dataset's ``options``, so the
database holds neither a key nor an address. The operator token is not
bounded.
"""

from __future__ import annotations

import hashlib
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

from fastapi import Request

from ..errors import QueueFull
from ..settings import Settings
from ..store import Stores
from .access import Principal


def client_of(request: Request, principal: Principal) -> str:
    """A stable, opaque name of the caller: its first key's hash, else its address's."""
    if principal.key_hashes:
        return "key:" + principal.key_hashes[0][:16]
    host = request.client.host if request.client else "unknown"
    return "ip:" + hashlib.sha256(host.encode()).hexdigest()[:16]


class UploadsInFlight:
    """Uploads of each client between the share check and their dataset's row.

    Uploads sent at once all pass a check of the stored queue before any of
    them is stored; counting those still arriving closes that gap. Used on
    the event loop only (one thread), so a plain counter suffices.
    """

    def __init__(self) -> None:
        self._count: Counter[str] = Counter()

    def others(self, client: str) -> int:
        """Uploads of ``client`` in flight besides the caller's own."""
        return self._count[client] - 1

    @contextmanager
    def arriving(self, client: str) -> Iterator[None]:
        """Count one upload of ``client`` until its dataset is stored (or it fails)."""
        self._count[client] += 1
        try:
            yield
        finally:
            self._count[client] -= 1
            if not self._count[client]:
                del self._count[client]


def check_queue_share(stores: Stores, settings: Settings, principal: Principal, client: str,
                      arriving: int = 0) -> None:
    """Refuse another upload from a client with ``max_queued_per_client`` jobs waiting.

    ``arriving`` counts the client's other uploads not stored yet
    (:class:`UploadsInFlight`). Runs before the body is read, so a refused
    upload costs no disk. Blocking (one query): call it in a thread.

    Raises
    ------
    QueueFull
        Answered 429 with the reason.
    """
    if principal.admin and not settings.public:
        return  # the operator token
    limit = settings.max_queued_per_client
    waiting = stores.datasets.count_waiting(client) + arriving
    if waiting >= limit:
        raise QueueFull(
            f"you already have {waiting} uploads arriving or waiting to be built (the limit is {limit}, "
            "ISOHYPSE_MAX_QUEUED_PER_CLIENT): upload again when one is done"
        )
