// The elevation profile chart under the map: distance and elevation axes,
// the sea level, the profile exact at every triangle edge (core/measure),
// a hover marker that follows the map and drives it, CSV export.
import type { LineMeasure, ProfilePoint } from "../core/measure";
import { atDistance, elevationRange, niceTicks, profileCsv } from "../core/profile";
import type { ReadoffError } from "../core/readoff";
import { formatValue } from "./overlay";

const MARGIN = { left: 52, right: 12, top: 10, bottom: 26 };

export interface ProfileShown {
  measure: LineMeasure;
  error: ReadoffError;
  seaLevel: number;
  units: string;
  /** Finest tile level among those read. */
  finest: number;
}

/** A tick value with the decimals its step needs. */
function tickLabel(v: number, ticks: number[]): string {
  const step = ticks.length > 1 ? ticks[1] - ticks[0] : Math.abs(v) || 1;
  return v.toFixed(Math.max(0, Math.ceil(-Math.log10(step) - 1e-9)));
}

export class ProfileChart {
  readonly el: HTMLElement;
  readonly canvas: HTMLCanvasElement;
  private readonly caption: HTMLElement;
  private shown: ProfileShown | null = null;
  private marker: number | null = null;
  /** The distance under the pointer (null when it leaves): the map shows the point there. */
  onHover: (p: ProfilePoint | null) => void = () => undefined;
  onClose: () => void = () => undefined;

  constructor(host: HTMLElement) {
    this.el = document.createElement("section");
    this.el.id = "profile";
    this.el.setAttribute("aria-label", "elevation profile");
    this.el.hidden = true;
    const bar = document.createElement("div");
    bar.className = "profile-bar";
    this.caption = document.createElement("span");
    this.caption.className = "profile-caption";
    const csv = document.createElement("button");
    csv.type = "button";
    csv.textContent = "CSV";
    csv.title = "download the profile as CSV";
    csv.addEventListener("click", () => this.download());
    const close = document.createElement("button");
    close.type = "button";
    close.textContent = "×";
    close.title = "close the profile";
    close.addEventListener("click", () => this.onClose());
    bar.append(this.caption, csv, close);
    this.canvas = document.createElement("canvas");
    this.canvas.className = "profile-chart";
    this.el.append(bar, this.canvas);
    host.append(this.el);
    this.canvas.addEventListener("pointermove", (e) => {
      const d = this.distanceAt(e.offsetX);
      const p = d === null || !this.shown ? null : atDistance(this.shown.measure, d);
      this.setMarker(p ? p.d : null);
      this.onHover(p);
    });
    this.canvas.addEventListener("pointerleave", () => { this.setMarker(null); this.onHover(null); });
  }

  get profile(): ProfileShown | null {
    return this.shown;
  }

  show(p: ProfileShown): void {
    this.shown = p;
    this.marker = null;
    this.el.hidden = false;
    const u = p.units;
    this.caption.textContent = `${formatValue(p.measure.horizontal)} ${u} horizontal, ${formatValue(p.measure.surface)} ${u} along the surface`
      + (p.measure.covered < p.measure.horizontal ? ` (${formatValue(p.measure.covered)} ${u} over it)` : "")
      + ` · heights ± ${formatValue(p.error.bound)} ${u}, level ${p.error.level === p.finest ? p.finest : `${p.error.level}–${p.finest}`}`;
    this.draw();
  }

  hide(): void {
    this.shown = null;
    this.el.hidden = true;
  }

  csv(): string {
    const p = this.shown;
    return p ? profileCsv(p.measure, p.seaLevel, p.error, p.units) : "";
  }

  /** Marker at horizontal distance d (from the map's hover), or none. */
  setMarker(d: number | null): void {
    if (d === this.marker) return;
    this.marker = d;
    this.draw();
  }

  get markerDistance(): number | null {
    return this.marker;
  }

  private download(): void {
    const blob = new Blob([this.csv()], { type: "text/csv" });
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = "profile.csv";
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }

  private frame(): { w: number; h: number; x: (d: number) => number; y: (z: number) => number; zr: [number, number] } | null {
    const p = this.shown;
    if (!p) return null;
    const w = this.canvas.clientWidth || 600, h = this.canvas.clientHeight || 140;
    const zr = elevationRange(p.measure, p.seaLevel);
    const dmax = Math.max(p.measure.horizontal, 1e-9);
    const x = (d: number) => MARGIN.left + (d / dmax) * (w - MARGIN.left - MARGIN.right);
    const y = (z: number) => MARGIN.top + ((zr[1] - z) / (zr[1] - zr[0])) * (h - MARGIN.top - MARGIN.bottom);
    return { w, h, x, y, zr };
  }

