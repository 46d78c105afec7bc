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


class HeadersTooLarge(LimitExceeded):
    """A request's header block goes past the size or count limit."""


class RequestTimeout(IsohypseError):
    """A request's headers or body stopped arriving before it was complete."""


class InsufficientStorage(IsohypseError):
    """The data directory's disk has less free space than the configured margin."""


class QueueFull(LimitExceeded):
    """One client already has as many conversion jobs waiting as it may."""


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


class Unavailable(IsohypseError):
    """The service cannot do this now, through no fault of the request (render queue
    full, no OpenGL on the machine); ``retry_after`` is the seconds worth waiting,
    ``None`` when waiting will not help.
    """

    def __init__(self, message: str = "", *, retry_after: int | None = None) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class UnknownHost(IsohypseError):
    """The request names a host this server does not serve (``--allowed-hosts``):
    what DNS rebinding looks like from here.
    """
