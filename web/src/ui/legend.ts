// Legend: the colour bar of the dataset's part of the LUT, with ticks at
// round values placed by the mapping in use (so a non-linear mapping spreads
// them like the colours) and labels that never overlap (measured boxes); the
// unit and the sea-level reference; the five tiers' styles with their
// intervals, and which base interval is in force.
import type { DatasetMeta, Params } from "../core/params";
import { LUT_SIZE, lutColors, makeMapping, tickCandidates, valueToT, type Mapping } from "../core/lut";
import { resolveTiers, type BaseIntervalSource } from "../core/tiers";

/** A tick or interval as a map prints it: 1000 and 0.005, not 1.00e+3 or 0.00500. */
export function fmt(x: number): string {
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e6 || a < 1e-4) return x.toExponential(2);
  if (a >= 1000) return String(Math.round(x));
  return String(+x.toPrecision(4));
}

/** A signed height: "+2", "-0.5", "0". */
export function signed(x: number): string {
  return x > 0 ? `+${fmt(x)}` : fmt(x);
}

/** A placed tick label: `x` of its tick, `[left, right]` of its text box (CSS px). */
export interface PlacedTick {
  value: number;
  text: string;
  x: number;
  left: number;
  right: number;
}

/** What `layoutTicks` needs to know about the bar and the text. */
export interface TickLayout {
  /** Bar position of a value (CSS px). */
  xOf(value: number): number;
  /** The label of a value. */
  text(value: number): string;
  /** Width of a label (CSS px): `ctx.measureText(s).width` in the browser. */
  measure(text: string): number;
  /** The labels must lie within `[left, right]`. */
  bounds: [number, number];
  /** Least gap between two labels, px. */
  gap: number;
  /** Boxes already taken (the unit's label). */
  reserved?: [number, number][];
}

/**
 * Legend ticks from `candidates` (most important first): a label is centred
 * on its tick, shifted inwards at the bar's ends by at most half its width
 * (so it still stands over its tick), and kept only where its box keeps
 * `gap` from every label kept before. Returned left to right.
 */
export function layoutTicks(candidates: number[], layout: TickLayout): PlacedTick[] {
  const taken: [number, number][] = [...(layout.reserved ?? [])];
  const kept: PlacedTick[] = [];
  const [lo, hi] = layout.bounds;
  for (const value of candidates) {
    const x = layout.xOf(value);
    if (!Number.isFinite(x)) continue;
    const text = layout.text(value);
    const w = layout.measure(text);
    let left = x - w / 2;
    if (left < lo) left = lo;
    if (left + w > hi) left = hi - w;
    if (left < lo || Math.abs(left + w / 2 - x) > w / 2 + 1e-9) continue;
    const right = left + w;
    if (taken.some(([a, b]) => left < b + layout.gap && right > a - layout.gap)) continue;
    taken.push([left, right]);
    kept.push({ value, text, x, left, right });
  }
  return kept.sort((a, b) => a.x - b.x);
}

/** The base interval in use and where it comes from (the viewer knows the visible one). */
export interface BaseIntervalInUse {
  value: number;
  source: BaseIntervalSource;
}

/** One line saying which base interval is in force. */
export function describeBase(base: BaseIntervalInUse, units: string): string {
  const why = {
    visible: "automatic, from the heights in view",
    dataset: "automatic, from the whole dataset",
    manual: "fixed",
  }[base.source];
  return `Base interval ${fmt(base.value)} ${units} (${why})`;
}

/** The legend's caption: what is tinted, its unit, and the zero the values are measured from. */
export function caption(params: Params, meta: DatasetMeta): string[] {
  const units = meta.units ?? "m";
  if (params.field !== null) return [params.field];
  const lines = [`Height (${units}) above sea level`];
  if (params.seaLevel !== 0) lines.push(`heights from sea level at ${signed(params.seaLevel)} ${units}`);
  return lines;
}

const FONT = "10px system-ui, sans-serif";
const BAR_H = 18;
const BAR_Y = 4;
const LABEL_GAP = 6;

export class Legend {
  private readonly canvas = document.createElement("canvas");
  private readonly caption = document.createElement("div");
  private readonly tiers = document.createElement("div");
  private readonly base = document.createElement("div");
  /** The ticks of the last drawn bar (for tests and the automation API). */
  ticks: PlacedTick[] = [];

  constructor(el: HTMLElement, private readonly meta: DatasetMeta) {
    this.canvas.setAttribute("aria-label", "colour bar");
    this.tiers.className = "tiers";
    this.caption.className = "caption";
    this.base.className = "base";
    el.replaceChildren(this.caption, this.canvas, this.tiers, this.base);
  }

  update(params: Params, base: BaseIntervalInUse): void {
    const units = this.meta.units ?? "m";
    const field = params.field;
    this.caption.replaceChildren(...caption(params, this.meta).map((line, i) => {
      const d = document.createElement("div");
      d.textContent = line;
      if (i > 0) d.className = "reference";
      return d;
    }));
    const tiers = resolveTiers(params, this.meta, base.source === "visible" ? base.value : null);
    this.drawBar(params, tiers);
    this.tiers.replaceChildren();
    const unit = field === null ? ` ${units}` : "";
    tiers.forEach((t, i) => {
      const sw = document.createElement("div");
      const [r, g, b] = t.color.map((c) => Math.round(c * 255));
      sw.className = "swatch";
      sw.style.borderTopColor = `rgb(${r},${g},${b})`;
      sw.style.borderTopWidth = i < 2 ? "3px" : "1.5px";
      const label = document.createElement("div");
      label.textContent = `${i + 1}: every ${fmt(t.interval)}${unit}${t.offset ? ` from ${fmt(t.offset)}${unit}` : ""}`;
      if (!t.enabled) { sw.classList.add("off"); label.classList.add("off"); }
      this.tiers.append(sw, label);
    });
    this.base.textContent = describeBase(base, field === null ? units : "");
  }

