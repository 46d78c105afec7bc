/**
 * Contour tiers: the automatic base interval, the spec table's defaults,
 * which tiers a tile of vertical error `e` can draw, and the finest tier in
 * view (what refinement must serve). Python twin: `server/isohypse/shading/tiers.py`.
 */
import type { DatasetMeta, Params } from "./params";
import { elevationRange, horizontalExtent, THICK_FRACTION, THIN_FRACTION, TIER_TABLE } from "./params";
import { hexToRgb } from "./lut";

/**
 * Level-of-detail fading: a tier is at full weight while the tile's vertical
 * error is below `LOD_FADE_START * D` and gone above `LOD_FADE_END * D`
 * (lessons.md: a tile with 4 m error cannot place a 1 m line).
 */
export const LOD_FADE_START = 0.25;
export const LOD_FADE_END = 0.5;

/** Default half-thickness of a field's tiers, as a fraction of the tier interval. */
export const FIELD_HALF_FRACTION = 0.02;

/** A tier with every derived value filled in, as the shader receives it. */
export interface ResolvedTier {
  enabled: boolean;
  interval: number;
  offset: number;
  color: [number, number, number];
  halfThickness: number;
  /**
   * Smallest distance in value between this tier's lines and the lines of
   * any enabled tier of the same interval (the tier itself included): the
   * spacing that density fading judges. Tiers 3 and 4 of the defaults
   * interleave, so each has lines every B/20, not B/10.
   */
  spacing: number;
}

/** `10^e` computed the same way in both languages (exact for integer e). */
function pow10(e: number): number {
  return e >= 0 ? Math.pow(10, e) : 1 / Math.pow(10, -e);
}

/**
 * Automatic base interval `B = 10^floor(log10(max - min))` (shading.md 3):
 * 1 for the icosahedron (range 3.236), 10 for Barataria Pass (-22.4..8.2).
 * An empty or invalid range gives 1.
 */
export function autoBaseInterval(min: number, max: number): number {
  const range = max - min;
  if (!(range > 0) || !Number.isFinite(range)) return 1;
  let e = Math.floor(Math.log10(range));
  // log10 may be off by one ulp around exact powers of ten.
  if (pow10(e + 1) <= range) e += 1;
  else if (pow10(e) > range) e -= 1;
  return pow10(e);
}

/**
 * How far the visible range may leave the decade `[B, 10 B)` of the base
 * interval in use before `"visible"` switches to the next one: a pan that
 * moves the range across a power of ten and back does not flicker.
 */
export const VISIBLE_HYSTERESIS = 1.5;

/**
 * The `"visible"` base interval: `autoBaseInterval` of the visible range
 * `[lo, hi]` (heights of the tiles in view), except that the interval in use,
 * `previous`, is kept while the range stays within
 * `[previous / VISIBLE_HYSTERESIS, 10 previous VISIBLE_HYSTERESIS)`.
 */
export function visibleBaseInterval(lo: number, hi: number, previous: number | null): number {
  const next = autoBaseInterval(lo, hi);
  if (previous === null || !(previous > 0) || next === previous) return next;
  const range = hi - lo;
  if (range >= previous / VISIBLE_HYSTERESIS && range < 10 * previous * VISIBLE_HYSTERESIS) return previous;
  return next;
}

/** Where the base interval in use comes from (what the legend says). */
export type BaseIntervalSource = "manual" | "dataset" | "visible";

/**
 * Which base interval is in force: the manual number; `"visible"` with the
 * interval of the heights in view (`visibleBase`, from the renderer); else
 * the paper's, from the selected field's (or elevation's) whole range. A
 * `"visible"` without a visible interval, or on a field (the renderers
 * follow heights, not field values), is the paper's.
 */
export function baseIntervalSource(params: Params, visibleBase?: number | null): BaseIntervalSource {
  const b = params.baseInterval;
  if (typeof b === "number" && b > 0) return "manual";
  if (b === "visible" && params.field === null && typeof visibleBase === "number" && visibleBase > 0) return "visible";
  return "dataset";
}

/**
 * Where the `"visible"` interval starts, before any tile is drawn, and what
 * its hysteresis is first measured against: the paper's interval of the
 * elevation range. The viewer and the server renderer both start here and
 * update it only from settled tiles (`visibleBaseInterval`), so a page
 * opened on a link and its thumbnail settle on the same interval.
 */
export function initialVisibleBase(meta: DatasetMeta): number {
  const [lo, hi] = elevationRange(meta);
  return autoBaseInterval(lo, hi);
}

/** The base interval in use (see `baseIntervalSource`). */
export function resolveBaseInterval(params: Params, meta: DatasetMeta, visibleBase?: number | null): number {
  const source = baseIntervalSource(params, visibleBase);
  if (source === "manual") return params.baseInterval as number;
  if (source === "visible") return visibleBase as number;
  return datasetBaseInterval(params, meta);
}

