"""Resources one upload may take: estimates refused up front, OS-enforced job budgets,
warm workers, a bounded share of the queue per client, the CLI on SIGTERM."""

from __future__ import annotations

import asyncio
import os
import signal
import struct
import subprocess
import sys
import time
import tracemalloc
import zipfile
from pathlib import Path

import httpx
import numpy as np
import pytest

from grid_files import write_cf, write_geotiff
from isohypse.jobs import run_job
from isohypse.limits import BYTES_PER_NODE, Estimate, grid_estimate, human_bytes, refuse_over
from isohypse.readers import estimate, read
from isohypse.store import open_stores
from service_support import REPO, run_with_client, test_settings, wait_status, write_asc

MIB = 1 << 20


def ramp_tif(path: Path, rows: int, cols: int) -> Path:
    """A deflate GeoTIFF of a gentle ramp: a few KB on disk for any size."""
    z = np.broadcast_to(np.linspace(0.0, 50.0, cols, dtype=np.float32), (rows, cols))
    write_geotiff(path, np.ascontiguousarray(z), compression="zlib")
    return path


def npz_with_unused(path: Path, member_bytes: int) -> Path:
    """A 64 x 64 ``z`` grid and an unused member of ``member_bytes`` zeros, deflated."""
    import io

    buf = io.BytesIO()
    np.save(buf, np.add.outer(np.arange(64.0), np.arange(64.0)))
    text = repr({"descr": "|u1", "fortran_order": False, "shape": (member_bytes,)}).encode()
    text += b" " * (64 - (10 + len(text) + 1) % 64) + b"\n"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("z.npy", buf.getvalue())
        with zf.open("unused.npy", "w", force_zip64=True) as fh:
            fh.write(b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text)
            block = bytes(1 << 22)
            for start in range(0, member_bytes, len(block)):
                fh.write(block[: min(len(block), member_bytes - start)])
    return path


