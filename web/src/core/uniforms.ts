/**
 * Params + tile record -> uniform values, per `shaders/terrain.uniforms.json`.
 * Python twin: `server/isohypse/shading/uniforms.py`. Values are plain
 * numbers or flat arrays (matrices column-major, arrays of vectors flattened).
 *
 * Frame scope: the same for every tile of a frame. Tile scope: from the tile
 * record (`extras.isohypse` of the tile's node, contract 3), computed in
 * float64 here so the shader never derives `h` from a float32 world matrix.
 */
import type { DatasetMeta, Params } from "./params";
import { horizontalExtent, THICK_FRACTION } from "./params";
import { ABSOLUTE_BREAKS, hexToRgb, LUT_SIZE, lutColors, makeMapping } from "./lut";
import { directUniforms, uniformCode } from "./paramSchema";
import {
  FIELD_HALF_FRACTION,
  LOD_FADE_END,
  LOD_FADE_START,
  resolveBaseInterval,
  resolveTiers,
  type ResolvedTier,
} from "./tiers";

/** A uniform's value: a number, or a flat array of numbers. */
export type UniformValue = number | number[];
/** Uniform name -> value. */
export type UniformValues = Record<string, UniformValue>;

/** The per-tile record of contract 3 (`extras.isohypse` of the node). */
export interface TileRecord {
  /** z_data = hScale * POSITION.y + hOffset (POSITION.y as the shader receives it). */
  hScale: number;
  hOffset: number;
  /** Vertical error of the tile, data units. */
  geometricError: number;
  /** Affines of the fields: value_i = fields[i][0] * _Fi + fields[i][1]. */
  fields?: [number, number][];
}

/** What the renderer knows about the frame. */
export interface FrameInputs {
  /** View -> clip, column-major 4x4. */
  projectionMatrix: ArrayLike<number>;
  /**
   * World -> view, column-major 4x4, with world axes parallel to the data
   * frame (x east, y north, z up; exaggeration, if any, a scale of world z).
   * Only its rotation is used here.
   */
  viewMatrix: ArrayLike<number>;
  /** Drawing-buffer size, pixels. */
  viewport: [number, number];
  /**
   * The base interval that follows the visible range (`visibleBaseInterval`
   * of the tiles in view), used when `params.baseInterval` is `"visible"`.
   */
  visibleBase?: number | null;
  /**
   * The slope density fading judges every tier from (`viewSlope` of the tiles in view);
   * null or absent: each fragment's smooth normal judges.
   */
  viewSlope?: number | null;
}

const IDENTITY4 = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];

