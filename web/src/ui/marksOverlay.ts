// The marks drawn over the map: a 2D canvas above the WebGL one, redrawn
// after every viewer frame that moved what it shows; while the view moves, the
// last picture is moved with it (a CSS transform) and redrawn once the view
// rests (see docs/viewer.md "Marks", "Costs"). Drawing rules (the server renderer draws the
// same, see docs/viewer.md "Marks"): polygon fills, then every line's halo,
// then the lines per colour, then point halos and discs, the selected mark
// on top, then labels placed greedily in list order.
import { Matrix4, Vector3 } from "three";
import type { Viewer } from "../three/viewer";
import { SurfaceHeights, cameraWorldPosition } from "../three/surfaceHeight";
import {
  MARK_STYLE, labelAnchor, markBounds, markColour, pathVertices, placeLabels, projectInto, screenBounds,
  pushDecimated, screenAffine, segmentSteps, type Affine, type Bounds, type LabelCandidate, type MarkKind, type MarkLike, type Projector, type Rect,
  type ScreenMark, type Vertex,
} from "../core/marks";
import { FOV_DEG } from "../core/params";
import { inert } from "../core/inert";

const S = MARK_STYLE;
/** Screen pixels per densified piece of a line in 3D. */
const STEP_PX = 8;
/** Height lookups per frame for draping (the rest continues next frame). */
const DRAPE_BUDGET = 10000;
/** Height lookups per frame for hiding parts behind terrain (beyond it, drawn unhidden). */
const HIDE_BUDGET = 40000;
/** Label work per frame: candidates looked at, labels placed. */
const MAX_LABEL_CANDIDATES = 1500;
const MAX_LABELS = 300;
/** Draped heights are refreshed at most this often after tiles change (ms). */
const DRAPE_REFRESH_MS = 1000;
const CULL_MARGIN_PX = 16;
/** Screen vertices closer than this (px, both axes) to the previous one are dropped. */
const DECIMATE_PX = 1;
/**
 * The view counts as resting after this long without a move (ms), or 1.5
 * moves' intervals if longer (a slow machine's pan moves every 200-300 ms).
 */
const STILL_MS = 120;
/** Gaps between moves longer than this start a new movement (ms). */
const MOVE_GAP_MS = 600;
/** A moved picture is redrawn at once if scaled more than this (either way). */
const MAX_MOVE_SCALE = 3;
export const LABEL_FONT = `${S.labelFontPx}px "${S.labelFont}", sans-serif`;

interface Drape {
  /** Per path segment: surface z at k / n, k = 0..n (NaN off the drawn surface). */
  seg: (Float64Array | null)[];
  /** Per path segment: the tile generation its samples were taken in. */
  gen: number[];
}

export interface OverlayMark {
  mark: MarkLike;
  colour: string;
  bounds: Bounds;
  anchor: Vertex;
  path: readonly Vertex[];
  drape: Drape | null;
}

export interface Draft {
  kind: MarkKind;
  vertices: Vertex[];
  /** Cursor in canvas CSS px, for the rubber band. */
  cursor: [number, number] | null;
  colour: string;
}

export interface OverlayStats {
  /** Marks with something on screen in the last draw. */
  drawn: number;
  labels: number;
  /** Duration of the last draw (ms). */
  ms: number;
  /** Whether draping or labelling left work for later frames (or a moved picture waits for its redraw). */
  pending: boolean;
}

/** What the picture on the canvas was drawn for. */
interface Drawn {
  m: Float64Array;
  width: number;
  height: number;
  dpr: number;
  projection: string;
}

export function overlayMark(mark: MarkLike): OverlayMark {
  return {
    mark,
    colour: markColour(mark),
    bounds: markBounds(mark.coordinates),
    anchor: labelAnchor(mark.kind, mark.coordinates),
    path: pathVertices(mark.kind, mark.coordinates),
    drape: null,
  };
}

