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
