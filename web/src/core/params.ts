/**
 * Shading parameters and the camera view: the typed state that the panel
 * edits, the URL hash encodes (see `docs/view-state.md`) and the uniforms are
 * built from. Pure data and pure functions; no three.js.
 *
 * Defaults, ranges and codes live in `shaders/params.json` (read through
 * `paramSchema.ts`); the defaults that depend on the dataset are computed
 * here from its metadata (`asset.extras.isohypse` of the tileset, contract
 * 3), so that any dataset, from a 2 m-relief wetland to a 4,000 m-relief
 * ocean basin, opens with visible, readable lines.
 *
 * The Python twin is `server/isohypse/shading/params.py`; both must produce
 * the same defaults for the same metadata (tested on `tests/vectors/`).
 */

import { type Derivations, schemaDefaults } from "./paramSchema";

/** How a value is mapped to the LUT index `t` in [0, 1]. */
export type MappingKind = "linear" | "atan" | "histogram" | "absolute";

/** How the on-screen size of a line is measured for visibility fading. */
export type FadingMode = "paper" | "screen" | "map";

/** Camera projection: orthographic top-down map, or perspective orbit. */
export type Projection = "map" | "3d";

/** A histogram of values: `counts[i]` values lie in `[edges[i], edges[i+1])`. */
export interface Histogram {
  edges: number[];
  counts: number[];
}

/** One scalar field of the tileset (`asset.extras.isohypse.fields[i]`). */
export interface FieldMeta {
  name: string;
  min: number;
  max: number;
  histogram?: Histogram | null;
}

/**
 * The part of `asset.extras.isohypse` that shading needs (contract 3).
 * Everything is optional except the bounds, so that a hand-made tileset
 * still opens.
 */
export interface DatasetMeta {
  name?: string;
  units?: string;
  origin?: [number, number, number];
  /** `[[xmin, ymin, zmin], [xmax, ymax, zmax]]`, projected frame, metres. */
  bounds: [[number, number, number], [number, number, number]];
  elevation?: { min: number; max: number };
  seaLevel?: number | null;
  baseInterval?: number | null;
  histogram?: Histogram | null;
  fields?: FieldMeta[];
}

/** One contour tier. `null` means "derived" (from the base interval or the extent). */
export interface Tier {
  enabled: boolean;
  /** Interval `D` in data units; `null`: from the base interval per the spec table. */
  interval: number | null;
  /** Offset `o` in data units; `null`: from the base interval per the spec table. */
  offset: number | null;
  /** `#rrggbb`, lower case. */
  color: string;
  /**
   * Half-thickness `d` in data units (with gradient exponent 0.5 it acts as a
   * ground half-width in metres); `null`: from the horizontal extent.
   */
  halfThickness: number | null;
}

/** Every shading parameter. Nested groups mirror the panel and the view-state keys. */
export interface Params {
  /** Elevation of the sea surface, data units; `h = z - seaLevel`. */
  seaLevel: number;
  /** Vertical exaggeration of the drawn geometry; never changes `h`. */
  exaggeration: number;
  /** Name of the scalar field tinted and contoured; `null` = elevation. */
  field: string | null;
  /** For a field: the value at the LUT's sea/land split; `null` = the field's mid-range. */
  pivot: number | null;
  mapping: {
    kind: MappingKind;
    /** Exponent `p` of `t = 0.5 + 0.5 sign(a) |a|^p` (all three mappings). */
    power: number;
    /** atan only: `H` per side is `scale` times that side's extreme value. */
    scale: number;
  };
  lut: {
    /** A key of `LUT_PRESETS` in `lut.ts`. */
    preset: string;
    /** Stepped bands (classic map) or interpolated. */
    stepped: boolean;
    /** 20 `#rrggbb` entries overriding the preset (LUT editor), or `null`. */
    colors: string[] | null;
  };
  /**
   * Base interval `B`; `null` = automatic `10^floor(log10(range))` of the
   * dataset's range; `"visible"` = automatic from the visible range.
   */
  baseInterval: number | null | "visible";
  /** Master switch of the contour lines (the cheap path when off). */
  contours: boolean;
  /** Tiers 1..5 (index 0..4); composed 5 -> 1 so coarse tiers draw on top. */
  tiers: [Tier, Tier, Tier, Tier, Tier];
  /** Smoothing distance `s` as a fraction of the effective half-thickness. */
  smoothing: number;
  /** Gradient compensation exponent `g` (0 = off, 0.5 = geometric). */
  gradientExponent: number;
  fading: {
    mode: FadingMode;
    /**
     * `V0`: on-screen half-width of a line's band, in pixels, at which `V = 1`.
     * The paper measures in normalised device coordinates; pixels keep the
     * line weight of a 256 px thumbnail and a full-screen view alike.
     */
    v0: number;
    /** Exponent `k` of `d_eff = d_g / V^k`, `W_eff = W min(1, V^k)`. */
    k: number;
  };
  density: {
    /** Fade a tier out where its lines crowd closer than `maxPx` .. `minPx`. */
    enabled: boolean;
    minPx: number;
    maxPx: number;
  };
  water: { shininess: number; specular: number };
  land: { shininess: number; specular: number };
  light: {
    /** Direction the light comes from, degrees clockwise from north. */
    azimuth: number;
    /** Degrees above the horizon. */
    elevation: number;
    /** Ambient share of the lighting, 0..1. */
    ambient: number;
  };
  /** Surface opacity 0..1; at 0 only the (opaque) contour lines are drawn. */
  opacity: number;
}

