// 3d-tiles-renderer set-up: meshopt + quantisation, refinement on vertical
// error, tile preparation for the terrain program, and the "ready" rule.
import { TilesRenderer } from "3d-tiles-renderer";
import { GLTFExtensionsPlugin } from "3d-tiles-renderer/plugins";
import { MeshoptDecoder } from "three/examples/jsm/libs/meshopt_decoder.module.js";
import type { Tile } from "3d-tiles-renderer/core";
import { MAX_SCREEN_ERROR_PX } from "../core/levels";

interface ViewErrorTarget {
  inView: boolean;
  error: number;
  distanceFromCamera: number;
}

export interface TileStats {
  queued: number;
  downloading: number;
  parsing: number;
  loaded: number;
  failed: number;
  visible: number;
}

/**
 * The refinement error of a tile in pixels (core/levels refinementError): the
 * larger of screen-space error and vertical error against the finest tier in
 * view, compared with errorTarget. `distance` is the camera distance to the
 * tile's bounds (tileset metres), as the base renderer measured it.
 */
export type RefinementError = (tile: Tile, distance: number) => number;

/**
 * TilesRenderer that refines a tile also when its vertical error is too large
 * for the finest contour tier in view (a line on a coarse tile is crisp and
 * wrong), not only on screen-space error.
 */
export class TerrainTiles extends TilesRenderer {
  refinementError: RefinementError | null = null;

  /** @param headers sent with every tile request (the dataset's key; fetchOptions reaches tileset and content fetches) */
  constructor(url: string, headers: Record<string, string> = {}) {
    super(url);
    this.fetchOptions = { ...this.fetchOptions, headers };
    this.registerPlugin(new GLTFExtensionsPlugin({ meshoptDecoder: MeshoptDecoder }));
    // Terrain tiles are small; keep the whole working set rather than reloading.
    this.lruCache.minSize = 2000;
    this.lruCache.maxSize = 4000;
    this.errorTarget = MAX_SCREEN_ERROR_PX;
  }

  calculateTileViewError(tile: Tile, target: ViewErrorTarget): void {
    (TilesRenderer.prototype as unknown as {
      calculateTileViewError(t: Tile, tg: ViewErrorTarget): void;
    }).calculateTileViewError.call(this, tile, target);
    if (!target.inView || !this.refinementError) return;
    target.error = Math.max(target.error, this.refinementError(tile, target.distanceFromCamera));
  }

  /**
   * Isohypse draws in the projected frame: a georeferenced tile's box and
   * transform there are in its `extras.isohypse` (the standard ones are
   * earth-centred), and its vertical deviation, which refinement weighs
   * against the contour tiers, is `extras.isohypse.verticalError`
   * (`geometricError` also covers the tiles below it). docs/contracts.md §3.
   */
  preprocessNode(tile: Tile, tilesetDir: string, parentTile: Tile | null = null): void {
    const t = tile as Tile & { extras?: { isohypse?: Record<string, unknown> }; transform?: number[] };
    const ext = t.extras?.isohypse;
    if (ext) {
      const box = ext.box, transform = ext.transform, err = ext.verticalError;
      if (Array.isArray(box) && box.length === 12) t.boundingVolume = { box: box as number[] };
      if (Array.isArray(transform) && transform.length === 16) t.transform = transform as number[];
      if (typeof err === "number" && Number.isFinite(err) && err >= 0) t.geometricError = err;
    }
    (TilesRenderer.prototype as unknown as {
      preprocessNode(t: Tile, d: string, p: Tile | null): void;
    }).preprocessNode.call(this, tile, tilesetDir, parentTile);
  }

  get tileStats(): TileStats {
    return (this as unknown as { stats: TileStats }).stats;
  }

  /** Nothing queued, downloading or parsing, progress 1, root tileset in. */
  get idle(): boolean {
    const s = this.tileStats;
    return (
      this.root !== null &&
      s.queued === 0 &&
      s.downloading === 0 &&
      s.parsing === 0 &&
      this.loadProgress === 1 &&
      !this.processNodeQueue.running &&
      !this.parseQueue.running &&
      !this.downloadQueue.running
    );
  }
}