export class MarksOverlay {
  readonly canvas = document.createElement("canvas");
  private readonly ctx: CanvasRenderingContext2D;
  marks: OverlayMark[] = [];
  selected: string | null = null;
  filter: ((m: MarkLike) => boolean) | null = null;
  draft: Draft | null = null;
  /** What the last draw put on screen, for hit tests (index into `marks`). */
  screen: ScreenMark[] = [];
  /** Label boxes of the last draw (canvas CSS px), for tests. */
  labelRects: Rect[] = [];
  stats: OverlayStats = { drawn: 0, labels: 0, ms: 0, pending: false };
  private heights: SurfaceHeights | null = null;
  private tileGen = 0;
  private drapeGen = 0;
  private drapeGenAt = 0;
  private queued = false;
  private stale = true;
  private draws = 0;
  private lastKey: number[] = [];
  private isBlank = true;
  private readonly widths = new Map<string, number>();
  private readonly sprites = new Map<string, HTMLCanvasElement>();
  private readonly m = new Matrix4();
  private readonly eye = new Vector3();
  private readonly tmp = new Float64Array(3);
  private drawn: Drawn | null = null;
  /** The screen map the picture is shown under while the view moves (null: at rest, as drawn). */
  moved: Affine | null = null;
  private lastMove = 0;
  private moveGap = 0;
  private settleTimer = 0;

  /**
   * @param viewer the viewer drawn over
   * @param furniture canvas-relative boxes of map furniture labels must avoid
   */
  constructor(private readonly viewer: Viewer, private readonly furniture: () => Rect[] = () => []) {
    this.canvas.className = "marks-overlay";
    this.canvas.setAttribute("aria-hidden", "true");
    const ctx = this.canvas.getContext("2d", { willReadFrequently: true });
    if (!ctx) throw new Error("no 2D canvas");
    this.ctx = ctx;
    viewer.canvas.insertAdjacentElement("afterend", this.canvas);
  }

  /** Redraw on the next animation frame (for changes the viewer does not see). */
  requestDraw(): void {
    this.stale = true;
    // one callback at a time: a draw that leaves work asks again, and must not multiply
    if (this.queued) return;
    this.queued = true;
    const draws = this.draws;
    requestAnimationFrame(() => {
      this.queued = false;
      if (!this.stale) return;
      // the view moves: its redraw comes when it rests
      if (this.moved && this.settleTimer) return;
      // the viewer drew (and so did the overlay) since: no second draw in this frame
      if (this.draws !== draws) this.requestDraw();
      else this.draw();
    });
  }

  private attach(): SurfaceHeights | null {
    if (this.heights) return this.heights;
    const tiles = this.viewer.tiles;
    if (!tiles) return null;
    this.heights = new SurfaceHeights(tiles.group, this.viewer.rig.origin);
    const bump = () => { this.tileGen++; this.heights?.invalidate(); };
    for (const type of ["load-model", "dispose-model", "tile-visibility-change"]) {
      tiles.addEventListener(type as "load-model", bump);
    }
    return this.heights;
  }

  private textWidth(text: string): number {
    let w = this.widths.get(text);
    if (w === undefined) {
      w = this.ctx.measureText(text).width;
      if (this.widths.size > 20000) this.widths.clear();
      this.widths.set(text, w);
    }
    return w;
  }

  /**
   * Redraw after a viewer frame, unless nothing the marks depend on changed
   * (the camera, the canvas, in 3D the tiles drawn): the viewer also draws
   * for shading changes and streaming tiles, which leave marks in place.
   */
  drawIfChanged(): void {
    const cam = this.viewer.rig.camera;
    this.m.multiplyMatrices(cam.projectionMatrix, cam.matrixWorldInverse);
    const key = [...this.m.elements, this.viewer.canvas.clientWidth, this.viewer.canvas.clientHeight,
      window.devicePixelRatio || 1, this.viewer.rig.view.projection === "3d" ? this.tileGen : -1];
    const same = this.lastKey.length === key.length && key.every((k, i) => k === this.lastKey[i]);
    // the tiles alone changing (3D, streaming after a move) is no move: it must not put off the redraw at rest
    const sameView = this.lastKey.length === key.length && key.every((k, i) => i === key.length - 1 || k === this.lastKey[i]);
    this.lastKey = key;
    if (same && !this.stale && !this.stats.pending) return;
    if (!sameView && this.move()) return;
    if (this.moved && this.settleTimer) return;
    this.draw();
  }

  /** Draw now if the picture shown is a moved one (for hit tests and readers of `screen`). */
  settle(): void {
    if (this.moved) this.draw();
  }

