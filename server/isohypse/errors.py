"""Exception types of Isohypse.

Every error a user can cause is an :class:`IsohypseError`; its subclass says
what went wrong, and ``api/errors.py`` maps each subclass to one HTTP status,
the CLI maps them all to exit code 2. Anything else is a bug and may show a
traceback.
"""

from __future__ import annotations

from typing import Any


class IsohypseError(Exception):
    """Base of all errors caused by input, configuration or requests."""


class InputError(IsohypseError):
    """A file cannot be read as a surface: malformed, truncated, unsupported."""


class UnsupportedFormat(InputError):
    """The file's name and content match no reader."""


class LimitExceeded(IsohypseError):
    """A request or file goes past a configured limit (size, count, memory)."""


class InsufficientStorage(IsohypseError):
    """The data directory's disk has less free space than the configured margin."""


class NotFound(IsohypseError):
    """A dataset, tile or other named thing does not exist."""


class Forbidden(IsohypseError):
    """The caller may see this dataset but not do this (e.g. write with a view link)."""


class Conflict(IsohypseError):
    """The request does not fit the current state (e.g. dataset not ready).

    ``current`` is the record as stored when a write named a stale version
    (the API answers it beside the message, so the client can show both).
    """

    def __init__(self, message: str = "", *, current: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.current = current


class InvalidParameter(IsohypseError):
    """A parameter (view state, size, option) is malformed or out of range."""


class DatabaseUnavailable(IsohypseError):
    """The database cannot be used: unreachable, damaged, another program's, or not this data's.

    Raised at start (and by the command-line tools that open the stores) with
    one line naming the database, password hidden, and what to do.
    """
