// Elevation of the drawn surface at a horizontal point, and whether the
// surface hides a point from the camera: what marks need to follow the
// surface in 3D. A vertical Raycaster on a tile tests every triangle of it
// (tiles hold up to 65536), far too slow for the thousands of samples of
// draped lines, so each drawn tile gets a uniform grid of its triangles in
// the horizontal plane, built once when first asked (WeakMap per mesh).
// Hiding is decided exactly on the drawn triangles: along the sight line the
// surface and the line are both linear inside a triangle, so the surface can
// only rise above the line where the line crosses a triangle edge; a cell's
// highest vertex lets most of the line pass without looking at triangles.
import { Vector3, type Mesh, type Object3D } from "three";
import { attributeValues, tileRecord } from "./quantised";

interface TileGrid {
  /** World (tileset frame minus origin) x, y and data z per vertex. */
  wx: Float64Array;
  wy: Float64Array;
  hz: Float64Array;
  index: ArrayLike<number>;
  level: number;
  x0: number;
  y0: number;
  x1: number;
  y1: number;
  cell: number;
  nx: number;
  ny: number;
  /** Triangles of cell c: items[start[c] .. start[c + 1]). */
  start: Uint32Array;
  items: Uint32Array;
  /** Highest data elevation of the triangles touching cell c, and of the tile. */
  cellTop: Float64Array;
  top: number;
}

const grids = new WeakMap<Mesh, TileGrid>();

function buildGrid(mesh: Mesh): TileGrid | null {
  const rec = tileRecord(mesh);
  const index = mesh.geometry.index?.array;
  if (!rec || !index || !mesh.parent) return null;
  const raw = attributeValues(mesh.geometry.getAttribute("position") as never);
  const n = raw.length / 3;
  mesh.updateWorldMatrix(true, false);
  const e = mesh.matrixWorld.elements;
  const wx = new Float64Array(n), wy = new Float64Array(n), hz = new Float64Array(n);
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (let i = 0; i < n; i++) {
    const a = raw[3 * i], b = raw[3 * i + 1], c = raw[3 * i + 2];
    const x = e[0] * a + e[4] * b + e[8] * c + e[12];
    const y = e[1] * a + e[5] * b + e[9] * c + e[13];
    wx[i] = x; wy[i] = y;
    // the exact data elevation, as the pick reads it (not the float32 world z)
    hz[i] = rec.hScale * b + rec.hOffset;
    if (x < x0) x0 = x;
    if (x > x1) x1 = x;
    if (y < y0) y0 = y;
    if (y > y1) y1 = y;
  }
  const tris = index.length / 3;
  const side = Math.max(1, Math.ceil(Math.sqrt(tris / 2)));
  const cell = Math.max((x1 - x0) / side, (y1 - y0) / side, 1e-9);
  const nx = Math.max(1, Math.ceil((x1 - x0) / cell));
  const ny = Math.max(1, Math.ceil((y1 - y0) / cell));
  const cellOf = (v: number, lo: number, m: number) => Math.min(m - 1, Math.max(0, Math.floor((v - lo) / cell)));
  const counts = new Uint32Array(nx * ny + 1);
  const span = (t: number, visit: (c: number) => void) => {
    const a = index[3 * t], b = index[3 * t + 1], c = index[3 * t + 2];
    const i0 = cellOf(Math.min(wx[a], wx[b], wx[c]), x0, nx), i1 = cellOf(Math.max(wx[a], wx[b], wx[c]), x0, nx);
    const j0 = cellOf(Math.min(wy[a], wy[b], wy[c]), y0, ny), j1 = cellOf(Math.max(wy[a], wy[b], wy[c]), y0, ny);
    for (let j = j0; j <= j1; j++) for (let i = i0; i <= i1; i++) visit(j * nx + i);
  };
  for (let t = 0; t < tris; t++) span(t, (c) => { counts[c + 1]++; });
  for (let c = 0; c < nx * ny; c++) counts[c + 1] += counts[c];
  const fill = counts.slice(0, nx * ny);
  const items = new Uint32Array(counts[nx * ny]);
  const cellTop = new Float64Array(nx * ny).fill(-Infinity);
  let top = -Infinity;
  for (let t = 0; t < tris; t++) {
    const h = Math.max(hz[index[3 * t]], hz[index[3 * t + 1]], hz[index[3 * t + 2]]);
    if (h > top) top = h;
    span(t, (c) => { items[fill[c]++] = t; if (h > cellTop[c]) cellTop[c] = h; });
  }
  return { wx, wy, hz, index, level: rec.level, x0, y0, x1, y1, cell, nx, ny, start: counts, items, cellTop, top };
}

/**
 * Narrow `span` ([t0, t1] of a line p + t d) to where lo <= p + t d <= hi
 * (a slab of a box); an empty span ends with t1 < t0.
 */
