"""LUT presets and the value -> LUT-index mapping, CPU side.

Twin of ``web/src/core/lut.ts``: legends, the histogram samples the shader
reads (``u_histCdf``) and the side scales ``H``. The shader computes the
mapping itself in ``shaders/chunks/mapping.glsl``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from .params import Meta, Params, elevation_range

LUT_SIZE = 20
CDF_SAMPLES = 64
_TINY = 1e-9

#: Presets, entries 0-9 sea (deep to shallow), 10-19 land (same as lut.ts).
LUT_PRESETS: dict[str, list[str]] = {
    "classic": [
        "#08306b", "#08468f", "#0b5aa8", "#1c6fb8", "#3184c2", "#4a98cb", "#66abd4", "#86bfdc", "#a8d2e6", "#c8e3f0",
        "#2e8b3a", "#5aa33f", "#95bf4c", "#d2d764", "#f1e07a", "#d9b25a", "#b07f3b", "#a8462c", "#9a9a9a", "#ffffff",
    ],
    "atlas": [
        "#1d3b73", "#25508a", "#2f659f", "#3d7ab2", "#5090c2", "#67a5cf", "#82b9da", "#a0cce3", "#bedeec", "#d8ecf4",
        "#acd0a5", "#94bf8b", "#a8c68f", "#bdcc96", "#d1d7ab", "#e1e4b5", "#efebc0", "#e8e1b6", "#ded6a3", "#cac0a0",
    ],
    "gray": [
        "#1a2433", "#243042", "#2f3c51", "#3b4960", "#48566f", "#56647e", "#65738d", "#75829b", "#8692a9", "#98a3b6",
        "#5a5a5a", "#666666", "#737373", "#808080", "#8d8d8d", "#9a9a9a", "#a8a8a8", "#b7b7b7", "#c8c8c8", "#dcdcdc",
    ],
}

#: Band edges of the ``"absolute"`` mapping, metres from sea level: LUT entry
#: ``i`` covers ``[ABSOLUTE_BREAKS[i], ABSOLUTE_BREAKS[i + 1])`` (see lut.ts).
ABSOLUTE_BREAKS: list[float] = [
    -11000, -4000, -2000, -1000, -200, -50, -20, -10, -5, -2,
    0, 50, 100, 200, 500, 1000, 1500, 2000, 3000, 5000, 9000,
]


def absolute_side_value(v: float) -> float:
    """``a(v)`` of the absolute mapping: ``-1 + k/10`` at ``ABSOLUTE_BREAKS[k]``, linear between, clamped."""
    b = ABSOLUTE_BREAKS
    if v < b[0]:
        return -1.0
    for i in range(LUT_SIZE):
        if b[i] <= v < b[i + 1]:
            return (i + (v - b[i]) / (b[i + 1] - b[i])) / 10 - 1
    return 1.0


_HEX = re.compile(r"^#?([0-9a-fA-F]{6})$")


def hex_to_rgb(hex_colour: str) -> list[float]:
    """``#rrggbb`` -> ``[r, g, b]`` in 0..1 (sRGB-encoded, written as is)."""
    m = _HEX.match(hex_colour)
    if m is None:
        raise ValueError(f"not a #rrggbb colour: '{hex_colour}'")
    n = int(m.group(1), 16)
    return [((n >> 16) & 255) / 255, ((n >> 8) & 255) / 255, (n & 255) / 255]


def lut_colors(params: Params) -> list[str]:
    """The 20 colours in use: the editor's override, else the preset."""
    colors = params["lut"].get("colors")
    if colors and len(colors) == LUT_SIZE:
        return list(colors)
    return list(LUT_PRESETS.get(params["lut"]["preset"], LUT_PRESETS["classic"]))


@dataclass
class ValueDomain:
    """Range of ``v`` (value minus sea level or pivot), its histogram, the zero."""

    min: float
    max: float
    histogram: dict[str, list[float]] | None
    zero: float


def _field(params: Params, meta: Meta) -> dict[str, Any] | None:
    if params.get("field") is None:
        return None
    return next((f for f in meta.get("fields") or [] if f["name"] == params["field"]), None)