  private drawBar(params: Params, tiers: ReturnType<typeof resolveTiers>): void {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = Math.max(100, this.canvas.clientWidth || 260);
    const hgt = 62;
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(hgt * dpr);
    const ctx = this.canvas.getContext("2d");
    if (!ctx) return;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, hgt);
    ctx.font = FONT;
    const m = makeMapping(params, this.meta);
    const colors = lutColors(params);
    const units = params.field === null ? (this.meta.units ?? "m") : "";
    // The bar shows the dataset's part of the LUT, stretched to the width:
    // with the absolute mapping a 150 m prairie fills it with its three bands.
    const { min, max } = m.domain;
    const tmin = valueToT(m, min), tmax = valueToT(m, max);
    const unitW = units ? ctx.measureText(units).width + 4 : 0;
    const x0 = 2, x1 = w - 2 - unitW;
    const px = (t: number) => x0 + ((x1 - x0) * (t - tmin)) / Math.max(tmax - tmin, 1e-12);
    const half = LUT_SIZE / 2;
    if (params.lut.stepped) {
      for (let i = 0; i < LUT_SIZE; i++) {
        const a = Math.max(i / LUT_SIZE, tmin), b = Math.min((i + 1) / LUT_SIZE, tmax);
        if (b <= a) continue;
        ctx.fillStyle = colors[i];
        ctx.fillRect(px(a), BAR_Y, px(b) - px(a) + 0.5, BAR_H);
      }
    } else {
      // as the shader: interpolated between entry centres within one side, flat beyond the outer centres
      for (const side of [0, 1]) {
        const a = Math.max(side / 2, tmin), b = Math.min((side + 1) / 2, tmax);
        if (b <= a) continue;
        const g = ctx.createLinearGradient(px(side / 2), 0, px((side + 1) / 2), 0);
        for (let k = 0; k < half; k++) g.addColorStop((k + 0.5) / half, colors[side * half + k]);
        ctx.fillStyle = g;
        ctx.fillRect(px(a), BAR_Y, px(b) - px(a) + 0.5, BAR_H);
      }
    }
    ctx.strokeStyle = "#555";
    ctx.lineWidth = 1;
    ctx.strokeRect(x0 + 0.5, BAR_Y + 0.5, x1 - x0 - 1, BAR_H - 1);
    ctx.fillStyle = "#222";
    ctx.textAlign = "left";
    const labelY = BAR_Y + BAR_H + 14;
    const unitBox: [number, number] = [w - unitW + 2, w - 2];
    if (units) ctx.fillText(units, unitBox[0], labelY);
    this.ticks = layoutTicks(tickCandidates(m, null, params.field === null ? 0 : m.domain.zero), {
      xOf: (v) => px(valueToT(m, v)),
      text: (v) => fmt(params.field === null ? v : v + m.domain.zero),
      measure: (s) => ctx.measureText(s).width,
      bounds: [0, w],
      gap: LABEL_GAP,
      reserved: units ? [unitBox] : [],
    });
    for (const tick of this.ticks) {
      ctx.fillRect(Math.round(tick.x), BAR_Y + BAR_H, 1, 4);
      ctx.fillText(tick.text, tick.left, labelY);
    }
    // what the bar says, for screen readers; the label boxes, for tests
    this.canvas.setAttribute("aria-label", `colour bar: ${this.ticks.map((t) => t.text).join(", ")}${units ? ` ${units}` : ""}`);
    this.canvas.dataset.ticks = JSON.stringify(this.ticks.map((t) => ({ text: t.text, x: t.x, left: t.left, right: t.right })));
    this.canvas.dataset.unit = JSON.stringify(units ? { text: units, left: unitBox[0], right: unitBox[1] } : null);
    drawTierMarks(ctx, m, tiers, px);
  }
}

/** Tiers 1 and 2 under the bar: where the thick lines fall on the scale. */
function drawTierMarks(ctx: CanvasRenderingContext2D, m: Mapping, tiers: ReturnType<typeof resolveTiers>, px: (t: number) => number): void {
  const { min, max } = m.domain;
  for (let i = 1; i >= 0; i--) {
    const t = tiers[i];
    if (!t.enabled || !(t.interval > 0)) continue;
    if ((max - min) / t.interval > 60) continue;
    ctx.fillStyle = `rgb(${t.color.map((c) => Math.round(c * 255)).join(",")})`;
    for (let k = Math.ceil((min - t.offset) / t.interval); t.offset + k * t.interval <= max; k++) {
      const v = t.offset + k * t.interval;
      ctx.fillRect(Math.round(px(valueToT(m, v))) - 1, BAR_Y + BAR_H + 22, 2, 10);
    }
  }
}