/** The camera, in the tileset's projected frame (metres, z up, unexaggerated). */
export interface View {
  projection: Projection;
  /** Point looked at, absolute projected coordinates (x, y, z). */
  target: [number, number, number];
  /**
   * Distance from camera to target in metres. In map projection the visible
   * height is `2 * distance * tan(FOV_DEG / 2)`, so switching projections
   * keeps the scale at the target.
   */
  distance: number;
  /** Degrees clockwise from north of the viewing direction. */
  heading: number;
  /** Degrees from straight down (0) towards the horizon (90); map forces 0. */
  tilt: number;
}

/** Vertical field of view of the 3D view, degrees (fixed, not in the view state). */
export const FOV_DEG = 45;

/** Tier colours of the spec table. */
export const TIER_COLORS = {
  red: "#e01010",
  black: "#141414",
  gray: "#808080",
} as const;

/** Default tier layout of `shading.md` section 3, as multiples of the base interval. */
export const TIER_TABLE: ReadonlyArray<{
  interval: number;
  offset: number;
  color: string;
  thick: boolean;
}> = [
  { interval: 1, offset: 0, color: TIER_COLORS.red, thick: true },
  { interval: 1, offset: 0.5, color: TIER_COLORS.black, thick: true },
  { interval: 0.1, offset: 0, color: TIER_COLORS.red, thick: false },
  { interval: 0.1, offset: 0.05, color: TIER_COLORS.black, thick: false },
  { interval: 0.01, offset: 0, color: TIER_COLORS.gray, thick: false },
];

/**
 * Default half-thicknesses as fractions of the horizontal extent. Chosen with
 * the default fading (`v0` 1 px, `k` 0.6) so that at the default view in an
 * 800 px high viewport (extent plus 10 % filling it) thick lines are about
 * 2.5 px wide at full weight and thin ones 1.8 px at 0.8 weight.
 */
export const THICK_FRACTION = 0.0025;
export const THIN_FRACTION = 0.001;

/** Horizontal extent of the dataset (the larger side of its bounds), metres. */
export function horizontalExtent(meta: DatasetMeta): number {
  const [lo, hi] = meta.bounds;
  const e = Math.max(hi[0] - lo[0], hi[1] - lo[1]);
  return e > 0 ? e : 1;
}

/** Elevation range `[min, max]` from `elevation`, falling back to the bounds. */
export function elevationRange(meta: DatasetMeta): [number, number] {
  if (meta.elevation) return [meta.elevation.min, meta.elevation.max];
  return [meta.bounds[0][2], meta.bounds[1][2]];
}

/** Round to 1, 2 or 5 times a power of ten (the nearest below or equal). */
export function niceFloor(x: number): number {
  if (!(x > 0) || !Number.isFinite(x)) return 1;
  const p = Math.pow(10, Math.floor(Math.log10(x)));
  const m = x / p;
  // A small tolerance so that 5 stays 5 despite floating-point division.
  const f = m >= 5 - 1e-9 ? 5 : m >= 2 - 1e-9 ? 2 : 1;
  return f * p;
}