  /**
   * Show the last picture moved to where the current view puts it, and ask
   * for a redraw when the view rests.
   *
   * @returns false where the picture cannot stand for the view (none drawn, resized, another projection, zoomed far)
   */
  private move(): boolean {
    const d = this.drawn;
    const v = this.viewer, rig = v.rig;
    if (!d || this.isBlank && (this.marks.length > 0 || this.draft)) return false;
    const t0 = performance.now();
    const dpr = Math.min(window.devicePixelRatio || 1, 3);
    if (d.width !== rig.width || d.height !== rig.height || d.dpr !== dpr || d.projection !== rig.view.projection) return false;
    if (v.canvas.clientWidth !== d.width || v.canvas.clientHeight !== d.height) return false;
    const to: Projector = { m: this.m.elements, origin: rig.origin, width: rig.width, height: rig.height };
    const from: Projector = { m: d.m, origin: rig.origin, width: d.width, height: d.height };
    const t = screenAffine(from, to, rig.view.target, rig.view.distance / 4);
    if (!t) return false;
    const scale = Math.sqrt(Math.abs(t[0] * t[3] - t[1] * t[2]));
    const cx = t[0] * d.width / 2 + t[2] * d.height / 2 + t[4], cy = t[1] * d.width / 2 + t[3] * d.height / 2 + t[5];
    if (scale > MAX_MOVE_SCALE || scale < 1 / MAX_MOVE_SCALE || cx < 0 || cx > d.width || cy < 0 || cy > d.height) return false;
    this.moved = t;
    this.canvas.style.transformOrigin = "0 0";
    this.canvas.style.transform = `matrix(${t.join(",")})`;
    this.draws++;
    const now = performance.now();
    const gap = now - this.lastMove;
    this.moveGap = gap < MOVE_GAP_MS ? gap : 0;
    this.lastMove = now;
    this.stats = { ...this.stats, ms: now - t0, pending: true };
    if (!this.settleTimer) this.settleTimer = window.setTimeout(this.rest, STILL_MS);
    return true;
  }

  private readonly rest = (): void => {
    const wait = Math.max(STILL_MS, 1.5 * this.moveGap) - (performance.now() - this.lastMove);
    if (wait > 1) { this.settleTimer = window.setTimeout(this.rest, wait); return; }
    this.settleTimer = 0;
    if (this.moved) this.requestDraw();
  };

  draw(): void {
    this.stale = false;
    this.draws++;
    const t0 = performance.now();
    if (this.settleTimer) { clearTimeout(this.settleTimer); this.settleTimer = 0; }
    const v = this.viewer;
    const map = v.canvas;
    const w = map.clientWidth, h = map.clientHeight;
    const dpr = Math.min(window.devicePixelRatio || 1, 3);
    const c = this.canvas;
    const style = c.style;
    if (style.left !== `${map.offsetLeft}px`) style.left = `${map.offsetLeft}px`;
    if (style.top !== `${map.offsetTop}px`) style.top = `${map.offsetTop}px`;
    if (style.width !== `${w}px`) { style.width = `${w}px`; style.height = `${h}px`; }
    const cw = Math.max(1, Math.round(w * dpr)), ch = Math.max(1, Math.round(h * dpr));
    if (c.width !== cw || c.height !== ch) { c.width = cw; c.height = ch; }
    if (this.moved) { style.transform = ""; this.moved = null; }
    const ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, cw, ch);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    this.screen = [];
    this.labelRects = [];
    if (!v.meta || (this.marks.length === 0 && !this.draft)) {
      this.drawn = null;
      this.blank();
      this.stats = { drawn: 0, labels: 0, ms: performance.now() - t0, pending: false };
      return;
    }
    const rig = v.rig;
    const cam = rig.camera;
    this.m.multiplyMatrices(cam.projectionMatrix, cam.matrixWorldInverse);
    this.drawn = { m: Float64Array.from(this.m.elements), width: rig.width, height: rig.height, dpr, projection: rig.view.projection };
    const proj: Projector = { m: this.m.elements, origin: rig.origin, width: rig.width, height: rig.height };
    const is3d = rig.view.projection === "3d";
    const heights = is3d ? this.attach() : null;
    if (heights && this.drapeGen !== this.tileGen && t0 - this.drapeGenAt >= DRAPE_REFRESH_MS) {
      this.drapeGen = this.tileGen;
      this.drapeGenAt = t0;
    }
    if (heights) {
      heights.lookups = 0;
      cameraWorldPosition(cam, this.eye);
    }
    const ctxState = new FrameState(proj, heights, rig, this.eye, this.drapeGen, v.meta.bounds);
    const view: Rect = { x0: -CULL_MARGIN_PX, y0: -CULL_MARGIN_PX, x1: rig.width + CULL_MARGIN_PX, y1: rig.height + CULL_MARGIN_PX };
    const zr = rig.zRange;

