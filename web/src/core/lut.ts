/**
 * LUT presets and the value -> LUT-index mapping (shading.md section 2), on
 * the CPU: for legends (ticks that follow the mapping), for the histogram
 * CDF the shader samples, and for the side scales `H`. The shader computes
 * the same maths in `shaders/chunks/mapping.glsl`; the Python twin is
 * `server/isohypse/shading/lut.py`.
 */
import type { DatasetMeta, Histogram, MappingKind, Params } from "./params";
import { elevationRange } from "./params";

/** Number of LUT entries: 10 bathymetric (deep to shallow), 10 hypsometric. */
export const LUT_SIZE = 20;
/** Samples of the histogram mapping passed to the shader (`u_histCdf`). */
export const CDF_SAMPLES = 64;

/**
 * LUT presets, `#rrggbb`, entries 0-9 sea (deep to shallow), 10-19 land.
 * `classic` follows the paper: blues, then green, yellow, brown, red, gray, white.
 */
export const LUT_PRESETS: Readonly<Record<string, readonly string[]>> = {
  classic: [
    "#08306b", "#08468f", "#0b5aa8", "#1c6fb8", "#3184c2", "#4a98cb", "#66abd4", "#86bfdc", "#a8d2e6", "#c8e3f0",
    "#2e8b3a", "#5aa33f", "#95bf4c", "#d2d764", "#f1e07a", "#d9b25a", "#b07f3b", "#a8462c", "#9a9a9a", "#ffffff",
  ],
  atlas: [
    "#1d3b73", "#25508a", "#2f659f", "#3d7ab2", "#5090c2", "#67a5cf", "#82b9da", "#a0cce3", "#bedeec", "#d8ecf4",
    "#acd0a5", "#94bf8b", "#a8c68f", "#bdcc96", "#d1d7ab", "#e1e4b5", "#efebc0", "#e8e1b6", "#ded6a3", "#cac0a0",
  ],
  gray: [
    "#1a2433", "#243042", "#2f3c51", "#3b4960", "#48566f", "#56647e", "#65738d", "#75829b", "#8692a9", "#98a3b6",
    "#5a5a5a", "#666666", "#737373", "#808080", "#8d8d8d", "#9a9a9a", "#a8a8a8", "#b7b7b7", "#c8c8c8", "#dcdcdc",
  ],
};

/** `#rrggbb` -> `[r, g, b]` in 0..1 (sRGB-encoded values, written to the framebuffer as is). */
export function hexToRgb(hex: string): [number, number, number] {
  const m = /^#?([0-9a-fA-F]{6})$/.exec(hex);
  if (!m) throw new Error(`not a #rrggbb colour: '${hex}'`);
  const n = parseInt(m[1], 16);
  return [((n >> 16) & 255) / 255, ((n >> 8) & 255) / 255, (n & 255) / 255];
}

/**
 * Band edges of the `"absolute"` mapping, metres from sea level: LUT entry
 * `i` covers `[ABSOLUTE_BREAKS[i], ABSOLUTE_BREAKS[i + 1])`, so a colour means
 * the same height in every dataset (a 150 m prairie is lowland green, a
 * 3,300 m alp gray rock). Sea 0-9 deep to shallow, land 10-19; the outer
 * ends (-11000, 9000) only bound the interpolation of a continuous LUT.
 * The sea is split finely near the shore (2, 5, 10, 20 m, as charts shade
 * depths), since most surveyed water is estuary and shelf, with the shelf
 * edge (200 m), the slope (1000, 2000 m) and the abyss (4000 m) beyond.
 */
export const ABSOLUTE_BREAKS: readonly number[] = [
  -11000, -4000, -2000, -1000, -200, -50, -20, -10, -5, -2,
  0, 50, 100, 200, 500, 1000, 1500, 2000, 3000, 5000, 9000,
];

/**
 * `a(v)` of the absolute mapping: piecewise linear through the breaks, `-1 +
 * k/10` at `ABSOLUTE_BREAKS[k]`, clamped beyond the ends (the shader's
 * `u_mapping == 3` branch).
 */
export function absoluteSideValue(v: number): number {
  const b = ABSOLUTE_BREAKS;
  if (v < b[0]) return -1;
  for (let i = 0; i < LUT_SIZE; i++) {
    if (v >= b[i] && v < b[i + 1]) return (i + (v - b[i]) / (b[i + 1] - b[i])) / 10 - 1;
  }
  return 1;
}

/** The 20 colours in use: the editor's override or the preset (unknown preset: classic). */
export function lutColors(params: Params): string[] {
  if (params.lut.colors && params.lut.colors.length === LUT_SIZE) return [...params.lut.colors];
  return [...(LUT_PRESETS[params.lut.preset] ?? LUT_PRESETS.classic)];
}

