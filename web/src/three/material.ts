// The terrain program as a three.js RawShaderMaterial per tile: shader text
// from shaders/ through core's include resolver, uniform slots from the
// uniform map, values from core/uniforms (frame scope shared by all tiles,
// tile scope per tile; u_modelViewMatrix composed here in float64).
import {
  DoubleSide, FrontSide, GLSL3, Matrix3, Matrix4, NormalBlending, RawShaderMaterial, Vector2, Vector3,
  type Camera, type IUniform, type Mesh, type WebGLRenderer,
} from "three";
import type { Tile } from "3d-tiles-renderer/core";
import { resolveIncludes, withVersion } from "../core/shaderInclude";
import type { DatasetMeta, Params } from "../core/params";
import uniformMap from "../../../shaders/terrain.uniforms.json";
import { frameUniforms, tileUniforms, type UniformValues } from "../core/uniforms";
import { refinementError, slopeFromBox, type LodCamera } from "../core/levels";
import { resolveTiers, type ResolvedTier } from "../core/tiers";
import { FOV_DEG } from "../core/params";
import type { CameraRig } from "./camera";
import type { TileRecord } from "./quantised";

const sources = import.meta.glob("../../../shaders/**/*.glsl", { query: "?raw", import: "default", eager: true }) as Record<string, string>;

function source(rel: string): string | undefined {
  return sources[`../../../shaders/${rel}`];
}

/** Vertex and fragment text, includes resolved, without the #version line (three adds it for GLSL3). */
export function programSources(): { vertex: string; fragment: string } {
  const load = (name: string) => source(`chunks/${name}.glsl`);
  const vert = source("terrain.vert.glsl");
  const frag = source("terrain.frag.glsl");
  if (!vert || !frag) throw new Error("shaders/terrain.{vert,frag}.glsl missing from the build");
  return {
    vertex: withVersion(resolveIncludes(vert, load, "terrain.vert.glsl"), ""),
    fragment: withVersion(resolveIncludes(frag, load, "terrain.frag.glsl"), ""),
  };
}

interface UniformSpec { type: string; count?: number; scope: "frame" | "tile" }
const SPECS = (uniformMap as { uniforms: Record<string, UniformSpec> }).uniforms;

function slot(spec: UniformSpec): unknown {
  const n = spec.count ?? 0;
  const one = (): unknown => {
    switch (spec.type) {
      case "float": case "int": return 0;
      case "vec2": return new Vector2();
      case "vec3": return new Vector3();
      case "mat3": return new Matrix3();
      case "mat4": return new Matrix4();
      default: throw new Error(`uniform type ${spec.type} not handled`);
    }
  };
  if (!n) return one();
  if (spec.type === "float" || spec.type === "int") return new Float32Array(n);
  return Array.from({ length: n }, one);
}

/** Write a plain value (number, number[] or number[][]) into a uniform slot. */
function assign(u: IUniform, v: unknown): void {
  const cur = u.value as unknown;
  if (typeof cur === "number") { u.value = Number(v); return; }
  if (cur instanceof Float32Array) { (cur as Float32Array).set(v as ArrayLike<number>); return; }
  if (Array.isArray(cur)) {
    const list = v as ArrayLike<number>[] | ArrayLike<number>;
    const items = cur as (Vector2 | Vector3)[];
    const k = items[0] instanceof Vector3 ? 3 : 2;
    items.forEach((item, i) => {
      const src = Array.isArray((list as ArrayLike<number>[])[0]) || ArrayBuffer.isView((list as ArrayLike<number>[])[0])
        ? (list as ArrayLike<number>[])[i]
        : Array.prototype.slice.call(list as ArrayLike<number>, i * k, i * k + k);
      item.fromArray(src as number[]);
    });
    return;
  }
  const m = cur as Matrix3 | Matrix4 | Vector2 | Vector3;
  if (v instanceof Matrix4 || v instanceof Matrix3) { (m as Matrix4).copy(v as Matrix4); return; }
  m.fromArray(v as number[]);
}

const tmp = new Matrix4();
const tmpSize = new Vector2();
const tmpView = new Matrix4();

export class TerrainShading {
  /** Frame-scope uniform objects, shared by every tile material. */
  private readonly frame: Record<string, IUniform> = {};
  private readonly materials = new Map<Mesh, RawShaderMaterial>();
  private readonly program = programSources();
  private params: Params;
  /** Index of the selected field's `_Fi` attribute, or -1 for elevation. */
  fieldIndex = -1;

  constructor(private readonly meta: DatasetMeta, params: Params) {
    for (const [name, spec] of Object.entries(SPECS)) if (spec.scope === "frame") this.frame[name] = { value: slot(spec) };
    this.params = params;
    this.setParams(params);
  }

  private tiers: ResolvedTier[] = [];
  /** The base interval of the visible range (`"visible"` base interval), from the viewer. */
  private visibleBase: number | null = null;

