"""``isohypse.show`` in a real JupyterLab, driven in headless Chromium: a check to run by hand.

The test suite drives the widget through a harness
(``tests/browser/test_notebook_widget.py``); JupyterLab itself is not a
dependency of the project. This script runs the real thing. It starts
JupyterLab from a separate environment that has it (``--jupyter``, e.g. made
with ``uv venv /tmp/jl && uv pip install --python /tmp/jl/bin/python
jupyterlab``), with a kernel that sees this checkout's packages and the
anywidget and ipywidgets lab extensions of ``.venv``. It then opens a
notebook, runs its cells one by one, prints what the cells printed, and saves
a screenshot of the widget.

    .venv/bin/python scripts/jupyterlab_widget_check.py --jupyter /tmp/jl TILESET [--out shot.png]

It exits 1 unless every check holds: the tileset's metadata reached
the kernel, ``set_view`` from Python switched the viewer to 3D, and ``pick``
answered with a height inside the tileset's range.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SITE = REPO / ".venv" / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
CELLS = [
    "import isohypse\nw = isohypse.show({tileset!r}, height=420)\nw",
    "import json\nprint('META', json.dumps({{'bounds': w.meta.get('bounds'), 'error': w.error}}))",
    "w.set_view(projection='3d', tilt=55, heading=30)\nw.pick(300, 200)",
    "print('AFTER', json.dumps({{'state': w.state, 'picked': w.picked}}))",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tileset", type=Path)
    ap.add_argument("--jupyter", type=Path, required=True, help="environment with jupyterlab installed")
    ap.add_argument("--out", type=Path, default=Path("jupyterlab-widget.png"))
    args = ap.parse_args()
    sys.path.insert(0, str(REPO / "tests"))
    from playwright.sync_api import sync_playwright

    from conftest import CHROMIUM_ARGS

    with tempfile.TemporaryDirectory(prefix="isohypse-jl-") as tmp:
        root = Path(tmp)
        kernel = root / "data" / "kernels" / "isohypse"
        kernel.mkdir(parents=True)
        (kernel / "kernel.json").write_text(json.dumps({
            "argv": [str(args.jupyter / "bin" / "python"), "-m", "ipykernel_launcher", "-f", "{connection_file}"],
            "display_name": "isohypse", "language": "python",
            "env": {"PYTHONPATH": f"{REPO / 'server'}:{SITE}"},
        }))
        cells = [c.format(tileset=str(args.tileset.resolve())) for c in CELLS]
        (root / "nb").mkdir()
        (root / "nb" / "t.ipynb").write_text(json.dumps({
            "cells": [{"cell_type": "code", "metadata": {}, "source": c, "outputs": [], "execution_count": None}
                      for c in cells],
            "metadata": {"kernelspec": {"name": "isohypse", "display_name": "isohypse", "language": "python"}},
            "nbformat": 4, "nbformat_minor": 5,
        }))
        port = _free_port()
        env = {**os.environ, "JUPYTER_PATH": f"{root / 'data'}:{REPO / '.venv' / 'share' / 'jupyter'}",
               "JUPYTER_DATA_DIR": str(root / "data"), "JUPYTER_CONFIG_DIR": str(root / "config"),
               "JUPYTER_RUNTIME_DIR": str(root / "run")}
        lab = subprocess.Popen(
            [str(args.jupyter / "bin" / "jupyter-lab"), "--allow-root", "--no-browser", f"--port={port}",
             "--ip=127.0.0.1", "--IdentityProvider.token=check", f"--ServerApp.root_dir={root / 'nb'}",
             "--LabApp.expose_app_in_browser=True"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            time.sleep(10)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": 1200, "height": 900})
                page.goto(f"http://127.0.0.1:{port}/lab/tree/t.ipynb?token=check")
                page.wait_for_function("() => window.jupyterapp && document.querySelector('.jp-Notebook')",
                                       timeout=120_000)
                time.sleep(5)

                def run(i: int, wait: float) -> None:
                    page.evaluate(f"""async () => {{ const app = window.jupyterapp;
                        app.shell.currentWidget.content.activeCellIndex = {i};
                        await app.commands.execute('notebook:run-cell'); }}""")
                    time.sleep(wait)

                run(0, 0)
                page.wait_for_selector(".isohypse-widget canvas", timeout=180_000)
                time.sleep(12)  # the tiles stream in
                run(1, 4)
                run(2, 10)
                run(3, 4)
                texts = page.evaluate("() => [...document.querySelectorAll('.jp-OutputArea-output')]"
                                      ".map(e => e.innerText).filter(t => t.trim())")
                page.locator(".isohypse-widget").screenshot(path=str(args.out))
                browser.close()
        finally:
            os.killpg(lab.pid, signal.SIGTERM)
            lab.wait(30)
    lines = {t.split(" ", 1)[0]: json.loads(t.split(" ", 1)[1]) for t in texts if t.startswith(("META", "AFTER"))}
    print(json.dumps(lines, indent=1)[:3000])
    meta, after = lines.get("META", {}), lines.get("AFTER", {})
    ok = bool(meta.get("bounds")) and not meta.get("error") and "p:3" in after.get("state", "")
    result = (after.get("picked") or {}).get("result") or {}
    if ok and meta["bounds"]:
        lo, hi = meta["bounds"]
        ok = lo[2] - 0.01 <= float(result.get("z", float("nan"))) <= hi[2] + 0.01
    print(f"{'ok' if ok else 'FAILED'}; screenshot {args.out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
