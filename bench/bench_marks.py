"""Marks benchmark: frame times while panning with 0 and with 10,000 marks.

Chromium/SwiftShader, a small synthetic terrain. Marks are mixed kinds
(half points, 30 % polylines, 20 % polygons of 2..8 vertices, titled, all
categories) spread over the dataset, given to ``window.isohypse.marksLayer``.
For each projection (map, 3D) and each mark count, alternating in rounds in
one page, the view is panned step by step and each frame is timed:

- *draw*: one viewer draw (the WebGL frame, waited for with a one-pixel
  ``readPixels``, and the overlay's draw, called from the viewer's frame
  event) plus a one-pixel ``getImageData`` of the overlay, which waits for
  its raster;
- *rAF*: the interval between animation frames while the pan is driven
  from ``requestAnimationFrame`` (what the person sees, compositing included);
- *rest*: after each pan, the overlay's redraw once the view rests (while
  the view moves, the overlay shows its last picture moved with the view;
  the redraw comes in a frame of its own, the viewer does not draw then).

Prints one table (median and max per condition, ratio of 10,000 marks to 0)
and the overlay's own draw time.

    .venv/bin/python bench/bench_marks.py [--triangles 100000] [--marks 10000] [--steps 30] [--rounds 3] [--views map,3d]

The terrain is ``bench/terrain.py`` (bench/out/, built once and reused).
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

MAKE_MARKS = """([n, seed]) => {
    const meta = window.isohypse.meta;
    const [[x0, y0, z0], [x1, y1, z1]] = meta.bounds;
    const cats = ["note", "question", "error", "feature", "refine"];
    let s = seed;
    const rnd = () => (s = (s * 16807) % 2147483647) / 2147483647;
    const marks = [];
    const zm = (z0 + z1) / 2;
    for (let i = 0; i < n; i++) {
        const u = rnd(), kindDraw = rnd();
        const kind = u < 0.5 ? "point" : u < 0.8 ? "polyline" : "polygon";
        const cx = x0 + (x1 - x0) * rnd(), cy = y0 + (y1 - y0) * rnd();
        const r = (x1 - x0) * (0.002 + 0.01 * kindDraw);
        const count = kind === "point" ? 1 : (kind === "polyline" ? 2 : 3) + Math.floor(rnd() * 6);
        const coordinates = [];
        for (let k = 0; k < count; k++) {
            const a = (2 * Math.PI * k) / count + rnd() * 0.5;
            coordinates.push(kind === "point" ? [cx, cy, zm] : [cx + r * Math.cos(a), cy + r * Math.sin(a), zm]);
        }
        marks.push({id: `m${i}`, kind, coordinates, title: `mark ${i}`, category: cats[i % cats.length]});
    }
    return marks;
}"""

# One condition: pan `steps` times, timing each frame both ways (see the module docstring).
PAN = """async ([steps, stepPx]) => {
    const api = window.isohypse, layer = api.marksLayer;
    const viewer = window.isohypseViewer;  // the page's debugging handle: one frame, as the page draws it
    const gl = viewer.renderer.getContext(), px = new Uint8Array(4);
    const ctx = layer.overlay.canvas.getContext("2d", {willReadFrequently: true});
    const v0 = api.getView();
    const mpp = 2 * v0.distance * Math.tan(Math.PI / 8) / document.querySelector("#map").clientHeight;
    const at = (i) => {
        const a = (2 * Math.PI * i) / steps, d = stepPx * mpp * 6;
        return [v0.target[0] + d * Math.cos(a), v0.target[1] + d * Math.sin(a), v0.target[2]];
    };
    const draw = [], overlay = [], rest = [];
    // the overlay's redraw at rest: its duration once the moved picture is replaced
    // (not waiting for 3D draping to finish: seconds of frames with 10,000 marks)
    const settled = () => new Promise((resolve) => {
        const step = () => layer.overlay.moved ? requestAnimationFrame(step) : resolve(layer.stats().ms);
        requestAnimationFrame(step);
    });
    for (let i = 0; i < steps; i++) {
        api.setView({target: at(i)});
        const t0 = performance.now();
        viewer.rig.apply();
        viewer.draw();
        gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
        ctx.getImageData(0, 0, 1, 1);
        draw.push(performance.now() - t0);
        overlay.push(layer.stats().ms);
    }
    rest.push(await settled());
    const raf = await new Promise((resolve) => {
        const out = [];
        let i = 0, last = 0;
        const step = (t) => {
            if (i > 0) out.push(t - last);
            last = t;
            if (i++ >= steps) return resolve(out);
            api.setView({target: at(i)});
            requestAnimationFrame(step);
        };
        requestAnimationFrame(step);
    });
    rest.push(await settled());
    api.setView({target: v0.target});
    return {draw, overlay, raf, rest};
}"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--triangles", type=int, default=100_000)
    ap.add_argument("--marks", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=30, help="pan steps per measurement")
    ap.add_argument("--rounds", type=int, default=3, help="alternations of 0 and N marks")
    ap.add_argument("--views", default="map,3d", help="projections measured, comma-separated")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=800)
    a = ap.parse_args()

    out = REPO / "bench" / "out"
    out.mkdir(parents=True, exist_ok=True)
    name = f"t{a.triangles // 1000}k"
    ply = out / f"{name}.ply"
    tiles = out / "tiles"
    if not ply.exists():
        subprocess.run([sys.executable, str(REPO / "bench" / "terrain.py"),
                        "--triangles", str(a.triangles), "--origin", "780000,3260000", "--out", str(ply)], check=True)
    if not (tiles / name / "tileset.json").exists():
        from isohypse.build import build

        build(ply, tiles / name)
    dist = out / "dist-marks"
    subprocess.run(["npx", "vite", "build", "--outDir", str(dist), "--emptyOutDir", "--logLevel", "error"],
                   cwd=REPO, check=True)

    from playwright.sync_api import sync_playwright

    results: dict[tuple[str, int], dict[str, list[float]]] = {}
    open_ms: dict[str, list[float]] = {}
    with StaticServer(dist, tiles) as server, sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=chromium_args())
        ctx = browser.new_context(viewport={"width": a.width + 300, "height": a.height}, device_scale_factor=1)
        page = ctx.new_page()
        page.goto(f"{server.url}/view/{name}")
        page.wait_for_function("() => window.isohypse !== undefined && window.isohypse.marksLayer !== undefined")
        page.evaluate("() => window.isohypse.ready")
        page.evaluate(f"() => {{ window.__marks = ({MAKE_MARKS})([{a.marks}, 7]); }}")
        views = [v for v in ("map", "3d") if v in a.views.split(",")]
        for projection in views:
            if projection == "3d":
                page.evaluate("() => window.isohypse.setView({projection: '3d', tilt: 45, heading: 20})")
                page.evaluate("() => window.isohypse.ready")
            for _ in range(a.rounds):
                for n in (0, a.marks):
                    t0 = time.perf_counter()
                    page.evaluate("(n) => window.isohypse.marksLayer.setMarks(n ? window.__marks : [])", n)
                    # open: setMarks and the first overlay draw (3D: draping continues over later frames)
                    page.evaluate("() => window.isohypse.measureFrames(1)")
                    if n:
                        open_ms.setdefault(projection, []).append((time.perf_counter() - t0) * 1000)
                    page.evaluate("() => window.isohypse.ready")
                    r = page.evaluate(PAN, [a.steps, 4])
                    print(f"{projection} {n} marks: {statistics.median(r['draw']):.0f} ms a draw", file=sys.stderr, flush=True)
                    acc = results.setdefault((projection, n), {"draw": [], "overlay": [], "raf": [], "rest": []})
                    for k in acc:
                        acc[k].extend(r.get(k, []))
        browser.close()

    def cell(xs: list[float]) -> str:
        return f"{statistics.median(xs):.1f} / {max(xs):.1f}"

    print(f"canvas {a.width}x{a.height}, {a.triangles:,}-triangle terrain, {a.marks:,} marks, "
          f"{a.rounds} rounds x {a.steps} pan steps, Chromium SwiftShader\n")
    print(f"| view | frame | 0 marks: median / max ms | {a.marks:,} marks: median / max ms | "
          "ratio of medians | max with marks / median without |")
    print("|---|---|---|---|---|---|")
    for projection in views:
        z, m = results[(projection, 0)], results[(projection, a.marks)]
        for k, label in (("draw", "draw (WebGL + overlay)"), ("raf", "rAF interval")):
            print(f"| {projection} | {label} | {cell(z[k])} | {cell(m[k])} | "
                  f"{statistics.median(m[k]) / statistics.median(z[k]):.2f} | {max(m[k]) / statistics.median(z[k]):.2f} |")
    print()
    print("| view | overlay in a pan frame with marks: median / max ms | overlay redraw at rest: median / max ms | "
          "open (setMarks + first frame), median ms |")
    print("|---|---|---|---|")
    for projection in views:
        m = results[(projection, a.marks)]
        rest = cell(m["rest"]) if m["rest"] else "-"
        print(f"| {projection} | {cell(m['overlay'])} | {rest} | {statistics.median(open_ms[projection]):.0f} |")


if __name__ == "__main__":
    main()
