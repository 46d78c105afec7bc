/**
 * Level-of-detail rule, shared by the viewer and the server renderer (Python
 * twin: `server/isohypse/shading/levels.py`): a tile is refined when its
 * screen-space error is too large OR when its vertical error is too large
 * for the finest tier that shows on it (lessons.md: crisp lines in the wrong
 * place are worse than none).
 */
import type { Params, Projection } from "./params";
import { FOV_DEG } from "./params";
import type { ResolvedTier } from "./tiers";
import { finestIntervalInView, LOD_FADE_START } from "./tiers";

/** Default maximum screen-space error, pixels. */
export const MAX_SCREEN_ERROR_PX = 2;

/** What the rule needs to know about the camera. */
export interface LodCamera {
  projection: Projection;
  /** Viewport height, pixels. */
  viewportHeight: number;
  /** Map projection: visible height in metres. Ignored for 3d. */
  orthoHeight?: number;
  /** 3d: vertical field of view, degrees (default FOV_DEG). */
  fovDeg?: number;
  /** Vertical exaggeration (scales the visible vertical error). */
  exaggeration: number;
}

/** What the rule needs to know about a tile. */
export interface LodTile {
  /** Vertical error, data units (3D Tiles geometricError). */
  geometricError: number;
  /** Distance from the camera to the nearest point of the tile's bounds, metres. */
  distance: number;
  /** Typical slope (rise over run) of the tile; from its bounds when unknown. */
  slope: number;
}

/**
 * A slope estimate from a bounding box: its height over its larger side.
 * It errs low (a cliff in a flat tile), which errs towards refining.
 */
export function slopeFromBox(dx: number, dy: number, dz: number): number {
  return Math.max(1e-3, dz / Math.max(dx, dy, 1e-9));
}

/**
 * Lowest and highest z of a 3D Tiles `boundingVolume.box` (centre, then
 * three half-axes). Tile transforms only translate horizontally (contract
 * 3), so these are tileset heights.
 */
export function boxHeightRange(box: ArrayLike<number>): [number, number] {
  const half = Math.abs(box[5]) + Math.abs(box[8]) + Math.abs(box[11]);
  return [box[2] - half, box[2] + half];
}

/**
 * The visible height range: the union of the height ranges of the tiles
 * drawn in view (`null` when none is drawn). It errs wide, towards the
 * coarser interval, and changes only when the drawn tiles do.
 */
export function visibleHeightRange(boxes: Iterable<ArrayLike<number>>): [number, number] | null {
  let lo = Infinity;
  let hi = -Infinity;
  for (const b of boxes) {
    const [a, c] = boxHeightRange(b);
    lo = Math.min(lo, a);
    hi = Math.max(hi, c);
  }
  return lo <= hi ? [lo, hi] : null;
}

/** Pixels per metre at `distance` (3d) or anywhere (map). */
export function pixelsPerMetre(camera: LodCamera, distance: number): number {
  if (camera.projection === "map") return camera.viewportHeight / Math.max(camera.orthoHeight ?? 1, 1e-12);
  const fov = ((camera.fovDeg ?? FOV_DEG) * Math.PI) / 180;
  return camera.viewportHeight / (2 * Math.max(distance, 1e-9) * Math.tan(fov / 2));
}

/** Screen-space error of a tile, pixels (exaggeration included, as drawn). */
export function screenSpaceError(camera: LodCamera, tile: LodTile): number {
  return tile.geometricError * camera.exaggeration * pixelsPerMetre(camera, tile.distance);
}

/**
 * The vertical error a tile may have: a quarter of the finest tier interval
 * that shows on it (`Infinity` when no tier shows or contours are off).
 */
export function allowedVerticalError(
  camera: LodCamera,
  tile: LodTile,
  tiers: ResolvedTier[],
  params: Params,
): number {
  if (!params.contours) return Infinity;
  const D = finestIntervalInView(tiers, pixelsPerMetre(camera, tile.distance), tile.slope, params.density);
  return D === null ? Infinity : LOD_FADE_START * D;
}

/**
 * One error figure for a tile, in pixels, that needs refining exactly when
 * it exceeds `maxScreenError`: the larger of the screen-space error and the
 * vertical error as a multiple of what the finest tier allows. A tiles
 * renderer that compares one number per tile against a target can use it
 * unchanged.
 */
export function refinementError(
  camera: LodCamera,
  tile: LodTile,
  tiers: ResolvedTier[],
  params: Params,
  maxScreenError = MAX_SCREEN_ERROR_PX,
): number {
  const sse = screenSpaceError(camera, tile);
  const allowed = allowedVerticalError(camera, tile, tiers, params);
  const vertical = Number.isFinite(allowed) ? (maxScreenError * tile.geometricError) / Math.max(allowed, 1e-30) : 0;
  return Math.max(sse, vertical);
}

