// Pure geometry of marks on screen (docs/collaboration.md "Marks", style from
// schema/annotations.json): projection with one float64 matrix, culling,
// segment densification, hit testing, label anchors and greedy label
// placement, and the view that frames a set of marks. No three.js here.
import annotations from "../../../schema/annotations.json";
import { FOV_DEG } from "./params";

export type MarkKind = "point" | "polyline" | "polygon";
export type Vertex = [number, number, number];

/** What drawing needs of a Mark (docs/collaboration.md). */
export interface MarkLike {
  id: string;
  kind: MarkKind;
  coordinates: Vertex[];
  title?: string;
  category?: string;
  colour?: string;
}

export interface MarkStyle {
  pointRadiusPx: number;
  lineWidthPx: number;
  haloWidthPx: number;
  haloColour: string;
  polygonFillOpacity: number;
  labelFontPx: number;
  labelFont: string;
  labelOffsetPx: [number, number];
  labelHaloPx: number;
  labelColour: string;
  labelPaddingPx: number;
  selectedWidthPx: number;
}

export interface Category {
  id: string;
  label: string;
  colour: string;
}

export const MARK_STYLE: MarkStyle = annotations.style as MarkStyle;
export const CATEGORIES: readonly Category[] = annotations.categories;
export const DEFAULT_CATEGORY: string = annotations.defaultCategory;
export const MIN_VERTICES: Record<MarkKind, number> = annotations.minVertices;
export const MAX_VERTICES: number = annotations.maxVertices;
export const MARK_KINDS: readonly MarkKind[] = annotations.kinds as MarkKind[];

const HEX = /^#[0-9a-fA-F]{6}$/;
const categoryColours = new Map(CATEGORIES.map((c) => [c.id, c.colour]));

/** The colour a mark is drawn in: its category's, else its own, else the default category's. */
export function markColour(m: Pick<MarkLike, "category" | "colour">): string {
  const c = m.category !== undefined ? categoryColours.get(m.category) : undefined;
  if (c) return c;
  if (m.colour && HEX.test(m.colour)) return m.colour.toLowerCase();
  return categoryColours.get(DEFAULT_CATEGORY) ?? "#1f6feb";
}

// ------------------------------------------------------------------ projection

/**
 * Tileset frame to canvas pixels with one matrix: `m` is the column-major
 * 4x4 projection * view of the camera (world = tileset frame minus origin),
 * the same arithmetic as Viewer.project in float64.
 */
export interface Projector {
  m: ArrayLike<number>;
  origin: readonly [number, number, number];
  width: number;
  height: number;
}

/**
 * Project one point into out[0..2] = (px, py, ndc depth).
 *
 * @returns false where Viewer.project answers null (depth outside [-1, 1])
 */
export function projectInto(p: Projector, x: number, y: number, z: number, out: Float64Array | number[], o = 0): boolean {
  const e = p.m;
  const wx = x - p.origin[0], wy = y - p.origin[1], wz = z - p.origin[2];
  const w = 1 / (e[3] * wx + e[7] * wy + e[11] * wz + e[15]);
  const nx = (e[0] * wx + e[4] * wy + e[8] * wz + e[12]) * w;
  const ny = (e[1] * wx + e[5] * wy + e[9] * wz + e[13]) * w;
  const nz = (e[2] * wx + e[6] * wy + e[10] * wz + e[14]) * w;
  out[o] = ((nx + 1) / 2) * p.width;
  out[o + 1] = ((1 - ny) / 2) * p.height;
  out[o + 2] = nz;
  return nz >= -1 && nz <= 1;
}

// ------------------------------------------------------------------ boxes

export interface Rect {
  x0: number;
  y0: number;
  x1: number;
  y1: number;
}

export type Bounds = [Vertex, Vertex];

/** Axis-aligned bounds of vertices: [[xmin, ymin, zmin], [xmax, ymax, zmax]]. */
export function markBounds(coords: readonly Vertex[]): Bounds {
  const lo: Vertex = [Infinity, Infinity, Infinity];
  const hi: Vertex = [-Infinity, -Infinity, -Infinity];
  for (const v of coords) {
    for (let k = 0; k < 3; k++) {
      if (v[k] < lo[k]) lo[k] = v[k];
      if (v[k] > hi[k]) hi[k] = v[k];
    }
  }
  return [lo, hi];
}

export function unionBounds(list: readonly Bounds[]): Bounds | null {
  if (list.length === 0) return null;
  return markBounds(list.flatMap((b) => [b[0], b[1]]));
}

export function rectsOverlap(a: Rect, b: Rect): boolean {
  return a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;
}

