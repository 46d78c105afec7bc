// The back-map of a georeferenced tileset (core/georef.ts) against its Python
// twin on shared vectors (tests/vectors/georef.json, tests/vectors/make_georef.py).
import { describe, expect, it } from "vitest";
import { readFileSync } from "node:fs";
import { applyBackMap, parseBackMap, termCount } from "../src/core/georef";

interface Case { map: unknown; f: number[][]; xy: number[][]; source: number[][] }
const vectors = JSON.parse(readFileSync(new URL("../../tests/vectors/georef.json", import.meta.url), "utf8")) as { cases: Case[] };

describe("applyBackMap", () => {
  it("gives the Python map's projected x, y to the micrometre", () => {
    for (const c of vectors.cases) {
      const map = parseBackMap(c.map);
      expect(map).not.toBeNull();
      const got = applyBackMap(map!, c.f.flat());
      c.xy.forEach(([x, y], i) => {
        expect(Math.abs(got[2 * i] - x)).toBeLessThan(1e-6);
        expect(Math.abs(got[2 * i + 1] - y)).toBeLessThan(1e-6);
      });
      // and the source positions within the fit's residual
      c.source.forEach(([x, y], i) => {
        expect(Math.hypot(got[2 * i] - x, got[2 * i + 1] - y)).toBeLessThanOrEqual((map!.residual ?? 0) + 1e-9);
      });
    }
  });

  it("refuses a malformed map", () => {
    expect(parseBackMap(null)).toBeNull();
    expect(parseBackMap({ degree: 3, unit: 1e5, x: [1, 2], y: [1, 2] })).toBeNull();
    expect(termCount(3)).toBe(10 + 6 + 3);
  });
});
