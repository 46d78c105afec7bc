// The TypeScript core against tests/vectors/shading_core.json, written by the
// Python twins (tests/vectors/make_shading_core.py): both sides must agree.
import { describe, expect, it } from "vitest";
import vectors from "../../tests/vectors/shading_core.json";
import { defaultMappingKind, defaultParams, mergeParams, type DatasetMeta, type DeepPartial, type Params } from "../src/core/params";
import { bandEdges, makeMapping, tickCandidates, tToValue, valueToT } from "../src/core/lut";
import { autoBaseInterval, baseIntervalSource, drawableTiers, resolveTiers, visibleBaseInterval, visibleTiers } from "../src/core/tiers";
import { allowedVerticalError, boxHeightRange, heightCells, needsRefinement, refinementError, visibleCellRange, visibleCellSlopes, visibleHeightRange, viewSlope, type LodCamera, type LodTile } from "../src/core/levels";
import { frameUniforms, tileUniforms } from "../src/core/uniforms";

const meta = vectors.meta as unknown as DatasetMeta;
const patches = vectors.patches as unknown as Record<string, DeepPartial<Params>>;
const paramsFor = (name: string): Params => mergeParams(defaultParams(meta), patches[name]);

/** Equal; numbers to 1e-9 relative (libm atan/tan differ by an ulp between languages). */
function close(actual: unknown, expected: unknown, path = ""): void {
  if (expected === null && actual === Infinity) return; // JSON has no Infinity
  if (typeof expected === "number") {
    expect(typeof actual, path).toBe("number");
    const a = actual as number;
    expect(Math.abs(a - expected), `${path}: ${a} vs ${expected}`).toBeLessThanOrEqual(1e-9 * Math.max(1, Math.abs(expected)));
  } else if (Array.isArray(expected)) {
    expect(Array.isArray(actual), `${path} is an array`).toBe(true);
    expect((actual as unknown[]).length, `${path} length`).toBe(expected.length);
    expected.forEach((e, i) => close((actual as unknown[])[i], e, `${path}[${i}]`));
  } else if (expected !== null && typeof expected === "object") {
    expect(Object.keys(actual as object).sort(), path).toEqual(Object.keys(expected).sort());
    for (const [k, e] of Object.entries(expected)) close((actual as Record<string, unknown>)[k], e, `${path}.${k}`);
  } else {
    expect(actual, path).toEqual(expected);
  }
}

type Case = { fn: string; params?: string; args?: unknown[]; result: unknown };

describe("the TypeScript core computes what the Python twin computes", () => {
  const cases = vectors.cases as Case[];
  it("has vectors for every function", () => {
    const fns = new Set(cases.map((c) => c.fn));
    for (const f of ["defaultMappingKind", "autoBaseInterval", "resolveTiers", "mapping", "drawableTiers", "visibleTiers", "refinementError", "uniforms", "visibleBaseInterval", "boxHeightRange", "visibleHeightRange", "resolveTiersVisible", "heightCells", "visibleCellRange", "visibleCellSlopes", "viewSlope"]) {
      expect(fns.has(f), f).toBe(true);
    }
  });
  cases.forEach((c, i) => {
    it(`${i}: ${c.fn} ${c.params ?? ""} ${JSON.stringify(c.args ?? []).slice(0, 60)}`, () => {
      const p = c.params ? paramsFor(c.params) : defaultParams(meta);
      const tiers = resolveTiers(p, meta);
      const args = c.args ?? [];
      switch (c.fn) {
        case "autoBaseInterval":
          close(autoBaseInterval(args[0] as number, args[1] as number), c.result);
          break;
        case "defaultMappingKind":
          expect(defaultMappingKind(args[0] as DatasetMeta)).toBe(c.result);
          break;
        case "resolveTiers":
          close(tiers, c.result);
          break;
        case "mapping": {
          const m = makeMapping(p, meta);
          close(
            {
              kind: m.kind,
              scales: m.scales,
              domain: [m.domain.min, m.domain.max, m.domain.zero],
              samples: m.samples,
              t: vectors.values.map((v) => valueToT(m, v)),
              inverse: [0.05, 0.3, 0.5, 0.62, 0.97].map((t) => tToValue(m, t)),
              bandEdges: bandEdges(m),
              ticks: tickCandidates(m),
              fieldTicks: tickCandidates(m, 8, m.domain.zero),
            },
            c.result,
          );
          break;
        }
        case "visibleBaseInterval":
          close(visibleBaseInterval(args[0] as number, args[1] as number, args[2] as number | null), c.result);
          break;
        case "boxHeightRange":
          close(boxHeightRange(args[0] as number[]), c.result);
          break;
        case "visibleHeightRange":
          close(visibleHeightRange(args[0] as number[][]), c.result);
          break;
        case "heightCells": {
          const h = heightCells(args[0] as number[], args[1] as number[], args[2] as number);
          close([h.x0, h.z0, h.dx, h.dz, Array.from(h.ymin), Array.from(h.ymax), Array.from(h.rise), Array.from(h.area)], c.result);
          break;
        }
        case "visibleCellRange": {
          const cells = heightCells(vectors.cases.find((x) => x.fn === "heightCells")!.args![0] as number[],
            vectors.cases.find((x) => x.fn === "heightCells")!.args![1] as number[], 4);
          close(visibleCellRange(cells, args[0] as number[], 30, -20), c.result);
          break;
        }
        case "visibleCellSlopes": {
          const cells = heightCells(vectors.cases.find((x) => x.fn === "heightCells")!.args![0] as number[],
            vectors.cases.find((x) => x.fn === "heightCells")!.args![1] as number[], 4);
          const r = visibleCellSlopes(cells, args[0] as number[], 30, 1200, 800);
          close([r.slopes, r.weights], c.result);
          break;
        }
        case "viewSlope":
          close(viewSlope(args[0] as number[], args[1] as number[]), c.result);
          break;
        case "resolveTiersVisible":
          close([baseIntervalSource(p, args[0] as number), resolveTiers(p, meta, args[0] as number)], c.result);
          break;
        case "drawableTiers":
          close(drawableTiers(tiers, args[0] as number), c.result);
          break;
        case "visibleTiers":
          close(visibleTiers(tiers, args[0] as number), c.result);
          break;
        case "refinementError": {
          const cam = args[0] as LodCamera;
          const tile = args[1] as LodTile;
          close(
            [refinementError(cam, tile, tiers, p), needsRefinement(cam, tile, tiers, p), allowedVerticalError(cam, tile, tiers, p)],
            c.result,
          );
          break;
        }
        case "uniforms": {
          const [proj, view, viewport] = args as [number[], number[], [number, number]];
          const frame = frameUniforms(p, meta, { projectionMatrix: proj, viewMatrix: view, viewport });
          const tile = tileUniforms(p, meta, { hScale: 30.6, hOffset: -22.4, geometricError: 0.25, fields: [[35, 0]] }, view);
          close({ frame, tile }, c.result);
          break;
        }
        default:
          throw new Error(`no such function in the vectors: ${c.fn}`);
      }
    });
  });
});
