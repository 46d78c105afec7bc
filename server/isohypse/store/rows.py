"""Small conversions every repository needs between rows and plain values."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any, cast

from sqlalchemy import CursorResult


def utc_now() -> datetime:
    return datetime.now(UTC)


def aware(value: datetime) -> datetime:
    """``value`` in UTC; SQLite hands back naive datetimes, which were UTC."""
    if value.tzinfo is None:
        value = value.replace(tzinfo=UTC)
    return value.astimezone(UTC)


def iso(value: datetime) -> str:
    return aware(value).isoformat()


def iso_or_none(value: datetime | None) -> str | None:
    return iso(value) if value is not None else None


def parse_time(value: Any) -> datetime | None:
    """An ISO 8601 string as an aware UTC datetime (naive means UTC); None if it is not one."""
    if not isinstance(value, str):
        return None
    try:
        return aware(datetime.fromisoformat(value))
    except ValueError:
        return None


def rowcount(result: Any) -> int:
    """Rows an UPDATE or DELETE hit."""
    return int(cast(CursorResult[Any], result).rowcount)
