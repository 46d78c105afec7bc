// The viewer: renderer, cameras, tiles, shading, picking, readiness; the
// object behind window.isohypse (docs/viewer.md).
import { Color, Matrix4, Mesh, Scene, Vector2, Vector3, WebGLRenderer, BufferAttribute, type Object3D } from "three";
import type { Tile } from "3d-tiles-renderer/core";
import {
  cloneParams, defaultParams, defaultView, mergeParams,
  type DatasetMeta, type DeepPartial, type Params, type View,
} from "../core/params";
import { CameraRig } from "./camera";
import { MapControls } from "./controls";
import { Picker, type DrawnSurface, type PickResult } from "./pick";
import { horizontalError, type QuantisationMeta } from "../core/readoff";
import { attributeValues, localPositions, maxIncidentSlope, reframeGeoreferenced, smoothNormals, storedNormals, storedSlopes, tileRecord } from "./quantised";
import { parseBackMap, type BackMapJson } from "../core/georef";
import { TerrainTiles } from "./tiles";
import { TerrainShading } from "./material";
import { validateParams } from "../core/paramSchema";
import { REGISTRIES } from "../core/viewState";
import { boxHeightRange, heightCells, visibleCellRange, visibleCellSlopes, viewSlope, type HeightCells } from "../core/levels";
import { baseIntervalSource, initialVisibleBase, resolveBaseInterval, visibleBaseInterval, type BaseIntervalSource } from "../core/tiers";

/** asset.extras.isohypse with what the viewer reads beyond DatasetMeta. */
export interface TilesetMeta extends DatasetMeta, QuantisationMeta {
  version?: number;
  levels?: number;
  leafTriangles?: number;
  /** Georeferenced tilesets: the earth-centred frame and the map back to the projected one. */
  georef?: { backMap?: unknown; frameStep?: unknown };
}

export interface ViewerEvents {
  /** The view or parameters changed (by the user or the API). */
  change(): void;
  /** Loading progress 0..1, and whether loading is over. */
  progress(fraction: number, idle: boolean): void;
  /** The tileset cannot be shown. */
  error(message: string): void;
  /** Called after every drawn frame. */
  frame(): void;
}

export interface LoadOptions {
  /** Request headers for the tileset and its tiles. */
  headers?: Record<string, string>;
  /** One line saying what an HTTP status of the tileset means, or null for the generic line. */
  statusMessage?: (status: number) => string | null;
}

const IDLE_FRAMES = 4;
const LOADING_DRAW_MS = 250;
// scratch matrices of followVisibleRange
const viewProjection = new Matrix4();
const clipMatrix = new Matrix4();

interface Waiter {
  frames: number;
  resolve(): void;
  reject(e: Error): void;
}

export class Viewer {
  readonly renderer: WebGLRenderer;
  readonly scene = new Scene();
  readonly rig = new CameraRig();
  tiles: TerrainTiles | null = null;
  meta: TilesetMeta | null = null;
  params!: Params;
  controls: MapControls;
  shading: TerrainShading | null = null;
  private picker: Picker | null = null;
  private dirty = true;
  private waiters: Waiter[] = [];
  private failure: Error | null = null;
  private lastProgress = -1;
  private running = true;
  private lastDraw = 0;
  /** The base interval of the heights in view, with hysteresis (`visibleBaseInterval`). */
  private visibleBase: number | null = null;
  private backMap: BackMapJson | null = null;

  constructor(readonly canvas: HTMLCanvasElement, private readonly events: Partial<ViewerEvents> = {}) {
    this.renderer = new WebGLRenderer({ canvas, antialias: false, alpha: true, powerPreference: "high-performance" });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(new Color(0x000000), 0);
    this.controls = new MapControls(canvas, {
      rig: this.rig,
      surfacePoint: (x, y) => this.surfacePoint(x, y),
      changed: () => this.changed(),
      fit: () => this.fit(),
      toggleProjection: () => this.setView({ ...this.rig.view, projection: this.rig.view.projection === "map" ? "3d" : "map" }),
    });
    new ResizeObserver(() => this.resize()).observe(canvas);
    this.resize();
    requestAnimationFrame(this.frame);
  }

