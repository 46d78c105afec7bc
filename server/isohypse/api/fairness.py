"""Queue fairness: how many conversion jobs one client may have waiting.

A client is the owner key it presents (the first of its keys), else its
address: an uploader who holds no key yet is known by where it connects
from. Only a hash of either is stored, in the dataset's ``options``, so the
database holds neither a key nor an address. The operator token is not
bounded.
"""

from __future__ import annotations

import hashlib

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


def check_queue_share(stores: Stores, settings: Settings, principal: Principal, client: str) -> None:
    """Refuse another upload from a client with ``max_queued_per_client`` jobs waiting.

    Runs before the body is read, so a refused upload costs no disk.
    Blocking (one query): call it in a thread.

    Raises
    ------
    QueueFull
        Answered 429 with the reason.
    """
    if principal.admin and not settings.public:
        return  # the operator token
    limit = settings.max_queued_per_client
    waiting = stores.datasets.count_waiting(client)
    if waiting >= limit:
        raise QueueFull(
            f"you already have {waiting} uploads waiting to be built (the limit is {limit}, "
            "ISOHYPSE_MAX_QUEUED_PER_CLIENT): upload again when one is done"
        )
