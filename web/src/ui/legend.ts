// Legend: the colour bar with ticks placed by the mapping in use (so a
// non-linear mapping spreads them like the colours), and the five tiers'
// styles with their current intervals.
import type { DatasetMeta, Params } from "../core/params";
import { LUT_SIZE, legendTicks, lutColors, makeMapping, valueToT } from "../core/lut";
import { resolveTiers } from "../core/tiers";

/** A tick or interval as a map prints it: 1000 and 0.005, not 1.00e+3 or 0.00500. */
export function fmt(x: number): string {
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e6 || a < 1e-4) return x.toExponential(2);
  if (a >= 1000) return String(Math.round(x));
  return String(+x.toPrecision(4));
}

export class Legend {
  private readonly canvas = document.createElement("canvas");
  private readonly caption = document.createElement("div");
  private readonly tiers = document.createElement("div");

  constructor(el: HTMLElement, private readonly meta: DatasetMeta) {
    this.canvas.setAttribute("aria-label", "colour bar");
    this.tiers.className = "tiers";
    this.caption.className = "caption";
    el.replaceChildren(this.caption, this.canvas, this.tiers);
  }

  update(params: Params): void {
    const units = this.meta.units ?? "m";
    const field = params.field;
    this.caption.textContent = field === null ? `Elevation (${units}), sea level ${fmt(params.seaLevel)}` : `${field}`;
    this.drawBar(params);
    const tiers = resolveTiers(params, this.meta);
    this.tiers.replaceChildren();
    tiers.forEach((t, i) => {
      const sw = document.createElement("div");
      const [r, g, b] = t.color.map((c) => Math.round(c * 255));
      sw.className = "swatch";
      sw.style.borderTopColor = `rgb(${r},${g},${b})`;
      sw.style.borderTopWidth = i < 2 ? "3px" : "1.5px";
      const label = document.createElement("div");
      label.textContent = `${i + 1}: every ${fmt(t.interval)}${t.offset ? ` from ${fmt(t.offset)}` : ""}${field === null ? ` ${units}` : ""}`;
      if (!t.enabled) { sw.classList.add("off"); label.classList.add("off"); }
      this.tiers.append(sw, label);
    });
  }

  private drawBar(params: Params): void {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = Math.max(100, this.canvas.clientWidth || 260);
    const hgt = 62;
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(hgt * dpr);
    const ctx = this.canvas.getContext("2d");
    if (!ctx) return;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, hgt);
    const m = makeMapping(params, this.meta);
    const colors = lutColors(params);
    const x0 = 6, x1 = w - 6, barH = 18, y0 = 4;
    const px = (t: number) => x0 + (x1 - x0) * t;
    // the bar is drawn in t (LUT index), the values move with the mapping
    const { min, max } = m.domain;
    const tmin = valueToT(m, min), tmax = valueToT(m, max);
    for (let i = 0; i < LUT_SIZE; i++) {
      const a = Math.max(i / LUT_SIZE, tmin), b = Math.min((i + 1) / LUT_SIZE, tmax);
      if (b <= a) continue;
      if (params.lut.stepped) {
        ctx.fillStyle = colors[i];
        ctx.fillRect(px(a), y0, px(b) - px(a) + 0.5, barH);
      } else {
        const g = ctx.createLinearGradient(px(i / LUT_SIZE), 0, px((i + 1) / LUT_SIZE), 0);
        g.addColorStop(0, colors[i]);
        g.addColorStop(1, colors[Math.min(i + 1, LUT_SIZE - 1)] ?? colors[i]);
        ctx.fillStyle = i === 9 ? colors[9] : g;
        ctx.fillRect(px(a), y0, px(b) - px(a) + 0.5, barH);
      }
    }
    ctx.strokeStyle = "#555";
    ctx.lineWidth = 1;
    ctx.strokeRect(px(tmin) + 0.5, y0 + 0.5, px(tmax) - px(tmin) - 1, barH - 1);
    ctx.fillStyle = "#222";
    ctx.font = "10px system-ui, sans-serif";
    ctx.textAlign = "center";
    for (const tick of legendTicks(m, Math.max(3, Math.floor(w / 45)), 34 / w)) {
      const x = px(tick.t);
      ctx.fillRect(Math.round(x), y0 + barH, 1, 4);
      ctx.fillText(fmt(tick.absolute), Math.min(x1 - 8, Math.max(x0 + 8, x)), y0 + barH + 14);
    }
    // tiers 1 and 2 across the bar: where the thick lines fall on the scale
    const tiers = resolveTiers(params, this.meta);
    for (let i = 1; i >= 0; i--) {
      const t = tiers[i];
      if (!t.enabled || !(t.interval > 0)) continue;
      const n = (max - min) / t.interval;
      if (n > 60) continue;
      ctx.fillStyle = `rgb(${t.color.map((c) => Math.round(c * 255)).join(",")})`;
      for (let k = Math.ceil((min - t.offset) / t.interval); t.offset + k * t.interval <= max; k++) {
        const v = t.offset + k * t.interval;
        ctx.fillRect(Math.round(px(valueToT(m, v))) - 1, y0 + barH + 22, 2, 10);
      }
    }
  }
}