    const fills = new Map<string, Path2D>();
    const lines = new Map<string, Path2D>();
    const dots = new Map<string, number[]>();
    let selected: { om: OverlayMark; sm: ScreenMark } | null = null;
    const visible: number[] = [];
    const get = (map: Map<string, Path2D>, k: string) => {
      let p = map.get(k);
      if (!p) { p = new Path2D(); map.set(k, p); }
      return p;
    };
    const r = S.pointRadiusPx, halo = S.haloWidthPx;

    for (let i = 0; i < this.marks.length; i++) {
      const om = this.marks[i];
      const mk = om.mark;
      if (this.filter && !this.filter(mk)) continue;
      let runs: number[][];
      let closedFill = false;
      if (mk.kind === "point" || mk.coordinates.length === 1) {
        const p = mk.coordinates[0];
        if (!projectInto(proj, p[0], p[1], p[2], this.tmp)) continue;
        const x = this.tmp[0], y = this.tmp[1];
        if (x < view.x0 || x > view.x1 || y < view.y0 || y > view.y1) continue;
        if (ctxState.hidden(p[0], p[1], p[2])) continue;
        runs = [[x, y]];
      } else {
        const b: Bounds = is3d ? [[om.bounds[0][0], om.bounds[0][1], Math.min(zr[0], om.bounds[0][2])], [om.bounds[1][0], om.bounds[1][1], Math.max(zr[1], om.bounds[1][2])]] : om.bounds;
        const sb = screenBounds(proj, b, this.tmp, !is3d && rig.view.tilt === 0);
        if (sb && (sb.x1 < view.x0 || sb.x0 > view.x1 || sb.y1 < view.y0 || sb.y0 > view.y1)) continue;
        const built = is3d ? ctxState.drapedRuns(om) : ctxState.flatRuns(om);
        runs = built.runs;
        closedFill = mk.kind === "polygon" && built.whole;
        if (runs.length === 0) continue;
      }
      const sm: ScreenMark = { index: i, kind: mk.kind, runs, closed: closedFill };
      this.screen.push(sm);
      visible.push(i);
      if (mk.id === this.selected) { selected = { om, sm }; continue; }
      if (mk.kind === "point" || mk.coordinates.length === 1) {
        let d = dots.get(om.colour);
        if (!d) { d = []; dots.set(om.colour, d); }
        d.push(runs[0][0], runs[0][1]);
        continue;
      }
      // one path per colour and role, each used for its halo and its colour
      // (the browser's path calls are what 10,000 marks cost)
      if (closedFill) addRun(get(fills, om.colour), runs[0], true);
      else {
        const line = get(lines, om.colour);
        for (const run of runs) addRun(line, run, false);
      }
    }