def value_domain(params: Params, meta: Meta) -> ValueDomain:
    """Domain of the selected field relative to sea level (elevation) or pivot."""
    field = _field(params, meta)
    if field is not None:
        lo, hi = float(field["min"]), float(field["max"])
        hist = field.get("histogram")
        pivot = params.get("pivot")
        zero = float(pivot) if pivot is not None else (lo + hi) / 2
    else:
        lo, hi = elevation_range(meta)
        hist = meta.get("histogram")
        zero = float(params["seaLevel"])
    shifted = (
        {"edges": [e - zero for e in hist["edges"]], "counts": list(hist["counts"])} if hist else None
    )
    return ValueDomain(lo - zero, hi - zero, shifted, zero)


def side_scales(kind: str, scale: float, domain: ValueDomain) -> tuple[float, float]:
    """``H`` per side (sea, land)."""
    f = scale if kind == "atan" else 1.0
    return max(-domain.min, _TINY) * f, max(domain.max, _TINY) * f


def _cumulative(h: dict[str, list[float]], x: float) -> float:
    c = 0.0
    edges, counts = h["edges"], h["counts"]
    for i, n in enumerate(counts):
        a, b = edges[i], edges[i + 1]
        if x >= b:
            c += n
        elif x > a:
            c += (n * (x - a)) / (b - a)
    return c


def _linear_side(v: float, d: ValueDomain) -> float:
    return max(-1.0, v / max(-d.min, _TINY)) if v < 0 else min(1.0, v / max(d.max, _TINY))


def histogram_side_value(h: dict[str, list[float]], domain: ValueDomain, v: float) -> float:
    """Signed side-CDF ``a(v)`` in [-1, 1], each side equalised on its own."""
    total = float(sum(h["counts"]))
    at_zero = _cumulative(h, 0.0)
    if v < 0:
        if at_zero <= 0:
            return max(-1.0, v / max(-domain.min, _TINY))
        return -(1 - min(1.0, _cumulative(h, v) / at_zero))
    land = total - at_zero
    if land <= 0:
        return min(1.0, v / max(domain.max, _TINY))
    return min(1.0, (_cumulative(h, v) - at_zero) / land)


def histogram_samples(domain: ValueDomain) -> list[float]:
    """``u_histCdf``: ``a(v)`` at CDF_SAMPLES points evenly over the domain."""
    out = []
    for i in range(CDF_SAMPLES):
        v = domain.min + ((domain.max - domain.min) * i) / (CDF_SAMPLES - 1)
        h = domain.histogram
        out.append(histogram_side_value(h, domain, v) if h else _linear_side(v, domain))
    return out


@dataclass
class Mapping:
    """The mapping of one parameter set over one domain."""

    kind: str
    power: float
    scales: tuple[float, float]
    domain: ValueDomain
    samples: list[float] | None


def make_mapping(params: Params, meta: Meta) -> Mapping:
    """Mapping of the current parameters (histogram without histogram, absolute for a field: linear)."""
    domain = value_domain(params, meta)
    kind = params["mapping"]["kind"]
    if kind == "histogram" and not domain.histogram:
        kind = "linear"
    if kind == "absolute" and _field(params, meta) is not None:
        kind = "linear"
    return Mapping(
        kind,
        float(params["mapping"]["power"]),
        side_scales(kind, float(params["mapping"]["scale"]), domain),
        domain,
        histogram_samples(domain) if kind == "histogram" else None,
    )


def side_value(m: Mapping, v: float) -> float:
    """``a(v)`` before the power, as the shader computes it."""
    H = m.scales[0] if v < 0 else m.scales[1]
    if m.kind == "atan":
        return (2 / math.pi) * math.atan(v / H)
    if m.kind == "absolute":
        return absolute_side_value(v)
    if m.kind == "histogram" and m.samples:
        span = max(m.domain.max - m.domain.min, 1e-30)
        x = min(1.0, max(0.0, (v - m.domain.min) / span)) * (CDF_SAMPLES - 1)
        i0 = math.floor(x)
        i1 = min(i0 + 1, CDF_SAMPLES - 1)
        a = m.samples[i0] + (m.samples[i1] - m.samples[i0]) * (x - i0)
        return min(a, 0.0) if v < 0 else max(a, 0.0)
    return min(1.0, max(-1.0, v / H))


