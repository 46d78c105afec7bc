import { describe, expect, it } from "vitest";
import { defaultParams, mergeParams, type DatasetMeta } from "../src/core/params";
import { frameUniforms } from "../src/core/uniforms";
import { MAX_SLOPE, maxIncidentSlope } from "../src/three/quantised";

/** Tileset (x, y, z up) points as mesh-local glTF positions (x, z, -y), what localPositions returns. */
function gltf(points: number[][]): Float64Array {
  return new Float64Array(points.flatMap(([x, y, z]) => [x, z, -y]));
}

describe("maxIncidentSlope (twin of max_incident_slope, same cases as tests/test_render_lines.py)", () => {
  it("takes each vertex's steepest face, leaving out slivers standing on edge", () => {
    // a square pyramid rising 0.5, a vertical sliver on one side, a lone vertex
    const pos = gltf([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 0.5], [1, -1, 3], [5, 5, 5]]);
    const s = maxIncidentSlope(pos, [0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4, 1, 5, 2]);
    for (let i = 0; i < 5; i++) expect(s[i]).toBeCloseTo(0.5, 6);
    expect(s[5]).toBeCloseTo(MAX_SLOPE, 0);
    expect(s[6]).toBe(0);
  });

  it("gives the corners shared with a steep face that face's slope", () => {
    const s = maxIncidentSlope(gltf([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 3]]), [0, 1, 2, 1, 3, 2]);
    expect(s[0]).toBe(0);
    expect(s[1]).toBeCloseTo(3 * Math.SQRT2, 5);
    expect(s[2]).toBe(s[1]);
    expect(s[3]).toBe(s[1]);
  });
});

describe("map fading mode", () => {
  const meta = { bounds: [[0, 0, 0], [1000, 1000, 200]], elevation: { min: 0, max: 200 }, seaLevel: 0 } as DatasetMeta;
  const eye = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
  const frame = { projectionMatrix: eye, viewMatrix: eye, viewport: [800, 800] as [number, number] };

  it("is the default, with fixed pixel weights per tier", () => {
    const p = defaultParams(meta);
    expect(p.fading.mode).toBe("map");
    const u = frameUniforms(p, meta, frame);
    expect(u.u_fadingMode).toBe(2);
    const half = u.u_tierLinePx as number[];
    [1.25, 1.25, 0.6287, 0.6287, 0.5658].forEach((v, i) => expect(half[i]).toBeCloseTo(v, 3));
  });

  it("follows half-thickness and V0, and thins the finest tier only where it is finer than the rest", () => {
    const p = defaultParams(meta);
    const p2 = mergeParams(p, { fading: { v0: 2 } });
    p2.tiers[0] = { ...p2.tiers[0], halfThickness: 5 };
    const half2 = frameUniforms(p2, meta, frame).u_tierLinePx as number[];
    expect(half2[0]).toBeCloseTo(2 * 1.25 * Math.pow(2, 0.75), 6);
    expect(half2[2]).toBeCloseTo(2 * 0.6287, 3);
    const p3 = mergeParams(p, {});
    p3.tiers[4] = { ...p3.tiers[4], enabled: false };
    expect((frameUniforms(p3, meta, frame).u_tierLinePx as number[])[2]).toBeCloseTo(0.5658, 3);
  });
});
