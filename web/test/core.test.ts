// Facts the renderer-independent core must satisfy by specification
// (shading.md, lessons.md), whatever the implementation; the vectors test
// checks agreement with the Python twin on top.
import { describe, expect, it } from "vitest";
import uniformMap from "../../shaders/terrain.uniforms.json";
import {
  defaultExaggeration,
  defaultParams,
  defaultView,
  FOV_DEG,
  mergeParams,
  niceFloor,
  type DatasetMeta,
} from "../src/core/params";
import { ABSOLUTE_BREAKS, bandEdges, hexToRgb, LUT_PRESETS, makeMapping, tickCandidates, tToValue, valueToT } from "../src/core/lut";
import { autoBaseInterval, baseIntervalSource, drawableTiers, finestIntervalInView, initialVisibleBase, lodFade, resolveBaseInterval, resolveTiers, visibleBaseInterval } from "../src/core/tiers";
import { needsRefinement, pixelsPerMetre, refinementError, screenSpaceError, slopeFromBox, type LodCamera } from "../src/core/levels";
import { frameUniforms, lightVector, tileUniforms } from "../src/core/uniforms";

const barataria: DatasetMeta = {
  bounds: [
    [760000, 3240000, -22.4],
    [800000, 3280000, 8.2],
  ],
  elevation: { min: -22.4, max: 8.2 },
  seaLevel: 0,
  histogram: { edges: [-22.4, -15, -8, -4, -2, 0, 2, 8.2], counts: [5, 20, 100, 400, 900, 300, 40] },
  fields: [{ name: "salinity", min: 0, max: 35 }],
};
const icosahedron: DatasetMeta = { bounds: [[-1.7, -1.7, -1.618], [1.7, 1.7, 1.618]] };

describe("params", () => {
  it("take sea level and base interval from the metadata", () => {
    const p = defaultParams({ ...barataria, seaLevel: 266.5 });
    expect(p.seaLevel).toBe(266.5);
    expect(p.tiers.every((t) => t.enabled && t.interval === null)).toBe(true);
    expect(defaultParams(icosahedron).seaLevel).toBe(0);
  });
  it("exaggerate a flat wetland, not a mountain", () => {
    expect(defaultExaggeration(barataria)).toBe(50);
    const alps: DatasetMeta = { bounds: [[0, 0, 200], [5000, 5000, 2200]] };
    expect(defaultExaggeration(alps)).toBe(1);
    expect(niceFloor(65.4)).toBe(50);
    expect(niceFloor(0.3)).toBe(0.2);
  });
  it("frame the whole surface in the default view", () => {
    const v = defaultView(barataria);
    expect(v.projection).toBe("map");
    expect(v.target.slice(0, 2)).toEqual([780000, 3260000]);
    expect(2 * v.distance * Math.tan((FOV_DEG * Math.PI) / 360)).toBeCloseTo(44000, 6);
  });
  it("merge partial updates without touching the original", () => {
    const p = defaultParams(barataria);
    const q = mergeParams(p, { fading: { k: 1 }, tiers: [undefined, { enabled: false }] as never });
    expect(q.fading).toEqual({ ...p.fading, k: 1 });
    expect(q.tiers[1].enabled).toBe(false);
    expect(q.tiers[0]).toEqual(p.tiers[0]);
    expect(p.tiers[1].enabled).toBe(true);
    expect(mergeParams(p, { baseInterval: 5 }).baseInterval).toBe(5);
  });
});