  /**
   * Fetch tileset.json (for a clear error and the metadata), then stream it.
   * `headers` (the dataset's key) go with the tileset and every tile;
   * `statusMessage` may say in one line what an HTTP failure means (a 404 on
   * a private dataset without a key).
   */
  async load(url: string, opts: LoadOptions = {}): Promise<TilesetMeta> {
    let json: { asset?: { extras?: { isohypse?: TilesetMeta } }; root?: unknown };
    const headers = opts.headers ?? {};
    let r: Response | null = null;
    try {
      // revalidated (ETag, cheap): a revoked key must hear 404 now, not after a year in the cache
      r = await fetch(url, { headers, cache: "no-cache" });
      if (!r.ok) throw new Error(`HTTP ${r.status} ${r.statusText}`.trim());
      json = await r.json();
    } catch (e) {
      const said = r && !r.ok ? opts.statusMessage?.(r.status) : null;
      throw this.fail(said ?? `Cannot load the tileset ${url}: ${(e as Error).message}`);
    }
    const meta = json.asset?.extras?.isohypse;
    if (!meta || !Array.isArray(meta.bounds) || !json.root) {
      throw this.fail(`Cannot show ${url}: not an Isohypse tileset (asset.extras.isohypse.bounds missing)`);
    }
    this.meta = meta;
    this.backMap = parseBackMap(meta.georef?.backMap, meta.georef?.frameStep);
    if (meta.georef && !this.backMap) throw this.fail(`Cannot show ${url}: its georef.backMap is malformed`);
    this.params = defaultParams(meta);
    this.visibleBase = initialVisibleBase(meta);
    const origin = meta.origin ?? [0, 0, 0];
    this.rig.origin = [origin[0], origin[1], origin[2] ?? 0];
    const [lo, hi] = meta.bounds;
    this.rig.extent = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1e-6);
    this.rig.zRange = [lo[2], hi[2]];
    this.rig.view = defaultView(meta);