/**
 * Screen rectangle of a data box (its 8 corners projected), or null when a
 * corner cannot be projected (behind the camera): then the caller must not
 * cull on it.
 */
export function screenBounds(p: Projector, b: Bounds, tmp: Float64Array = new Float64Array(3), flat = false): Rect | null {
  const r: Rect = { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
  // `flat`: a top-down orthographic view, where z moves nothing across the screen
  for (let i = 0, n = flat ? 4 : 8; i < n; i++) {
    if (!projectInto(p, b[i & 1][0], b[(i >> 1) & 1][1], b[(i >> 2) & 1][2], tmp)) return null;
    if (tmp[0] < r.x0) r.x0 = tmp[0];
    if (tmp[0] > r.x1) r.x1 = tmp[0];
    if (tmp[1] < r.y0) r.y0 = tmp[1];
    if (tmp[1] > r.y1) r.y1 = tmp[1];
  }
  return r;
}

// ------------------------------------------------------------------ densification

/**
 * Pieces to cut a segment of `lengthPx` screen pixels into so that none is
 * longer than `stepPx`: a power of two (so a cached set of samples survives
 * small zooms), at most `max`.
 */
export function segmentSteps(lengthPx: number, stepPx = 8, max = 256): number {
  if (!(lengthPx > stepPx)) return 1;
  const n = Math.ceil(lengthPx / stepPx);
  return Math.min(max, 2 ** Math.ceil(Math.log2(n)));
}

/**
 * Append pixel (x, y) to a flat run unless it lies within `minPx` of the
 * last one kept (sub-pixel detail costs stroking time and shows nothing);
 * `last` forces it in (a path's end).
 */
export function pushDecimated(run: number[], x: number, y: number, minPx: number, last = false): void {
  const n = run.length;
  if (n >= 2 && !last && Math.abs(x - run[n - 2]) < minPx && Math.abs(y - run[n - 1]) < minPx) return;
  run.push(x, y);
}

/** Vertices of the drawn path: the ring closed for a polygon (first vertex repeated). */
export function pathVertices(kind: MarkKind, coords: readonly Vertex[]): readonly Vertex[] {
  return kind === "polygon" && coords.length > 2 ? [...coords, coords[0]] : coords;
}

// ------------------------------------------------------------------ hit testing

/** Distance from (px, py) to the segment a-b, all in pixels. */
export function distToSegment(px: number, py: number, ax: number, ay: number, bx: number, by: number): number {
  const dx = bx - ax, dy = by - ay;
  const l2 = dx * dx + dy * dy;
  let t = l2 > 0 ? ((px - ax) * dx + (py - ay) * dy) / l2 : 0;
  t = Math.max(0, Math.min(1, t));
  return Math.hypot(px - (ax + t * dx), py - (ay + t * dy));
}

/** Even-odd test of (px, py) against a ring given as flat [x0, y0, x1, y1, ...] (implicitly closed). */
export function pointInPolygon(px: number, py: number, ring: ArrayLike<number>, n = ring.length / 2): boolean {
  let inside = false;
  for (let i = 0, j = n - 1; i < n; j = i++) {
    const xi = ring[2 * i], yi = ring[2 * i + 1], xj = ring[2 * j], yj = ring[2 * j + 1];
    if (yi > py !== yj > py && px < ((xj - xi) * (py - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

/**
 * A mark as drawn on screen: its kind and runs of flat [x, y, ...] pixel
 * polylines; `closed` when a polygon is wholly visible as one ring (its
 * last vertex joins the first).
 */
export interface ScreenMark {
  index: number;
  kind: MarkKind;
  runs: ArrayLike<number>[];
  closed?: boolean;
}

/**
 * The mark under (px, py): the nearest point within `tolPx` (plus the disc
 * radius), else the nearest line or outline within `tolPx`, else the
 * topmost (last drawn) polygon containing the pixel; -1 for none.
 */
export function hitTest(marks: readonly ScreenMark[], px: number, py: number, tolPx = 4, radiusPx = MARK_STYLE.pointRadiusPx): number {
  let best = -1, bestD = Infinity;
  for (const m of marks) {
    if (m.kind !== "point") continue;
    for (const r of m.runs) {
      const d = Math.hypot(r[0] - px, r[1] - py);
      if (d <= radiusPx + tolPx && d <= bestD) { best = m.index; bestD = d; }
    }
  }
  if (best >= 0) return best;
  for (const m of marks) {
    if (m.kind === "point") continue;
    for (const r of m.runs) {
      const n = r.length;
      for (let i = 0; i + 3 < n; i += 2) {
        const d = distToSegment(px, py, r[i], r[i + 1], r[i + 2], r[i + 3]);
        if (d <= tolPx && d <= bestD) { best = m.index; bestD = d; }
      }
      if (m.closed && n >= 6) {
        const d = distToSegment(px, py, r[n - 2], r[n - 1], r[0], r[1]);
        if (d <= tolPx && d <= bestD) { best = m.index; bestD = d; }
      }
    }
  }
  if (best >= 0) return best;
  for (let k = marks.length - 1; k >= 0; k--) {
    const m = marks[k];
    if (m.kind !== "polygon") continue;
    if (m.closed && m.runs.length === 1 && pointInPolygon(px, py, m.runs[0])) return m.index;
  }
  return -1;
}

// ------------------------------------------------------------------ labels

/**
 * Where a mark's label hangs, in the tileset frame: a point's vertex; the
 * middle of a polyline by horizontal length; a polygon's area centroid
 * (horizontal; z the mean of its vertices), the vertex mean if it has no area.
 */
export function labelAnchor(kind: MarkKind, c: readonly Vertex[]): Vertex {
  if (kind === "point" || c.length === 1) return [c[0][0], c[0][1], c[0][2]];
  if (kind === "polyline") {
    let total = 0;
    for (let i = 1; i < c.length; i++) total += Math.hypot(c[i][0] - c[i - 1][0], c[i][1] - c[i - 1][1]);
    let left = total / 2;
    for (let i = 1; i < c.length; i++) {
      const l = Math.hypot(c[i][0] - c[i - 1][0], c[i][1] - c[i - 1][1]);
      if (l >= left && l > 0) {
        const t = left / l;
        return [0, 1, 2].map((k) => c[i - 1][k] + t * (c[i][k] - c[i - 1][k])) as Vertex;
      }
      left -= l;
    }
    return [c[0][0], c[0][1], c[0][2]];
  }
  // shoelace about the first vertex (large projected coordinates lose digits otherwise)
  const x0 = c[0][0], y0 = c[0][1];
  let a = 0, cx = 0, cy = 0, z = 0;
  for (let i = 0; i < c.length; i++) {
    const p = c[i], q = c[(i + 1) % c.length];
    const px = p[0] - x0, py = p[1] - y0, qx = q[0] - x0, qy = q[1] - y0;
    const cr = px * qy - qx * py;
    a += cr;
    cx += (px + qx) * cr;
    cy += (py + qy) * cr;
    z += p[2];
  }
  z /= c.length;
  if (Math.abs(a) < 1e-12) {
    return [c.reduce((s, p) => s + p[0], 0) / c.length, c.reduce((s, p) => s + p[1], 0) / c.length, z];
  }
  return [x0 + cx / (3 * a), y0 + cy / (3 * a), z];
}

/**
 * The box a label takes: text from (ax + offset x) leftwards-aligned, its
 * vertical middle at (ay + offset y), padded by labelPaddingPx.
 */
export function labelRect(ax: number, ay: number, textWidth: number, s: MarkStyle = MARK_STYLE): Rect {
  const x = ax + s.labelOffsetPx[0];
  const y = ay + s.labelOffsetPx[1];
  const p = s.labelPaddingPx;
  return { x0: x - p, y0: y - s.labelFontPx / 2 - p, x1: x + textWidth + p, y1: y + s.labelFontPx / 2 + p };
}

export interface LabelCandidate {
  /** Caller's handle, returned for placed labels. */
  index: number;
  ax: number;
  ay: number;
  width: number;
}

/**
 * Greedy placement in the given order: a label is placed when its box lies
 * wholly inside `bounds` and overlaps neither an obstacle (map furniture)
 * nor a label placed before it. At most `maxPlaced` are placed.
 *
 * @returns the placed candidates with their boxes, in order
 */
export function placeLabels(
  candidates: readonly LabelCandidate[], obstacles: readonly Rect[], bounds: Rect,
  maxPlaced = Infinity, s: MarkStyle = MARK_STYLE,
): { index: number; rect: Rect }[] {
  // a uniform grid of placed boxes keeps the overlap test local (thousands of candidates)
  const cell = 64;
  const grid = new Map<number, Rect[]>();
  const key = (i: number, j: number) => i * 65536 + j;
  const placed: { index: number; rect: Rect }[] = [];
  for (const c of candidates) {
    if (placed.length >= maxPlaced) break;
    const r = labelRect(c.ax, c.ay, c.width, s);
    if (r.x0 < bounds.x0 || r.y0 < bounds.y0 || r.x1 > bounds.x1 || r.y1 > bounds.y1) continue;
    if (obstacles.some((o) => rectsOverlap(r, o))) continue;
    const i0 = Math.floor(r.x0 / cell), i1 = Math.floor(r.x1 / cell);
    const j0 = Math.floor(r.y0 / cell), j1 = Math.floor(r.y1 / cell);
    let free = true;
    for (let i = i0; i <= i1 && free; i++) {
      for (let j = j0; j <= j1 && free; j++) {
        for (const o of grid.get(key(i, j)) ?? []) if (rectsOverlap(r, o)) { free = false; break; }
      }
    }
    if (!free) continue;
    for (let i = i0; i <= i1; i++) {
      for (let j = j0; j <= j1; j++) {
        const k = key(i, j);
        const list = grid.get(k);
        if (list) list.push(r); else grid.set(k, [r]);
      }
    }
    placed.push({ index: c.index, rect: r });
  }
  return placed;
}

// ------------------------------------------------------------------ fly-to

/**
 * Target and distance (core/params View) that frame `b` in a canvas of
 * width x height CSS px at `heading` degrees, with `margin` (fraction) around
 * it and at least `minExtent` metres across (a point has none).
 */
export function frameBounds(
  b: Bounds, width: number, height: number, heading = 0, margin = 0.15, minExtent = 1,
): { target: Vertex; distance: number } {
  const dx = b[1][0] - b[0][0], dy = b[1][1] - b[0][1];
  const psi = (heading * Math.PI) / 180;
  // extents of the box seen on a screen rotated by the heading
  const w = Math.max(minExtent, Math.abs(dx * Math.cos(psi)) + Math.abs(dy * Math.sin(psi)));
  const h = Math.max(minExtent, Math.abs(dx * Math.sin(psi)) + Math.abs(dy * Math.cos(psi)));
  const mpp = Math.max(w / Math.max(1, width), h / Math.max(1, height)) * (1 + 2 * margin);
  const distance = (mpp * height) / (2 * Math.tan((FOV_DEG * Math.PI) / 360));
  return {
    target: [(b[0][0] + b[1][0]) / 2, (b[0][1] + b[1][1]) / 2, (b[0][2] + b[1][2]) / 2],
    distance,
  };
}

// ------------------------------------------------------------------ moving picture

/** A 2D affine map of screen px: (x, y) -> (a x + c y + e, b x + d y + f), CSS `matrix(a, b, c, d, e, f)`. */
export type Affine = [number, number, number, number, number, number];

/**
 * The screen map taking where points were drawn under `from` to where
 * `to` puts them, fitted on three points around `centre` (tileset frame)
 * `size` apart. Exact for any change of an orthographic top-down view (pan,
 * zoom, heading); for a perspective view, right near the centre's plane
 * only, so a picture moved with it serves while the view moves.
 *
 * @returns null where a point falls outside either view's depth range or the map is degenerate
 */
export function screenAffine(from: Projector, to: Projector, centre: readonly number[], size: number): Affine | null {
  const a = new Float64Array(3), b = new Float64Array(3);
  const src: number[] = [], dst: number[] = [];
  for (const [dx, dy] of [[0, 0], [size, 0], [0, size]]) {
    const x = centre[0] + dx, y = centre[1] + dy, z = centre[2];
    if (!projectInto(from, x, y, z, a) || !projectInto(to, x, y, z, b)) return null;
    src.push(a[0], a[1]);
    dst.push(b[0], b[1]);
  }
  // solve [X Y] = M [x y 1] from the three pairs, relative to the first point
  const ux = src[2] - src[0], uy = src[3] - src[1], vx = src[4] - src[0], vy = src[5] - src[1];
  const det = ux * vy - uy * vx;
  if (!(Math.abs(det) > 1e-9)) return null;
  const UX = dst[2] - dst[0], UY = dst[3] - dst[1], VX = dst[4] - dst[0], VY = dst[5] - dst[1];
  // M2 [u v] = [U V]  =>  M2 = [U V] [u v]^-1
  const ia = vy / det, ib = -uy / det, ic = -vx / det, id = ux / det;
  const ma = UX * ia + VX * ib, mb = UY * ia + VY * ib;
  const mc = UX * ic + VX * id, md = UY * ic + VY * id;
  const e = dst[0] - (ma * src[0] + mc * src[1]), f = dst[1] - (mb * src[0] + md * src[1]);
  const out: Affine = [ma, mb, mc, md, e, f];
  return out.every(Number.isFinite) ? out : null;
}

/** Apply an affine screen map to one point. */
export function applyAffine(t: Affine, x: number, y: number): [number, number] {
  return [t[0] * x + t[2] * y + t[4], t[1] * x + t[3] * y + t[5]];
}
