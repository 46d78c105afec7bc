"""Streaming multipart upload: the body goes to the file store as it arrives.

Starlette's form parsing would spool the whole file to a temporary file
before the route sees it, and cannot stop at a size limit. Here the request
stream is fed to python-multipart's push parser; the ``file`` part is written
through a :class:`~isohypse.store.files.UploadWriter` in blocks of about
1 MiB (off the event loop), so memory stays bounded whatever the file size,
and the upload stops with 413 as soon as it passes the limit.

What a hostile body can make the server hold is bounded here too: at most
:data:`MAX_PARTS` parts and :data:`FIELD_LIMIT` bytes per text field
(python-multipart bounds neither: two million tiny fields grew the server by
475 MB and kept the event loop busy for tens of seconds; it does bound each
part's headers, to 8 lines of about 4 KiB). Past a limit nothing more is
parsed; the rest of the body is read and dropped (up to :data:`DRAIN_BYTES`)
so the client sees the answer. An upload is refused with 507 when the data
directory's disk would keep less than the configured margin free, also when
the disk fills while it streams.
"""

from __future__ import annotations

import asyncio
import math
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from fastapi import Request
from python_multipart.multipart import MultipartParser, parse_options_header

from ..errors import InputError, InsufficientStorage, InvalidParameter, IsohypseError, LimitExceeded
from ..store import Dataset, Stores
from ..store.files import UploadWriter, safe_filename
from .limits import check_free_space, is_disk_full

FIELD_LIMIT = 4096  # bytes of a text field (name, sea_level)
#: Parts of one upload: file, name, sea_level, elevation_up, with room to spare.
MAX_PARTS = 16
FLUSH_BYTES = 1 << 20
#: How often (bytes written) free space is looked at again while a file streams.
SPACE_CHECK_BYTES = 64 << 20
#: Bytes still read (and dropped) after the limit so the client sees the 413
#: instead of a reset connection; beyond that the connection is dropped.
DRAIN_BYTES = 16 << 20

UPLOAD_OPENAPI: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {
                        "file": {
                            "type": "string",
                            "format": "binary",
                            "description": "The surface (any format `isohypse build` reads; "
                            "recognised by its name and content).",
                        },
                        "name": {"type": "string", "description": "Display name."},
                        "sea_level": {
                            "type": "number",
                            "description": "Elevation (m) of the shoreline; default 0.",
                        },
                        "elevation_up": {
                            "type": "boolean",
                            "description": "Values are elevations, positive up (ADCIRC depths "
                            "are positive down by default).",
                        },
                    },
                }
            }
        },
    }
}


class _Stop(Exception):
    """Raised from a parser callback to stop parsing once a limit is passed."""


@dataclass
class _Part:
    headers: dict[str, str] = field(default_factory=dict)
    name: str = ""
    filename: str | None = None
    text: bytearray = field(default_factory=bytearray)