    ctx.lineJoin = "round";
    ctx.lineCap = "round";
    ctx.globalAlpha = S.polygonFillOpacity;
    for (const [colour, p] of fills) { ctx.fillStyle = colour; ctx.fill(p, "evenodd"); }
    ctx.globalAlpha = 1;
    ctx.strokeStyle = S.haloColour;
    ctx.lineWidth = S.lineWidthPx + 2 * halo;
    for (const p of fills.values()) ctx.stroke(p);
    for (const p of lines.values()) ctx.stroke(p);
    ctx.lineWidth = S.lineWidthPx;
    for (const [colour, p] of fills) { ctx.strokeStyle = colour; ctx.stroke(p); }
    for (const [colour, p] of lines) { ctx.strokeStyle = colour; ctx.stroke(p); }
    // points: each its halo disc and coloured disc, as one bitmap at whole
    // device pixels (a path of thousands of circles costs more to raster than the terrain)
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    for (const [colour, pts] of dots) this.blit(this.sprite(colour, r, halo, dpr), pts, dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (selected) this.drawSelected(selected.om, selected.sm);
    if (this.draft) this.drawDraft(this.draft, proj);

    // labels: the selected mark's first, then list order
    const candidates: LabelCandidate[] = [];
    const order = selected ? [selected.sm.index, ...visible.filter((i) => i !== selected!.sm.index)] : visible;
    ctx.font = LABEL_FONT;
    let looked = 0;
    for (const i of order) {
      if (looked >= MAX_LABEL_CANDIDATES) break;
      const om = this.marks[i];
      const title = inert((om.mark.title ?? "").trim());
      if (!title) continue;
      looked++;
      const a = ctxState.anchor(om);
      if (!a) continue;
      candidates.push({ index: i, ax: a[0], ay: a[1], width: this.textWidth(title) });
    }
    const placed = placeLabels(candidates, this.furniture(), { x0: 0, y0: 0, x1: rig.width, y1: rig.height }, MAX_LABELS);
    ctx.textBaseline = "middle";
    ctx.textAlign = "left";
    ctx.lineWidth = 2 * S.labelHaloPx;
    ctx.strokeStyle = S.haloColour;
    ctx.fillStyle = S.labelColour;
    for (const p of placed) {
      const title = inert((this.marks[p.index].mark.title ?? "").trim());
      const x = p.rect.x0 + S.labelPaddingPx, y = (p.rect.y0 + p.rect.y1) / 2;
      ctx.strokeText(title, x, y);
      ctx.fillText(title, x, y);
      this.labelRects.push(p.rect);
    }
    if (visible.length === 0 && !this.draft) this.blank();
    else if (this.isBlank) {
      this.canvas.style.visibility = "";
      this.isBlank = false;
    }
    const pending = ctxState.pending;
    this.stats = { drawn: visible.length, labels: placed.length, ms: performance.now() - t0, pending };
    if (pending) this.requestDraw();
  }

  /**
   * A point: a disc of `radius` CSS px in `colour` on a halo disc `halo` px
   * wider, on a bitmap of an even number of device px, centred.
   */
  private sprite(colour: string, radius: number, halo: number, dpr: number): HTMLCanvasElement {
    const key = `${colour} ${radius} ${halo} ${dpr}`;
    let c = this.sprites.get(key);
    if (!c) {
      c = document.createElement("canvas");
      const size = 2 * Math.ceil((radius + halo) * dpr + 1);
      c.width = c.height = size;
      // CPU-backed like the overlay: a GPU sprite would be read back on every draw
      const g = c.getContext("2d", { willReadFrequently: true })!;
      for (const [fill, rr] of [[S.haloColour, radius + halo], [colour, radius]] as const) {
        g.fillStyle = fill;
        g.beginPath();
        g.arc(size / 2, size / 2, rr * dpr, 0, 2 * Math.PI);
        g.fill();
      }
      this.sprites.set(key, c);
    }
    return c;
  }

  /** Draw a sprite centred on each point (flat [x, y, ...] CSS px), snapped to device pixels. */
  private blit(sprite: HTMLCanvasElement, pts: number[], dpr: number): void {
    const half = sprite.width / 2;
    for (let i = 0; i < pts.length; i += 2) {
      this.ctx.drawImage(sprite, Math.round(pts[i] * dpr) - half, Math.round(pts[i + 1] * dpr) - half);
    }
  }

  /**
   * Make sure the canvas shows nothing. Chromium (SwiftShader) was seen to
   * keep showing, and reading back, the previous picture after a frame that
   * only cleared the whole canvas (the clear is lost without a drawing after
   * it): so an empty overlay is hidden as well as cleared.
   */
  private blank(): void {
    if (this.isBlank) return;
    this.canvas.style.visibility = "hidden";
    this.isBlank = true;
  }