def _sign(a: float) -> float:
    return 1.0 if a > 0 else -1.0 if a < 0 else 0.0


def value_to_t(m: Mapping, v: float) -> float:
    """LUT index ``t`` in [0, 1] of ``v``; the shore stays at ``v = 0``."""
    a = side_value(m, v)
    t = 0.5 + 0.5 * _sign(a) * math.pow(abs(a), m.power)
    return min(t, 0.4999) if v < 0 else max(t, 0.5)


def t_to_value(m: Mapping, t: float) -> float:
    """Inverse of :func:`value_to_t` by bisection."""
    if t <= 0:
        return m.domain.min
    if t >= 1:
        return m.domain.max
    lo = min(m.domain.min, 0.0)
    hi = max(m.domain.max, 0.0)
    if m.kind == "atan":
        lo = min(lo, -m.scales[0] * 1e6)
        hi = max(hi, m.scales[1] * 1e6)
    for _ in range(200):
        mid = (lo + hi) / 2
        if value_to_t(m, mid) < t:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def band_edges(m: Mapping) -> list[float]:
    """The 21 band edges of a stepped LUT (values at t = k/20, clamped)."""
    out = []
    for k in range(LUT_SIZE + 1):
        v = 0.0 if k == LUT_SIZE // 2 else t_to_value(m, k / LUT_SIZE)
        out.append(min(m.domain.max, max(m.domain.min, v)))
    return out


def nice_step(span: float, n: int) -> float:
    """1-2-5 step of about ``span / n``."""
    raw = span / max(1, n)
    if not (raw > 0) or not math.isfinite(raw):
        return 1.0
    p = math.pow(10, math.floor(math.log10(raw)))
    q = raw / p
    return (1 if q < 1.5 else 2 if q < 3.5 else 5 if q < 7.5 else 10) * p


def _roundness(v: float) -> int:
    a = abs(v)
    return next((i for i, d in enumerate((1000, 500, 100, 50, 10)) if a % d == 0), 5)


def tick_candidates(m: Mapping, max_ticks: int | None = None, shift: float = 0.0) -> list[float]:
    """Round values worth a legend tick, most important first (see ``tickCandidates``).

    Returns
    -------
    list of float
        Values ``v`` relative to the zero, within the domain: the zero, the
        absolute mapping's band edges (roundest first), then multiples of
        1-2-5 steps from about 2 to about ``max_ticks`` per bar (default 16,
        128 for atan and histogram, which stretch part of the range); round in
        ``v + shift`` (0 for elevation, the pivot for a field, whose pivot is
        then no candidate itself).
    """
    lo, hi = m.domain.min + shift, m.domain.max + shift
    span = hi - lo
    eps = 1e-9 * max(abs(lo), abs(hi), 1e-30)
    out: list[float] = []

    def add(v: float) -> None:
        if lo - eps <= v <= hi + eps and not any(abs(u - v) <= eps for u in out):
            out.append(float(v))

    if shift == 0 and lo <= 0 <= hi:
        add(0.0)
    if m.kind == "absolute" and shift == 0:
        inside = [b for b in ABSOLUTE_BREAKS[1:-1] if lo <= b <= hi]
        inside.sort(key=lambda b: (_roundness(b), -abs(b)))
        for b in inside:
            add(b)
    finest = max_ticks if max_ticks is not None else (128 if m.kind in ("atan", "histogram") else 16)
    n = 2
    while n <= finest:
        step = nice_step(span, n)
        k = math.ceil(lo / step - 1e-9)
        while k * step <= hi + eps:
            add(0.0 if k == 0 else float(f"{k * step:.12g}"))
            k += 1
        n *= 2
    return [u - shift for u in out]
