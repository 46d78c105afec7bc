"""Helpers of the marks browser tests (drawing and parity): wait for the overlay, pick."""

from __future__ import annotations

from typing import Any


def frames(viewer: Any, n: int = 4) -> None:
    """Let the overlay draw in its own animation frames, draping finished."""
    viewer.js("""(n) => new Promise((resolve) => {
        let k = 0;
        const step = () => (++k >= n && !window.isohypse.marksLayer.stats().pending) ? resolve() : requestAnimationFrame(step);
        requestAnimationFrame(step);
    })""", n)


def pick(viewer: Any, x: float, y: float) -> list[float]:
    r = viewer.js("([x, y]) => window.isohypse.pick(x, y)", [x, y])
    assert r is not None, f"nothing picked at {x}, {y}"
    return [r["x"], r["y"], r["z"]]
