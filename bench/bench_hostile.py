"""Hostile pages, hosts and the error contract (issue 10): each case against a real server.

Starts ``isohypse serve`` (private, ``--no-demo``) from a checkout (this one by
default; ``--checkout /work/main`` measures the code before the fixes), runs
every case once and prints a Markdown table: status, ``error``, the first
80 characters of the answer, milliseconds, and the traceback lines the case
added to the server's log. Last, the server's peak resident memory.

    .venv/bin/python bench/bench_hostile.py [--checkout DIR]
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import httpx

from _server import REPO, Server

EVIL = "http://evil.example"
GRID = b"ncols 4\nnrows 4\nxllcorner 0\nyllcorner 0\ncellsize 10\n" + b"1 2 3 4\n" * 4
LATIN1_OBJ = b"o caf\xe9\nv 0 0 0\nv 10 0 1\nv 0 10 2\nv 10 10 3\nf 1 2 3\nf 2 4 3\n"


def start(checkout: Path, root: Path, web_dir: Path) -> Server:
    """``isohypse serve`` (private) of ``checkout``, serving the web app in ``web_dir``."""
    root.mkdir(parents=True, exist_ok=True)
    return Server(root / "data", workers=None, log=root / "server.log",
                  python=checkout / ".venv" / "bin" / "python", cwd=checkout,
                  env={"ISOHYPSE_WEB_DIR": str(web_dir)}, start_s=90)


def upload(base: str, data: bytes, name: str = "g.asc", headers: dict[str, str] | None = None) -> httpx.Response:
    return httpx.post(f"{base}/api/datasets", files={"file": (name, data)}, headers=headers or {}, timeout=60)


def wait_done(base: str, ds: str, key: str) -> dict[str, object]:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        body: dict[str, object] = httpx.get(f"{base}/api/datasets/{ds}",
                                            headers={"Authorization": f"Bearer {key}"}).json()
        if body.get("status") in ("ready", "failed"):
            return body
        time.sleep(0.3)
    raise SystemExit(f"dataset {ds} not done")


def abort_upload(port: int) -> httpx.Response | None:
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(b"POST /api/datasets HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: multipart/form-data; "
                  b"boundary=b\r\nContent-Length: 100000\r\n\r\n--b\r\nContent-Disposition: form-data; "
                  b'name="file"; filename="a.asc"\r\n\r\n' + b"1 " * 5000)
        time.sleep(0.5)
    time.sleep(1.0)
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkout", type=Path, default=REPO, help="the code to measure (has .venv)")
    args = ap.parse_args()
    checkout = args.checkout.resolve()
    web = checkout / "web" / "dist"
    rows: list[tuple[str, str, str, str, float, int]] = []
    with tempfile.TemporaryDirectory(prefix="bench-hostile-") as tmp:
        root = Path(tmp)
        srv = start(checkout, root, web)
        try:
            ok = upload(srv.base, GRID).json()
            ds, key = str(ok["id"]), str(ok["owner_key"])
            auth = {"Authorization": f"Bearer {key}"}
            wait_done(srv.base, ds, key)
            thumb = f"{srv.base}/api/datasets/{ds}/thumbnail.png"

            def count_uploads() -> int:
                return sum(1 for p in (root / "data" / "uploads").rglob("*") if p.is_file())

            cases: list[tuple[str, Callable[[], httpx.Response | None]]] = [
                ("upload, Origin: evil.example", lambda: upload(srv.base, GRID, headers={"Origin": EVIL})),
                ("mark POST, Origin: evil.example", lambda: httpx.post(
                    f"{srv.base}/api/datasets/{ds}/annotations", headers={**auth, "Origin": EVIL},
                    json={"kind": "point", "coordinates": [[5, 5, 1]], "title": "x"})),
                ("list, Host: evil.example (rebinding)", lambda: httpx.get(
                    f"{srv.base}/api/datasets", headers={**auth, "Host": f"evil.example:{srv.port}"})),
                ("thumbnail ?h=abc", lambda: httpx.get(thumb, params={"h": "abc"}, headers=auth)),
                ("unknown route /api/nope", lambda: httpx.get(f"{srv.base}/api/nope")),
                ("PUT /api/health", lambda: httpx.put(f"{srv.base}/api/health")),
                ("view=v1;t:-1e308,1e308,0", lambda: httpx.get(
                    thumb, params={"view": "v1;t:-1e308,1e308,0"}, headers=auth, timeout=60)),
                ("DELETE, Origin: evil.example (last: it may work)", lambda: httpx.delete(
                    f"{srv.base}/api/datasets/{ds}", headers={**auth, "Origin": EVIL})),
                ("aborted upload (client closes)", lambda: abort_upload(srv.port)),
            ]
            for name, fn in cases:
                before_log = srv.text().count("Traceback")
                before_files = count_uploads()
                t0 = time.perf_counter()
                r = fn()
                ms = (time.perf_counter() - t0) * 1000
                tb = srv.text().count("Traceback") - before_log
                left = count_uploads() - before_files
                if r is None:
                    rows.append((name, "-", "-", f"{left} files left", ms, tb))
                    continue
                try:
                    body = r.json()
                    err = str(body.get("error") or "-") if isinstance(body, dict) else "-"
                    detail = str(body.get("detail") or body.get("status") or "")[:80] if isinstance(body, dict) else str(body)[:80]
                except ValueError:
                    err, detail = "(not JSON)", r.text[:80]
                if left:
                    detail += f" [{left} files stored]"
                rows.append((name, str(r.status_code), err, detail, ms, tb))
            page = httpx.get(f"{srv.base}/")
            csp = page.headers.get("content-security-policy", "none")
            rows.append(("headers of /", str(page.status_code), "-",
                         f"CSP: {'yes' if csp != 'none' else 'none'}; nosniff: "
                         f"{page.headers.get('x-content-type-options', 'none')}; XFO: "
                         f"{page.headers.get('x-frame-options', 'none')}", 0.0, 0))
            r = upload(srv.base, LATIN1_OBJ, "latin1.obj")
            t0 = time.perf_counter()
            done = wait_done(srv.base, str(r.json()["id"]), str(r.json()["owner_key"]))
            rows.append(("Latin-1 OBJ upload", str(r.status_code), str(done["status"]),
                         str(done.get("error"))[:80], (time.perf_counter() - t0) * 1000, 0))
            peak = srv.peak_rss_mb()
        finally:
            srv.stop()
        missing = start(checkout, root / "missing", root / "no-such-web-dir")
        try:
            t0 = time.perf_counter()
            r = httpx.get(f"{missing.base}/")
            rows.append(("/ without a built web app", str(r.status_code), str(r.json().get("error")),
                         str(r.json().get("detail"))[:80], (time.perf_counter() - t0) * 1000, 0))
        finally:
            missing.stop()
    print(f"checkout: {checkout}\n")
    print("| case | status | error | answer | ms | tracebacks logged |")
    print("|---|---|---|---|---|---|")
    for name, status, err, detail, ms, tb in rows:
        print(f"| {name} | {status} | {err} | {detail.replace('|', '/')} | {ms:.0f} | {tb} |")
    print(f"\nserver peak RSS: {peak:.0f} MB")


if __name__ == "__main__":
    sys.exit(main())