describe("tiers", () => {
  it("follow the spec table from the automatic base interval", () => {
    expect(autoBaseInterval(-1.618, 1.618)).toBe(1);
    expect(autoBaseInterval(-22.4, 8.2)).toBe(10);
    expect(autoBaseInterval(0, 1000)).toBe(1000);
    const t = resolveTiers(defaultParams(barataria), barataria);
    expect(t.map((x) => x.interval)).toEqual([10, 10, 1, 1, 0.1].map((x) => expect.closeTo(x, 12)));
    expect(t.map((x) => x.offset)).toEqual([0, 5, 0, 0.5, 0].map((x) => expect.closeTo(x, 12)));
    expect(t[0].halfThickness).toBeGreaterThan(t[2].halfThickness);
    expect(hexToRgb("#ff8000")).toEqual([1, 128 / 255, 0]);
  });
  it("judge density on the spacing of the interleaved tiers listed before", () => {
    const t = resolveTiers(defaultParams(barataria), barataria);
    // tier 2 lies halfway between tier 1's lines and fades first; tier 1 keeps its own interval
    expect(t.map((x) => x.spacing)).toEqual([10, 5, 1, 0.5, 0.1].map((x) => expect.closeTo(x, 12)));
    const p = defaultParams(barataria);
    p.tiers[1].enabled = false;
    const alone = resolveTiers(p, barataria);
    expect(alone[0].spacing).toBeCloseTo(10, 12);
    expect(alone[2].spacing).toBeCloseTo(1, 12);
    // so refinement keeps tier 3: its 1 m lines are 7 px apart (tier 4, 3.5 px from them, fades)
    expect(finestIntervalInView(t, 7, 1, { enabled: true, minPx: 4, maxPx: 8 })).toBe(1);
    expect(finestIntervalInView(t, 3, 1, { enabled: true, minPx: 4, maxPx: 8 })).toBe(10);
  });
  it("three thick red lines at -1, 0, 1 on the icosahedron", () => {
    const t = resolveTiers(defaultParams(icosahedron), icosahedron);
    expect(t[0].interval).toBe(1);
    expect(t[0].color[0]).toBeGreaterThan(0.8);
    expect(t[0].color[1]).toBeLessThan(0.1);
  });
  it("use the field's range for a field", () => {
    const p = mergeParams(defaultParams(barataria), { field: "salinity" });
    expect(resolveBaseInterval(p, barataria)).toBe(10);
    expect(resolveTiers(p, barataria)[0].halfThickness).toBeCloseTo(0.2, 12);
  });
  it("fade with the tile's vertical error at a quarter of the interval", () => {
    expect(lodFade(0.25, 1)).toBe(1);
    expect(lodFade(0.5, 1)).toBe(0);
    expect(lodFade(0.375, 1)).toBeCloseTo(0.5, 12);
    const t = resolveTiers(defaultParams(barataria), barataria);
    expect(drawableTiers(t, 0.02)).toEqual([0, 1, 2, 3, 4]);
    expect(drawableTiers(t, 0.3)).toEqual([0, 1]);
    expect(drawableTiers(t, 4)).toEqual([]);
  });
  it("name the finest tier whose lines are not crowded", () => {
    const p = defaultParams(barataria);
    const t = resolveTiers(p, barataria);
    // 1 px per metre on a 1:10 slope: 0.1 m lines 1 px apart (faded), 1 m lines 10 px apart.
    expect(finestIntervalInView(t, 1, 0.1, p.density)).toBeCloseTo(1, 12);
    expect(finestIntervalInView(t, 1, 0.1, { ...p.density, enabled: false })).toBeCloseTo(0.1, 12);
    expect(finestIntervalInView(t, 0.001, 1, p.density)).toBeNull();
  });
});

