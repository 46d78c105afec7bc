"""``/api/datasets/{id}/shares`` and ``signed-url``: the owner's links, and plain URLs.

A share link carries its key in the URL fragment, which browsers never send;
a signed URL is for where only a plain URL works (an image in a report): it
carries an expiring HMAC derived from a share, never a key.
"""

from __future__ import annotations

import asyncio
import time
from datetime import UTC, datetime
from urllib.parse import urlencode, urlsplit

from fastapi import APIRouter, Response

from ...errors import Forbidden, InvalidParameter
from ...store.shares import sign
from ..access import PrincipalDep, forget_access, requires
from ..deps import ServicesDep
from ..models import ShareCreated, ShareIn, ShareList, ShareOut, SignedUrlIn, SignedUrlOut

router = APIRouter(tags=["sharing"])


@router.get("/api/datasets/{dataset_id}/shares", response_model=ShareList,
            openapi_extra=requires("owner"))
async def list_shares(dataset_id: str, services: ServicesDep) -> ShareList:
    """The dataset's keys (the owner key and every share link), never the keys themselves."""
    rows = await asyncio.to_thread(services.stores.shares.list_for, dataset_id)
    return ShareList(shares=[ShareOut(**s.to_dict()) for s in rows])


@router.post("/api/datasets/{dataset_id}/shares", response_model=ShareCreated,
             status_code=201, openapi_extra=requires("owner"))
async def create_share(dataset_id: str, body: ShareIn, services: ServicesDep) -> ShareCreated:
    """A new link granting ``view`` or ``edit``; its key is in the answer, this once."""
    share, key = await asyncio.to_thread(
        services.stores.shares.create, dataset_id, role=body.role, label=body.label,
        expires_in_s=body.expires_in_s)
    return ShareCreated(**share.to_dict(), key=key, link=f"/view/{dataset_id}#key={key}")


@router.delete("/api/datasets/{dataset_id}/shares/{share_id}", status_code=204,
               openapi_extra=requires("owner"))
async def revoke_share(dataset_id: str, share_id: str, services: ServicesDep) -> Response:
    """Revoke a link: its key, and URLs signed from it, stop working at once."""
    await asyncio.to_thread(services.stores.shares.revoke, dataset_id, share_id)
    forget_access(services)
    return Response(status_code=204)


def _scope(path: str) -> str:
    if path == "thumbnail.png":
        return "thumbnail"
    if path == "tiles" or path.startswith("tiles/"):
        return "tiles"
    raise InvalidParameter("path must be 'thumbnail.png?...' or 'tiles/...'")


@router.post("/api/datasets/{dataset_id}/signed-url", response_model=SignedUrlOut,
             openapi_extra=requires("view"))
async def signed_url(dataset_id: str, body: SignedUrlIn, services: ServicesDep,
                     principal: PrincipalDep) -> SignedUrlOut:
    """A plain URL that opens a thumbnail or the tiles without a key, until it expires."""
    parts = urlsplit(body.path)
    if parts.scheme or parts.netloc or ".." in parts.path:
        raise InvalidParameter("path must be relative to the dataset")
    scope = _scope(parts.path.lstrip("/"))
    if principal.share_id is not None:
        kid = principal.share_id
    elif principal.admin and services.settings.admin_token:
        kid = "operator"
    else:
        raise Forbidden("signed URLs are made from a key of this dataset")
    expires = int(time.time()) + body.expires_in_s
    secret = await asyncio.to_thread(services.stores.shares.signing_secret)
    sig = sign(secret, dataset_id, kid, scope, expires)
    prefix = (f"/api/datasets/{dataset_id}/thumbnail.png" if scope == "thumbnail"
              else f"/tiles/{dataset_id}/{parts.path.lstrip('/')[len('tiles/'):]}")
    query = "&".join(q for q in (parts.query, urlencode({"exp": expires, "kid": kid, "sig": sig}))
                     if q)
    return SignedUrlOut(url=f"{prefix}?{query}",
                        expires_at=datetime.fromtimestamp(expires, UTC).isoformat())