/** Whether a tile with children must be replaced by them (`refine: REPLACE`). */
export function needsRefinement(
  camera: LodCamera,
  tile: LodTile,
  tiers: ResolvedTier[],
  params: Params,
  maxScreenError = MAX_SCREEN_ERROR_PX,
): boolean {
  return refinementError(camera, tile, tiers, params, maxScreenError) > maxScreenError;
}

/** Cells per side of a tile's height grid (`heightCells`). */
export const HEIGHT_CELLS = 8;

/**
 * Lowest and highest stored height per cell of an n x n grid over a tile's
 * stored horizontal extent (glTF x and z; y is up), each triangle counted in
 * every cell its horizontal bounding box touches: a conservative picture of
 * which heights lie where, so that the visible range of a view that sees part
 * of a tile is that part's, not the whole tile's. Heights are as stored
 * (`POSITION.y`); `z = hScale * y + hOffset` makes them elevations.
 */
export interface HeightCells {
  n: number;
  /** Stored x and z of the grid's corner, and the cell size along each. */
  x0: number;
  z0: number;
  dx: number;
  dz: number;
  /** (n * n) per cell, row-major over (z, x); +Infinity / -Infinity where no triangle lies. */
  ymin: Float64Array;
  ymax: Float64Array;
  /**
   * (n * n) per cell, over the triangles whose centroid lies in it: the sum of slope times
   * horizontal area, and of horizontal area (stored units; `rise / area` is the cell's mean slope).
   */
  rise: Float64Array;
  area: Float64Array;
}

/** Steepest slope (stored units) a triangle adds to its cell's mean (a vertical sliver would add infinity). */
export const MAX_CELL_SLOPE = 1e3;

/**
 * The height grid of a tile from its positions as the shader receives them.
 *
 * @param pos (count * 3) stored positions, glTF frame (y up)
 * @param index (3 * triangles) vertex indices, or null for a triangle soup
 */
export function heightCells(pos: ArrayLike<number>, index: ArrayLike<number> | null, n = HEIGHT_CELLS): HeightCells {
  let x0 = Infinity, x1 = -Infinity, z0 = Infinity, z1 = -Infinity;
  for (let i = 0; i < pos.length; i += 3) {
    x0 = Math.min(x0, pos[i]); x1 = Math.max(x1, pos[i]);
    z0 = Math.min(z0, pos[i + 2]); z1 = Math.max(z1, pos[i + 2]);
  }
  const dx = Math.max(x1 - x0, 1e-30) / n;
  const dz = Math.max(z1 - z0, 1e-30) / n;
  const ymin = new Float64Array(n * n).fill(Infinity);
  const ymax = new Float64Array(n * n).fill(-Infinity);
  const rise = new Float64Array(n * n);
  const area = new Float64Array(n * n);
  const cell = (v: number, v0: number, d: number) => Math.min(n - 1, Math.max(0, Math.floor((v - v0) / d)));
  const m = index ? index.length : pos.length / 3;
  for (let f = 0; f + 2 < m; f += 3) {
    const a = 3 * (index ? index[f] : f), b = 3 * (index ? index[f + 1] : f + 1), c = 3 * (index ? index[f + 2] : f + 2);
    const i0 = cell(Math.min(pos[a], pos[b], pos[c]), x0, dx), i1 = cell(Math.max(pos[a], pos[b], pos[c]), x0, dx);
    const j0 = cell(Math.min(pos[a + 2], pos[b + 2], pos[c + 2]), z0, dz), j1 = cell(Math.max(pos[a + 2], pos[b + 2], pos[c + 2]), z0, dz);
    const lo = Math.min(pos[a + 1], pos[b + 1], pos[c + 1]), hi = Math.max(pos[a + 1], pos[b + 1], pos[c + 1]);
    // slope times horizontal area is half the horizontal part of the normal
    const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
    const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
    const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const flat = 0.5 * Math.abs(ny);
    const kc = cell((pos[a + 2] + pos[b + 2] + pos[c + 2]) / 3, z0, dz) * n + cell((pos[a] + pos[b] + pos[c]) / 3, x0, dx);
    rise[kc] += Math.min(0.5 * Math.hypot(nx, nz), MAX_CELL_SLOPE * flat);
    area[kc] += flat;
    for (let j = j0; j <= j1; j++) {
      for (let i = i0; i <= i1; i++) {
        const k = j * n + i;
        if (lo < ymin[k]) ymin[k] = lo;
        if (hi > ymax[k]) ymax[k] = hi;
      }
    }
  }
  return { n, x0, z0, dx, dz, ymin, ymax, rise, area };
}