function clipSlab(span: [number, number], p: number, d: number, lo: number, hi: number): void {
  if (Math.abs(d) < 1e-12) {
    if (p < lo || p > hi) span[1] = -Infinity;
    return;
  }
  let a = (lo - p) / d, b = (hi - p) / d;
  if (a > b) [a, b] = [b, a];
  span[0] = Math.max(span[0], a);
  span[1] = Math.min(span[1], b);
}

/**
 * The sight line from (x, y, z) along (dx, dy, dz), t in [t0, t1] (world
 * frame, heights as data elevation minus `oz`): whether tile g's surface
 * rises above it by more than tol (given at the line's start, shrinking to
 * 0 at the eye as the size of a pixel does). Walks the cells the line crosses in order
 * (Amanatides-Woo); returns the cells walked, the caller's work measure.
 */
function blocks(
  g: TileGrid, x: number, y: number, z: number, dx: number, dy: number, dz: number,
  t0: number, t1: number, oz: number, tol: number,
): { hit: boolean; cells: number } {
  // clip to the tile's box
  const span: [number, number] = [t0, t1];
  clipSlab(span, x, dx, g.x0, g.x1);
  clipSlab(span, y, dy, g.y0, g.y1);
  [t0, t1] = span;
  if (t1 < t0) return { hit: false, cells: 0 };
  // the line's height as a data elevation plus tol, which shrinks toward the eye as a pixel does
  const below = (t: number) => z + t * dz + tol * (1 - t) + oz;
  if (g.top <= Math.min(below(t0), below(t1))) return { hit: false, cells: 1 };
  const cellOf = (v: number, lo: number, m: number) => Math.min(m - 1, Math.max(0, Math.floor((v - lo) / g.cell)));
  let i = cellOf(x + t0 * dx, g.x0, g.nx), j = cellOf(y + t0 * dy, g.y0, g.ny);
  const si = dx > 0 ? 1 : -1, sj = dy > 0 ? 1 : -1;
  const nextT = (p: number, d: number, lo: number, k: number, s: number) => {
    if (Math.abs(d) < 1e-15) return Infinity;
    return (lo + (k + (s > 0 ? 1 : 0)) * g.cell - p) / d;
  };
  let tx = nextT(x, dx, g.x0, i, si), ty = nextT(y, dy, g.y0, j, sj);
  const stepX = Math.abs(dx) < 1e-15 ? Infinity : g.cell / Math.abs(dx);
  const stepY = Math.abs(dy) < 1e-15 ? Infinity : g.cell / Math.abs(dy);
  const { wx, wy, hz, index } = g;
  let ta = t0, cells = 0;
  for (;;) {
    const tb = Math.min(tx, ty, t1);
    const c = j * g.nx + i;
    cells++;
    if (g.cellTop[c] > Math.min(below(ta), below(tb))) {
      for (let k = g.start[c]; k < g.start[c + 1]; k++) {
        const tri = g.items[k];
        for (let e = 0; e < 3; e++) {
          const a = index[3 * tri + e], b = index[3 * tri + ((e + 1) % 3)];
          // the line x + t d against the edge a + u (b - a)
          const ex = wx[b] - wx[a], ey = wy[b] - wy[a];
          const den = dx * ey - dy * ex;
          if (Math.abs(den) < 1e-18) continue;
          const qx = wx[a] - x, qy = wy[a] - y;
          const t = (qx * ey - qy * ex) / den;
          const u = (qx * dy - qy * dx) / den;
          if (u < 0 || u > 1 || t < ta || t > tb) continue;
          if (hz[a] + u * (hz[b] - hz[a]) > below(t)) return { hit: true, cells };
        }
      }
    }
    if (tb >= t1) return { hit: false, cells };
    if (tx < ty) { i += si; tx += stepX; } else { j += sj; ty += stepY; }
    if (i < 0 || j < 0 || i >= g.nx || j >= g.ny) return { hit: false, cells };
    ta = tb;
  }
}

function heightIn(g: TileGrid, x: number, y: number): number | null {
  if (x < g.x0 || x > g.x1 || y < g.y0 || y > g.y1) return null;
  const i = Math.min(g.nx - 1, Math.floor((x - g.x0) / g.cell));
  const j = Math.min(g.ny - 1, Math.floor((y - g.y0) / g.cell));
  const c = j * g.nx + i;
  const { wx, wy, hz, index } = g;
  for (let k = g.start[c]; k < g.start[c + 1]; k++) {
    const t = g.items[k];
    const a = index[3 * t], b = index[3 * t + 1], d = index[3 * t + 2];
    const det = (wy[b] - wy[d]) * (wx[a] - wx[d]) + (wx[d] - wx[b]) * (wy[a] - wy[d]);
    if (det === 0) continue;
    const w0 = ((wy[b] - wy[d]) * (x - wx[d]) + (wx[d] - wx[b]) * (y - wy[d])) / det;
    const w1 = ((wy[d] - wy[a]) * (x - wx[d]) + (wx[a] - wx[d]) * (y - wy[d])) / det;
    const w2 = 1 - w0 - w1;
    const eps = -1e-9;
    if (w0 >= eps && w1 >= eps && w2 >= eps) return w0 * hz[a] + w1 * hz[b] + w2 * hz[d];
  }
  return null;
}

