"""Resources one upload may take: peak memory, time and outcome of hostile inputs,
and the build's bytes per node.

Each case runs ``isohypse build`` (or a plain ``build()`` call) in a fresh
process under an address-space limit (``RLIMIT_AS``, default 4 GiB, so no
case can take this machine) and prints one table row: exit code, the last
line of stderr (the message a user sees), wall seconds, peak resident memory
(``ru_maxrss`` of the child) and what was left beside the output folder.

- ``tif4999``: a deflate GeoTIFF of 4999 x 4999 cells (within the 25 M node
  limit) whose file is a few hundred KB;
- ``tif2500``: the same at 2500 x 2500;
- ``npz-unused``: an ``.npz`` with a small grid and an unused member of
  1.6 GB of zeros (about 1.6 MB compressed);
- ``queue``: ten bad uploads from two clients, then a good one: seconds
  until the good one is ready (warm workers, the per-client bound);
- ``upload``: the 4999 x 4999 file uploaded to an in-process app with the
  default settings (status, message, seconds to answer);
- ``bytes/node``: GeoTIFF grids of 1 and 4 M nodes built in a fresh
  process: (peak RSS - baseline) / nodes. The baseline is a process with the
  pipeline imported, its kernels loaded and a 16 x 16 GeoTIFF built, so that
  what every GeoTIFF build loads once (tifffile and its codecs, some 40 MiB)
  is not counted per node; the older baseline (imports only, the figures in
  BENCHMARKS.md before the int32 work) is printed beside it. With
  ``--stages`` each grid is built once more with RSS sampled every 2 ms
  (``bench/_rss_stages.py``): the peak per stage of ``build()``.

    .venv/bin/python bench/bench_jobres.py [--limit-mb 4096] [--cases tif4999,tif2500,npz-unused,nodes]
        [--nodes 1000,2000] [--cli-memory-mb 4096] [--stages]

``ISOHYPSE`` below is the ``isohypse`` beside this Python: run it with another
checkout's ``.venv/bin/python`` to measure that checkout.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
ISOHYPSE = str(Path(PY).with_name("isohypse"))


def write_tif(path: Path, n: int, epsg: int | None = None) -> Path:
    """An n x n float32 deflate GeoTIFF of a gentle ramp (compresses to almost nothing).

    With ``epsg`` (a projected CRS in metres) it carries that CRS, placed at
    (500000, 3000000), so that the build georeferences it.
    """
    import tifffile

    row = np.linspace(0.0, 100.0, n, dtype=np.float32)
    data = np.broadcast_to(row, (n, n))
    x0, y0 = (500000.0, 3000000.0) if epsg else (0.0, 0.0)
    tags = [(33550, 12, 3, (1.0, 1.0, 0.0)), (33922, 12, 6, (0, 0, 0, x0, y0 + float(n), 0))]
    if epsg:  # GeoKeyDirectory: projected model, pixel is area, the projected CRS
        tags.append((34735, 3, 16, (1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, epsg)))
    tifffile.imwrite(path, data, compression="zlib", tile=(256, 256), extratags=tags)
    return path


def write_npz_unused(path: Path, member_bytes: int = 1_600_000_000) -> Path:
    """A 64 x 64 ``z`` grid plus an unused member of ``member_bytes`` zeros, deflated."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("z.npy", _npy_bytes(np.add.outer(np.arange(64.0), np.arange(64.0))))
        header = _npy_header((member_bytes,), "|u1")
        with zf.open("unused.npy", "w", force_zip64=True) as fh:
            fh.write(header)
            block = bytes(1 << 24)
            left = member_bytes
            while left > 0:
                fh.write(block[: min(left, len(block))])
                left -= len(block)
    return path


def _npy_header(shape: tuple[int, ...], descr: str) -> bytes:
    text = repr({"descr": descr, "fortran_order": False, "shape": shape}).encode()
    pad = 64 - (10 + len(text) + 1) % 64
    text += b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text


