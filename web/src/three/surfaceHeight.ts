// Elevation of the drawn surface at a horizontal point, and whether the
// surface hides a point from the camera: what marks need to follow the
// surface in 3D. A vertical Raycaster on a tile tests every triangle of it
// (tiles hold up to 65536), far too slow for the thousands of samples of
// draped lines, so each drawn tile gets a uniform grid of its triangles in
// the horizontal plane, built once when first asked (WeakMap per mesh).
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
  for (let t = 0; t < tris; t++) span(t, (c) => { items[fill[c]++] = t; });
  return { wx, wy, hz, index, level: rec.level, x0, y0, x1, y1, cell, nx, ny, start: counts, items };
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
   * Whether the surface rises above the straight line from the tileset-frame
   * point p to the camera at `eye` (world frame, unexaggerated: the ray is
   * judged in data units; exaggeration scales surface and ray alike).
   * Only the stretch of the line inside the data's box (`bounds`, tileset
   * frame) can be blocked; it is marched in at most `steps` samples, from
   * `skip` metres off p (the point lies on the surface itself).
   */
  hidden(
    px: number, py: number, pz: number, eye: Vector3, bounds: readonly [readonly number[], readonly number[]],
    skip: number, tol: number, steps = 64,
  ): boolean {
    const o = this.origin;
    const x = px - o[0], y = py - o[1], z = pz - o[2];
    const dx = eye.x - x, dy = eye.y - y, dz = eye.z - z;
    const hl = Math.hypot(dx, dy);
    if (hl <= skip) return false;
    let t0 = skip / hl, t1 = 1;
    // clip the line to the box (slabs); above the highest ground nothing blocks it
    const slab = (p0: number, d: number, lo: number, hi: number) => {
      if (Math.abs(d) < 1e-12) { if (p0 < lo || p0 > hi) t1 = -1; return; }
      let a = (lo - p0) / d, b = (hi - p0) / d;
      if (a > b) [a, b] = [b, a];
      t0 = Math.max(t0, a);
      t1 = Math.min(t1, b);
    };
    slab(x, dx, bounds[0][0] - o[0], bounds[1][0] - o[0]);
    slab(y, dy, bounds[0][1] - o[1], bounds[1][1] - o[1]);
    slab(z, dz, -Infinity, bounds[1][2] - o[2]);
    if (t1 <= t0) return false;
    const n = Math.max(2, Math.min(steps, Math.ceil(((t1 - t0) * hl) / skip)));
    for (let k = 0; k < n; k++) {
      const t = t0 + ((t1 - t0) * (k + 0.5)) / n;
      const h = this.heightWorld(x + t * dx, y + t * dy);
      if (h !== null && h - o[2] > z + t * dz + tol) return true;
    }
    return false;
  }
}

/** Camera position in the world frame (the rig hangs cameras under a 1/E scale). */
export function cameraWorldPosition(camera: Object3D, target = new Vector3()): Vector3 {
  camera.updateWorldMatrix(true, false);
  return target.setFromMatrixPosition(camera.matrixWorld);
}
