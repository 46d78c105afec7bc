"""Who may do what: the one place where every request's access is decided.

Each route declares its level with ``openapi_extra=requires(level)``;
:func:`authorize`, included with every router by :mod:`isohypse.api.app`,
reads the declaration of the matched route, resolves the caller's keys into a
:class:`Principal` and refuses what the level does not allow. A route
without a declaration is refused (fail closed); ``tests/test_access.py``
walks the route table to prove that none forgot.

Levels:

``public``
    anyone (health, the web app's pages and assets).
``create``
    anyone may upload; the upload answer carries the owner key.
``list``
    anyone; the route lists only what :func:`listing_roles` allows.
``view`` / ``edit`` / ``owner``
    a route of one dataset (path parameter ``dataset_id``): the caller's best
    role on that dataset must be at least this. No role at all is 404, the
    same answer as for a dataset that does not exist; a role too low is 403.
``admin``
    the operator token only.

Roles come from keys (``Authorization: Bearer`` and ``X-Isohypse-Key``,
docs/collaboration.md), from the operator token, from a signed URL
(``view`` on thumbnails and tiles), or from a public dataset (``view``).
``--public`` makes everyone the operator.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import re
import time
import unicodedata
from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import Depends, Request

from ..errors import Forbidden, NotFound
from ..settings import Settings
from ..store.datasets import Dataset
from ..store.files import ID_RE
from ..store.shares import KEY_RE, key_hash, signature_ok
from .deps import Services, get_services

LEVELS = ("public", "create", "list", "view", "edit", "owner", "admin")
#: Roles on one dataset, weakest first.
RANK = {"public": 1, "view": 1, "edit": 2, "owner": 3, "admin": 4}
ACCESS_KEY = "x-isohypse-access"
MAX_KEYS = 500
#: How long a resolved (dataset, keys) -> role answer is reused. Revocation in
#: this process clears it at once; another replica sees it within this time.
CACHE_S = 1.0
#: Path families a signed URL may open, by the scope it was signed for.
SIGNED_SCOPES = {"thumbnail": "/api/datasets/{dataset_id}/thumbnail.png",
                 "tiles": "/tiles/{dataset_id}/{path:path}"}
MAX_SIGNED_S = 7 * 86400
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def requires(level: str) -> dict[str, Any]:
    """``openapi_extra`` of a route whose access level is ``level`` (one of :data:`LEVELS`)."""
    if level not in LEVELS:
        raise ValueError(f"unknown access level {level!r}")
    return {ACCESS_KEY: level}


@dataclass(frozen=True)
class Principal:
    """The caller as the access check resolved it.

    ``role`` is the caller's role on the route's dataset (``None`` outside a
    dataset route); ``share_id`` the key it came from; ``user`` the display
    name that writes record as author.
    """

    role: str | None
    share_id: str | None
    user: str
    dataset_id: str | None
    admin: bool
    key_hashes: tuple[str, ...] = field(default=(), repr=False)


def route_level(request: Request) -> str | None:
    route = request.scope.get("route")
    extra = getattr(route, "openapi_extra", None) or {}
    level = extra.get(ACCESS_KEY)
    return level if isinstance(level, str) else None


def presented_keys(request: Request) -> list[str]:
    """Every well-formed key or token in the two key headers (at most :data:`MAX_KEYS`)."""
    found: list[str] = []
    auth = request.headers.get("authorization", "")
    if auth[:7].lower() == "bearer ":
        found.append(auth[7:].strip())
    for part in request.headers.get("x-isohypse-key", "").split(",")[:MAX_KEYS]:
        if part.strip():
            found.append(part.strip())
    return found


def display_name(request: Request, settings: Settings) -> str:
    """The author's name: the trusted proxy header when configured, else the typed one."""
    if settings.trusted_user_header:
        raw = request.headers.get(settings.trusted_user_header, "")
    else:
        raw = request.headers.get("x-isohypse-user", "")
    # Header bytes arrive as latin-1; the page sends UTF-8 percent-encoded or plain.
    with contextlib.suppress(UnicodeError):
        raw = raw.encode("latin-1").decode("utf-8")
    name = unicodedata.normalize("NFC", _CONTROL.sub("", raw)).strip()[:80]
    return name or "anonymous"


def _is_admin(settings: Settings, keys: list[str]) -> bool:
    token = settings.admin_token
    if token is None:
        return False
    return any(hmac.compare_digest(k.encode(), token.encode()) for k in keys)


class RoleCache:
    """Short-lived answers of (dataset, key hashes) -> (dataset, role, share id)."""

    def __init__(self) -> None:
        self._entries: dict[tuple[str, tuple[str, ...]], tuple[float, Any]] = {}

    def get(self, key: tuple[str, tuple[str, ...]]) -> Any:
        hit = self._entries.get(key)
        if hit is None or time.monotonic() - hit[0] > CACHE_S:
            return None
        return hit[1]

    def put(self, key: tuple[str, tuple[str, ...]], value: Any) -> None:
        if len(self._entries) > 10000:
            self._entries.clear()
        self._entries[key] = (time.monotonic(), value)

    def clear(self) -> None:
        self._entries.clear()


def role_cache(services: Services) -> RoleCache:
    cache = services.extensions.get("role-cache")
    if cache is None:
        cache = services.extensions["role-cache"] = RoleCache()
    assert isinstance(cache, RoleCache)
    return cache


def forget_access(services: Services) -> None:
    """Drop cached roles (a key was revoked or a dataset deleted): effective at once."""
    role_cache(services).clear()


