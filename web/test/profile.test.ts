// web/src/core/profile.ts: reading the profile at a distance and near a map
// position, axis ticks, and the CSV.
import { describe, expect, it } from "vitest";
import { measureLine, type TriangleMesh } from "../src/core/measure";
import { atDistance, elevationRange, nearestDistance, niceTicks, profileCsv } from "../src/core/profile";
import { readoffError } from "../src/core/readoff";

// z = x over [0, 10] x [0, 10], and a second square from x = 20 (a gap between)
const plane: TriangleMesh = { positions: [0, 0, 0, 10, 0, 10, 10, 10, 10, 0, 10, 0], triangles: [0, 1, 2, 0, 2, 3] };
const far: TriangleMesh = { positions: [20, 0, 5, 30, 0, 5, 30, 10, 5, 20, 10, 5], triangles: [0, 1, 2, 0, 2, 3] };

describe("profile", () => {
  const m = measureLine([plane, far], [[-5, 5], [25, 5]]);
  it("has two runs across the gap, split at the diagonal", () => {
    expect(m.runs).toHaveLength(2);
    expect(m.runs[0].map((p) => p.d)).toEqual([5, 10, 15]);
    expect(m.covered).toBeCloseTo(15, 12);
    expect(m.surface).toBeCloseTo(10 * Math.SQRT2 + 5, 12);
  });
  it("reads at a distance, null in the gap", () => {
    expect(atDistance(m, 12.5)?.z).toBeCloseTo(7.5, 12);
    expect(atDistance(m, 20)).toBeNull();
    expect(atDistance(m, 27)?.z).toBe(5);
  });
  it("finds the nearest distance to a map position", () => {
    const n = nearestDistance(m, 3, 7)!;
    expect(n.d).toBeCloseTo(8, 12);
    expect(n.off).toBeCloseTo(2, 12);
  });
  it("writes every point as CSV, runs apart, the bound stated", () => {
    const text = profileCsv(m, 1, readoffError(3, 0.001, 0.05, 1));
    const lines = text.trimEnd().split("\n");
    expect(lines[0]).toContain("within 0.05100 m");
    expect(lines[0]).toContain("level 3");
    expect(lines[2]).toBe("distance,x,y,z,h,surface_distance");
    expect(lines[3]).toBe("5.0000,0.0000,5.0000,0.0000,-1.0000,0.0000");
    expect(lines.filter((l) => l === "")).toHaveLength(1);
    expect(lines).toHaveLength(3 + 3 + 1 + 2);
  });
  it("ticks are round and the sea level is in range", () => {
    expect(niceTicks(0, 1400, 6)).toEqual([0, 200, 400, 600, 800, 1000, 1200, 1400]);
    expect(niceTicks(-3.2, 7.9, 4)).toEqual([-2, 0, 2, 4, 6]);
    const [lo, hi] = elevationRange(m, -4);
    expect(lo).toBeLessThan(-4);
    expect(hi).toBeGreaterThan(10);
  });
});
