"""Build benchmark: ``isohypse.build.build`` on synthetic terrains, beside gltfpack.

Prints one table per run. For each mesh (``bench/terrain.py
--triangles N --origin 780000,3260000``, written once to bench/out/):

- build wall seconds (median of repeats) in a fresh process, from the PLY
  path (``readers.read`` included, imports not), for 1 and 2 workers;
- per stage: read, prepare, partition, tile pyramid (wall), and CPU seconds
  summed over workers for simplify, error and encode;
- peak memory: proportional set size (PSS) of the build's process tree,
  sampled every 20 ms (shared pages of forked workers counted once);
- tiles, levels, bytes per leaf triangle (leaf tiles only, and all levels),
  max leaf error (vertical, horizontal);
- the same mesh through ``npx gltfpack -cc`` (one level): seconds, bytes per
  triangle and its elevation step, measured by decoding its output;
- for the 2M mesh: bytes per leaf triangle with the stored shading data
  (``NORMAL``, 16-bit octahedral, and ``_SLOPE``, the default) and without
  (``vertex_shading=False``, the tiles of before), and the main process's
  seconds computing it; and meshopt's simplifier against
  fast-simplification on one node.

    .venv/bin/python bench/bench_build.py [--sizes 125000,2000000,5000000] [--repeats 3] [--repeats-large 1]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "bench" / "out"
TERRAIN = REPO / "bench" / "terrain.py"
PY = sys.executable


def mesh(n: int) -> Path:
    path = OUT / f"terrain_{n}.ply"
    if not path.exists():
        OUT.mkdir(parents=True, exist_ok=True)
        subprocess.run([PY, str(TERRAIN), "--triangles", str(n), "--origin", "780000,3260000", "--out", str(path)], check=True)
    return path


def tree_pss(pid: int) -> int:
    """PSS (bytes) of a process and all its descendants."""
    total = 0
    stack = [pid]
    while stack:
        p = stack.pop()
        try:
            for line in Path(f"/proc/{p}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1]) * 1024
                    break
            for t in Path(f"/proc/{p}/task").iterdir():
                kids = (t / "children").read_text().split()
                stack.extend(int(k) for k in kids)
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return total


def run_child(args: list[str]) -> tuple[dict[str, Any], int]:
    """Run ``--child`` in a fresh process; return its JSON and peak PSS."""
    proc = subprocess.Popen([PY, __file__, "--child", *args], stdout=subprocess.PIPE, text=True)
    peak = 0
    stop = threading.Event()

    def sample() -> None:
        nonlocal peak
        while not stop.is_set():
            peak = max(peak, tree_pss(proc.pid))
            time.sleep(0.02)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    out, _ = proc.communicate()
    stop.set()
    th.join()
    if proc.returncode != 0:
        raise RuntimeError(f"child failed: {args}")
    return json.loads(out.strip().splitlines()[-1]), peak


def child(ply: str, out: str, workers: int) -> None:
    from isohypse.build import build
    from isohypse.tiling import warm_up

    warm_up()  # numba cache load is an import cost, not build work
    s = build(ply, out, workers=workers)
    print(json.dumps(s.to_dict()))


def gltfpack(ply: Path, tmp: Path) -> dict[str, Any]:
    """gltfpack -cc on the same mesh (float32 positions relative to the corner)."""
    import trimesh

    m = trimesh.load(ply, process=False)
    v = np.asarray(m.vertices, dtype=np.float64)
    local = v - v.min(axis=0)
    src = tmp / "in.glb"
    trimesh.Trimesh(local.astype(np.float32), np.asarray(m.faces), process=False).export(src)
    dst = tmp / "gltfpack.glb"
    t = time.perf_counter()
    subprocess.run(["npx", "--no-install", "gltfpack", "-i", str(src), "-o", str(dst), "-cc"], check=True, cwd=REPO, capture_output=True)
    seconds = time.perf_counter() - t
    dec = tmp / "dec"
    dec.mkdir(exist_ok=True)
    res = subprocess.run(["node", str(REPO / "tests" / "js" / "decode_glb.mjs"), str(dec), str(dst)], check=True, capture_output=True, text=True, cwd=REPO)
    doc = json.loads(res.stdout)[0]
    gl = doc["json"]
    prim = gl["meshes"][0]["primitives"][0]
    acc = gl["accessors"][prim["attributes"]["POSITION"]]
    bv = gl["bufferViews"][acc["bufferView"]]
    raw = np.frombuffer(Path(doc["views"][acc["bufferView"]]).read_bytes(), dtype=np.uint8).reshape(acc["count"], bv["byteStride"])
    dtype = {5123: np.uint16, 5122: np.int16, 5126: np.float32, 5121: np.uint8}[acc["componentType"]]
    vals = raw[:, : 3 * np.dtype(dtype).itemsize].copy().view(dtype).reshape(-1, 3).astype(np.float64)
    if acc.get("normalized"):
        vals /= float(np.iinfo(dtype).max)
    node = next(n for n in gl["nodes"] if "mesh" in n)
    scale = np.array(node.get("scale", [1, 1, 1]), dtype=np.float64)
    y = np.unique(vals[:, 1] * scale[1])
    step = float(np.diff(y).min()) if len(y) > 1 else 0.0
    size = dst.stat().st_size
    return {"seconds": seconds, "bytes": size, "bytes_per_triangle": size / len(m.faces), "elevation_step_m": step}


def shading_cost(ply: Path, tmp: Path) -> list[list[str]]:
    """The 2M mesh built with and without the stored NORMAL / _SLOPE (2 workers, in this process)."""
    from isohypse.build import build
    from isohypse.tiling import TilingOptions

    rows = []
    for shading in (False, True):
        s = build(ply, tmp / f"shading-{shading}", workers=2, options=TilingOptions(vertex_shading=shading))
        tris = s.triangles
        rows.append([
            "NORMAL + _SLOPE" if shading else "none (before)",
            f"{s.bytes_per_leaf_triangle:.3f}", f"{s.bytes_per_leaf_triangle_all_levels:.3f}",
            f"{s.normal_bytes / tris:.3f}", f"{s.slope_bytes / tris:.3f}",
            f"{s.stage_seconds.get('shading', 0.0):.2f}", f"{s.seconds:.2f}",
        ])
    return rows


def simplifier_comparison(ply: Path) -> list[list[str]]:
    """The first node above the leaves (4 leaves) of the mesh, to a quarter, both ways."""
    import fast_simplification

    from isohypse import readers
    from isohypse.tiling import TilingOptions
    from isohypse.tiling.error import vertical_error
    from isohypse.tiling.partition import partition
    from isohypse.tiling.quantise import make_grid
    from isohypse.tiling.simplify import compact, simplify_node

    s = readers.read(ply)
    o = TilingOptions()
    grid = make_grid(s.vertices, o.horizontal_step, o.vertical_step)
    dec = grid.local(grid.quantise(s.vertices))
    src = s.vertices - grid.origin
    part = partition(dec, s.faces, o.tile_triangles)
    level = max(0, part.depth - 1)
    codes, start, end = part.nodes(level)
    faces = part.faces[start[0] : end[0]]
    used, local = compact(faces)
    pts = src[used]
    target = len(faces) // 4
    rows = []
    t = time.process_time()
    out = simplify_node(dec, faces, target)
    sec = time.process_time() - t
    rows.append(["meshopt simplify, LOCK_BORDER", f"{len(faces):,}", f"{len(out):,}", f"{sec:.3f}", f"{vertical_error(dec, out, pts):.3f}", "subset of source vertices"])
    p = dec[used]
    p0 = p.min(axis=0)
    t = time.process_time()
    pv, pf = fast_simplification.simplify((p - p0).astype(np.float32), local.astype(np.int32), target_count=target, preserve_border=True)
    sec = time.process_time() - t
    err = vertical_error(pv.astype(np.float64) + p0, pf.astype(np.int64), pts)
    rows.append(["fast-simplification, preserve_border", f"{len(faces):,}", f"{len(pf):,}", f"{sec:.3f}", f"{err:.3f}", "new vertex positions (off the grid)"])
    return rows


def fmt_case(n: int, w: int, runs: list[tuple[dict[str, Any], int]]) -> list[str]:
    sec = statistics.median(r[0]["seconds"] for r in runs)
    s = min(runs, key=lambda r: abs(r[0]["seconds"] - sec))[0]
    st, ws = s["stage_seconds"], s["worker_seconds"]
    peak = max(r[1] for r in runs) / 2**20
    return [
        f"{n:>9,}", str(w), f"{sec:6.2f}",
        f"{st['read']:.2f}", f"{st['prepare']:.2f}", f"{st['partition']:.2f}", f"{st.get('shading', 0.0):.2f}",
        f"{st['pyramid']:.2f}",
        f"{ws['simplify']:.2f}", f"{ws['error']:.2f}", f"{ws['encode']:.2f}",
        f"{peak:,.0f}", str(s["tiles"]), str(s["levels"]),
        f"{s['bytes_per_leaf_triangle']:.3f}", f"{s['bytes_per_leaf_triangle_all_levels']:.3f}",
        f"{s['max_leaf_error_m'] * 1000:.3f}", f"{s['max_leaf_horizontal_error_m'] * 100:.2f}",
        str(len(runs)),
    ]


HEADER = ["triangles", "workers", "build s", "read", "prepare", "partition", "leaf shading", "pyramid",
          "simplify cpu", "error cpu", "encode cpu", "peak MiB", "tiles", "levels",
          "B/leaf tri", "B/leaf tri all levels", "leaf err mm", "leaf err cm (h)", "runs"]


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="125000,2000000,5000000")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--repeats-large", type=int, default=1, help="repeats for meshes over 3M triangles")
    ap.add_argument("--no-gltfpack", action="store_true")
    ap.add_argument("--child", nargs=3, metavar=("PLY", "OUT", "WORKERS"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        child(a.child[0], a.child[1], int(a.child[2]))
        return
    sizes = [int(s) for s in a.sizes.split(",")]
    workers = [int(w) for w in a.workers.split(",")]
    rows, packs = [], []
    extra: list[list[str]] = []
    simp: list[list[str]] = []
    with tempfile.TemporaryDirectory(prefix="isohypse-bench-build-") as tmpd:
        tmp = Path(tmpd)
        for n in sizes:
            ply = mesh(n)
            reps = a.repeats_large if n > 3_000_000 else a.repeats
            for w in workers:
                if n > 3_000_000 and w == 1 and len(workers) > 1:
                    continue  # the machine is shared: the large case runs once, with both cores
                runs = [run_child([str(ply), str(tmp / f"out-{n}-{w}"), str(w)]) for _ in range(reps)]
                rows.append(fmt_case(n, w, runs))
                print(rows[-1], file=sys.stderr, flush=True)
            if not a.no_gltfpack:
                g = gltfpack(ply, tmp)
                packs.append([f"{n:>9,}", f"{g['seconds']:.2f}", f"{g['bytes_per_triangle']:.3f}", f"{g['elevation_step_m']:.3f}"])
            if n == 2_000_000:
                extra = shading_cost(ply, tmp)
                simp = simplifier_comparison(ply)
    print(f"cpu: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end")
    print(table(HEADER, rows))
    if packs:
        print()
        print(table(["triangles", "gltfpack -cc s", "B/triangle", "elevation step m"], packs))
    if simp:
        print()
        print(table(["simplifier (2M, one node)", "in", "out", "cpu s", "vertical error m", "vertices"], simp))
    if extra:
        print()
        print(table(["stored shading (2M, 2 workers)", "B/leaf tri", "B/leaf tri all levels",
                     "NORMAL B per leaf tri (all levels)", "_SLOPE B per leaf tri (all levels)",
                     "shading s (main process)", "build s"], extra))


if __name__ == "__main__":
    main()
