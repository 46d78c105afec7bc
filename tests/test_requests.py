"""Bounded requests: header blocks, multipart parts, stalled bodies, a nearly full disk, listing pages.

The protocol-level cases (headers, timeouts) run against a real
``isohypse serve`` over raw sockets, since only uvicorn sees them; the rest
through the ASGI client. Each asserts the status, the one-line message, the
time to answer and that nothing is left behind (``.partial`` files,
descriptors, server memory where a body could make it grow).
"""

from __future__ import annotations

import asyncio
import errno
import os
import re
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import update

from conftest import free_port
from isohypse.api.listing import (
    CoalescedRead,
    ListingGate,
    Page,
    PageCache,
    decode_cursor,
    etag_matches,
)
from isohypse.api.upload import FIELD_LIMIT, MAX_PARTS
from isohypse.errors import InvalidParameter
from isohypse.store import open_stores
from isohypse.store.models import DatasetRow
from isohypse.store.rows import utc_now
from service_support import ServerProcess, run_with_client, server, test_settings

OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\n"
B = "xXtestXx"
TIMEOUT_S = 2.0


def rss_kb(pid: int) -> int:
    m = re.search(r"VmRSS:\s+(\d+) kB", Path(f"/proc/{pid}/status").read_text())
    assert m
    return int(m.group(1))


def fds(pid: int) -> int:
    """The server's open sockets and upload files: what a stalled upload holds.

    Pipes to job workers come and go as workers are recycled, so they are
    not counted.
    """
    n = 0
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:  # closed meanwhile
            continue
        n += target.startswith("socket:") or "/uploads/" in target
    return n


def leftovers(data_dir: Path) -> list[Path]:
    return sorted(p for p in (data_dir / "uploads").rglob("*") if p.is_file())


def multipart_head(port: int, length: int) -> bytes:
    return (f"POST /api/datasets HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
            f"Content-Type: multipart/form-data; boundary={B}\r\n"
            f"Content-Length: {length}\r\n\r\n").encode()


def field(name: str, value: bytes, extra_headers: str = "") -> bytes:
    return (f"--{B}\r\nContent-Disposition: form-data; name=\"{name}\"\r\n{extra_headers}\r\n"
            ).encode() + value + b"\r\n"


def file_part(content: bytes = OBJ, filename: str = "t.obj") -> bytes:
    return (f"--{B}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{filename}\"\r\n"
            f"Content-Type: application/octet-stream\r\n\r\n").encode() + content + b"\r\n"


END = f"--{B}--\r\n".encode()


def answer(sock: socket.socket, timeout: float = 15.0) -> tuple[int, dict[str, str], bytes]:
    """Read one HTTP answer: (status, lower-cased headers, body)."""
    sock.settimeout(timeout)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        assert chunk, f"connection closed without an answer: {data!r}"
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict((k.lower(), v.strip()) for k, v in (ln.split(":", 1) for ln in lines[1:]))
    while len(body) < int(headers.get("content-length", "0")):
        chunk = sock.recv(65536)
        if not chunk:
            break
        body += chunk
    return int(lines[0].split()[1]), headers, body


def exchange(port: int, data: bytes) -> tuple[int, dict[str, str], bytes, float]:
    """Send ``data`` (stopping early once an answer comes, as a client would); read the answer."""
    import select

    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", port)) as s:
        try:
            for i in range(0, len(data), 65536):
                if select.select([s], [], [], 0)[0]:
                    break  # refused before all was sent
                s.sendall(data[i:i + 65536])
        except OSError:
            pass  # the answer is still there to read
        status, headers, body = answer(s)
    return status, headers, body, time.monotonic() - t0


