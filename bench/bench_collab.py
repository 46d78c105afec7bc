"""Live changes: how fast a change reaches 100 open viewers, and what it costs the database.

    .venv/bin/python bench/bench_collab.py [--viewers 100] [--changes 50] [--gap-ms 100]
        [--database-url postgresql+psycopg://...]

A real ``isohypse serve --public`` on loopback (SQLite in a temporary data
directory, or the PostgreSQL database given; its tables are left as they are,
so give it an empty throwaway database). ``--viewers`` clients stream ``/api/datasets/{id}/changes`` of one
dataset; one writer makes ``--changes`` marks, one every ``--gap-ms``
(``spaced``), then the same number back to back (``burst``). For each
change and viewer the delivery time is measured from the moment the write's
HTTP answer reached the writer ("ack") and from the moment the request was
sent ("sent") to the moment that viewer parsed the event. Viewers and the
writer run in this one process, on the same cores as the server, so the
figures include the client side's scheduling.

The query rate is the change hub's own count of change-log reads (it logs
``change hub: {...}`` when the server stops), over the time the streams were
open; runs with 1 and with ``--viewers`` viewers show that it does not grow
with the viewers.

Prints one markdown table, for BENCHMARKS.md ("Collaboration").
"""

from __future__ import annotations

import argparse
import asyncio
import json
import re
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from _server import Server

MAX_VIEWERS = 500
MAX_CHANGES = 1000


def start(root: Path, database_url: str | None) -> Server:
    """``isohypse serve --public`` on a free loopback port, its log in ``root``."""
    return Server(root / "data", public=True, log=root / "server.log",
                  args=["--database-url", database_url] if database_url else [])


def stop(srv: Server) -> dict[str, Any] | None:
    """Stop the server; the hub's statistics from its log (None if it logged none)."""
    srv.stop()
    found = re.findall(r"change hub: (\{.*\})", srv.text())
    return json.loads(found[-1]) if found else None


def dataset(base: str, root: Path) -> str:
    n = 16
    rows = "\n".join(" ".join(f"{(i * j) % 7:.1f}" for j in range(n)) for i in range(n))
    grid = root / "grid.asc"
    grid.write_text(f"ncols {n}\nnrows {n}\nxllcorner 0\nyllcorner 0\ncellsize 10\n{rows}\n")
    with open(grid, "rb") as fh:
        r = httpx.post(f"{base}/api/datasets", files={"file": (grid.name, fh)}, timeout=60)
    r.raise_for_status()
    return str(r.json()["id"])


async def viewer(client: httpx.AsyncClient, url: str, received: dict[str, float],
                 hello: list[int]) -> None:
    """Stream one viewer's events; ``received[mark id]`` = when its ``mark.created`` was parsed."""
    async with client.stream("GET", url) as r:
        r.raise_for_status()
        event, data = None, ""
        async for line in r.aiter_lines():
            if line.startswith("event:"):
                event = line[6:].strip()
            elif line.startswith("data:"):
                data = line[5:].strip()
            elif line == "":
                if event == "hello":
                    hello.append(1)
                elif event == "change":
                    received[json.loads(data)["id"]] = time.perf_counter()
                event, data = None, ""


async def run(base: str, ds: str, viewers: int, changes: int, gap_s: float) -> dict[str, Any]:
    api = f"{base}/api/datasets/{ds}"
    limits = httpx.Limits(max_connections=viewers + 10, max_keepalive_connections=viewers + 10)
    got: list[dict[str, float]] = [{} for _ in range(viewers)]
    hellos: list[int] = []
    writes: list[tuple[str, str, float, float]] = []  # (mode, mark id, sent, ack)
    opened = time.perf_counter()
    async with httpx.AsyncClient(limits=limits, timeout=httpx.Timeout(30, read=None)) as vc, \
            httpx.AsyncClient(timeout=30) as wc:
        tasks = [asyncio.create_task(viewer(vc, f"{api}/changes", got[i], hellos))
                 for i in range(viewers)]
        deadline = time.monotonic() + 60
        while len(hellos) < viewers and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        if len(hellos) < viewers:
            raise SystemExit(f"only {len(hellos)} of {viewers} viewers connected")
        for mode, gap in (("spaced", gap_s), ("burst", 0.0)):
            for i in range(changes):
                sent = time.perf_counter()
                r = await wc.post(f"{api}/annotations", json={
                    "kind": "point", "coordinates": [[i, i, 0.0]], "title": f"{mode} {i}"})
                ack = time.perf_counter()
                r.raise_for_status()
                writes.append((mode, r.json()["id"], sent, ack))
                if gap:
                    await asyncio.sleep(gap)
        wait_until = time.monotonic() + 30
        while time.monotonic() < wait_until and min(len(g) for g in got) < len(writes):
            await asyncio.sleep(0.05)
        streamed = time.perf_counter() - opened
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    out: dict[str, Any] = {"streamed_s": streamed, "missing": 0}
    for mode in ("spaced", "burst"):
        ack_ms, sent_ms = [], []
        for m, mark_id, sent, ack in writes:
            if m != mode:
                continue
            for g in got:
                t = g.get(mark_id)
                if t is None:
                    out["missing"] += 1
                    continue
                ack_ms.append((t - ack) * 1000)
                sent_ms.append((t - sent) * 1000)
        out[mode] = {"ack": ack_ms, "sent": sent_ms}
    return out


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(round(q * (len(s) - 1)))))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--viewers", type=int, default=100)
    ap.add_argument("--changes", type=int, default=50, help="changes per mode (spaced, burst)")
    ap.add_argument("--gap-ms", type=float, default=100.0)
    ap.add_argument("--database-url", default=None, help="PostgreSQL instead of SQLite")
    args = ap.parse_args()
    viewers = max(1, min(MAX_VIEWERS, args.viewers))
    changes = max(1, min(MAX_CHANGES, args.changes))
    rows = []
    for n in sorted({1, viewers}):
        with tempfile.TemporaryDirectory(prefix="isohypse-bench-collab-") as tmp:
            root = Path(tmp)
            srv = start(root, args.database_url)
            try:
                ds = dataset(srv.base, root)
                result = asyncio.run(run(srv.base, ds, n, changes, args.gap_ms / 1000))
            finally:
                stats = stop(srv)
        polls = stats["polls"] if stats else float("nan")
        rate = polls / result["streamed_s"] if stats else float("nan")
        for mode in ("spaced", "burst"):
            ack, sent = result[mode]["ack"], result[mode]["sent"]
            rows.append((n, mode, len(sent), statistics.median(ack), pct(ack, 0.99), max(ack),
                         statistics.median(sent), pct(sent, 0.99), rate, result["missing"]))
    print(f"\nLive changes: {changes} marks per mode (spaced: one every {args.gap_ms:g} ms; "
          "burst: back to back), "
          f"{'PostgreSQL' if args.database_url else 'SQLite'}, loopback\n")
    print("| viewers | mode | deliveries | ack->event median ms | p99 ms | max ms "
          "| sent->event median ms | p99 ms | change-log queries/s | missing |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n, mode, count, med, p99, mx, smed, sp99, rate, missing in rows:
        print(f"| {n} | {mode} | {count:,} | {med:.1f} | {p99:.1f} | {mx:.1f} | {smed:.1f} "
              f"| {sp99:.1f} | {rate:.1f} | {missing} |")


if __name__ == "__main__":
    main()
