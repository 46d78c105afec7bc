"""Viewer benchmark: Chromium/SwiftShader at 1280x800 on the 2M-triangle terrain.

Prints one table: navigation to ``window.isohypse.ready`` over loopback, then
milliseconds per frame with contours on and off measured alternately in the
same page (per measurement the fastest of its frames, then medians over the
rounds, and the median of the per-round on/off ratios), and triangles drawn.

    .venv/bin/python bench/bench_viewer.py [--triangles 2000000] [--rounds 7] [--frames 6]

The terrain is ``bench/terrain.py --triangles N --origin 780000,3260000``
(written to bench/out/, built to bench/out/tiles/ once and reused).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "server"))

from browser.conftest import chromium_args  # noqa: E402
from browser.static_server import StaticServer  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--triangles", type=int, default=2_000_000)
    ap.add_argument("--rounds", type=int, default=7, help="on/off alternations")
    ap.add_argument("--frames", type=int, default=6, help="frames per measurement")
    ap.add_argument("--loads", type=int, default=3, help="navigations timed to ready")
    ap.add_argument("--view", default="", help="view state for the measured view (default: whole surface)")
    a = ap.parse_args()

    out = REPO / "bench" / "out"
    out.mkdir(parents=True, exist_ok=True)
    name = f"t{a.triangles // 1000}k" if a.triangles < 1_000_000 else f"t{a.triangles // 1_000_000}m"
    ply = out / f"{name}.ply"
    tiles = out / "tiles"
    if not ply.exists():
        subprocess.run([sys.executable, str(REPO / "bench" / "terrain.py"),
                        "--triangles", str(a.triangles), "--origin", "780000,3260000", "--out", str(ply)], check=True)
    if not (tiles / name / "tileset.json").exists():
        from isohypse.build import build

        t0 = time.perf_counter()
        build(ply, tiles / name)
        print(f"built {name} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    dist = out / "dist"
    subprocess.run(["npx", "vite", "build", "--outDir", str(dist), "--emptyOutDir", "--logLevel", "error"],
                   cwd=REPO, check=True)

    from playwright.sync_api import sync_playwright

    with StaticServer(dist, tiles) as server, sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=chromium_args())
        ctx = browser.new_context(viewport={"width": 1280 + 300, "height": 800}, device_scale_factor=1)
        page = ctx.new_page()
        url = f"{server.url}/view/{name}" + (f"#{a.view}" if a.view else "")
        loads = []
        for _ in range(a.loads):
            t0 = time.perf_counter()
            page.goto(url)
            page.wait_for_function("() => window.isohypse !== undefined")
            page.evaluate("() => window.isohypse.ready")
            loads.append(time.perf_counter() - t0)
        size = page.evaluate("() => { const c = document.querySelector('canvas#map'); return [c.width, c.height]; }")
        # On and off alternate inside one synchronous call: no animation frame runs in
        # between, so the tiles renderer cannot swap tiles and both draw the same triangles.
        rounds = page.evaluate("""([rounds, n]) => {
            const api = window.isohypse, out = [];
            for (let i = 0; i < rounds; i++) {
                api.setParams({contours: true});
                const on = api.measureFrames(n);
                api.setParams({contours: false});
                const off = api.measureFrames(n);
                // the fastest frame of each: the machine is shared, its noise only adds time
                out.push([Math.min(...on.frames), Math.min(...off.frames), on.triangles, off.triangles]);
            }
            api.setParams({contours: true});
            return out;
        }""", [a.rounds, a.frames])
        browser.close()
        on = [r[0] for r in rounds]
        off = [r[1] for r in rounds]
        tris = [r[2] for r in rounds]
        assert all(r[2] == r[3] for r in rounds), "on and off drew different triangles"

    m_on, m_off = statistics.median(on), statistics.median(off)
    ratio = statistics.median(x / y for x, y in zip(on, off, strict=True))
    print(f"| canvas | triangles drawn | navigation to ready (median of {a.loads}) | ms/frame contours on | "
          f"ms/frame contours off | on/off (median of per-round ratios) |")
    print("|---|---|---|---|---|---|")
    print(f"| {size[0]}x{size[1]} | {int(statistics.median(tris)):,} | {statistics.median(loads):.2f} s | "
          f"{m_on:.1f} | {m_off:.1f} | {ratio:.3f} |")
    print(f"\nper round on:  {', '.join(f'{x:.1f}' for x in on)}\nper round off: {', '.join(f'{x:.1f}' for x in off)}",
          file=sys.stderr)

if __name__ == "__main__":
    main()