/** What is being mapped: its value range relative to its zero, and its histogram. */
export interface ValueDomain {
  /** Range of `v` (value minus sea level or pivot). */
  min: number;
  max: number;
  /** Histogram in the same shifted units, if the dataset has one. */
  histogram: Histogram | null;
  /** What was subtracted: sea level (elevation) or pivot (field). */
  zero: number;
}

/**
 * The value domain of the selected field: elevation relative to sea level,
 * or a field relative to its pivot (default: mid-range).
 */
export function valueDomain(params: Params, meta: DatasetMeta): ValueDomain {
  let lo: number;
  let hi: number;
  let hist: Histogram | null | undefined;
  let zero: number;
  const field = params.field === null ? undefined : meta.fields?.find((f) => f.name === params.field);
  if (field) {
    lo = field.min;
    hi = field.max;
    hist = field.histogram;
    zero = params.pivot ?? (field.min + field.max) / 2;
  } else {
    [lo, hi] = elevationRange(meta);
    hist = meta.histogram;
    zero = params.seaLevel;
  }
  const shifted = hist ? { edges: hist.edges.map((e) => e - zero), counts: [...hist.counts] } : null;
  return { min: lo - zero, max: hi - zero, histogram: shifted, zero };
}

/** Guard against a zero side (no sea, no land): any positive scale works there. */
const TINY = 1e-9;

/**
 * `H` per side (sea, land): the side's extreme for linear and histogram, a
 * fraction `scale` of it for atan.
 */
export function sideScales(kind: MappingKind, scale: number, domain: ValueDomain): [number, number] {
  const f = kind === "atan" ? scale : 1;
  return [Math.max(-domain.min, TINY) * f, Math.max(domain.max, TINY) * f];
}

/** Number of values `<= x` of a histogram, uniform within bins. */
function cumulative(h: Histogram, x: number): number {
  let c = 0;
  for (let i = 0; i < h.counts.length; i++) {
    const a = h.edges[i];
    const b = h.edges[i + 1];
    if (x >= b) c += h.counts[i];
    else if (x > a) c += (h.counts[i] * (x - a)) / (b - a);
  }
  return c;
}

/**
 * The signed side-CDF `a(v)` in [-1, 1]: -1 at the deepest value, 0 at the
 * zero, 1 at the highest, each side equalised on its own. A side without
 * values falls back to linear.
 */
export function histogramSideValue(h: Histogram, domain: ValueDomain, v: number): number {
  const total = h.counts.reduce((s, c) => s + c, 0);
  const atZero = cumulative(h, 0);
  if (v < 0) {
    if (atZero <= 0) return Math.max(-1, v / Math.max(-domain.min, TINY));
    return -(1 - Math.min(1, cumulative(h, v) / atZero));
  }
  const land = total - atZero;
  if (land <= 0) return Math.min(1, v / Math.max(domain.max, TINY));
  return Math.min(1, (cumulative(h, v) - atZero) / land);
}

/** `u_histCdf`: `a(v)` at CDF_SAMPLES points evenly over [domain.min, domain.max]. */
export function histogramSamples(domain: ValueDomain): number[] {
  const out: number[] = [];
  for (let i = 0; i < CDF_SAMPLES; i++) {
    const v = domain.min + ((domain.max - domain.min) * i) / (CDF_SAMPLES - 1);
    out.push(domain.histogram ? histogramSideValue(domain.histogram, domain, v) : linearSide(v, domain));
  }
  return out;
}

function linearSide(v: number, d: ValueDomain): number {
  return v < 0 ? Math.max(-1, v / Math.max(-d.min, TINY)) : Math.min(1, v / Math.max(d.max, TINY));
}

/** The mapping of one parameter set over one domain, CPU side. */
export interface Mapping {
  kind: MappingKind;
  power: number;
  scales: [number, number];
  domain: ValueDomain;
  /** Only for histogram: the shader's samples (the CPU interpolates the same ones). */
  samples: number[] | null;
}

/**
 * Build the mapping of the current parameters. Histogram falls back to
 * linear without a histogram, absolute for a field (its heights in metres
 * mean nothing there).
 */
export function makeMapping(params: Params, meta: DatasetMeta): Mapping {
  const domain = valueDomain(params, meta);
  let kind: MappingKind = params.mapping.kind;
  if (kind === "histogram" && !domain.histogram) kind = "linear";
  if (kind === "absolute" && isFieldSelected(params, meta)) kind = "linear";
  return {
    kind,
    power: params.mapping.power,
    scales: sideScales(kind, params.mapping.scale, domain),
    domain,
    samples: kind === "histogram" ? histogramSamples(domain) : null,
  };
}

/** Whether a known scalar field (not elevation) is the mapped value. */
function isFieldSelected(params: Params, meta: DatasetMeta): boolean {
  return params.field !== null && !!meta.fields?.some((f) => f.name === params.field);
}

