// web/src/core/measure.ts and readoff.ts against the Python twins
// (tests/vectors/readoff.json, written by tests/vectors/make_readoff.py) and
// against analytic answers on a pyramid and a cone.
import { readFileSync } from "node:fs";
import { describe, expect, it } from "vitest";
import { measureLine, measurePolygon, type TriangleMesh, type XY } from "../src/core/measure";
import { horizontalError, readoffError } from "../src/core/readoff";

interface VectorFile {
  meshes: {
    name: string; positions: number[]; triangles: number[];
    lines: { path: XY[]; result: unknown }[];
    polygons: { ring: XY[]; level: number; result: unknown }[];
  }[];
  bounds: { extras: object; level: number; vertical: number; slope: number; horizontal: number; result: unknown }[];
}

const doc = JSON.parse(readFileSync(new URL("../../tests/vectors/readoff.json", import.meta.url), "utf8")) as VectorFile;

/** Same structure, numbers within 1e-9 relative (at least absolute for small ones). */
function same(a: unknown, b: unknown, path = ""): string | null {
  if (typeof b === "number") {
    if (typeof a !== "number") return `${path}: ${String(a)} is not a number`;
    return Math.abs(a - b) <= 1e-9 * Math.max(1, Math.abs(b)) ? null : `${path}: ${a} != ${b}`;
  }
  if (Array.isArray(b)) {
    if (!Array.isArray(a) || a.length !== b.length) return `${path}: length ${Array.isArray(a) ? a.length : "-"} != ${b.length}`;
    for (let i = 0; i < b.length; i++) { const d = same(a[i], b[i], `${path}[${i}]`); if (d) return d; }
    return null;
  }
  if (b && typeof b === "object") {
    const ao = a as Record<string, unknown>, bo = b as Record<string, unknown>;
    if (!ao || typeof ao !== "object" || Object.keys(ao).sort().join() !== Object.keys(bo).sort().join()) return `${path}: keys differ`;
    for (const k of Object.keys(bo)) { const d = same(ao[k], bo[k], `${path}.${k}`); if (d) return d; }
    return null;
  }
  return a === b ? null : `${path}: ${String(a)} != ${String(b)}`;
}

describe("shared vectors", () => {
  for (const m of doc.meshes) {
    const mesh: TriangleMesh = { positions: m.positions, triangles: m.triangles };
    it(`${m.name}: lines`, () => {
      for (const l of m.lines) expect(same(measureLine([mesh], l.path), l.result)).toBeNull();
    });
    it(`${m.name}: polygons`, () => {
      for (const p of m.polygons) expect(same(measurePolygon([mesh], p.ring, p.level), p.result)).toBeNull();
    });
  }
  it("error bounds", () => {
    for (const b of doc.bounds) {
      const h = horizontalError(b.extras);
      expect(h).toBeCloseTo(b.horizontal, 12);
      expect(same(readoffError(b.level, b.vertical, h, b.slope), b.result)).toBeNull();
    }
  });
});

/** A fan cone: apex (0, 0, h), rim of `sides` vertices at z = 0, one on +x. */
function cone(sides: number, r: number, h: number): TriangleMesh {
  const positions = [0, 0, h];
  const triangles: number[] = [];
  for (let k = 0; k < sides; k++) {
    const t = (2 * Math.PI * k) / sides;
    positions.push(r * Math.cos(t), r * Math.sin(t), 0);
    triangles.push(0, 1 + k, 1 + ((k + 1) % sides));
  }
  return { positions, triangles };
}

describe("analytic answers", () => {
  const rel = (a: number, b: number) => Math.abs(a - b) / Math.abs(b);
  it("cone: volume above a level and the profile over the apex", () => {
    const sides = 24, r = 3, h = 4;
    const base = 0.5 * sides * r * r * Math.sin((2 * Math.PI) / sides);
    const mesh = cone(sides, r, h);
    for (const level of [0, 1, 3.2]) {
      const m = measurePolygon([mesh], [[-4, -4], [4, -4], [4, 4], [-4, 4]], level);
      expect(rel(m.covered, base)).toBeLessThan(1e-9);
      expect(rel(m.above, (base * (h - level) * (1 - level / h) ** 2) / 3)).toBeLessThan(1e-9);
    }
    const l = measureLine([mesh], [[-3.5, 0], [3.5, 0]]);
    expect(rel(l.covered, 2 * r)).toBeLessThan(1e-9);
    expect(rel(l.surface, 2 * Math.hypot(r, h))).toBeLessThan(1e-9);
    expect(l.runs).toHaveLength(1);
    expect(Math.max(...l.runs[0].map((p) => p.z))).toBeCloseTo(h, 12);
  });
  it("a plane z = x cut by a level inside a clockwise square", () => {
    // two triangles over [0, 10]^2; level 4: above 10 * 6^2 / 2, below 10 * 4^2 / 2
    const mesh: TriangleMesh = { positions: [0, 0, 0, 10, 0, 10, 10, 10, 10, 0, 10, 0], triangles: [0, 1, 2, 0, 2, 3] };
    const m = measurePolygon([mesh], [[0, 0], [0, 10], [10, 10], [10, 0]], 4);
    expect(rel(m.above, 180)).toBeLessThan(1e-12);
    expect(rel(m.below, 80)).toBeLessThan(1e-12);
    expect(m.area).toBe(100);
  });
});