  private drawSelected(om: OverlayMark, sm: ScreenMark): void {
    const ctx = this.ctx;
    const halo = S.haloWidthPx;
    if (sm.kind === "point" || om.mark.coordinates.length === 1) {
      const x = sm.runs[0][0], y = sm.runs[0][1];
      const rr = S.pointRadiusPx + (S.selectedWidthPx - S.lineWidthPx);
      ctx.beginPath();
      ctx.arc(x, y, rr + halo, 0, 2 * Math.PI);
      ctx.fillStyle = S.haloColour;
      ctx.fill();
      ctx.beginPath();
      ctx.arc(x, y, rr, 0, 2 * Math.PI);
      ctx.fillStyle = om.colour;
      ctx.fill();
      return;
    }
    const p = new Path2D();
    for (const run of sm.runs) addRun(p, run, !!sm.closed);
    if (sm.closed) {
      const f = new Path2D();
      addRun(f, sm.runs[0], true);
      ctx.globalAlpha = S.polygonFillOpacity;
      ctx.fillStyle = om.colour;
      ctx.fill(f, "evenodd");
      ctx.globalAlpha = 1;
    }
    ctx.strokeStyle = S.haloColour;
    ctx.lineWidth = S.selectedWidthPx + 2 * halo;
    ctx.stroke(p);
    ctx.strokeStyle = om.colour;
    ctx.lineWidth = S.selectedWidthPx;
    ctx.stroke(p);
  }

  private drawDraft(d: Draft, proj: Projector): void {
    const ctx = this.ctx;
    const pts: number[] = [];
    for (const v of d.vertices) {
      if (projectInto(proj, v[0], v[1], v[2], this.tmp)) pts.push(this.tmp[0], this.tmp[1]);
    }
    const p = new Path2D();
    if (pts.length >= 4) addRun(p, pts, false);
    const band = new Path2D();
    if (d.cursor && pts.length >= 2 && d.kind !== "point") {
      band.moveTo(pts[pts.length - 2], pts[pts.length - 1]);
      band.lineTo(d.cursor[0], d.cursor[1]);
      if (d.kind === "polygon" && pts.length >= 4) band.lineTo(pts[0], pts[1]);
    }
    ctx.lineWidth = S.lineWidthPx + 2 * S.haloWidthPx;
    ctx.strokeStyle = S.haloColour;
    ctx.stroke(p);
    ctx.stroke(band);
    ctx.lineWidth = S.lineWidthPx;
    ctx.strokeStyle = d.colour;
    ctx.stroke(p);
    ctx.setLineDash([6, 4]);
    ctx.stroke(band);
    ctx.setLineDash([]);
    for (let i = 0; i < pts.length; i += 2) {
      ctx.beginPath();
      ctx.arc(pts[i], pts[i + 1], S.pointRadiusPx - 1 + S.haloWidthPx, 0, 2 * Math.PI);
      ctx.fillStyle = S.haloColour;
      ctx.fill();
      ctx.beginPath();
      ctx.arc(pts[i], pts[i + 1], S.pointRadiusPx - 1, 0, 2 * Math.PI);
      ctx.fillStyle = d.colour;
      ctx.fill();
    }
  }

}

function addRun(p: Path2D, run: ArrayLike<number>, close: boolean): void {
  if (run.length < 2) return;
  p.moveTo(run[0], run[1]);
  for (let k = 2; k + 1 < run.length; k += 2) p.lineTo(run[k], run[k + 1]);
  if (run.length === 2) p.lineTo(run[0] + 0.01, run[1]);
  if (close) p.closePath();
}

/** Per-draw working state: projection, the surface, work budgets. */
class FrameState {
  pending = false;
  private readonly tmp = new Float64Array(3);
  private readonly a = new Float64Array(3);
  private readonly b = new Float64Array(3);
  private readonly pxPerDist: number;

  constructor(
    private readonly proj: Projector,
    private readonly heights: SurfaceHeights | null,
    private readonly rig: Viewer["rig"],
    private readonly eye: Vector3,
    private readonly gen: number,
    private readonly bounds: readonly [readonly number[], readonly number[]],
  ) {
    // metres of one screen pixel per metre of distance from the camera
    this.pxPerDist = (2 * Math.tan((FOV_DEG * Math.PI) / 360)) / rig.height;
  }

  /** Whether terrain hides a tileset-frame point from the camera (3D only; within budget). */
  hidden(x: number, y: number, z: number): boolean {
    const h = this.heights;
    if (!h || h.lookups > HIDE_BUDGET + DRAPE_BUDGET) return false;
    const rig = this.rig, eye = this.eye;
    const dist = Math.hypot(eye.x - (x - rig.origin[0]), eye.y - (y - rig.origin[1]), (eye.z - (z - rig.origin[2])) * rig.exaggeration);
    const px = dist * this.pxPerDist;
    // start 4 px off the point (it lies on the surface), tolerate a pixel of height
    return h.hidden(x, y, z, eye, this.bounds, 4 * px, px / rig.exaggeration);
  }