/** `a(v)`, the signed side value before the power, as the shader computes it. */
export function sideValue(m: Mapping, v: number): number {
  const H = v < 0 ? m.scales[0] : m.scales[1];
  if (m.kind === "atan") return (2 / Math.PI) * Math.atan(v / H);
  if (m.kind === "absolute") return absoluteSideValue(v);
  if (m.kind === "histogram" && m.samples) {
    const span = Math.max(m.domain.max - m.domain.min, 1e-30);
    const x = Math.min(1, Math.max(0, (v - m.domain.min) / span)) * (CDF_SAMPLES - 1);
    const i0 = Math.floor(x);
    const i1 = Math.min(i0 + 1, CDF_SAMPLES - 1);
    const a = m.samples[i0] + (m.samples[i1] - m.samples[i0]) * (x - i0);
    return v < 0 ? Math.min(a, 0) : Math.max(a, 0);
  }
  return Math.min(1, Math.max(-1, v / H));
}

/** LUT index `t` in [0, 1] of a value `v` (relative to sea level / pivot). */
export function valueToT(m: Mapping, v: number): number {
  const a = sideValue(m, v);
  const t = 0.5 + 0.5 * Math.sign(a) * Math.pow(Math.abs(a), m.power);
  return v < 0 ? Math.min(t, 0.4999) : Math.max(t, 0.5);
}

/** Inverse of `valueToT` (by bisection, so it holds for every mapping): the value at index `t`. */
export function tToValue(m: Mapping, t: number): number {
  if (t <= 0) return m.domain.min;
  if (t >= 1) return m.domain.max;
  let lo = Math.min(m.domain.min, 0);
  let hi = Math.max(m.domain.max, 0);
  // valueToT saturates beyond the domain for linear/histogram; atan needs room.
  if (m.kind === "atan") {
    lo = Math.min(lo, -m.scales[0] * 1e6);
    hi = Math.max(hi, m.scales[1] * 1e6);
  }
  for (let i = 0; i < 200; i++) {
    const mid = (lo + hi) / 2;
    if (valueToT(m, mid) < t) lo = mid;
    else hi = mid;
  }
  return (lo + hi) / 2;
}

/** The 21 band edges of a stepped LUT: value at t = k/20 (clamped to the domain). */
export function bandEdges(m: Mapping): number[] {
  const out: number[] = [];
  for (let k = 0; k <= LUT_SIZE; k++) {
    const v = k === LUT_SIZE / 2 ? 0 : tToValue(m, k / LUT_SIZE);
    out.push(Math.min(m.domain.max, Math.max(m.domain.min, v)));
  }
  return out;
}

/** 1-2-5 step of about `span / n`. */
export function niceStep(span: number, n: number): number {
  const raw = span / Math.max(1, n);
  if (!(raw > 0) || !Number.isFinite(raw)) return 1;
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

/** How round a band edge of the absolute mapping is: 1000s before 500s, 100s, 50s, 10s. */
function roundness(v: number): number {
  const a = Math.abs(v);
  const i = [1000, 500, 100, 50, 10].findIndex((d) => a % d === 0);
  return i < 0 ? 5 : i;
}

/**
 * Values worth a legend tick, most important first (a legend keeps them in
 * this order while their labels fit): the zero (sea level or the pivot),
 * the absolute mapping's band edges (roundest first), then multiples of
 * 1-2-5 steps from coarse (about 2 per bar) to fine (about `maxTicks`;
 * by default 16, or 128 for atan and histogram, which stretch part of the
 * range over most of the bar).
 * Round in what the legend prints, `v + shift`: elevation prints `v`, the
 * height from sea level (`shift` 0, the legend states the sea level when it
 * is not 0); a field prints its own values (`shift` = the pivot, and the
 * pivot itself is not a candidate). Returned as `v`.
 */
export function tickCandidates(m: Mapping, maxTicks: number | null = null, shift = 0): number[] {
  const finest = maxTicks ?? (m.kind === "atan" || m.kind === "histogram" ? 128 : 16);
  const min = m.domain.min + shift;
  const max = m.domain.max + shift;
  const span = max - min;
  const eps = 1e-9 * Math.max(Math.abs(min), Math.abs(max), 1e-30);
  const out: number[] = [];
  const add = (v: number) => {
    if (v >= min - eps && v <= max + eps && !out.some((u) => Math.abs(u - v) <= eps)) out.push(v);
  };
  if (shift === 0 && min <= 0 && max >= 0) add(0);
  if (m.kind === "absolute" && shift === 0) {
    const inside = ABSOLUTE_BREAKS.slice(1, -1).filter((b) => b >= min && b <= max);
    inside.sort((a, b) => roundness(a) - roundness(b) || Math.abs(b) - Math.abs(a));
    inside.forEach(add);
  }
  for (let n = 2; n <= finest; n *= 2) {
    const step = niceStep(span, n);
    for (let k = Math.ceil(min / step - 1e-9); k * step <= max + eps; k++) add(k === 0 ? 0 : Number((k * step).toPrecision(12)));
  }
  return out.map((u) => u - shift);
}