def mesh_2dm(path: Path, n: int) -> Path:
    """An n x n node SMS 2DM mesh (a format whose cost no header states)."""
    i = np.arange(n * n)
    nodes = np.column_stack([i + 1, i % n, i // n, np.sin(i * 0.01)])
    r, c = np.divmod(np.arange((n - 1) * (n - 1)), n - 1)
    a = r * n + c + 1
    tris = np.concatenate([np.column_stack([a, a + 1, a + n + 1]), np.column_stack([a, a + n + 1, a + n])])
    ids = np.arange(1, len(tris) + 1)
    with open(path, "w") as fh:
        fh.write("MESH2D\n")
        np.savetxt(fh, nodes, fmt="ND %d %.1f %.1f %.4f")
        np.savetxt(fh, np.column_stack([ids, tris, np.ones(len(tris))]), fmt="E3T %d %d %d %d %d")
    return path


# -- estimates from headers --------------------------------------------------------


def test_estimates_read_only_headers(tmp_path: Path) -> None:
    """Every format with counts in its header says what the build would make."""
    write_cf(tmp_path / "g.nc", np.zeros((30, 40)), np.arange(40.0), np.arange(30.0))
    (tmp_path / "g.asc").write_text("ncols 5000\nnrows 4000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n")
    np.save(tmp_path / "g.npy", np.zeros((300, 200)))
    (tmp_path / "m.ply").write_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 3000000\nproperty float x\nproperty float y\n"
        b"property float z\nelement face 6000000\nproperty list uchar int vertex_indices\n"
        b"end_header\n0 0 0\n")
    (tmp_path / "m.off").write_text("OFF\n# a comment\n300 500 0\n0 0 0\n")
    (tmp_path / "m.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 10) + b"\0" * 500)
    (tmp_path / "fort.14").write_text("title\n200 100\n1 0 0 0\n")
    t = time.perf_counter()
    tif = estimate(ramp_tif(tmp_path / "g.tif", 2000, 3000))
    assert tif is not None and (tif.what, tif.vertices) == ("3000 x 2000 grid", 6_000_000)
    assert time.perf_counter() - t < 10
    got = {name: estimate(tmp_path / name) for name in
           ("g.nc", "g.asc", "g.npy", "m.ply", "m.off", "m.stl", "fort.14")}  # fmt: skip
    assert {k: (e.what, e.vertices, e.triangles) for k, e in got.items() if e} == {
        "g.nc": ("40 x 30 grid", 1200, 2 * 29 * 39),
        "g.asc": ("5000 x 4000 grid", 20_000_000, 2 * 3999 * 4999),
        "g.npy": ("200 x 300 grid", 60_000, 2 * 299 * 199),
        "m.ply": ("mesh of 3,000,000 vertices and 6,000,000 triangles", 3_000_000, 6_000_000),
        "m.off": ("mesh of 300 vertices and 500 triangles", 300, 500),
        "m.stl": ("mesh of 8 vertices and 10 triangles", 8, 10),
        "fort.14": ("mesh of 100 vertices and 400 triangles", 100, 400),
    }
    # The ASC text and its parsed values are counted beside the grid.
    assert got["g.asc"] is not None and got["g.asc"].extra_bytes >= 8 * 20_000_000
    (tmp_path / "p.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert estimate(tmp_path / "p.obj") is None  # no counts in the header: the rlimit bounds it


def test_over_the_budget_message_names_the_estimate_and_the_limit() -> None:
    e = grid_estimate(4999, 4999)
    assert e.bytes == 4999 * 4999 * BYTES_PER_NODE
    with pytest.raises(Exception) as info:
        refuse_over(e, 2 << 30, setting="ISOHYPSE_JOB_MEMORY_MB")
    assert type(info.value).__name__ == "LimitExceeded"
    assert str(info.value) == (f"4999 x 4999 grid needs about {human_bytes(e.bytes)} to build, "
                               "the limit is 2.0 GiB (ISOHYPSE_JOB_MEMORY_MB)")
    refuse_over(e, None)  # no budget
    refuse_over(None, 1)  # no estimate
    refuse_over(Estimate("tiny", 3, 1), 1 << 20)


def test_npz_reads_only_the_members_it_uses(tmp_path: Path) -> None:
    """An unused 200 MB member (200 KB compressed) is never decoded."""
    path = npz_with_unused(tmp_path / "unused.npz", 200_000_000)
    assert path.stat().st_size < 1_000_000
    e = estimate(path)
    assert e is not None and (e.what, e.extra_bytes) == ("64 x 64 grid", 64 * 64 * 8)
    tracemalloc.start()
    t = time.perf_counter()
    try:
        surface = read(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert surface.n_vertices == 64 * 64
    assert surface.meta["arrays"] == ["unused", "z"]
    assert peak < 20 * MIB, f"peak {peak / MIB:.0f} MiB"
    assert time.perf_counter() - t < 10


# -- refused up front ----------------------------------------------------------------


def test_upload_over_the_job_budget_is_refused_at_once(tmp_path: Path) -> None:
    """A 1000 x 1000 grid (a few KB) against a 64 MiB budget: 413 with the reason, nothing kept."""
    settings = test_settings(tmp_path, job_memory_mb=64)
    payload = ramp_tif(tmp_path / "big.tif", 1000, 1000).read_bytes()
    assert len(payload) < 200_000
    need = human_bytes(1000 * 1000 * BYTES_PER_NODE)

    async def check(client: httpx.AsyncClient, _app: object) -> None:
        t = time.perf_counter()
        r = await client.post("/api/datasets", files={"file": ("big.tif", payload)})
        assert time.perf_counter() - t < 10
        assert r.status_code == 413, r.text
        assert r.json() == {"error": "LimitExceeded", "detail": (
            f"big.tif: 1000 x 1000 grid needs about {need} to build, "
            "the limit is 64 MiB (ISOHYPSE_JOB_MEMORY_MB)")}
        assert (await client.get("/api/datasets")).json()["datasets"] == []

    run_with_client(settings, check)
    uploads = settings.data_dir / "uploads"
    assert not uploads.exists() or list(uploads.iterdir()) == []


def test_a_queued_job_over_the_budget_fails_before_reading(tmp_path: Path) -> None:
    """A dataset queued under a larger budget fails with the reason, no value decoded."""
    settings = test_settings(tmp_path, job_memory_mb=64)
    stores = open_stores(settings, run_migrations=True)
    try:
        folder = settings.data_dir / "uploads" / ("a" * 32)
        folder.mkdir(parents=True)
        ramp_tif(folder / "big.tif", 1000, 1000)
        stores.datasets.create("a" * 32, name="big", filename="big.tif", size_bytes=1)
        ds = stores.datasets.claim_next()
        assert ds is not None
        t = time.perf_counter()
        assert run_job(settings, ds.id, ds.attempt) == "failed"
        assert time.perf_counter() - t < 10
        row = stores.datasets.get(ds.id)
        assert row is not None and row.status == "failed"
        assert row.error is not None
        assert row.error.startswith("big.tif: 1000 x 1000 grid needs about ")
        assert row.error.endswith("the limit is 64 MiB (ISOHYPSE_JOB_MEMORY_MB)")
    finally:
        stores.close()


# -- budgets enforced by the OS on the worker ---------------------------------------


async def _upload(client: httpx.AsyncClient, name: str, payload: bytes, **headers: str) -> httpx.Response:
    return await client.post("/api/datasets", files={"file": (name, payload)}, headers=headers)


def test_job_past_its_memory_limit_fails_and_the_next_succeeds(tmp_path: Path) -> None:
    """A 2DM mesh (no header count) needs more than 64 MiB: RLIMIT_AS stops it."""
    settings = test_settings(tmp_path, job_memory_mb=64)
    big = mesh_2dm(tmp_path / "big.2dm", 400).read_bytes()
    small = write_asc(tmp_path / "small.asc", [[float(r + c) for c in range(12)] for r in range(10)],
                      0.0, 0.0, 1.0).read_bytes()

    async def check(client: httpx.AsyncClient, app: object) -> None:
        r = await _upload(client, "big.2dm", big)
        assert r.status_code == 202, r.text
        failed = await wait_status(client, r.json()["id"], ("failed", "ready"), timeout=120)
        assert failed["status"] == "failed", failed
        assert "job memory limit of 64 MiB (ISOHYPSE_JOB_MEMORY_MB)" in failed["error"]
        assert "\n" not in failed["error"]
        r = await _upload(client, "small.asc", small)
        ready = await wait_status(client, r.json()["id"], ("failed", "ready"), timeout=120)
        assert ready["status"] == "ready", ready
        assert (await client.get("/api/health")).status_code == 200

    run_with_client(settings, check)


def test_job_past_its_cpu_limit_is_stopped_and_the_next_succeeds(tmp_path: Path) -> None:
    """RLIMIT_CPU of 2 s against a build of some 20 CPU seconds: SIGXCPU, the reason, a fresh worker."""
    settings = test_settings(tmp_path, job_timeout_s=2)
    big = ramp_tif(tmp_path / "slow.tif", 1200, 1200).read_bytes()
    small = write_asc(tmp_path / "small.asc", [[float(r * c) for c in range(12)] for r in range(10)],
                      0.0, 0.0, 1.0).read_bytes()

    async def check(client: httpx.AsyncClient, app: object) -> None:
        r = await _upload(client, "slow.tif", big)
        assert r.status_code == 202, r.text
        t = time.perf_counter()
        failed = await wait_status(client, r.json()["id"], ("failed", "ready"), timeout=120)
        assert failed["status"] == "failed", failed
        assert failed["error"] == ("stopped: the build used more than the job time limit of 2 s "
                                   "of CPU (ISOHYPSE_JOB_TIMEOUT_S)")
        assert time.perf_counter() - t < 60
        r = await _upload(client, "small.asc", small)
        ready = await wait_status(client, r.json()["id"], ("failed", "ready"), timeout=120)
        assert ready["status"] == "ready", ready

    run_with_client(settings, check)


# -- warm workers and a fair queue ------------------------------------------------------


def test_quick_failures_reuse_the_warm_worker_and_one_client_is_bounded(tmp_path: Path) -> None:
    settings = test_settings(tmp_path, max_queued_per_client=3)
    junk = b"ply\nnonsense\n"  # recognised at upload, refused by the reader in the job
    other = "ihk_" + "A" * 43  # a key held by another client (it opens no dataset)

    async def check(client: httpx.AsyncClient, app: object) -> None:
        jobs = app.state.services.jobs  # type: ignore[attr-defined]
        ids = []
        for i in range(3):
            r = await _upload(client, f"junk{i}.ply", junk)
            assert r.status_code == 202, r.text
            ids.append(r.json()["id"])
        # The worker is still warming up: three wait, the fourth is one too many.
        r = await _upload(client, "junk3.ply", junk)
        assert r.status_code == 429, r.text
        assert r.json() == {"error": "QueueFull", "detail": (
            "you already have 3 uploads arriving or waiting to be built (the limit is 3, "
            "ISOHYPSE_MAX_QUEUED_PER_CLIENT): upload again when one is done")}
        r = await _upload(client, "theirs.ply", junk, authorization=f"Bearer {other}")
        assert r.status_code == 202, r.text  # another client's share is its own
        ids.append(r.json()["id"])
        for dataset_id in ids:
            body = await wait_status(client, dataset_id, ("failed", "ready"), timeout=120)
            assert body["status"] == "failed" and "PLY" in body["error"]
        pids = jobs.worker_pids
        t = time.perf_counter()
        for i in range(5):
            r = await _upload(client, f"again{i}.ply", junk)
            assert r.status_code == 202, r.text
            await wait_status(client, r.json()["id"], ("failed",), timeout=60)
        # One warm process took them all: no process start per job.
        assert jobs.worker_pids == pids
        assert time.perf_counter() - t < 30

    run_with_client(settings, check)


def test_uploads_sent_at_once_cannot_pass_the_bound_together(tmp_path: Path) -> None:
    """Six uploads at once from one client: the share check sees those still arriving."""
    settings = test_settings(tmp_path, max_queued_per_client=3)
    junk = b"ply\nnonsense\n"

    async def check(client: httpx.AsyncClient, app: object) -> None:
        answers = await asyncio.gather(*(_upload(client, f"at_once{i}.ply", junk) for i in range(6)))
        codes = sorted(r.status_code for r in answers)
        assert codes.count(202) <= 3 and codes.count(429) >= 3, codes
        assert set(codes) <= {202, 429}, codes

    run_with_client(settings, check)


# -- the CLI on SIGTERM ----------------------------------------------------------------


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_cli_build_cleans_up_on_sigterm(tmp_path: Path) -> None:
    """SIGTERM during the tile stage: exit 143, one line, no scratch folder, no pool worker left."""
    src = ramp_tif(tmp_path / "grid.tif", 1000, 1000)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "isohypse", "build", str(src), "-o", str(out), "--workers", "2"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")},
    )
    try:
        deadline = time.monotonic() + 240
        while not list(tmp_path.glob(".out.tmp-*")) or len(_children(proc.pid)) < 2:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline, "the build never reached its tile stage"
            time.sleep(0.05)
        workers = _children(proc.pid)
        t = time.perf_counter()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143
    assert time.perf_counter() - t < 30
    assert err.decode().strip().splitlines()[-1] == "isohypse: terminated; nothing was written"
    assert "Traceback" not in err.decode()
    assert list(tmp_path.glob(".out*")) == [] and not out.exists()
    deadline = time.monotonic() + 10
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers), "pool workers outlived the build"


def test_cli_build_refuses_an_input_over_its_memory_budget(tmp_path: Path) -> None:
    src = ramp_tif(tmp_path / "grid.tif", 1000, 1000)
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "isohypse", "build", str(src), "-o", str(tmp_path / "out"),
                        "--memory-mb", "100"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert time.perf_counter() - t < 30
    assert r.returncode == 2
    need = human_bytes(1000 * 1000 * BYTES_PER_NODE)
    assert r.stderr.strip() == (f"isohypse: error: grid.tif: 1000 x 1000 grid needs about {need} "
                                "to build, the limit is 100 MiB (--memory-mb)")
    assert list(tmp_path.glob("*out*")) == []



def test_a_build_fits_the_budget_its_estimate_admits(tmp_path: Path) -> None:
    """A 1000 x 1000 grid under an OS limit of just its estimate (BYTES_PER_NODE a node): it builds.

    BYTES_PER_NODE is a measured peak with a margin, over a process that
    has built before (bench/bench_jobres.py: what the first read of a format
    loads once is not per node): such a process, limited by ``job_limits``
    as a worker's job is, must build the grid, with two workers forked
    inside the limit. Were the build to grow past the figure, the limit
    would stop it here.
    """
    small, big = ramp_tif(tmp_path / "small.tif", 16, 16), ramp_tif(tmp_path / "big.tif", 1000, 1000)
    code = f"""
from isohypse.build import build
from isohypse.limits import job_limits
from isohypse.readers import estimate
from isohypse.tiling import warm_up
warm_up()
build({str(small)!r}, {str(tmp_path / "small")!r}, workers=1)
e = estimate(__import__("pathlib").Path({str(big)!r}))
assert e.bytes == 1000 * 1000 * {BYTES_PER_NODE}, e
with job_limits(e.bytes, None):
    build({str(big)!r}, {str(tmp_path / "big")!r}, workers=2)
"""
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-800:]
    assert (tmp_path / "big" / "tileset.json").is_file()