def _npy_bytes(a: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def run_limited(cmd: list[str], limit_mb: int, cwd: Path) -> tuple[int, str, float, int]:
    """Run ``cmd`` under RLIMIT_AS through GNU time.

    Returns
    -------
    (exit code, last line of stderr, wall seconds, peak RSS in bytes)
    """
    limit = limit_mb << 20

    def pre() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    env = {**os.environ, "NUMBA_CACHE_DIR": str(REPO / "bench" / "out" / "numba")}
    t = time.perf_counter()
    proc = subprocess.run(["/usr/bin/time", "-f", "PEAK %M", *cmd], cwd=cwd, capture_output=True,
                          preexec_fn=pre, env=env)
    seconds = time.perf_counter() - t
    lines = [ln for ln in proc.stderr.decode("utf-8", "replace").splitlines() if ln.strip()]
    peak = int(lines.pop().split()[1]) * 1024 if lines and lines[-1].startswith("PEAK") else -1
    lines = [ln for ln in lines if not ln.startswith("Command ")]  # GNU time's own note
    return proc.returncode, (lines[-1] if lines else ""), seconds, peak


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def queue_case(tmp: Path) -> None:
    """Ten bad uploads (two clients) then a good one: seconds until the good one is ready."""
    import asyncio

    import httpx

    from isohypse.api import create_app
    from isohypse.settings import load_settings

    web = tmp / "web-q"
    web.mkdir(exist_ok=True)
    (web / "index.html").write_text("<!doctype html>")
    (web / "view.html").write_text("<!doctype html>")
    settings = load_settings(data_dir=tmp / "data-q", demo=False, public=True, web_dir=web)
    app = create_app(settings)
    good = "ncols 8\nnrows 8\nxllcorner 0\nyllcorner 0\ncellsize 1\n" + "\n".join(
        " ".join(str(r * c) for c in range(8)) for r in range(8)) + "\n"

    async def wait(client: httpx.AsyncClient, ids: list[str]) -> None:
        while True:
            states = [(await client.get(f"/api/datasets/{i}")).json()["status"] for i in ids]
            if all(s in ("ready", "failed") for s in states):
                return
            await asyncio.sleep(0.05)

    async def run() -> None:
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            async with httpx.AsyncClient(transport=transport, base_url="http://bench") as client:
                await wait(client, [(await client.post("/api/datasets", files={"file": ("warm.asc", good)})).json()["id"]])
                bad, refused = [], 0
                for i in range(10):
                    key = {"authorization": "Bearer ihk_" + ("A" if i % 2 else "B") * 43}
                    r = await client.post("/api/datasets", files={"file": (f"junk{i}.ply", b"ply\nnonsense\n")},
                                          headers=key)
                    if r.status_code == 202:
                        bad.append(r.json()["id"])
                    else:
                        refused += 1
                t = time.perf_counter()
                r = await client.post("/api/datasets", files={"file": ("good.asc", good)})
                await wait(client, [*bad, r.json()["id"]])
                print(f"queue: 10 bad uploads ({refused} refused 429, limit {getattr(settings, 'max_queued_per_client', None)} "
                      f"per client), then a good one: ready {time.perf_counter() - t:.1f} s after its upload")

    asyncio.run(run())


def upload_case(tmp: Path, src: Path) -> None:
    """Upload ``src`` to an in-process app with the default settings: status, message, seconds."""
    import asyncio

    import httpx

    from isohypse.api import create_app
    from isohypse.settings import load_settings

    web = tmp / "web"
    web.mkdir(exist_ok=True)
    (web / "index.html").write_text("<!doctype html>")
    (web / "view.html").write_text("<!doctype html>")
    settings = load_settings(data_dir=tmp / "data", demo=False, public=True, web_dir=web)
    app = create_app(settings)

    async def run() -> None:
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            async with httpx.AsyncClient(transport=transport, base_url="http://bench") as client:
                t = time.perf_counter()
                r = await client.post("/api/datasets", files={"file": (src.name, src.read_bytes())})
                seconds = time.perf_counter() - t
                print(f"upload {src.name} (job memory {settings.job_memory_mb} MiB): {r.status_code} "
                      f"in {seconds:.2f} s: {r.json().get('detail', r.json().get('status'))}")

    asyncio.run(run())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--limit-mb", type=int, default=4096)
    ap.add_argument("--cases", default="tif4999,tif2500,npz-unused,nodes")
    ap.add_argument("--nodes", default="1000,2000")
    ap.add_argument("--cli-memory-mb", type=int, default=None,
                    help="pass --memory-mb to isohypse build (checkouts that have it)")
    ap.add_argument("--stages", action="store_true", help="also the peak per build stage (nodes case)")
    ap.add_argument("--crs", type=int, default=None, metavar="EPSG",
                    help="nodes case: grids carry this projected CRS, so the build georeferences them")
    args = ap.parse_args()
    cases = args.cases.split(",")
    with tempfile.TemporaryDirectory(prefix="bench-jobres-") as tmp_s:
        tmp = Path(tmp_s)
        print(f"limit: RLIMIT_AS {args.limit_mb} MiB per case")
        print(f"{'case':<12} {'input':>10} {'exit':>5} {'seconds':>8} {'peak MiB':>9}  left behind / message")
        if "queue" in cases:
            queue_case(tmp)
        if "upload" in cases:
            upload_case(tmp, write_tif(tmp / "tif4999.tif", 4999))
        for case in cases:
            if case in ("nodes", "upload", "queue"):
                continue
            if case.startswith("tif"):
                src = write_tif(tmp / f"{case}.tif", int(case[3:]))
            elif case == "npz-unused":
                src = write_npz_unused(tmp / "unused.npz")
            else:
                raise SystemExit(f"unknown case {case}")
            out = tmp / f"out-{case}"
            budget = ["--memory-mb", str(args.cli_memory_mb)] if args.cli_memory_mb else []
            rc, last, seconds, peak = run_limited([ISOHYPSE, "build", str(src), "-o", str(out), "--workers", "1",
                                                   *budget], args.limit_mb, tmp)
            left = [n for n in leftovers(tmp) if n.startswith(f".out-{case}")]
            kb = src.stat().st_size / 1024
            print(f"{case:<12} {kb:>8.0f}KB {rc:>5} {seconds:>8.1f} {peak / 2**20:>9.0f}  {left or '-'} | {last[:150]}")
        if "nodes" in cases:
            base_code = "import isohypse.build, isohypse.readers\nfrom isohypse.tiling import warm_up\nwarm_up()\n"
            _, _, _, base_imports = run_limited([PY, "-c", base_code], args.limit_mb, tmp)
            tiny = write_tif(tmp / "grid16.tif", 16)
            base_code += f"from isohypse.build import build\nbuild({str(tiny)!r}, {str(tmp / 'g16')!r}, workers=1)\n"
            _, _, _, base = run_limited([PY, "-c", base_code], args.limit_mb, tmp)
            print(f"\nbaseline: {base / 2**20:.0f} MiB (pipeline imported, kernels loaded, a 16 x 16 GeoTIFF built); "
                  f"imports only: {base_imports / 2**20:.0f} MiB")
            print(f"{'grid':<12} {'nodes':>10} {'seconds':>8} {'peak MiB':>9} {'B/node':>7} {'(imports-only baseline)':>24}")
            for n in [int(s) for s in args.nodes.split(",")]:
                src = write_tif(tmp / f"grid{n}.tif", n, args.crs)
                code = (base_code + f"build({str(src)!r}, {str(tmp / f'g{n}')!r}, workers=1)\n")
                rc, last, seconds, peak = run_limited([PY, "-c", code], args.limit_mb, tmp)
                if rc != 0:
                    print(f"{n}x{n:<7} failed: {last[:150]}")
                    continue
                print(f"{f'{n}x{n}':<12} {n * n:>10,} {seconds:>8.1f} {peak / 2**20:>9.0f} {(peak - base) / (n * n):>7.0f}"
                      f" {(peak - base_imports) / (n * n):>24.0f}")
                if args.stages:
                    code = (base_code + f"import sys\nsys.path.insert(0, {str(REPO / 'bench')!r})\n"
                            "from _rss_stages import profiled_build, rss\n"
                            f"profiled_build({str(src)!r}, {str(tmp / f's{n}')!r}, rss())\n")
                    proc = subprocess.run([PY, "-c", code], cwd=tmp, capture_output=True, text=True,
                                          env={**os.environ, "NUMBA_CACHE_DIR": str(REPO / "bench" / "out" / "numba")})
                    print(proc.stdout.rstrip() or proc.stderr.strip()[-300:])


if __name__ == "__main__":
    main()