class _Receiver:
    """python-multipart callbacks collecting fields and streaming the file."""

    def __init__(self, stores: Stores, dataset_id: str, limit: int) -> None:
        self.stores = stores
        self.dataset_id = dataset_id
        self.limit = limit
        self.part = _Part()
        self.header_field = bytearray()
        self.header_value = bytearray()
        self.fields: dict[str, str] = {}
        self.writer: UploadWriter | None = None
        self.filename: str | None = None
        self.file_done = False
        self.pending = bytearray()
        self.received = 0
        self.parts = 0
        self.error: Exception | None = None

    def callbacks(self) -> dict[str, Any]:
        return {
            "on_part_begin": self.on_part_begin,
            "on_header_field": lambda d, s, e: self.header_field.extend(d[s:e]),
            "on_header_value": lambda d, s, e: self.header_value.extend(d[s:e]),
            "on_header_end": self.on_header_end,
            "on_headers_finished": self.on_headers_finished,
            "on_part_data": self.on_part_data,
            "on_part_end": self.on_part_end,
        }

    def stop(self, error: Exception) -> None:
        self.error = error
        raise _Stop

    def on_part_begin(self) -> None:
        self.parts += 1
        if self.parts > MAX_PARTS:
            self.stop(LimitExceeded(f"more than {MAX_PARTS} parts in the form"))
        self.part = _Part()

    def on_header_end(self) -> None:
        key = self.header_field.decode("latin-1").strip().lower()
        self.part.headers[key] = self.header_value.decode("latin-1")
        self.header_field.clear()
        self.header_value.clear()

    def on_headers_finished(self) -> None:
        _, params = parse_options_header(self.part.headers.get("content-disposition", ""))
        self.part.name = params.get(b"name", b"").decode("utf-8", "replace")
        raw = params.get(b"filename")
        self.part.filename = raw.decode("utf-8", "replace") if raw is not None else None
        if self.part.name == "file" and self.writer is None and not self.file_done:
            self.filename = safe_filename(self.part.filename or "upload")
            self.writer = self.stores.files.open_upload(self.dataset_id, self.filename)

    def _is_file_part(self) -> bool:
        return self.part.name == "file" and self.writer is not None and not self.file_done

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self.error is not None:
            return
        if self._is_file_part():
            self.received += end - start
            if self.received > self.limit:
                self.error = LimitExceeded(
                    f"upload larger than the limit of {self.limit // (1024 * 1024)} MiB"
                )
                return
            self.pending.extend(data[start:end])
        else:
            self.part.text.extend(data[start:end])
            if len(self.part.text) > FIELD_LIMIT:
                self.stop(InvalidParameter(
                    f"form field {self.part.name[:40]!r} is longer than {FIELD_LIMIT} bytes"))

    def on_part_end(self) -> None:
        if self._is_file_part():
            self.file_done = True
        elif self.part.name and self.part.name != "file":
            self.fields[self.part.name] = self.part.text.decode("utf-8", "replace").strip()


def _options(fields: dict[str, str]) -> dict[str, Any]:
    options: dict[str, Any] = {}
    raw = fields.get("sea_level", "")
    if raw:
        try:
            sea_level = float(raw)
        except ValueError:
            raise InvalidParameter(f"sea_level must be a number, got {raw[:40]!r}") from None
        if not math.isfinite(sea_level):
            raise InvalidParameter("sea_level must be finite")
        options["sea_level"] = sea_level
    up = fields.get("elevation_up", "").lower()
    if up:
        if up not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
            raise InvalidParameter(f"elevation_up must be true or false, got {up[:40]!r}")
        options["elevation_up"] = up in ("1", "true", "yes", "on")
    return options


def _recognise(stores: Stores, dataset_id: str, filename: str, job_memory: int | None) -> None:
    """Refuse at once a file no reader takes (415), that is not what its name says
    (422), or whose header says it needs more memory than a job may take (413).

    Only the name and the headers are looked at; the full read happens in
    the build, whose errors fail the job with their message.
    """
    from ..limits import refuse_over
    from ..readers import detect, estimate

    path = stores.files.source_path(dataset_id, filename)
    try:
        detect(path)
        refuse_over(estimate(path), job_memory, setting="ISOHYPSE_JOB_MEMORY_MB")
    except IsohypseError as exc:
        raise type(exc)(f"{filename}: {exc}") from None


async def _stream_body(request: Request, parser: MultipartParser, rx: _Receiver,
                       disk: Path | None, min_free: int, declared: int) -> None:
    """Feed the body to ``parser``; past a limit, read and drop the rest (up to DRAIN_BYTES)."""
    drained = 0
    checked = 0
    async for chunk in request.stream():
        if rx.error is not None:
            drained += len(chunk)
            if drained > DRAIN_BYTES:
                break
            continue
        try:
            parser.write(chunk)
        except _Stop:
            continue
        except OSError:
            raise  # opening the upload file failed: the disk, not the body
        except Exception as exc:  # python-multipart's FormParserError and friends
            raise InvalidParameter(f"malformed multipart body: {exc}") from None
        if rx.writer is not None and len(rx.pending) >= FLUSH_BYTES:
            block = bytes(rx.pending)
            rx.pending.clear()
            await asyncio.to_thread(rx.writer.write, block)
            if disk is not None and rx.writer.size - checked >= SPACE_CHECK_BYTES:
                # others write too (builds, thumbnails): look again as the file grows
                checked = rx.writer.size
                check_free_space(disk, min_free, max(0, declared - rx.received))


