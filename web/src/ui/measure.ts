// Measuring on the map: draw a path (profile, distances) or a polygon (area,
// cut and fill against a level) with clicks, finished by a double click or
// Enter (Escape cancels). Everything is computed exactly on the drawn tiles
// (core/measure) and states the level read and its error bound.
import { measureLine, measurePolygon, type LineMeasure, type PolygonMeasure, type XY } from "../core/measure";
import { nearestDistance } from "../core/profile";
import type { ReadoffError } from "../core/readoff";
import type { Viewer } from "../three/viewer";
import { formatValue } from "./overlay";
import { ProfileChart } from "./profile";
import "./measure.css";

const SVG = "http://www.w3.org/2000/svg";
/** How near (CSS px) the pointer must be to the profile's path for the chart to follow it. */
const HOVER_PX = 12;

export type MeasureKind = "profile" | "area";

export interface PolygonShown extends PolygonMeasure {
  error: ReadoffError;
  finest: number;
  /** The volume bound: heights' bound times the covered area (m³). */
  volumeBound: number;
}

/** window.isohypse.readoff: the tool for automation and tests. */
export interface ReadoffApi {
  /** Start drawing (clicks on the map add vertices). */
  start(kind: MeasureKind): void;
  /** Finish the drawing now. */
  finish(): void;
  /** Profile along a path of tileset-frame positions, shown in the chart. */
  profile(path: XY[]): (LineMeasure & { error: ReadoffError; finest: number }) | null;
  /** Area and volumes inside a polygon against `level` (default the sea level), shown in the box. */
  polygon(ring: XY[], level?: number): PolygonShown | null;
  /** The shown profile as CSV ("" when none). */
  csv(): string;
  /** The path of the shown profile (tileset frame), or null. */
  path(): XY[] | null;
  /** Chart pixel (relative to the chart canvas) of distance d and height z. */
  chartPixel(d: number, z: number): [number, number] | null;
  /** Where the map marker is (canvas px) and the chart marker's distance. */
  markers(): { map: [number, number] | null; chart: number | null };
  clear(): void;
}

export class MeasureTool {
  readonly chart: ProfileChart;
  private readonly bar: HTMLElement;
  private readonly box: HTMLElement;
  private readonly svg: SVGSVGElement;
  private readonly dot: HTMLElement;
  private readonly levelInput: HTMLInputElement;
  private drawing: MeasureKind | null = null;
  private vertices: XY[] = [];
  private shownPath: XY[] | null = null;
  private shownKind: MeasureKind | null = null;
  private mapMarker: { x: number; y: number; z: number } | null = null;
  private hoverPx: [number, number] | null = null;
  /** A profile was shown or closed (saved views keep it). */
  onProfile: (path: XY[] | null) => void = () => undefined;

  /**
   * @param host  the map's container: the drawing, the marker and the profile chart go over it
   * @param side  where the tool buttons and the area results go (the side panel: nothing new over the map until used)
   */
  constructor(private readonly viewer: Viewer, host: HTMLElement, private readonly canvas: HTMLCanvasElement, side: HTMLElement) {
    this.bar = document.createElement("section");
    this.bar.id = "measure-tools";
    this.bar.setAttribute("aria-label", "measure");
    const heading = document.createElement("h3");
    heading.textContent = "Measure";
    this.bar.append(heading);
    const tool = (kind: MeasureKind, label: string, title: string) => {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = label;
      b.title = title;
      b.dataset.kind = kind;
      b.addEventListener("click", () => (this.drawing === kind ? this.finish() : this.start(kind)));
      return b;
    };
    this.bar.append(
      tool("profile", "Profile", "draw a path: click to add points, double click or Enter to finish"),
      tool("area", "Area", "draw a polygon: area, and volume above and below a level"),
    );
    this.box = document.createElement("div");
    this.box.id = "measure-result";
    this.box.hidden = true;
    this.levelInput = document.createElement("input");
    this.levelInput.type = "number";
    this.levelInput.step = "any";
    this.levelInput.title = "level for the volumes";
    this.levelInput.addEventListener("change", () => {
      if (this.shownKind === "area" && this.shownPath) this.polygon(this.shownPath, Number(this.levelInput.value));
    });
    this.svg = document.createElementNS(SVG, "svg");
    this.svg.id = "measure-overlay";
    this.svg.setAttribute("aria-hidden", "true");
    this.dot = document.createElement("div");
    this.dot.id = "measure-marker";
    this.dot.hidden = true;
    host.append(this.svg, this.dot);
    this.bar.append(this.box);
    side.insertBefore(this.bar, side.querySelector("#panel"));
    this.chart = new ProfileChart(host);
    this.chart.onHover = (p) => { this.mapMarker = p; this.frame(); };
    this.chart.onClose = () => this.clear();

    // capture: while drawing, clicks add vertices and do not pin read-offs
    canvas.addEventListener("click", (e) => {
      if (!this.drawing) return;
      e.stopImmediatePropagation();
      if (this.viewer.controls.moved) return;
      const r = this.viewer.pick(e.offsetX, e.offsetY);
      if (r) { this.vertices.push([r.x, r.y]); this.frame(); }
    }, true);
    canvas.addEventListener("dblclick", (e) => {
      if (!this.drawing) return;
      e.preventDefault();
      e.stopImmediatePropagation();
      this.finish();
    }, true);
    canvas.addEventListener("keydown", (e) => {
      if (!this.drawing) return;
      if (e.key === "Enter") { e.preventDefault(); this.finish(); }
      else if (e.key === "Escape") { e.preventDefault(); this.cancel(); }
    }, true);
    canvas.addEventListener("pointermove", (e) => {
      this.hoverPx = [e.offsetX, e.offsetY];
      if (this.drawing) { this.frame(); return; }
      this.mapHover(e.offsetX, e.offsetY);
    });
    canvas.addEventListener("pointerleave", () => { this.hoverPx = null; if (!this.drawing) this.chart.setMarker(null); });
  }