/**
 * Heights of the tiles drawn now under the tiles group. Call `invalidate()`
 * when the drawn set changes (tiles loaded, disposed, shown or hidden).
 */
export class SurfaceHeights {
  private drawn: TileGrid[] | null = null;
  private last: TileGrid | null = null;
  /** Height lookups since the last `resetCount()` (the callers' work budget). */
  lookups = 0;

  /**
   * @param root the tiles group
   * @param origin the tileset origin (world = tileset frame minus origin)
   */
  constructor(private readonly root: Object3D, private readonly origin: readonly [number, number, number]) {}

  invalidate(): void {
    this.drawn = null;
    this.last = null;
  }

  private tiles(): TileGrid[] {
    if (this.drawn) return this.drawn;
    const out: TileGrid[] = [];
    this.root.traverseVisible((o) => {
      const mesh = o as Mesh;
      if (!mesh.isMesh) return;
      let g = grids.get(mesh);
      if (g === undefined) {
        const built = buildGrid(mesh);
        if (!built) return;
        g = built;
        grids.set(mesh, g);
      }
      out.push(g);
    });
    // finest first: where a parent is still shown beside its children the children are truer
    out.sort((a, b) => b.level - a.level);
    this.drawn = out;
    return out;
  }

  /** Data elevation of the drawn surface at tileset-frame (x, y), or null off it. */
  height(x: number, y: number): number | null {
    return this.heightWorld(x - this.origin[0], y - this.origin[1]);
  }

  private heightWorld(x: number, y: number): number | null {
    this.lookups++;
    if (this.last) {
      const z = heightIn(this.last, x, y);
      if (z !== null) return z;
    }
    for (const g of this.tiles()) {
      if (g === this.last) continue;
      const z = heightIn(g, x, y);
      if (z !== null) { this.last = g; return z; }
    }
    return null;
  }

  /**
   * Whether the drawn surface rises above the straight line from the
   * tileset-frame point p to the camera at `eye` (world frame, unexaggerated:
   * the ray is judged in data units; exaggeration scales surface and ray
   * alike) by more than `tol` (a pixel's height at p; a pixel's height
   * wherever the line is blocked), judged exactly on the drawn triangles. Only
   * the stretch of the line inside the data's box (`bounds`, tileset frame)
   * can be blocked, from `skip` metres off p (the point lies on the surface
   * itself). Each cell walked counts as a lookup.
   */
  hidden(
    px: number, py: number, pz: number, eye: Vector3, bounds: readonly [readonly number[], readonly number[]],
    skip: number, tol: number,
  ): boolean {
    const o = this.origin;
    const x = px - o[0], y = py - o[1], z = pz - o[2];
    const dx = eye.x - x, dy = eye.y - y, dz = eye.z - z;
    const hl = Math.hypot(dx, dy);
    if (hl <= skip) return false;
    // clip the line to the box (slabs); above the highest ground nothing blocks it
    const span: [number, number] = [skip / hl, 1];
    clipSlab(span, x, dx, bounds[0][0] - o[0], bounds[1][0] - o[0]);
    clipSlab(span, y, dy, bounds[0][1] - o[1], bounds[1][1] - o[1]);
    clipSlab(span, z, dz, -Infinity, bounds[1][2] - o[2]);
    const [t0, t1] = span;
    if (t1 <= t0) return false;
    // inside a triangle the gap between surface and line is linear, so past the edges only the start remains
    const h0 = this.heightWorld(x + t0 * dx, y + t0 * dy);
    if (h0 !== null && h0 - o[2] > z + t0 * dz + tol * (1 - t0)) return true;
    // every drawn tile may block: a parent kept beside its loading children differs from them by its error only
    for (const g of this.tiles()) {
      const r = blocks(g, x, y, z, dx, dy, dz, t0, t1, o[2], tol);
      this.lookups += r.cells;
      if (r.hit) return true;
    }
    return false;
  }
}

/** Camera position in the world frame (the rig hangs cameras under a 1/E scale). */
export function cameraWorldPosition(camera: Object3D, target = new Vector3()): Vector3 {
  camera.updateWorldMatrix(true, false);
  return target.setFromMatrixPosition(camera.matrixWorld);
}