  /** The view's slope that density fading judges from (`viewSlope`, from the viewer); -1: none yet. */
  viewSlope = -1;

  /** Set the visible range's base interval (used while `params.baseInterval` is `"visible"`). */
  setVisibleBase(b: number | null): void {
    this.visibleBase = b;
    this.tiers = resolveTiers(this.params, this.meta, b);
  }

  setParams(params: Params): void {
    this.params = params;
    this.tiers = resolveTiers(params, this.meta, this.visibleBase);
    const fields = this.meta.fields ?? [];
    this.fieldIndex = params.field === null ? -1 : fields.findIndex((f) => f.name === params.field);
    const transparent = params.opacity < 1;
    for (const [mesh, m] of this.materials) {
      m.transparent = transparent;
      m.depthWrite = true;
      m.needsUpdate = m.needsUpdate || false;
      this.updateTile(mesh, m);
    }
  }

  createMaterial(rec: TileRecord, mesh: Mesh, tile: Tile): RawShaderMaterial {
    const uniforms: Record<string, IUniform> = { ...this.frame };
    for (const [name, spec] of Object.entries(SPECS)) if (spec.scope === "tile") uniforms[name] = { value: slot(spec) };
    const m = new RawShaderMaterial({
      name: "isohypse-terrain",
      glslVersion: GLSL3,
      vertexShader: this.program.vertex,
      fragmentShader: this.program.fragment,
      uniforms,
      transparent: this.params.opacity < 1,
      blending: NormalBlending,
      side: FrontSide,
    });
    // A closed surface (icosahedron) or an overhang shows its back: draw both sides.
    m.side = DoubleSide;
    m.userData.record = rec;
    m.userData.tile = tile;
    this.materials.set(mesh, m);
    this.updateTile(mesh, m);
    mesh.onBeforeRender = (_r, _s, camera: Camera) => {
      // float64 composition on the CPU; three's own modelViewMatrix is not used
      tmp.multiplyMatrices(camera.matrixWorldInverse, mesh.matrixWorld);
      (m.uniforms.u_modelViewMatrix.value as Matrix4).copy(tmp);
    };
    return m;
  }

  release(mesh: Mesh): void {
    const m = this.materials.get(mesh);
    if (m) m.dispose();
    this.materials.delete(mesh);
  }

  private updateTile(mesh: Mesh, m: RawShaderMaterial): void {
    const rec = m.userData.record as TileRecord;
    const values = tileUniforms(this.params, this.meta, rec) as UniformValues;
    for (const [name, v] of Object.entries(values)) if (m.uniforms[name] && name !== "u_modelViewMatrix") assign(m.uniforms[name], v);
    void mesh;
  }

  /** Frame uniforms from the camera and the drawing buffer. */
  beginFrame(rig: CameraRig, renderer: WebGLRenderer): void {
    const cam = rig.camera;
    cam.updateMatrixWorld();
    const size = renderer.getDrawingBufferSize(new Vector2());
    const values = frameUniforms(this.params, this.meta, {
      projectionMatrix: cam.projectionMatrix.elements,
      viewMatrix: rig.rigidViewMatrix(tmpView).elements,
      viewport: [size.x, size.y],
      visibleBase: this.visibleBase,
      viewSlope: this.viewSlope,
    }) as UniformValues;
    for (const [name, v] of Object.entries(values)) if (this.frame[name]) assign(this.frame[name], v);
  }

  /** Pixel error of a tile for refinement (core/levels), compared with MAX_SCREEN_ERROR_PX. */
  refinementError(tile: Tile, distance: number, rig: CameraRig, renderer: WebGLRenderer): number {
    const height = renderer.getDrawingBufferSize(tmpSize).y;
    const camera: LodCamera = {
      projection: rig.view.projection,
      viewportHeight: height,
      orthoHeight: rig.mpp * rig.height,
      fovDeg: FOV_DEG,
      exaggeration: this.params.exaggeration,
    };
    // The build's median slope of the tile (tileset.json, so the server
    // renderer refines alike), else the bounding box's.
    let slope = tileSlope(tile);
    if (slope === undefined) {
      const box = (tile.boundingVolume as { box?: number[] }).box;
      slope = box
        ? slopeFromBox(2 * Math.hypot(box[3], box[4], box[5]), 2 * Math.hypot(box[6], box[7], box[8]), 2 * Math.hypot(box[9], box[10], box[11]))
        : 1;
    }
    return refinementError(camera, { geometricError: tile.geometricError, distance, slope }, this.tiers, this.params);
  }
}

/** `extras.isohypse.slope` of a tile (docs/contracts.md §3), or undefined. */
function tileSlope(tile: Tile): number | undefined {
  const s = (tile as Tile & { extras?: { isohypse?: { slope?: unknown } } }).extras?.isohypse?.slope;
  return typeof s === "number" && Number.isFinite(s) && s > 0 ? s : undefined;
}