def _resolve(services: Services, dataset_id: str,
             hashes: tuple[str, ...]) -> tuple[Dataset | None, str | None, str | None]:
    ds = services.stores.datasets.get(dataset_id)
    if ds is None:
        return None, None, None
    best: tuple[int, str | None, str | None] = (0, None, None)
    for share in services.stores.shares.active_by_hash(list(hashes)):
        if share.dataset_id == dataset_id and RANK[share.role] > best[0]:
            best = (RANK[share.role], share.role, share.id)
    if best[1] is None and ds.visibility == "public":
        return ds, "public", None
    return ds, best[1], best[2]


def _signed_role(services: Services, request: Request, dataset_id: str) -> tuple[str, str] | None:
    q = request.query_params
    sig, kid, exp = q.get("sig"), q.get("kid"), q.get("exp")
    if not (sig and kid and exp and exp.isdigit()):
        return None
    route = request.scope.get("route")
    path = getattr(route, "path", None)
    scope = next((s for s, p in SIGNED_SCOPES.items() if p == path), None)
    if scope is None or int(exp) < time.time():
        return None
    secret = services.stores.shares.signing_secret()
    if not signature_ok(secret, dataset_id, kid, scope, int(exp), sig):
        return None
    if kid == "operator":
        return ("view", kid) if services.settings.admin_token else None
    share = services.stores.shares.get(kid)
    if share is None or not share.active or share.dataset_id != dataset_id:
        return None
    return "view", kid


def hidden(dataset_id: str) -> NotFound:
    """The answer for a dataset the caller may not know about: as if it did not exist."""
    return NotFound(f"no dataset {dataset_id!r}")


async def authorize(request: Request, services: Annotated[Services, Depends(get_services)]) -> None:
    """Decide the request's access and leave the :class:`Principal` on ``request.state``."""
    level = route_level(request)
    if level is None:
        raise Forbidden("this route declares no access level")
    settings = services.settings
    keys = presented_keys(request)
    user = display_name(request, settings)
    admin = settings.public or _is_admin(settings, keys)
    hashes = tuple(sorted({key_hash(k) for k in keys if KEY_RE.match(k)}))
    dataset_id = request.path_params.get("dataset_id")
    if level in ("public", "create", "list"):
        request.state.principal = Principal(None, None, user, None, admin, hashes)
        return
    if level == "admin":
        if not admin:
            raise Forbidden("this needs the operator token")
        request.state.principal = Principal("admin", None, user, None, True, hashes)
        return
    if not isinstance(dataset_id, str):
        raise Forbidden("this route declares a dataset level without a dataset")
    if not ID_RE.match(dataset_id):
        raise hidden(dataset_id)
    cache = role_cache(services)
    cached = cache.get((dataset_id, hashes))
    if cached is None:
        cached = await asyncio.to_thread(_resolve, services, dataset_id, hashes)
        cache.put((dataset_id, hashes), cached)
    ds, role, share_id = cached
    if ds is None:
        raise hidden(dataset_id)
    if admin:
        role, share_id = "admin", None
    elif RANK.get(role or "", 0) < RANK["view"] or role == "public":
        signed = await asyncio.to_thread(_signed_role, services, request, dataset_id)
        if signed is not None:
            role, share_id = signed
    if role is None:
        raise hidden(dataset_id)
    if RANK[role] < RANK[level]:
        if level == "owner":
            raise Forbidden("only the dataset's owner may do this")
        raise Forbidden("this link may only look at the dataset, not change it")
    request.state.principal = Principal(role, share_id, user, dataset_id, admin, hashes)


def principal_of(request: Request) -> Principal:
    """The :class:`Principal` that :func:`authorize` left on the request."""
    principal = getattr(request.state, "principal", None)
    if not isinstance(principal, Principal):
        raise Forbidden("the access check did not run for this route")
    return principal


async def get_principal(request: Request) -> Principal:
    return principal_of(request)


PrincipalDep = Annotated[Principal, Depends(get_principal)]


def listing_roles(services: Services, principal: Principal) -> dict[str, str] | None:
    """The caller's role on each dataset its keys open; None for the operator (all).

    A caller lists these datasets and the public ones: see :func:`listed_role`.
    With ``--public`` everyone is the operator.
    """
    if principal.admin:
        return None
    roles: dict[str, str] = {}
    for share in services.stores.shares.active_by_hash(list(principal.key_hashes)):
        if RANK[share.role] > RANK.get(roles.get(share.dataset_id, ""), 0):
            roles[share.dataset_id] = share.role
    return roles


async def listing_roles_cached(services: Services, principal: Principal) -> dict[str, str] | None:
    """:func:`listing_roles`, reused for :data:`CACHE_S` like every role answer.

    A caller without keys opens no dataset of its own (no query at all);
    revocation in this process (:func:`forget_access`) is effective at once.
    The answer is shared: do not change it.
    """
    if principal.admin:
        return None
    if not principal.key_hashes:
        return {}
    cache = role_cache(services)
    key = ("", principal.key_hashes)  # "": no dataset id is empty
    roles = cache.get(key)
    if roles is None:
        roles = await asyncio.to_thread(listing_roles, services, principal)
        cache.put(key, roles)
    assert isinstance(roles, dict)
    return roles


def listed_role(roles: dict[str, str] | None, dataset_id: str) -> str:
    """The role shown beside a listed dataset, for ``roles`` of :func:`listing_roles`."""
    if roles is None:
        return "admin"
    return roles.get(dataset_id) or "public"