/**
 * The elevation range of the cells of a tile inside the view: a cell counts
 * unless all 8 corners of its box lie outside one clip plane (the test tile
 * selection uses). `null` when no cell is in view.
 *
 * @param clip stored position -> clip space, column-major 4x4 (projection, view and the mesh's world matrix)
 */
export function visibleCellRange(cells: HeightCells, clip: ArrayLike<number>, hScale: number, hOffset: number): [number, number] | null {
  let lo = Infinity, hi = -Infinity;
  cellsInView(cells, clip, (y0, y1) => {
    const a = hScale * y0 + hOffset, b = hScale * y1 + hOffset;
    lo = Math.min(lo, a, b);
    hi = Math.max(hi, a, b);
  });
  return lo <= hi ? [lo, hi] : null;
}

/** Calls `visit` with the stored lowest and highest height and the index of each cell in view, row-major. */
function cellsInView(cells: HeightCells, clip: ArrayLike<number>, visit: (y0: number, y1: number, k: number) => void): void {
  const { n, x0, z0, dx, dz, ymin, ymax } = cells;
  const out = new Array<number>(6);
  for (let j = 0; j < n; j++) {
    for (let i = 0; i < n; i++) {
      const k = j * n + i;
      if (!(ymin[k] <= ymax[k])) continue;
      out.fill(0);
      for (let c = 0; c < 8; c++) {
        const x = x0 + (i + (c & 1)) * dx, y = c & 2 ? ymax[k] : ymin[k], z = z0 + (j + (c & 4 ? 1 : 0)) * dz;
        const cx = clip[0] * x + clip[4] * y + clip[8] * z + clip[12];
        const cy = clip[1] * x + clip[5] * y + clip[9] * z + clip[13];
        const cz = clip[2] * x + clip[6] * y + clip[10] * z + clip[14];
        const cw = clip[3] * x + clip[7] * y + clip[11] * z + clip[15];
        if (cx < -cw) out[0]++;
        if (cx > cw) out[1]++;
        if (cy < -cw) out[2]++;
        if (cy > cw) out[3]++;
        if (cz < -cw) out[4]++;
        if (cz > cw) out[5]++;
      }
      if (out.some((o) => o === 8)) continue;
      visit(ymin[k], ymax[k], k);
    }
  }
}

/**
 * Mean slope of each cell of a tile in view that holds a triangle's centroid (rise over run,
 * metres per metre), and its ground area (square metres).
 *
 * @param clip as `visibleCellRange`
 * @param hScale metres of height per stored y
 * @param runX metres per stored x
 * @param runZ metres per stored z (their geometric mean scales the stored slopes)
 */
export function visibleCellSlopes(cells: HeightCells, clip: ArrayLike<number>, hScale: number, runX: number, runZ: number): { slopes: number[]; weights: number[] } {
  const slopes: number[] = [];
  const weights: number[] = [];
  const run = Math.sqrt(Math.max(Math.abs(runX * runZ), 1e-300));
  cellsInView(cells, clip, (_y0, _y1, k) => {
    if (!(cells.area[k] > 0)) return;
    slopes.push((cells.rise[k] / cells.area[k]) * Math.abs(hScale) / run);
    weights.push(cells.area[k] * run * run);
  });
  return { slopes, weights };
}

/**
 * The median slope of the ground in view: the area-weighted median of the cells' slopes
 * (`visibleCellSlopes` of every drawn tile together). Density fading judges a tier's spacing from
 * it once for the whole view, as a printed sheet has one set of intervals, so that a tier shows
 * or fades over the whole map rather than coming and going with the local slope (on ground
 * steeper than the median, the anti-merge fade keeps lines from merging). 0 where nothing in view
 * has relief; -1 without cells (the shader then judges from the local smooth normal).
 */
export function viewSlope(slopes: ArrayLike<number>, weights: ArrayLike<number>): number {
  const n = slopes.length;
  if (n === 0) return -1;
  const order = Array.from({ length: n }, (_, i) => i).sort((a, b) => slopes[a] - slopes[b]);
  const cum = new Float64Array(n);
  let sum = 0;
  for (let i = 0; i < n; i++) cum[i] = sum += weights[order[i]];
  const total = cum[n - 1];
  if (!(total > 0)) return 0;
  let k = 0;
  while (k < n - 1 && cum[k] < 0.5 * total) k++;
  return slopes[order[k]];
}