def one_line(body: bytes) -> dict[str, Any]:
    import json

    assert b"\n" not in body.strip()
    parsed = json.loads(body)
    assert set(parsed) == {"detail", "error"}
    return dict(parsed)


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    tmp = tmp_path_factory.mktemp("requests")
    with server(tmp / "data", free_port(),
                extra=["--no-demo", "--request-timeout-s", str(TIMEOUT_S),
                       "--max-header-kb", "16", "--max-headers", "50",
                       # twenty stalled uploads from this one client must all be let in to time out
                       "--max-queued-per-client", "32"]) as s:
        yield s


# -- header blocks ---------------------------------------------------------------


def test_a_huge_header_is_refused_431_without_holding_it(srv: ServerProcess) -> None:
    rss0 = rss_kb(srv.proc.pid)
    head = (f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\nX-Big: ").encode()
    status, headers, body, secs = exchange(srv.port, head + b"a" * (20 << 20) + b"\r\n\r\n")
    assert status == 431, body
    assert one_line(body) == {"detail": "request headers larger than 16 KiB",
                              "error": "HeadersTooLarge"}
    assert headers["connection"] == "close"
    assert secs < 10
    # refused at the limit, not after holding 20 MiB
    assert rss_kb(srv.proc.pid) - rss0 < 8 * 1024
    assert httpx.get(f"{srv.base}/api/health").status_code == 200  # and the server goes on


def test_too_many_headers_are_refused_431(srv: ServerProcess) -> None:
    lines = b"".join(b"X-H%d: v\r\n" % i for i in range(20000))
    head = f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\n".encode()
    status, _headers, body, secs = exchange(srv.port, head + lines + b"\r\n")
    assert status == 431
    assert one_line(body) == {"detail": "more than 50 request headers", "error": "HeadersTooLarge"}
    assert secs < 10


def test_a_malformed_request_is_400_in_the_one_line_json(srv: ServerProcess) -> None:
    status, headers, body, secs = exchange(srv.port, b"GARBAGE \x01\r\n\r\n")
    assert status == 400
    assert one_line(body) == {"detail": "invalid HTTP request", "error": "IsohypseError"}
    assert headers["connection"] == "close" and secs < 10


def test_ordinary_headers_still_pass(srv: ServerProcess) -> None:
    headers = {f"X-Extra-{i}": "v" * 100 for i in range(30)}
    assert httpx.get(f"{srv.base}/api/health", headers=headers).status_code == 200


def test_headers_that_stop_arriving_time_out_408(srv: ServerProcess) -> None:
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", srv.port)) as s:
        s.sendall(f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\nX-Slow: ".encode())
        status, headers, body = answer(s)
        assert s.recv(10) == b""  # and the connection is closed
    secs = time.monotonic() - t0
    assert status == 408
    assert one_line(body)["error"] == "RequestTimeout"
    assert "did not arrive within 2 s" in one_line(body)["detail"]
    assert headers["connection"] == "close"
    assert TIMEOUT_S - 0.5 < secs < TIMEOUT_S + 8


# -- bodies that stop arriving ---------------------------------------------------------


def test_stalled_uploads_time_out_and_leave_nothing(srv: ServerProcess) -> None:
    pid = srv.proc.pid
    fd0 = fds(pid)
    before = leftovers(srv.data_dir)
    sent = file_part(b"v 0 0 0\n" * 7400)[: 59 * 1024]
    socks = []
    t0 = time.monotonic()
    try:
        for _ in range(20):
            s = socket.create_connection(("127.0.0.1", srv.port))
            s.sendall(multipart_head(srv.port, 2147483648) + sent)
            socks.append(s)
        deadline = time.monotonic() + 10
        while len(list(srv.data_dir.rglob(".partial-*"))) < 20 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(list(srv.data_dir.rglob(".partial-*"))) == 20  # they are streaming
        for s in socks:
            status, headers, body = answer(s)
            assert status == 408
            assert one_line(body) == {
                "detail": f"the request body stopped arriving for {TIMEOUT_S:g} s",
                "error": "RequestTimeout"}
            assert headers["connection"] == "close"
            assert s.recv(10) == b""  # closed by the server, not left for the client
        secs = time.monotonic() - t0
    finally:
        for s in socks:
            s.close()
    assert secs < TIMEOUT_S + 10
    assert list(srv.data_dir.rglob(".partial-*")) == []
    assert leftovers(srv.data_dir) == before
    deadline = time.monotonic() + 5
    while fds(pid) > fd0 + 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert fds(pid) <= fd0 + 2  # the descriptors went with them


def test_a_slow_but_moving_upload_is_not_cut(srv: ServerProcess) -> None:
    body = file_part() + END
    with socket.create_connection(("127.0.0.1", srv.port)) as s:
        s.sendall(multipart_head(srv.port, len(body)))
        for i in range(0, len(body), 16):  # pauses shorter than the timeout
            s.sendall(body[i:i + 16])
            time.sleep(TIMEOUT_S / 8)
        status, _headers, text = answer(s)
    assert status == 202, text


# -- multipart bounds --------------------------------------------------------------------


def test_many_text_fields_are_refused_at_once(srv: ServerProcess) -> None:
    pid = srv.proc.pid
    rss0 = rss_kb(pid)
    before = leftovers(srv.data_dir)
    n = 100_000  # the issue saw 2 M grow the server by 475 MB; nothing is collected now
    body = b"".join(field(f"f{i}", b"x") for i in range(n)) + file_part() + END
    status, _headers, text, secs = exchange(srv.port, multipart_head(srv.port, len(body)) + body)
    assert status == 413
    assert one_line(text) == {"detail": f"more than {MAX_PARTS} parts in the form",
                              "error": "LimitExceeded"}
    assert secs < 10
    assert rss_kb(pid) - rss0 < 16 * 1024
    assert leftovers(srv.data_dir) == before


def test_a_long_text_field_is_refused(srv: ServerProcess) -> None:
    before = leftovers(srv.data_dir)
    body = field("name", b"n" * (FIELD_LIMIT + 1)) + file_part() + END
    status, _h, text, secs = exchange(srv.port, multipart_head(srv.port, len(body)) + body)
    assert status == 422
    assert one_line(text) == {"detail": f"form field 'name' is longer than {FIELD_LIMIT} bytes",
                              "error": "InvalidParameter"}
    assert secs < 10
    assert leftovers(srv.data_dir) == before


@pytest.mark.parametrize("extra", ["X-Pad: " + "p" * 20000 + "\r\n",
                                   "".join(f"X-{i}: v\r\n" for i in range(20))])
def test_huge_part_headers_are_refused(srv: ServerProcess, extra: str) -> None:
    body = field("name", b"x", extra_headers=extra) + file_part() + END
    status, _h, text, secs = exchange(srv.port, multipart_head(srv.port, len(body)) + body)
    assert status == 422
    detail = one_line(text)["detail"]
    assert re.fullmatch(r"malformed multipart body: Maximum header (size|count) exceeded", detail)
    assert secs < 10


def test_an_ordinary_form_still_uploads(srv: ServerProcess) -> None:
    r = httpx.post(f"{srv.base}/api/datasets", files={"file": ("t.obj", OBJ)},
                   data={"name": "tri", "sea_level": "1.5", "elevation_up": "true"})
    assert r.status_code == 202, r.text
    assert r.json()["name"] == "tri"


# -- a nearly full disk ---------------------------------------------------------------


def test_upload_below_the_free_space_margin_is_507(tmp_path: Path) -> None:
    import shutil

    (tmp_path / "data").mkdir()
    free_mb = shutil.disk_usage(tmp_path).free >> 20
    settings = test_settings(tmp_path, min_free_disk_mb=free_mb + 1024)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        t0 = time.monotonic()
        r = await client.post("/api/datasets", files={"file": ("t.obj", OBJ)})
        assert time.monotonic() - t0 < 10
        assert r.status_code == 507
        body = r.json()
        assert body["error"] == "InsufficientStorage"
        assert body["detail"].startswith("the server's disk is nearly full: ")
        assert "must stay free; delete datasets or try later" in body["detail"]
        assert str(tmp_path) not in body["detail"]  # no server path
        assert (await client.get("/api/datasets")).json()["datasets"] == []

    run_with_client(settings, check)
    assert leftovers(settings.data_dir) == []


def test_a_disk_that_fills_during_the_upload_is_507_and_leaves_nothing(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, min_free_disk_mb=0)

    async def check(client: httpx.AsyncClient, app: Any) -> None:
        files = app.state.services.stores.files
        real_open = files.open_upload

        def open_upload(dataset_id: str, filename: str) -> Any:
            writer = real_open(dataset_id, filename)

            def write(data: bytes) -> None:
                raise OSError(errno.ENOSPC, "No space left on device")

            writer.write = write
            return writer

        files.open_upload = open_upload
        r = await client.post("/api/datasets", files={"file": ("t.obj", OBJ)})
        assert r.status_code == 507
        assert r.json() == {"detail": "the server's disk is full; delete datasets or try later",
                            "error": "InsufficientStorage"}

    run_with_client(settings, check)
    assert leftovers(settings.data_dir) == []


# -- the listing -------------------------------------------------------------------------


def seed(settings: Any, n: int, visibility: str = "public") -> list[str]:
    """``n`` ready datasets (none queued: the job runner leaves them as they are)."""
    stores = open_stores(settings, run_migrations=True)
    ids = [f"{i:032x}" for i in range(n)]
    for i in ids:
        stores.datasets.create(i, name=f"ds {i[-3:]}", filename="x.obj", size_bytes=10,
                               visibility=visibility)
        claimed = stores.datasets.claim_next()
        assert claimed is not None and claimed.id == i
        stores.datasets.mark_ready(i, claimed.attempt, {"triangles": 1})
    stores.close()
    return ids


def test_listing_pages_walk_every_dataset_once(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    ids = seed(settings, 7)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        seen: list[str] = []
        cursor = None
        pages = 0
        while True:
            params = {"limit": "3", **({"cursor": cursor} if cursor else {})}
            r = await client.get("/api/datasets", params=params)
            assert r.status_code == 200, r.text
            body = r.json()
            assert len(body["datasets"]) <= 3
            seen += [d["id"] for d in body["datasets"]]
            pages += 1
            cursor = body["next_cursor"]
            if cursor is None:
                break
        assert pages == 3
        assert seen == ids[::-1]  # newest first, each once
        everything = (await client.get("/api/datasets")).json()
        assert [d["id"] for d in everything["datasets"]] == ids[::-1]
        assert everything["next_cursor"] is None

        bad = await client.get("/api/datasets", params={"cursor": "bm9wZQ"})
        assert bad.status_code == 422
        assert bad.json() == {"detail": "cursor: not a cursor this listing gave",
                              "error": "InvalidParameter"}
        too_many = await client.get("/api/datasets", params={"limit": "100000"})
        assert too_many.status_code == 422

    run_with_client(settings, check)


def test_listing_answers_304_to_its_etag_until_something_changes(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    ids = seed(settings, 3)

    async def check(client: httpx.AsyncClient, app: Any) -> None:
        first = await client.get("/api/datasets")
        etag = first.headers["etag"]
        assert re.fullmatch(r'"[0-9a-f]{32}"', etag)
        assert first.headers["cache-control"] == "private, no-cache"
        assert "X-Isohypse-Key" in first.headers["vary"]
        again = await client.get("/api/datasets", headers={"If-None-Match": etag})
        assert again.status_code == 304 and again.content == b""
        assert again.headers["etag"] == etag
        weak = await client.get("/api/datasets", headers={"If-None-Match": f'"x", W/{etag}'})
        assert weak.status_code == 304

        # a change of a listed row (as a build's progress makes) gives a full answer
        repo = app.state.services.stores.datasets
        target = ids[1]
        with repo.engine.begin() as conn:
            conn.execute(update(DatasetRow).where(DatasetRow.id == target)
                         .values(name="renamed", updated_at=utc_now()))
        changed = await client.get("/api/datasets", headers={"If-None-Match": etag})
        assert changed.status_code == 200 and changed.headers["etag"] != etag
        names = {d["id"]: d["name"] for d in changed.json()["datasets"]}
        assert names[target] == "renamed"

        # so does a deletion
        etag2 = changed.headers["etag"]
        await asyncio.to_thread(repo.delete, target)
        gone = await client.get("/api/datasets", headers={"If-None-Match": etag2})
        assert gone.status_code == 200
        assert target not in {d["id"] for d in gone.json()["datasets"]}

    run_with_client(settings, check)


def test_a_change_on_another_page_keeps_the_304(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    ids = seed(settings, 3)

    async def check(client: httpx.AsyncClient, app: Any) -> None:
        first = await client.get("/api/datasets", params={"limit": "1"})
        assert [d["id"] for d in first.json()["datasets"]] == [ids[-1]]
        repo = app.state.services.stores.datasets
        token = await asyncio.to_thread(repo.change_token)
        with repo.engine.begin() as conn:  # the oldest, on the last page, as a build's progress
            conn.execute(update(DatasetRow).where(DatasetRow.id == ids[0])
                         .values(stage="tiles", updated_at=utc_now()))
        assert await asyncio.to_thread(repo.change_token) != token  # so the page is built again
        again = await client.get("/api/datasets", params={"limit": "1"},
                                 headers={"If-None-Match": first.headers["etag"]})
        assert again.status_code == 304  # ... into the same bytes, the same ETag

    run_with_client(settings, check)


def test_listing_etag_depends_on_the_callers_keys(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, public=False)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        up = await client.post("/api/datasets", files={"file": ("t.obj", OBJ)})
        assert up.status_code == 202, up.text
        key = up.json()["owner_key"]
        anonymous = await client.get("/api/datasets")
        assert anonymous.json()["datasets"] == []
        mine = await client.get("/api/datasets", headers={
            "X-Isohypse-Key": key, "If-None-Match": anonymous.headers["etag"]})
        assert mine.status_code == 200  # someone else's ETag never opens another's page
        assert [d["role"] for d in mine.json()["datasets"]] == ["owner"]

    run_with_client(settings, check)


def test_a_slow_listing_does_not_hold_up_the_event_loop(tmp_path: Path) -> None:
    settings = test_settings(tmp_path)
    seed(settings, 2)

    async def check(client: httpx.AsyncClient, app: Any) -> None:
        repo = app.state.services.stores.datasets
        real = repo.list_page

        def slow(*args: Any, **kwargs: Any) -> Any:
            time.sleep(1.5)  # a large page on a slow database
            return real(*args, **kwargs)

        repo.list_page = slow
        listing = asyncio.create_task(client.get("/api/datasets"))
        await asyncio.sleep(0.2)
        t0 = time.monotonic()
        health = await client.get("/api/health")
        took = time.monotonic() - t0
        assert health.status_code == 200
        assert not listing.done()
        assert took < 1.0  # the listing runs in a thread, not on the loop
        assert (await listing).status_code == 200

    run_with_client(settings, check)


def test_a_revoked_key_lists_nothing_at_once(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, public=False)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        up = await client.post("/api/datasets", files={"file": ("t.obj", OBJ)})
        ds, owner = up.json()["id"], {"X-Isohypse-Key": up.json()["owner_key"]}
        made = await client.post(f"/api/datasets/{ds}/shares", headers=owner,
                                 json={"role": "view", "label": "colleague"})
        assert made.status_code == 201, made.text
        viewer = {"X-Isohypse-Key": made.json()["key"]}
        listed = await client.get("/api/datasets", headers=viewer)
        assert [(d["id"], d["role"]) for d in listed.json()["datasets"]] == [(ds, "view")]
        revoked = await client.delete(f"/api/datasets/{ds}/shares/{made.json()['id']}", headers=owner)
        assert revoked.status_code == 204
        # the listing's roles are reused for a second, but a revocation here clears them
        again = await client.get("/api/datasets", headers={
            **viewer, "If-None-Match": listed.headers["etag"]})
        assert again.status_code == 200 and again.json()["datasets"] == []

    run_with_client(settings, check)


def test_a_coalesced_read_is_shared_and_never_older_than_the_ask() -> None:
    release = threading.Event()
    reads: list[int] = []

    def read() -> str:
        reads.append(len(reads) + 1)
        n = len(reads)
        if n == 3:
            raise RuntimeError("the database went away")
        release.wait(10)
        return str(n)

    async def main() -> None:
        token = CoalescedRead(read)
        first = [asyncio.create_task(token.get()) for _ in range(10)]
        await asyncio.sleep(0.1)  # read 1 under way (blocked); the nine others asked after it began
        later = [asyncio.create_task(token.get()) for _ in range(10)]
        await asyncio.sleep(0.1)
        release.set()
        assert await asyncio.gather(*first) == ["1"] + ["2"] * 9
        assert await asyncio.gather(*later) == ["2"] * 10  # read 2 began after they asked
        asks = [asyncio.create_task(token.get()) for _ in range(3)]
        failed, *after = await asyncio.gather(*asks, return_exceptions=True)
        assert isinstance(failed, RuntimeError), failed  # the read's error, to its caller
        assert after == ["4", "4"]  # and the next read goes on

    asyncio.run(main())
    assert reads == [1, 2, 3, 4]


def test_the_listing_gate_lets_few_listings_in_and_everything_else_through() -> None:
    inside = {"listing": 0, "other": 0}
    most = dict(inside)

    def app_for(kind: str) -> Any:
        async def app(_scope: Any, _receive: Any, _send: Any) -> None:
            inside[kind] += 1
            most[kind] = max(most[kind], inside[kind])
            await asyncio.sleep(0.02)
            inside[kind] -= 1
        return app

    async def main() -> None:
        listing = {"type": "http", "path": "/api/datasets", "method": "GET"}
        gate = ListingGate(app_for("listing"), slots=3)
        await asyncio.gather(*(gate(listing, None, None) for _ in range(20)))  # type: ignore[arg-type]
        others = ListingGate(app_for("other"), slots=3)
        scopes = [{"type": "http", "path": "/tiles/x/tileset.json", "method": "GET"},
                  {"type": "http", "path": "/api/datasets", "method": "POST"}]
        await asyncio.gather(*(others(scopes[i % 2], None, None)  # type: ignore[arg-type]
                               for i in range(20)))

    asyncio.run(main())
    assert most == {"listing": 3, "other": 20}


def test_page_cache_and_helpers_are_bounded() -> None:
    cache = PageCache(pages=2, max_bytes=10)

    def body(key: str) -> bytes | None:
        page = cache.get(key)
        return None if page is None else page.body

    cache.put("a", Page.of(b"1234"))
    cache.put("b", Page.of(b"5678"))
    assert body("a") == b"1234"
    cache.put("c", Page.of(b"90"))  # more than 2 pages: the least recently used (b) goes
    assert body("b") is None and body("a") == b"1234" and body("c") == b"90"
    cache.put("d", Page.of(b"123456"))  # more than 10 bytes together: a goes
    assert body("a") is None
    cache.put("huge", Page.of(b"x" * 11))  # larger than the whole cache: not kept
    assert body("huge") is None
    assert Page.of(b"1").etag == Page.of(b"1").etag != Page.of(b"2").etag
    assert etag_matches('"1", "2"', '"2"') and etag_matches("*", '"3"')
    assert not etag_matches(None, '"1"') and not etag_matches('"1"', '"2"')
    assert decode_cursor(None) is None
    for bad in ("", "!!!", "bm9wZQ", "YXxi"):
        with pytest.raises(InvalidParameter):
            decode_cursor(bad)