describe("mapping", () => {
  it("keeps sea below 0.5 and land at or above it", () => {
    for (const kind of ["linear", "atan", "histogram"] as const) {
      const m = makeMapping(mergeParams(defaultParams(barataria), { mapping: { kind, power: 0.7 } }), barataria);
      expect(valueToT(m, -1e-9)).toBeLessThan(0.5);
      expect(valueToT(m, 0)).toBeGreaterThanOrEqual(0.5);
      const ts = [-22, -5, -1, 0, 1, 5, 8].map((v) => valueToT(m, v));
      expect([...ts].sort((a, b) => a - b)).toEqual(ts);
    }
  });
  it("computes the paper's atan-power formula", () => {
    const m = makeMapping(mergeParams(defaultParams(barataria), { mapping: { kind: "atan", power: 0.5, scale: 0.25 } }), barataria);
    const H = 0.25 * 8.2;
    expect(valueToT(m, 1)).toBeCloseTo(0.5 + 0.5 * Math.sqrt((2 / Math.PI) * Math.atan(1 / H)), 12);
  });
  it("moves with the sea level", () => {
    const m = makeMapping(mergeParams(defaultParams(barataria), { seaLevel: 2 }), barataria);
    expect(m.domain.min).toBeCloseTo(-24.4, 12);
    expect(valueToT(m, 0)).toBe(0.5);
  });
  it("inverts, and gives 21 band edges with the shore in the middle", () => {
    const m = makeMapping(mergeParams(defaultParams(barataria), { mapping: { kind: "atan", power: 0.6 } }), barataria);
    for (const t of [0.1, 0.4, 0.6, 0.9]) expect(valueToT(m, tToValue(m, t))).toBeCloseTo(t, 9);
    const e = bandEdges(m);
    expect(e).toHaveLength(21);
    expect(e[10]).toBe(0);
    expect([...e].sort((a, b) => a - b)).toEqual(e);
  });
  it("offers legend ticks at round values, sea level first", () => {
    const m = makeMapping(mergeParams(defaultParams(barataria), { mapping: { kind: "atan", power: 0.5, scale: 0.1 } }), barataria);
    const c = tickCandidates(m);
    expect(c[0]).toBe(0);
    expect(new Set(c).size).toBe(c.length);
    for (const v of c) {
      expect(v).toBeGreaterThanOrEqual(m.domain.min);
      expect(v).toBeLessThanOrEqual(m.domain.max);
      // a multiple of a 1-2-5 step of at least range / 128 (atan stretches the bar near sea level)
      const steps = [20, 10, 5, 2, 1, 0.5, 0.2];
      expect(steps.some((s) => Math.abs(v / s - Math.round(v / s)) < 1e-9), String(v)).toBe(true);
    }
  });
  it("offers round values of the printed number after a sea-level change", () => {
    // sea level 2 m: the legend prints heights from sea level, so ticks are round in h (not -48, -28)
    const m = makeMapping(mergeParams(defaultParams(barataria), { seaLevel: 2 }), barataria);
    for (const v of tickCandidates(m)) expect(Number.isInteger(v)).toBe(true);
    // a field prints its own values: round in value, not relative to the pivot
    const f = makeMapping(mergeParams(defaultParams(barataria), { field: "salinity", pivot: 12.3 }), barataria);
    for (const v of tickCandidates(f, 8, f.domain.zero)) expect(Math.abs((v + 12.3) % 5)).toBeLessThan(1e-9);
  });
  it("tints by absolute height: a 150 m prairie is lowland, a 3,300 m alp is rock", () => {
    const prairie: DatasetMeta = { bounds: [[0, 0, 120], [50000, 50000, 180]], elevation: { min: 120, max: 180 }, seaLevel: 0 };
    const alps: DatasetMeta = { bounds: [[0, 0, 600], [50000, 50000, 4800]], elevation: { min: 600, max: 4800 }, seaLevel: 0 };
    const entry = (meta: DatasetMeta, z: number) => {
      const m = makeMapping(defaultParams(meta), meta);
      expect(m.kind).toBe("absolute");
      return Math.floor(valueToT(m, z) * 20);
    };
    expect(entry(prairie, 150)).toBe(12); // 100-200 m
    expect(entry(alps, 150)).toBe(12); // the same height, the same colour in another dataset
    expect(entry(alps, 3300)).toBe(18); // 3000-5000 m: gray, not green
    const lut = LUT_PRESETS.classic;
    const [r, g, b] = hexToRgb(lut[18]);
    expect(g).toBeLessThanOrEqual(Math.max(r, b) + 1e-9); // no green cast at 3,300 m
    // every break is a band edge: just below and just above fall into neighbouring entries
    const m = makeMapping(defaultParams(alps), alps);
    ABSOLUTE_BREAKS.slice(1, -1).forEach((z, i) => {
      expect(Math.floor(valueToT(m, z - 1e-6) * 20)).toBe(i);
      expect(Math.floor(valueToT(m, z + 1e-6) * 20)).toBe(i + 1);
    });
  });
  it("follows the heights in view with hysteresis, for elevation only", () => {
    const p = defaultParams(barataria);
    expect(p.baseInterval).toBe("visible");
    expect(initialVisibleBase(barataria)).toBe(10); // the paper's, -22.4..8.2
    // panning across the 10 m decade boundary and back keeps 10 m until the range leaves the band
    let b = initialVisibleBase(barataria);
    const seen = [9.5, 10.5, 7, 9.9, 6.5, 7.5, 14.9, 15].map((r) => (b = visibleBaseInterval(0, r, b)));
    expect(seen).toEqual([10, 10, 10, 10, 1, 1, 1, 10]);
    expect(resolveBaseInterval(p, barataria, 1)).toBe(1);
    const field = mergeParams(p, { field: "salinity" });
    expect(baseIntervalSource(field, 1)).toBe("dataset"); // heights in view say nothing of salinity
    expect(resolveBaseInterval(field, barataria, 1)).toBe(10);
  });
  it("keeps absolute tints to elevation: a field falls back to linear", () => {
    const p = mergeParams(defaultParams(barataria), { field: "salinity", mapping: { kind: "absolute" } });
    expect(makeMapping(p, barataria).kind).toBe("linear");
    expect(defaultParams({ ...barataria, units: "ft" }).mapping.kind).not.toBe("absolute");
  });
  it("has at least three presets of 20 colours, classic among them", () => {
    expect(Object.keys(LUT_PRESETS).length).toBeGreaterThanOrEqual(3);
    expect(LUT_PRESETS.classic).toBeDefined();
    for (const colours of Object.values(LUT_PRESETS)) expect(colours).toHaveLength(20);
  });
});