  /** Horizontal distance under chart pixel px, or null off the plot. */
  distanceAt(px: number): number | null {
    const f = this.frame();
    if (!f || !this.shown) return null;
    const t = (px - MARGIN.left) / (f.w - MARGIN.left - MARGIN.right);
    return t < 0 || t > 1 ? null : t * this.shown.measure.horizontal;
  }

  /** Chart pixel of profile distance d and elevation z (for tests and the marker). */
  pixelOf(d: number, z: number): [number, number] | null {
    const f = this.frame();
    return f ? [f.x(d), f.y(z)] : null;
  }

  private draw(): void {
    const f = this.frame();
    const p = this.shown;
    if (!f || !p) return;
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = Math.round(f.w * dpr);
    this.canvas.height = Math.round(f.h * dpr);
    const g = this.canvas.getContext("2d");
    if (!g) return;
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, f.w, f.h);
    g.font = "10px sans-serif";
    g.fillStyle = "#333";
    g.strokeStyle = "#ddd";
    g.lineWidth = 1;
    // axes with round ticks
    g.textAlign = "right";
    g.textBaseline = "middle";
    const zt = niceTicks(f.zr[0], f.zr[1], 4);
    for (const z of zt) {
      const y = Math.round(f.y(z)) + 0.5;
      g.beginPath(); g.moveTo(MARGIN.left, y); g.lineTo(f.w - MARGIN.right, y); g.stroke();
      g.fillText(tickLabel(z, zt), MARGIN.left - 4, y);
    }
    g.textAlign = "center";
    g.textBaseline = "top";
    const dt = niceTicks(0, p.measure.horizontal, 6);
    for (const d of dt) {
      const x = Math.round(f.x(d)) + 0.5;
      g.beginPath(); g.moveTo(x, f.h - MARGIN.bottom); g.lineTo(x, f.h - MARGIN.bottom + 4); g.strokeStyle = "#333"; g.stroke();
      g.textAlign = x > f.w - 20 ? "right" : "center"; // the last label stays on the chart
      g.fillText(tickLabel(d, dt), x, f.h - MARGIN.bottom + 5);
    }
    g.textAlign = "left";
    g.fillText(p.units, 2, f.h - MARGIN.bottom + 5);
    g.strokeStyle = "#333";
    g.beginPath(); g.moveTo(MARGIN.left + 0.5, MARGIN.top); g.lineTo(MARGIN.left + 0.5, f.h - MARGIN.bottom + 0.5);
    g.lineTo(f.w - MARGIN.right, f.h - MARGIN.bottom + 0.5); g.stroke();
    // sea level
    const ys = Math.round(f.y(p.seaLevel)) + 0.5;
    g.strokeStyle = "#2a6fdb";
    g.setLineDash([4, 3]);
    g.beginPath(); g.moveTo(MARGIN.left, ys); g.lineTo(f.w - MARGIN.right, ys); g.stroke();
    g.setLineDash([]);
    g.fillStyle = "#2a6fdb";
    g.textBaseline = "bottom";
    g.fillText("sea level", MARGIN.left + 3, ys - 1);
    // the profile: every vertex, filled down to the axis
    g.fillStyle = "rgba(120, 100, 70, 0.25)";
    g.strokeStyle = "#5a3d1e";
    g.lineWidth = 1.5;
    for (const run of p.measure.runs) {
      if (run.length < 2) continue;
      g.beginPath();
      g.moveTo(f.x(run[0].d), f.h - MARGIN.bottom);
      for (const q of run) g.lineTo(f.x(q.d), f.y(q.z));
      g.lineTo(f.x(run[run.length - 1].d), f.h - MARGIN.bottom);
      g.closePath();
      g.fill();
      g.beginPath();
      run.forEach((q, i) => (i ? g.lineTo(f.x(q.d), f.y(q.z)) : g.moveTo(f.x(q.d), f.y(q.z))));
      g.stroke();
    }
    // the hover marker
    if (this.marker !== null) {
      const q = atDistance(p.measure, this.marker);
      if (q) {
        const x = f.x(q.d);
        g.strokeStyle = "#d1242f";
        g.lineWidth = 1;
        g.beginPath(); g.moveTo(x, MARGIN.top); g.lineTo(x, f.h - MARGIN.bottom); g.stroke();
        g.fillStyle = "#d1242f";
        g.beginPath(); g.arc(x, f.y(q.z), 3.5, 0, 2 * Math.PI); g.fill();
        g.textAlign = x > f.w / 2 ? "right" : "left";
        g.textBaseline = "top";
        g.fillText(`${formatValue(q.d)} ${p.units}: z ${formatValue(q.z)} ± ${formatValue(p.error.bound)}`, x + (x > f.w / 2 ? -5 : 5), MARGIN.top);
      }
    }
  }
}