    this.shading = new TerrainShading(meta, this.params);
    this.shading.setVisibleBase(this.visibleBase);
    const tiles = new TerrainTiles(url, headers);
    tiles.group.position.set(-this.rig.origin[0], -this.rig.origin[1], -this.rig.origin[2]);
    tiles.refinementError = (tile, distance) => this.shading?.refinementError(tile, distance, this.rig, this.renderer) ?? 0;
    tiles.addEventListener("load-model", (e: { scene: Object3D; tile: Tile }) => this.prepareTile(e.scene, e.tile));
    tiles.addEventListener("dispose-model", (e: { scene: Object3D }) => this.disposeTile(e.scene));
    tiles.addEventListener("needs-update", () => { this.dirty = true; });
    tiles.addEventListener("load-error", (e: { tile: Tile | null; error: Error; url: string | URL }) => {
      if (e.tile === null || e.tile === tiles.root) this.fail(`Cannot load the tileset ${String(e.url)}: ${e.error?.message ?? e.error}`);
      else console.error(`tile ${String(e.url)} failed: ${e.error?.message ?? e.error}`);
    });
    this.scene.add(tiles.group);
    this.tiles = tiles;
    this.picker = new Picker(tiles.group, (p) => this.rig.fromWorld(p), horizontalError(meta));
    this.applyParams();
    this.resize();
    return meta;
  }

  private fail(message: string): Error {
    const err = new Error(message);
    if (!this.failure) {
      this.failure = err;
      for (const w of this.waiters) w.reject(err);
      this.waiters = [];
      this.events.error?.(message);
    }
    return err;
  }

  // ------------------------------------------------------------------ tiles

  private prepareTile(scene: Object3D, tile: Tile): void {
    scene.traverse((o) => {
      const mesh = o as Mesh;
      if (!mesh.isMesh) return;
      const rec = tileRecord(mesh);
      if (!rec || !this.shading) return;
      const geom = mesh.geometry;
      // Stored shading data (the whole level's, equal on both sides of a tile
      // border) when the tileset has it; rebuilt from this tile alone otherwise.
      let normals = storedNormals(mesh);
      // an earth-centred tile is drawn in the projected frame like any other
      reframeGeoreferenced(mesh, this.backMap, rec);
      const pos = geom.getAttribute("position");
      // The program's attribute names (contract 5); "position" stays for raycasting.
      geom.setAttribute("a_position", pos);
      let slopes = storedSlopes(mesh, rec);
      if (!normals || !slopes) {
        const local = localPositions(mesh);
        const index = geom.index ? geom.index.array : null;
        normals ??= smoothNormals(local, index);
        slopes ??= maxIncidentSlope(local, index);
      }
      // which heights lie where in the tile, for the "visible" base interval
      mesh.userData.heightCells = heightCells(attributeValues(pos), geom.index ? geom.index.array : null);
      geom.setAttribute("a_normal", new BufferAttribute(normals, 3));
      geom.setAttribute("a_slope", new BufferAttribute(slopes, 1));
      // three.js uploads every attribute of a geometry: the encoded ones are spent.
      geom.deleteAttribute("normal");
      geom.deleteAttribute("_slope");
      const fieldIndex = this.shading.fieldIndex;
      const field = fieldIndex >= 0 ? geom.getAttribute(`_f${fieldIndex}`) : undefined;
      if (field) geom.setAttribute("a_field", field);
      const old = mesh.material;
      mesh.material = this.shading.createMaterial(rec, mesh, tile);
      (Array.isArray(old) ? old : [old]).forEach((m) => m.dispose());
      mesh.frustumCulled = false; // the tiles renderer culls by bounding volume already
    });
    this.dirty = true;
  }

  private disposeTile(scene: Object3D): void {
    scene.traverse((o) => {
      const mesh = o as Mesh;
      if (mesh.isMesh && this.shading) this.shading.release(mesh);
    });
  }

  // ------------------------------------------------------------------ frame loop

  private resize(): void {
    const w = this.canvas.clientWidth || 1;
    const h = this.canvas.clientHeight || 1;
    this.renderer.setSize(w, h, false);
    this.rig.setSize(w, h);
    if (this.tiles) {
      this.tiles.setCamera(this.rig.camera);
      this.tiles.setResolutionFromRenderer(this.rig.camera, this.renderer);
    }
    this.dirty = true;
  }

  private changed(): void {
    this.dirty = true;
    this.events.change?.();
  }

  private syncCamera(): void {
    if (!this.tiles) return;
    const cam = this.rig.camera;
    if (!this.tiles.hasCamera(cam)) {
      for (const c of [...this.tiles.cameras]) this.tiles.deleteCamera(c);
      this.tiles.setCamera(cam);
    }
    this.tiles.setResolutionFromRenderer(cam, this.renderer);
  }

  private frame = (): void => {
    if (!this.running) return;
    requestAnimationFrame(this.frame);
    const tiles = this.tiles;
    if (!tiles || this.failure) return;
    const wasDirty = this.dirty;
    this.rig.apply();
    this.syncCamera();
    tiles.update();
    const idle = tiles.idle;
    // from settled tiles only: the interval moves in the same steps as the server renderer's
    if (idle) this.followVisibleRange(tiles);
    // Draw when something changed; while tiles stream, at most every
    // LOADING_DRAW_MS, so that a slow frame (software GL) does not starve parsing.
    const now = performance.now();
    if (this.dirty && (idle || now - this.lastDraw >= LOADING_DRAW_MS)) {
      this.dirty = false;
      this.draw();
      this.lastDraw = performance.now();
    }
    const progress = tiles.loadProgress;
    if (progress !== this.lastProgress || idle) {
      this.lastProgress = progress;
      this.events.progress?.(progress, idle);
    }
    // ready: idle over several consecutive frames in which nothing changed
    for (const w of this.waiters) w.frames = idle && !wasDirty && !this.dirty ? w.frames + 1 : 0;
    const done = this.waiters.filter((w) => w.frames >= IDLE_FRAMES);
    this.waiters = this.waiters.filter((w) => w.frames < IDLE_FRAMES);
    done.forEach((w) => w.resolve());
  };

  /**
   * The `"visible"` base interval from the heights in view: of each drawn
   * tile, the cells of its height grid inside the view frustum (its bounding
   * box while its content is not prepared). Called once the tiles have
   * settled; changes only when the range leaves the hysteresis band, and
   * then redraws (tiers, refinement, legend).
   */
  private followVisibleRange(tiles: TerrainTiles): void {
    const cam = this.rig.camera;
    cam.updateMatrixWorld();
    viewProjection.multiplyMatrices(cam.projectionMatrix, cam.matrixWorldInverse);
    let lo = Infinity;
    let hi = -Infinity;
    const add = (r: [number, number] | null) => {
      if (r) { lo = Math.min(lo, r[0]); hi = Math.max(hi, r[1]); }
    };
    const slopes: number[] = [];
    const weights: number[] = [];
    for (const t of tiles.visibleTiles) {
      const scene = (t as Tile & { engineData?: { scene?: Object3D | null } }).engineData?.scene;
      let cells = 0;
      scene?.traverse((o) => {
        const mesh = o as Mesh;
        const grid = mesh.userData?.heightCells as HeightCells | undefined;
        const rec = mesh.isMesh ? tileRecord(mesh) : null;
        if (!grid || !rec) return;
        cells++;
        mesh.updateWorldMatrix(true, false);
        clipMatrix.multiplyMatrices(viewProjection, mesh.matrixWorld);
        add(visibleCellRange(grid, clipMatrix.elements, rec.hScale, rec.hOffset));
        // metres per stored x and z: the world axes are the data frame's, horizontally unscaled
        const e = mesh.matrixWorld.elements;
        const cs = visibleCellSlopes(grid, clipMatrix.elements, rec.hScale, Math.hypot(e[0], e[1], e[2]), Math.hypot(e[8], e[9], e[10]));
        for (let k = 0; k < cs.slopes.length; k++) { slopes.push(cs.slopes[k]); weights.push(cs.weights[k]); }
      });
      const box = (t.boundingVolume as { box?: number[] }).box;
      if (!cells && box) add(boxHeightRange(box));
    }
    // density fading's view slope, as the server renderer's (a redraw only when it moves)
    const slope = viewSlope(slopes, weights);
    if (this.shading && Math.abs(slope - this.shading.viewSlope) > 1e-3 * Math.max(Math.abs(slope), 1e-12)) {
      this.shading.viewSlope = slope;
      this.dirty = true;
    }
    if (!(lo <= hi)) return;
    const next = visibleBaseInterval(lo, hi, this.visibleBase);
    if (next === this.visibleBase) return;
    this.visibleBase = next;
    this.shading?.setVisibleBase(next);
    if (this.params.baseInterval === "visible") this.changed();
  }

  /** The base interval in force and where it comes from (legend, panel); null before the tileset is in. */
  baseInterval(): { value: number; source: BaseIntervalSource } | null {
    if (!this.meta) return null;
    return { value: resolveBaseInterval(this.params, this.meta, this.visibleBase), source: baseIntervalSource(this.params, this.visibleBase) };
  }

  /** The visible range's base interval, or null before the first tiles are drawn. */
  get visibleBaseInterval(): number | null {
    return this.visibleBase;
  }

  private draw(): void {
    if (!this.shading) return;
    this.shading.beginFrame(this.rig, this.renderer);
    this.renderer.render(this.scene, this.rig.camera);
    this.events.frame?.();
  }

  /** Resolves once nothing is queued, downloading or parsing for several frames. */
  ready(): Promise<void> {
    if (this.failure) return Promise.reject(this.failure);
    return new Promise((resolve, reject) => this.waiters.push({ frames: 0, resolve, reject }));
  }

  // ------------------------------------------------------------------ API

  getParams(): Params {
    return cloneParams(this.params);
  }

  /**
   * Apply a partial update. Throws `ParamError` (and changes nothing) for a
   * value outside `shaders/params.json`: what is drawn can always be linked.
   */
  setParams(partial: DeepPartial<Params>): void {
    const next = mergeParams(this.params, partial);
    validateParams(next, REGISTRIES);
    this.params = next;
    this.applyParams();
    this.changed();
  }

  /** Replace all parameters (from a decoded view state). */
  replaceParams(p: Params): void {
    this.params = cloneParams(p);
    this.applyParams();
    this.changed();
  }

  private applyParams(): void {
    if (!this.shading || !this.tiles) return;
    const oldField = this.shading.fieldIndex;
    this.shading.setParams(this.params);
    this.rig.exaggeration = this.params.exaggeration;
    this.rig.apply();
    if (this.shading.fieldIndex !== oldField) {
      // a_field points at another _Fi attribute: re-bind on every loaded tile
      this.tiles.forEachLoadedModel((scene) => scene.traverse((o) => {
        const mesh = o as Mesh;
        if (!mesh.isMesh) return;
        const f = this.shading!.fieldIndex >= 0 ? mesh.geometry.getAttribute(`_f${this.shading!.fieldIndex}`) : undefined;
        if (f) mesh.geometry.setAttribute("a_field", f);
        else mesh.geometry.deleteAttribute("a_field");
      }));
    }
    this.dirty = true;
  }

  getView(): View {
    const v = this.rig.view;
    return { projection: v.projection, target: [...v.target] as [number, number, number], distance: v.distance, heading: v.heading, tilt: v.tilt };
  }

  setView(view: Partial<View>): void {
    const v = { ...this.rig.view, ...view };
    if (view.target) v.target = [view.target[0], view.target[1], view.target[2] ?? this.rig.view.target[2]];
    this.rig.view = v;
    this.rig.apply();
    this.syncCamera();
    this.changed();
  }

  /** The default view of the dataset, keeping the projection. */
  fit(): void {
    if (this.meta) this.setView({ ...defaultView(this.meta), projection: this.rig.view.projection, tilt: this.rig.view.tilt });
  }

  /** World point on the drawn surface under a canvas pixel (CSS px), or null. */
  surfacePoint(px: number, py: number): Vector3 | null {
    if (!this.picker) return null;
    const hit = this.picker.hit(this.ndc(px, py), this.rig.camera);
    return hit ? hit.point : null;
  }

  private ndc(px: number, py: number): Vector2 {
    return new Vector2((px / this.rig.width) * 2 - 1, -(py / this.rig.height) * 2 + 1);
  }

  /** Read-off at a canvas pixel (CSS px, fractional allowed). */
  pick(px: number, py: number): PickResult | null {
    if (!this.picker) return null;
    return this.picker.pick(this.ndc(px, py), this.rig.camera, this.params.seaLevel);
  }

  /** The drawn tiles for exact measurement over box [x0, x1] × [y0, y1] (tileset frame). */
  drawnSurface(x0: number, y0: number, x1: number, y1: number): DrawnSurface | null {
    return this.picker ? this.picker.drawnSurface(x0, y0, x1, y1) : null;
  }

  /** Canvas pixel (CSS px) of a projected-frame point, or null behind the camera. */
  project(x: number, y: number, z: number): [number, number] | null {
    const p = this.rig.toWorld(x, y, z).project(this.rig.camera);
    if (p.z < -1 || p.z > 1) return null;
    return [((p.x + 1) / 2) * this.rig.width, ((1 - p.y) / 2) * this.rig.height];
  }

  /** Draw n frames back to back, each waited for; mean ms per frame and triangles. */
  measureFrames(n: number): { msPerFrame: number; triangles: number; frames: number[] } {
    const gl = this.renderer.getContext();
    const px = new Uint8Array(4);
    const times: number[] = [];
    this.rig.apply();
    this.draw();
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    for (let i = 0; i < Math.max(1, n); i++) {
      const t0 = performance.now();
      this.draw();
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); // waits for the GPU
      times.push(performance.now() - t0);
    }
    const sorted = [...times].sort((a, b) => a - b);
    return { msPerFrame: sorted[Math.floor(sorted.length / 2)], triangles: this.renderer.info.render.triangles, frames: times };
  }

  stop(): void {
    this.running = false;
    this.controls.dispose();
  }
}