  start(kind: MeasureKind): void {
    this.drawing = kind;
    this.vertices = [];
    for (const b of this.bar.querySelectorAll("button")) b.classList.toggle("active", b.dataset.kind === kind);
    this.canvas.classList.add("measuring");
    this.frame();
  }

  finish(): void {
    const kind = this.drawing;
    const v = this.vertices;
    this.cancel();
    if (kind === "profile" && v.length >= 2) this.profile(v);
    else if (kind === "area" && v.length >= 3) this.polygon(v);
  }

  private cancel(): void {
    this.drawing = null;
    this.vertices = [];
    for (const b of this.bar.querySelectorAll("button")) b.classList.remove("active");
    this.canvas.classList.remove("measuring");
    this.frame();
  }

  clear(): void {
    this.cancel();
    const had = this.shownKind === "profile";
    this.shownPath = null;
    this.shownKind = null;
    this.mapMarker = null;
    this.chart.hide();
    this.box.hidden = true;
    this.frame();
    if (had) this.onProfile(null);
  }

  private surface(points: XY[]) {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (const [x, y] of points) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
    return this.viewer.drawnSurface(x0, y0, x1, y1);
  }

  profile(path: XY[]): (LineMeasure & { error: ReadoffError; finest: number }) | null {
    const s = this.surface(path);
    if (!s || path.length < 2) return null;
    const m = measureLine(s.meshes, path);
    this.shownPath = path.map(([x, y]) => [x, y]);
    this.shownKind = "profile";
    this.box.hidden = true;
    this.chart.show({ measure: m, error: s.error, finest: s.finest, seaLevel: this.viewer.params.seaLevel, units: this.viewer.meta?.units ?? "m" });
    this.frame();
    this.onProfile(this.shownPath);
    return { ...m, error: s.error, finest: s.finest };
  }

  polygon(ring: XY[], level = this.viewer.params.seaLevel): PolygonShown | null {
    const s = this.surface(ring);
    if (!s || ring.length < 3 || !Number.isFinite(level)) return null;
    const m = measurePolygon(s.meshes, ring, level);
    const shown: PolygonShown = { ...m, error: s.error, finest: s.finest, volumeBound: s.error.bound * m.covered };
    if (this.shownKind === "profile") this.onProfile(null);
    this.shownPath = ring.map(([x, y]) => [x, y]);
    this.shownKind = "area";
    this.chart.hide();
    this.showPolygon(shown);
    this.frame();
    return shown;
  }