/**
 * A vertical exaggeration that makes relief readable in 3D: relief about a
 * twentieth of the extent, 1-2-5 rounded, between 1 and 100. A wetland of
 * 2 m over 50 km gets 100, a mountain range 1 or 2.
 */
export function defaultExaggeration(meta: DatasetMeta): number {
  const [zmin, zmax] = elevationRange(meta);
  const relief = zmax - zmin;
  if (!(relief > 0)) return 1;
  const e = niceFloor((0.05 * horizontalExtent(meta)) / relief);
  return Math.min(100, Math.max(1, e));
}

/** Whether the dataset's heights are metres (the readers convert to metres; a hand-made tileset may say otherwise). */
export function inMetres(meta: DatasetMeta): boolean {
  return meta.units === undefined || ["m", "metre", "metres", "meter", "meters"].includes(meta.units.toLowerCase());
}

/**
 * The default tint mapping: absolute heights (a colour means the same
 * height in every dataset, `ABSOLUTE_BREAKS` in lut.ts) for heights in
 * metres. Otherwise as before: linear for a surface that crosses sea level,
 * histogram-equalised for one wholly on one side (when the tileset carries a
 * histogram).
 */
export function defaultMappingKind(meta: DatasetMeta): MappingKind {
  if (inMetres(meta)) return "absolute";
  const [lo, hi] = elevationRange(meta);
  const sea = meta.seaLevel ?? 0;
  const oneSided = lo >= sea || hi <= sea;
  return oneSided && meta.histogram && meta.histogram.counts.length > 0 ? "histogram" : "linear";
}

/**
 * The defaults the schema derives from the dataset (`{"derive": name}` in
 * `shaders/params.json`); the Python twin has the same names.
 */
export const DERIVATIONS: Derivations<DatasetMeta> = {
  seaLevel: (meta) => meta.seaLevel ?? 0,
  exaggeration: defaultExaggeration,
  mappingKind: defaultMappingKind,
  tierColor: (_meta, tier) => TIER_TABLE[tier ?? 0].color,
  target: (meta) => {
    const [lo, hi] = meta.bounds;
    return [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  },
  // The whole surface with a 10 % margin in a square viewport.
  distance: (meta) => {
    const [lo, hi] = meta.bounds;
    const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1e-9);
    return (1.1 * size) / (2 * Math.tan((FOV_DEG * Math.PI) / 360));
  },
};

/** Default parameters for a dataset. */
export function defaultParams(meta: DatasetMeta): Params {
  return schemaDefaults("params", meta, DERIVATIONS) as unknown as Params;
}

/**
 * The default view: map projection, north up, the whole surface in view
 * with a 10 % margin (for a square viewport; wider ones show more).
 */
export function defaultView(meta: DatasetMeta): View {
  return schemaDefaults("view", meta, DERIVATIONS) as unknown as View;
}

/** A deep copy (Params is plain JSON data). */
export function cloneParams(p: Params): Params {
  return JSON.parse(JSON.stringify(p)) as Params;
}

/** Recursively partial, for `setParams(partial)`. */
export type DeepPartial<T> = {
  [K in keyof T]?: T[K] extends (infer U)[] ? U[] : T[K] extends object ? DeepPartial<T[K]> : T[K];
};

/**
 * Merge a partial update into parameters (returns a new object). Arrays
 * (tiers, LUT colours) are replaced whole, except `tiers`, which may be given
 * as a sparse array of partial tiers (`[undefined, {enabled: false}]`).
 */
export function mergeParams(base: Params, patch: DeepPartial<Params>): Params {
  const out = cloneParams(base) as unknown as Record<string, unknown>;
  for (const [key, value] of Object.entries(patch)) {
    if (value === undefined) continue;
    if (key === "tiers" && Array.isArray(value)) {
      const tiers = out.tiers as Tier[];
      value.forEach((t, i) => {
        if (t && i < 5) tiers[i] = { ...tiers[i], ...(t as Partial<Tier>) };
      });
    } else if (value !== null && typeof value === "object" && !Array.isArray(value)) {
      out[key] = { ...(out[key] as object), ...(value as object) };
    } else {
      out[key] = value;
    }
  }
  return out as unknown as Params;
}