  flatRuns(om: OverlayMark): { runs: number[][]; whole: boolean } {
    const run: number[] = [];
    const runs: number[][] = [];
    let whole = true;
    const path = om.path;
    for (let i = 0; i < path.length; i++) {
      const v = path[i];
      if (projectInto(this.proj, v[0], v[1], v[2], this.tmp)) {
        pushDecimated(run, this.tmp[0], this.tmp[1], DECIMATE_PX, i === path.length - 1);
      } else {
        whole = false;
        if (run.length >= 4) runs.push(run.splice(0));
        else run.length = 0;
      }
    }
    if (run.length >= 4) runs.push(run);
    if (om.mark.kind === "polygon" && whole && runs.length === 1) runs[0].length -= 2; // the ring is closed when drawn
    return { runs, whole: whole && runs.length === 1 };
  }

  /** The path cut into pieces of about STEP_PX on screen, on the drawn surface, hidden parts left out. */
  drapedRuns(om: OverlayMark): { runs: number[][]; whole: boolean } {
    const h = this.heights;
    const path = om.path;
    const segs = path.length - 1;
    if (!om.drape || om.drape.seg.length !== segs) om.drape = { seg: new Array(segs).fill(null), gen: new Array(segs).fill(-1) };
    const drape = om.drape;
    const runs: number[][] = [];
    let run: number[] = [];
    let whole = true;
    const cut = () => {
      whole = false;
      if (run.length >= 4) runs.push(run);
      run = [];
    };
    const a = this.a, b = this.b;
    for (let s = 0; s < segs; s++) {
      const p = path[s], q = path[s + 1];
      const okA = projectInto(this.proj, p[0], p[1], p[2], a);
      const okB = projectInto(this.proj, q[0], q[1], q[2], b);
      const n = segmentSteps(okA && okB ? Math.hypot(b[0] - a[0], b[1] - a[1]) : 64 * STEP_PX, STEP_PX);
      let zs = drape.seg[s];
      // old samples stay in use until new ones are taken (no flicker while tiles
      // swap), and serve while the zoom changes them less than twofold (a pan
      // changes every segment's length a little)
      const m0 = zs ? zs.length - 1 : 0;
      if (!zs || m0 < n / 2 || m0 > 2 * n || drape.gen[s] !== this.gen) {
        if (h && h.lookups < DRAPE_BUDGET) {
          zs = new Float64Array(n + 1);
          for (let k = 0; k <= n; k++) {
            const t = k / n;
            zs[k] = h.height(p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])) ?? NaN;
          }
          drape.seg[s] = zs;
          drape.gen[s] = this.gen;
        } else if (h) {
          this.pending = true;
        }
      }
      const m = zs ? zs.length - 1 : 1;
      for (let k = s === 0 ? 0 : 1; k <= m; k++) {
        const t = k / m;
        const x = p[0] + t * (q[0] - p[0]), y = p[1] + t * (q[1] - p[1]);
        // the vertices are exact picks; between them, the surface where it is drawn
        let z = k === 0 ? p[2] : k === m ? q[2] : zs ? zs[k] : NaN;
        if (Number.isNaN(z)) z = p[2] + t * (q[2] - p[2]);
        if (!projectInto(this.proj, x, y, z, this.tmp) || this.hidden(x, y, z)) { cut(); continue; }
        pushDecimated(run, this.tmp[0], this.tmp[1], DECIMATE_PX, s === segs - 1 && k === m);
      }
    }
    if (run.length >= 4) runs.push(run);
    if (om.mark.kind === "polygon" && whole && runs.length === 1) runs[0].length -= 2;
    return { runs, whole: whole && runs.length === 1 };
  }

  /** Label anchor on screen, or null when it is off screen or hidden. */
  anchor(om: OverlayMark): [number, number] | null {
    const [x, y] = om.anchor;
    let z = om.anchor[2];
    if (this.heights && om.mark.kind !== "point") z = this.heights.height(x, y) ?? z;
    if (!projectInto(this.proj, x, y, z, this.tmp)) return null;
    const sx = this.tmp[0], sy = this.tmp[1];
    if (this.hidden(x, y, z)) return null;
    return [sx, sy];
  }
}