  private showPolygon(m: PolygonShown): void {
    const u = this.viewer.meta?.units ?? "m";
    const row = (label: string, value: string) => {
      const p = document.createElement("div");
      const b = document.createElement("b");
      b.textContent = label;
      p.append(b, ` ${value}`);
      return p;
    };
    const level = document.createElement("label");
    level.append("level ");
    this.levelInput.value = String(m.level);
    level.append(this.levelInput, ` ${u}`);
    const close = document.createElement("button");
    close.type = "button";
    close.textContent = "×";
    close.title = "close";
    close.addEventListener("click", () => this.clear());
    this.box.replaceChildren(
      close,
      row("area", `${formatValue(m.area)} ${u}²` + (m.covered < m.area * (1 - 1e-9) ? ` (${formatValue(m.covered)} over the surface)` : "")),
      row("surface area", `${formatValue(m.surfaceArea)} ${u}²`),
      level,
      row("above (cut)", `${formatValue(m.above)} ${u}³`),
      row("below (fill)", `${formatValue(m.below)} ${u}³`),
      row("within", `± ${formatValue(m.volumeBound)} ${u}³ (heights ± ${formatValue(m.error.bound)} ${u}, level ${m.error.level === m.finest ? m.finest : `${m.error.level}–${m.finest}`})`),
    );
    this.box.hidden = false;
  }

  private mapHover(px: number, py: number): void {
    const shown = this.chart.profile;
    if (!shown) return;
    const r = this.viewer.pick(px, py);
    const near = r ? nearestDistance(shown.measure, r.x, r.y) : null;
    // near enough in pixels: compare with the metres a few pixels cover here
    const mpp = this.viewer.rig.mpp;
    const d = near && near.off <= HOVER_PX * mpp ? near.d : null;
    this.chart.setMarker(d);
  }

  /** Re-project the drawing, the shown geometry and the marker (every drawn frame). */
  frame(): void {
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    this.svg.setAttribute("viewBox", `0 0 ${w} ${h}`);
    this.svg.setAttribute("width", String(w));
    this.svg.setAttribute("height", String(h));
    const parts: { pts: XY[]; closed: boolean; cls: string }[] = [];
    if (this.shownPath) parts.push({ pts: this.shownPath, closed: this.shownKind === "area", cls: "shown" });
    if (this.drawing) parts.push({ pts: this.vertices, closed: this.drawing === "area", cls: "drawing" });
    const z = this.viewer.params.seaLevel;
    const nodes: SVGElement[] = [];
    for (const part of parts) {
      const px = part.pts.map(([x, y]) => this.viewer.project(x, y, this.heightAt(x, y) ?? z)).filter((p): p is [number, number] => p !== null);
      if (part.cls === "drawing" && this.hoverPx) px.push(this.hoverPx);
      const el = document.createElementNS(SVG, part.closed ? "polygon" : "polyline");
      el.setAttribute("points", px.map((p) => `${p[0].toFixed(1)},${p[1].toFixed(1)}`).join(" "));
      el.setAttribute("class", part.cls);
      nodes.push(el);
    }
    this.svg.replaceChildren(...nodes);
    const m = this.mapMarker;
    const at = m ? this.viewer.project(m.x, m.y, m.z) : null;
    this.dot.hidden = !at;
    if (at) { this.dot.style.left = `${at[0]}px`; this.dot.style.top = `${at[1]}px`; }
  }

  /** The shown profile's path with the profile's heights at its vertices, or null. */
  profilePath(): [number, number, number][] | null {
    if (this.shownKind !== "profile" || !this.shownPath) return null;
    const z0 = this.viewer.params.seaLevel;
    return this.shownPath.map(([x, y]) => [x, y, this.heightAt(x, y) ?? z0]);
  }

  /** Height of a shown profile point (for drawing the path at the surface), else null. */
  private heightAt(x: number, y: number): number | null {
    const p = this.chart.profile;
    if (!p) return null;
    let best: number | null = null, off = Infinity;
    for (const run of p.measure.runs) for (const q of run) {
      const o = Math.hypot(q.x - x, q.y - y);
      if (o < off) { off = o; best = q.z; }
    }
    return best;
  }

  api(): ReadoffApi {
    return {
      start: (k) => this.start(k),
      finish: () => this.finish(),
      profile: (path) => this.profile(path),
      polygon: (ring, level) => this.polygon(ring, level),
      csv: () => this.chart.csv(),
      path: () => (this.shownKind === "profile" && this.shownPath ? this.shownPath.map(([x, y]) => [x, y]) : null),
      chartPixel: (d, z) => this.chart.pixelOf(d, z),
      markers: () => {
        const m = this.mapMarker;
        return { map: m ? this.viewer.project(m.x, m.y, m.z) : null, chart: this.chart.markerDistance };
      },
      clear: () => this.clear(),
    };
  }
}
