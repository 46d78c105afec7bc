"""Keys to datasets: the owner key and share links (docs/collaboration.md).

A key is ``ihk_`` plus 43 base64url characters (32 random bytes). Only its
SHA-256 is stored: the key carries 256 random bits, so a fast hash is as
strong as a slow one here, and a lookup is one indexed equality. The key is
returned once, by :meth:`ShareRepository.create`, and never again.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
import uuid
from dataclasses import asdict, dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import Engine, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import sessionmaker

from ..errors import InvalidParameter, NotFound
from .models import ServiceStateRow, ShareRow
from .rows import aware, iso_or_none

ROLES = ("view", "edit", "owner")
KEY_PREFIX = "ihk_"
KEY_RE = re.compile(r"^ihk_[A-Za-z0-9_-]{43}$")
SECRET_KEY = "signing_secret"
MAX_EXPIRY_S = 10 * 365 * 86400


def new_key() -> str:
    """A fresh key: 32 random bytes, base64url, with the ``ihk_`` prefix."""
    return KEY_PREFIX + secrets.token_urlsafe(32)


def key_hash(key: str) -> str:
    return hashlib.sha256(key.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Share:
    """A key's record, without the key."""

    id: str
    dataset_id: str
    role: str
    label: str
    created_at: str | None
    expires_at: str | None
    revoked_at: str | None
    active: bool

    @classmethod
    def from_row(cls, row: ShareRow, now: datetime) -> Share:
        expires = aware(row.expires_at) if row.expires_at is not None else None
        active = row.revoked_at is None and (expires is None or expires > now)
        return cls(id=row.id, dataset_id=row.dataset_id, role=row.role, label=row.label,
                   created_at=iso_or_none(row.created_at), expires_at=iso_or_none(row.expires_at),
                   revoked_at=iso_or_none(row.revoked_at), active=active)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class ShareRepository:
    """Share rows over a SQLAlchemy engine (SQLite or PostgreSQL)."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._sessions = sessionmaker(engine, expire_on_commit=False)

    def create(self, dataset_id: str, *, role: str, label: str,
               expires_in_s: float | None = None) -> tuple[Share, str]:
        """A new key for ``dataset_id``; returns its record and the key (shown once)."""
        if role not in ROLES:
            raise InvalidParameter(f"role must be one of {', '.join(ROLES)}, got {role!r}")
        label = label.strip()
        if not label or len(label) > 200:
            raise InvalidParameter("a share needs a label of 1 to 200 characters")
        now = datetime.now(UTC)
        expires = None
        if expires_in_s is not None:
            if not 60 <= expires_in_s <= MAX_EXPIRY_S:
                raise InvalidParameter("expires_in_s must be between 60 s and 10 years")
            expires = now + timedelta(seconds=float(expires_in_s))
        key = new_key()
        row = ShareRow(id=uuid.uuid4().hex, dataset_id=dataset_id, role=role, label=label,
                       key_hash=key_hash(key), created_at=now, expires_at=expires,
                       revoked_at=None)
        with self._sessions() as s, s.begin():
            s.add(row)
        return Share.from_row(row, now), key

    def list_for(self, dataset_id: str) -> list[Share]:
        now = datetime.now(UTC)
        with self._sessions() as s:
            rows = s.scalars(select(ShareRow).where(ShareRow.dataset_id == dataset_id)
                             .order_by(ShareRow.created_at))
            return [Share.from_row(r, now) for r in rows]

    def get(self, share_id: str) -> Share | None:
        with self._sessions() as s:
            row = s.get(ShareRow, share_id)
            return Share.from_row(row, datetime.now(UTC)) if row is not None else None

    def revoke(self, dataset_id: str, share_id: str) -> Share:
        now = datetime.now(UTC)
        with self._sessions() as s, s.begin():
            row = s.get(ShareRow, share_id)
            if row is None or row.dataset_id != dataset_id:
                raise NotFound(f"no share {share_id!r} on this dataset")
            if row.role == "owner":
                raise InvalidParameter("the owner key cannot be revoked")
            if row.revoked_at is None:
                row.revoked_at = now
            return Share.from_row(row, now)

    def active_by_hash(self, hashes: list[str]) -> list[Share]:
        """The active shares whose key hashes are given (revoked and expired left out)."""
        if not hashes:
            return []
        now = datetime.now(UTC)
        with self._sessions() as s:
            rows = s.scalars(select(ShareRow).where(ShareRow.key_hash.in_(hashes)))
            return [sh for sh in (Share.from_row(r, now) for r in rows) if sh.active]

    # -- the signing secret of signed URLs ------------------------------------

    def signing_secret(self) -> bytes:
        """The server's HMAC secret, made once and kept in the database (all replicas share it)."""
        with self._sessions() as s:
            row = s.get(ServiceStateRow, SECRET_KEY)
            if row is not None:
                return bytes.fromhex(row.value)
        try:
            with self._sessions() as s, s.begin():
                s.add(ServiceStateRow(key=SECRET_KEY, value=secrets.token_hex(32)))
        except IntegrityError:
            pass  # another process made it first: use theirs
        with self._sessions() as s:
            row = s.get(ServiceStateRow, SECRET_KEY)
            assert row is not None
            return bytes.fromhex(row.value)


def sign(secret: bytes, dataset_id: str, share_id: str, scope: str, expires: int) -> str:
    """HMAC-SHA256 of what a signed URL grants, as 32 hex characters (128 bits)."""
    message = f"{dataset_id}\n{share_id}\n{scope}\n{expires}".encode()
    return hmac.new(secret, message, hashlib.sha256).hexdigest()[:32]


def signature_ok(secret: bytes, dataset_id: str, share_id: str, scope: str, expires: int,
                 signature: str) -> bool:
    return hmac.compare_digest(sign(secret, dataset_id, share_id, scope, expires), signature)