/** The paper's base interval: from the selected field's (or elevation's) whole range. */
export function datasetBaseInterval(params: Params, meta: DatasetMeta): number {
  const field = params.field === null ? undefined : meta.fields?.find((f) => f.name === params.field);
  if (field) return autoBaseInterval(field.min, field.max);
  const [lo, hi] = elevationRange(meta);
  return autoBaseInterval(lo, hi);
}

/**
 * The five tiers with derived values filled in: intervals and offsets from
 * the spec table times `B`, half-thickness from the horizontal extent
 * (elevation) or the interval (a field). `visibleBase`: see `resolveBaseInterval`.
 */
export function resolveTiers(params: Params, meta: DatasetMeta, visibleBase?: number | null): ResolvedTier[] {
  const B = resolveBaseInterval(params, meta, visibleBase);
  const extent = horizontalExtent(meta);
  const isField = params.field !== null && !!meta.fields?.some((f) => f.name === params.field);
  const resolved = params.tiers.map((tier, i) => {
    const row = TIER_TABLE[i];
    const interval = tier.interval ?? row.interval * B;
    const half =
      tier.halfThickness ??
      (isField ? FIELD_HALF_FRACTION * interval : (row.thick ? THICK_FRACTION : THIN_FRACTION) * extent);
    return {
      enabled: tier.enabled && params.contours,
      interval,
      offset: tier.offset ?? row.offset * B,
      color: hexToRgb(tier.color),
      halfThickness: half,
      spacing: interval,
    };
  });
  resolved.forEach((t) => (t.spacing = lineSpacing(resolved, t)));
  return resolved;
}

/**
 * `ResolvedTier.spacing` of tier `t` among `tiers`: the distance from its lines to those of the
 * enabled tiers of equal interval listed before it (only tiers of equal interval interleave). A
 * tier listed first keeps its own interval: where tiers 1 and 2 crowd, tier 2 fades first and
 * tier 1, drawn over it, keeps the index lines (as a map drops intermediate lines first).
 */
export function lineSpacing(tiers: Omit<ResolvedTier, "spacing">[], t: Omit<ResolvedTier, "spacing">): number {
  const D = t.interval;
  let spacing = D;
  for (const u of tiers.slice(0, tiers.indexOf(t))) {
    if (!u.enabled || !t.enabled || Math.abs(u.interval - D) > 1e-9 * D) continue;
    let delta = (((u.offset - t.offset) % D) + D) % D;
    delta = Math.min(delta, D - delta);
    if (delta > 1e-9 * D) spacing = Math.min(spacing, delta);
  }
  return spacing;
}

/** Hermite smoothstep, as GLSL defines it. */
export function smoothstep(e0: number, e1: number, x: number): number {
  const t = Math.min(1, Math.max(0, (x - e0) / (e1 - e0)));
  return t * t * (3 - 2 * t);
}

/** Weight 0..1 of a tier of interval `D` on a tile of vertical error `e` (the shader's LOD fade). */
export function lodFade(e: number, D: number): number {
  return 1 - smoothstep(LOD_FADE_START * D, LOD_FADE_END * D, e);
}

/** Indices of the enabled tiers that a tile of vertical error `e` draws at full weight. */
export function drawableTiers(tiers: ResolvedTier[], e: number): number[] {
  return tiers.flatMap((t, i) => (t.enabled && e <= LOD_FADE_START * t.interval ? [i] : []));
}

/** Indices of the enabled tiers that a tile of error `e` draws at all (weight > 0). */
export function visibleTiers(tiers: ResolvedTier[], e: number): number[] {
  return tiers.flatMap((t, i) => (t.enabled && lodFade(e, t.interval) > 0 ? [i] : []));
}

/**
 * The finest interval among enabled tiers whose lines are not density-faded
 * away: on a slope `slope` (rise over run) seen at `pxPerMetre` pixels per
 * metre, lines `spacing` apart in value lie `spacing / slope * pxPerMetre`
 * pixels apart, and a tier shows while that is above `minPx`. `null` if
 * none shows.
 *
 * @param density `params.density`; when disabled every enabled tier counts
 */
export function finestIntervalInView(
  tiers: ResolvedTier[],
  pxPerMetre: number,
  slope: number,
  density: Params["density"],
): number | null {
  let best: number | null = null;
  for (const t of tiers) {
    if (!t.enabled) continue;
    const spacing = (t.spacing / Math.max(slope, 1e-6)) * pxPerMetre;
    if (density.enabled && spacing <= density.minPx) continue;
    if (best === null || t.interval < best) best = t.interval;
  }
  return best;
}