async def receive_upload(request: Request, stores: Stores, limit: int, *,
                         disk: Path | None = None, min_free: int = 0,
                         job_memory: int | None = None, client: str | None = None) -> Dataset:
    """Stream a ``multipart/form-data`` upload into a new queued dataset.

    Parameters
    ----------
    request : Request
    stores : Stores
    limit : int
        Largest file in bytes.
    disk : Path, optional
        A folder on the disk uploads are written to (the data directory);
        with ``min_free``, the upload is refused while less is free.
    min_free : int
        Bytes that must stay free on ``disk`` after the upload.

    Raises
    ------
    LimitExceeded
        The body is larger than ``limit`` bytes, or has more than
        :data:`MAX_PARTS` parts (answered 413).
    InsufficientStorage
        The disk keeps less than ``min_free`` free, or fills up (answered 507).
    InvalidParameter, InputError
        Not multipart, no ``file`` field, empty file, malformed fields.
    UnsupportedFormat
        No reader recognises the file by its name or content (answered 415).
    RequestTimeout
        The body stopped arriving (raised by :class:`~.limits.BodyTimeout`).

    ``job_memory`` is the budget of the conversion job (larger estimates are
    refused, 413); ``client`` is recorded in the options (queue fairness).
    """
    ctype, params = parse_options_header(request.headers.get("content-type", ""))
    boundary = params.get(b"boundary")
    if ctype != b"multipart/form-data" or not boundary:
        raise InvalidParameter("expected a multipart/form-data body with the file in field 'file'")
    raw = request.headers.get("content-length", "")
    declared = int(raw) if raw.isdigit() else 0
    if declared > limit + 64 * 1024:
        raise LimitExceeded(f"upload larger than the limit of {limit // (1024 * 1024)} MiB")
    if disk is not None:
        check_free_space(disk, min_free, declared)

    dataset_id = uuid.uuid4().hex
    rx = _Receiver(stores, dataset_id, limit)
    parser = MultipartParser(boundary, cast(Any, rx.callbacks()))
    try:
        try:
            await _stream_body(request, parser, rx, disk, min_free, declared)
            if rx.error is not None:
                raise rx.error
            parser.finalize()
            if rx.writer is None or not rx.file_done:
                raise InvalidParameter("no file in form field 'file'")
            if rx.pending:
                await asyncio.to_thread(rx.writer.write, bytes(rx.pending))
                rx.pending.clear()
            if rx.writer.size == 0:
                raise InputError("the uploaded file is empty")
            options = _options(rx.fields)
            if client is not None:
                options["client"] = client
            size = await asyncio.to_thread(rx.writer.commit)
        except OSError as exc:
            if is_disk_full(exc):
                raise InsufficientStorage(
                    "the server's disk is full; delete datasets or try later") from None
            raise
    except BaseException:
        if rx.writer is not None:
            await asyncio.to_thread(rx.writer.abort)
        raise
    assert rx.filename is not None
    try:
        await asyncio.to_thread(_recognise, stores, dataset_id, rx.filename, job_memory)
    except BaseException:
        await asyncio.to_thread(stores.files.delete, dataset_id)
        raise
    name = rx.fields.get("name") or rx.filename.rsplit(".", 1)[0] or rx.filename
    try:
        return await asyncio.to_thread(
            stores.datasets.create,
            dataset_id,
            name=name[:200],
            filename=rx.filename,
            size_bytes=size,
            options=options,
        )
    except BaseException:
        await asyncio.to_thread(stores.files.delete, dataset_id)
        raise