describe("levels", () => {
  const map: LodCamera = { projection: "map", viewportHeight: 800, orthoHeight: 44000, exaggeration: 1 };
  it("measure pixels per metre and screen error", () => {
    expect(pixelsPerMetre(map, 123)).toBeCloseTo(800 / 44000, 12);
    const persp: LodCamera = { projection: "3d", viewportHeight: 600, exaggeration: 2 };
    const expected = (1 * 2 * 600) / (2 * 100 * Math.tan((22.5 * Math.PI) / 180));
    expect(screenSpaceError(persp, { geometricError: 1, distance: 100, slope: 1 })).toBeCloseTo(expected, 9);
    expect(slopeFromBox(100, 50, 10)).toBeCloseTo(0.1, 12);
  });
  it("refine on vertical error against the finest tier in view, not only pixels", () => {
    const p = defaultParams(barataria);
    const t = resolveTiers(p, barataria);
    const tile = { geometricError: 0.8, distance: 1, slope: 0.001 };
    expect(screenSpaceError(map, tile)).toBeLessThan(2);
    expect(needsRefinement(map, tile, t, p)).toBe(true);
    expect(refinementError(map, tile, t, p)).toBeCloseTo((2 * 0.8) / 0.25, 9);
    const coarse = mergeParams(p, { tiers: [undefined, undefined, { enabled: false }, { enabled: false }, { enabled: false }] as never });
    expect(needsRefinement(map, tile, resolveTiers(coarse, barataria), coarse)).toBe(false);
    const off = mergeParams(p, { contours: false });
    expect(needsRefinement(map, tile, resolveTiers(off, barataria), off)).toBe(false);
  });
});

describe("uniforms", () => {
  const spec = (uniformMap as { uniforms: Record<string, { type: string; count?: number; scope: string }> }).uniforms;
  const size: Record<string, number> = { float: 1, int: 1, vec2: 2, vec3: 3, vec4: 4, mat3: 9, mat4: 16 };
  const view = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -100, 1];
  const frame = { projectionMatrix: view, viewMatrix: view, viewport: [640, 480] as [number, number] };

  it("cover the uniform map, sized by type", () => {
    const p = defaultParams(barataria);
    const all = { ...frameUniforms(p, barataria, frame), ...tileUniforms(p, barataria, { hScale: 1, hOffset: 0, geometricError: 0 }) };
    expect(Object.keys(all).sort()).toEqual(Object.keys(spec).sort());
    for (const [name, s] of Object.entries(spec)) {
      const v = all[name];
      expect(Array.isArray(v) ? v.length : 1, name).toBe(size[s.type] * (s.count ?? 1));
    }
  });
  it("fold sea level into the h affine", () => {
    const p = mergeParams(defaultParams(barataria), { seaLevel: 266.5 });
    expect(tileUniforms(p, barataria, { hScale: 2, hOffset: 300, geometricError: 0.5 })).toMatchObject({
      u_hScale: 2,
      u_hOffset: 33.5,
      u_tileError: 0.5,
    });
  });
  it("switch the cheap path off when no tier is on", () => {
    const p = mergeParams(defaultParams(barataria), { tiers: Array(5).fill({ enabled: false }) as never });
    expect(frameUniforms(p, barataria, frame).u_contours).toBe(0);
    expect(frameUniforms(defaultParams(barataria), barataria, frame).u_contours).toBe(1);
  });
  it("put the light where azimuth and elevation say", () => {
    const [x, y, z] = lightVector(315, 45);
    expect([x, y, z].map((c) => +c.toFixed(6))).toEqual([-0.5, 0.5, 0.707107]);
  });
});
