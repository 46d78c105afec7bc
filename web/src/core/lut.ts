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

/** Build the mapping of the current parameters (histogram falls back to linear without a histogram). */
export function makeMapping(params: Params, meta: DatasetMeta): Mapping {
  const domain = valueDomain(params, meta);
  const kind: MappingKind = params.mapping.kind === "histogram" && !domain.histogram ? "linear" : params.mapping.kind;
  return {
    kind,
    power: params.mapping.power,
    scales: sideScales(kind, params.mapping.scale, domain),
    domain,
    samples: kind === "histogram" ? histogramSamples(domain) : null,
  };
}

/** `a(v)`, the signed side value before the power, as the shader computes it. */
export function sideValue(m: Mapping, v: number): number {
  const H = v < 0 ? m.scales[0] : m.scales[1];
  if (m.kind === "atan") return (2 / Math.PI) * Math.atan(v / H);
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

/** A legend tick: `value` relative to the zero, `absolute` = value + zero, `t` its place on the bar. */
export interface Tick {
  value: number;
  absolute: number;
  t: number;
}

/** 1-2-5 step of about `span / n`. */
export function niceStep(span: number, n: number): number {
  const raw = span / Math.max(1, n);
  if (!(raw > 0) || !Number.isFinite(raw)) return 1;
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

/**
 * Legend ticks at round values that follow the mapping: placed at `t` =
 * valueToT(value), so a non-linear mapping spreads or crowds them like the
 * colours. Ticks closer than `minDt` on the bar to an already kept one are
 * dropped, sea level (0) first, then the others from the ends inwards.
 */
export function legendTicks(m: Mapping, maxTicks = 8, minDt = 0.06): Tick[] {
  const { min, max } = m.domain;
  const step = niceStep(max - min, maxTicks);
  const candidates: number[] = [];
  if (min <= 0 && max >= 0) candidates.push(0);
  for (let k = Math.ceil(min / step); k * step <= max + 1e-9 * step; k++) {
    const v = k * step;
    if (Math.abs(v) > 1e-9 * step) candidates.push(v);
  }
  const kept: Tick[] = [];
  for (const v of candidates) {
    const t = valueToT(m, v);
    if (kept.every((k) => Math.abs(k.t - t) >= minDt)) kept.push({ value: v, absolute: v + m.domain.zero, t });
  }
  return kept.sort((a, b) => a.value - b.value);
}