/** Upper-left 3x3 of a column-major 4x4, column-major. */
export function rotationOf(m: ArrayLike<number>): number[] {
  return [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
}

/** Unit vector towards the light, data frame: azimuth clockwise from north, elevation above the horizon. */
export function lightVector(azimuthDeg: number, elevationDeg: number): [number, number, number] {
  const az = (azimuthDeg * Math.PI) / 180;
  const el = (elevationDeg * Math.PI) / 180;
  return [Math.sin(az) * Math.cos(el), Math.cos(az) * Math.cos(el), Math.sin(el)];
}

function mat3MulVec(m: number[], v: [number, number, number]): [number, number, number] {
  return [
    m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
    m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
    m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
  ];
}

function normalise(v: [number, number, number]): number[] {
  const l = Math.hypot(v[0], v[1], v[2]) || 1;
  return [v[0] / l, v[1] / l, v[2] / l];
}

/** Map mode: width in pixels of an index tier's lines per unit of V0. */
export const MAP_MAJOR_PX = 2.5;
/** Map mode: a tier's weight follows its half-thickness over an index tier's default, within these bounds... */
export const MAP_RATIO_RANGE: [number, number] = [0.4, 2];
/** ... to the power of this (the default 2.5 : 1 in half-thickness gives 2 : 1 in pixels). */
export const MAP_RATIO_EXPONENT = 0.75;
/** Map mode: the finest tier (its interval below every other enabled tier's) is drawn this much thinner (under 1.1 px a line flickers between pixels). */
export const MAP_FINEST_FACTOR = 0.9;

/** Default half-thickness of an index tier (tiers 1, 2): what map mode scales weights from. */
export function indexHalfThickness(params: Params, meta: DatasetMeta): number {
  if (fieldIndex(params, meta) >= 0) return FIELD_HALF_FRACTION * resolveBaseInterval(params, meta);
  return THICK_FRACTION * horizontalExtent(meta);
}

/**
 * Half-widths in pixels of each tier's lines in map mode: a printed map's
 * weights, the same at every zoom (Python twin `map_line_half_px`). A tier
 * whose half-thickness is an index tier's default (`reference`) is
 * `2.5 * v0` px wide, the others follow their half-thickness over that
 * (within 0.4..2, to the power 0.75: the default thin tiers become 1.26 px),
 * and the finest tier, where it is finer than every other enabled tier, is
 * 0.9 times thinner still (1.13 px).
 */
export function mapLineHalfPx(tiers: ResolvedTier[], reference: number, v0: number): number[] {
  const intervals = tiers.filter((t) => t.enabled).map((t) => t.interval);
  const finest = intervals.length ? Math.min(...intervals) : 0;
  const coarse = intervals.length ? Math.max(...intervals) : 0;
  const [lo, hi] = MAP_RATIO_RANGE;
  return tiers.map((t) => {
    const ratio = reference > 0 ? Math.min(hi, Math.max(lo, t.halfThickness / reference)) : 1;
    let px = MAP_MAJOR_PX * v0 * Math.pow(ratio, MAP_RATIO_EXPONENT);
    if (finest < coarse && t.interval <= finest * (1 + 1e-9)) px *= MAP_FINEST_FACTOR;
    return px / 2;
  });
}

/** Index of the selected field in `meta.fields`, or -1 for elevation (or an unknown field). */
export function fieldIndex(params: Params, meta: DatasetMeta): number {
  if (params.field === null) return -1;
  return (meta.fields ?? []).findIndex((f) => f.name === params.field);
}

/** Uniforms shared by all tiles of a frame. */
export function frameUniforms(params: Params, meta: DatasetMeta, frame: FrameInputs): UniformValues {
  const mapping = makeMapping(params, meta);
  const tiers = resolveTiers(params, meta, frame.visibleBase);
  const rot = rotationOf(frame.viewMatrix);
  const colors = lutColors(params);
  const samples = mapping.samples ?? new Array<number>(64).fill(0);
  return {
    u_projectionMatrix: Array.from(frame.projectionMatrix),
    u_dataToView: rot,
    u_exaggeration: params.exaggeration,
    u_valueSource: fieldIndex(params, meta) >= 0 ? 1 : 0,
    u_viewport: [frame.viewport[0], frame.viewport[1]],
    ...directUniforms(params),
    u_mapping: uniformCode("mapping.kind", mapping.kind),
    u_mappingPower: params.mapping.power,
    u_mappingScale: [mapping.scales[0], mapping.scales[1]],
    u_histCdf: samples,
    u_histRange: [mapping.domain.min, mapping.domain.max],
    u_tintBreaks: [...ABSOLUTE_BREAKS],
    u_lut: colors.slice(0, LUT_SIZE).flatMap(hexToRgb),
    u_lutStepped: params.lut.stepped ? 1 : 0,
    u_contours: params.contours && tiers.some((t) => t.enabled) ? 1 : 0,
    u_tierEnabled: tiers.map((t) => (t.enabled ? 1 : 0)),
    u_tierInterval: tiers.map((t) => t.interval),
    u_tierOffset: tiers.map((t) => t.offset),
    u_tierHalfWidth: tiers.map((t) => t.halfThickness),
    u_tierSpacing: tiers.map((t) => t.spacing),
    u_tierHalfWidthK: tiers.map((t) => Math.pow(t.halfThickness, params.fading.k)),
    u_tierLinePx: mapLineHalfPx(tiers, indexHalfThickness(params, meta), params.fading.v0),
    u_tierColor: tiers.flatMap((t) => t.color),
    u_fadingMode: uniformCode("fading.mode", params.fading.mode),
    u_density: [params.density.enabled ? 1 : 0, params.density.minPx, params.density.maxPx],
    u_viewSlope: frame.viewSlope ?? -1,
    u_lodFade: [LOD_FADE_START, LOD_FADE_END],
    u_lightDirection: normalise(mat3MulVec(rot, lightVector(params.light.azimuth, params.light.elevation))),
    u_shininess: [params.water.shininess, params.land.shininess],
    u_specular: [params.water.specular, params.land.specular],
  };
}

/**
 * Uniforms of one tile: `h` affine with sea level folded in (float64), the
 * field affine with the pivot folded in, the tile's vertical error, and the
 * model-view matrix if the renderer passes one (it composes it in float64).
 */
export function tileUniforms(
  params: Params,
  meta: DatasetMeta,
  tile: TileRecord,
  modelViewMatrix: ArrayLike<number> = IDENTITY4,
): UniformValues {
  const i = fieldIndex(params, meta);
  let fieldScale = 0;
  let fieldOffset = 0;
  if (i >= 0) {
    const f = meta.fields![i];
    const [a, b] = tile.fields?.[i] ?? [1, 0];
    const pivot = params.pivot ?? (f.min + f.max) / 2;
    fieldScale = a;
    fieldOffset = b - pivot;
  }
  return {
    u_modelViewMatrix: Array.from(modelViewMatrix),
    u_hScale: tile.hScale,
    u_hOffset: tile.hOffset - params.seaLevel,
    u_fieldScale: fieldScale,
    u_fieldOffset: fieldOffset,
    u_tileError: tile.geometricError,
  };
}
