// Shared vectors for the per-vertex shading data, written by the TypeScript
// code itself: `WRITE_VECTORS=1 npx vitest run web/test/normals.test.ts`
// writes tests/vectors/normals.json from web/src/three/quantised.ts; without
// it this test checks that the code still computes what the file says, and
// tests/test_render_normals.py checks the Python twins
// (server/isohypse/render/normals.py, render/glb.py) on the same file.
import { readFileSync, writeFileSync } from "node:fs";
import { describe, expect, it } from "vitest";
import { BufferAttribute, BufferGeometry, Mesh } from "three";
import { MAX_SLOPE, smoothNormals, storedNormals, storedSlopes, tileRecord, maxIncidentSlope } from "../src/three/quantised";

const FILE = new URL("../../tests/vectors/normals.json", import.meta.url);

/** Deterministic pseudo-random numbers in [0, 1) (a 32-bit LCG). */
function lcg(seed: number): () => number {
  let s = seed >>> 0;
  return () => {
    s = (Math.imul(s, 1664525) + 1013904223) >>> 0;
    return s / 4294967296;
  };
}

interface MeshCase { name: string; note: string; positions: number[]; index: number[] }

/** Mesh-local glTF positions (x east, y up, z = -north), as localPositions returns them. */
function cases(): MeshCase[] {
  const out: MeshCase[] = [];
  // A bumpy 5 x 5 grid, counter-clockwise from above.
  const r = lcg(7);
  const grid: number[] = [];
  const gi: number[] = [];
  for (let j = 0; j < 5; j++) for (let i = 0; i < 5; i++) grid.push(i * 10, 3 * r() + 0.5 * i, -j * 10);
  for (let j = 0; j < 4; j++) {
    for (let i = 0; i < 4; i++) {
      const a = j * 5 + i, b = a + 1, c = a + 6, d = a + 5;
      gi.push(a, b, c, a, c, d);
    }
  }
  out.push({ name: "grid", note: "bumpy height field", positions: grid, index: gi });
  // A fan around vertex 0 with one triangle folded over (clockwise from above,
  // as quantisation can leave one): it counts with its sign.
  out.push({
    name: "fold", note: "one triangle folded over: summed with its sign",
    positions: [0, 0, 0, 10, 1, 0, 0, 2, -10, -10, 0.5, 0, 3, 0.2, -1],
    index: [0, 1, 2, 0, 2, 3, 0, 1, 4],
  });
  // A closed octahedron, wound counter-clockwise from outside: its lower
  // faces point down and its vertex normals point outwards.
  const oct = [1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1];
  const octIdx: number[] = [];
  for (const [a, b] of [[0, 5], [5, 1], [1, 4], [4, 0]]) {
    octIdx.push(a, b, 2); // upper (glTF y up)
    octIdx.push(b, a, 3); // lower
  }
  out.push({ name: "octahedron", note: "closed surface, outward normals", positions: oct, index: octIdx });
  // A vertical wall, a degenerate triangle and a vertex of no triangle.
  out.push({
    name: "wall", note: "vertical face (slope MAX_SLOPE), degenerate face, unused vertex",
    positions: [0, 0, 0, 10, 0, 0, 10, 5, 0, 20, 0, 0, 30, 0, 0, 5, 5, -5, 40, 40, 40],
    index: [0, 1, 2, 1, 3, 4, 0, 1, 5],
  });
  // Large coordinates of a tile far from its origin, steep and gentle.
  const far: number[] = [];
  const fr = lcg(11);
  for (let k = 0; k < 12; k++) far.push(52000 + 300 * fr(), 1200 + 400 * fr(), -(31000 + 300 * fr()));
  const fi: number[] = [];
  for (let k = 0; k + 2 < 12; k++) fi.push(k, k + 1, k + 2);
  out.push({ name: "far", note: "large local coordinates, random triangles", positions: far, index: fi });
  return out;
}

interface StoredCase { name: string; normal: number[]; scale: number[]; slope: number[]; slopeAngle: [number, number] }

function storedCases(): StoredCase[] {
  const r = lcg(3);
  const normal: number[] = [];
  const slope: number[] = [0, 1, 65535, 32768, 1000];
  for (let k = 0; k < 5; k++) {
    const v = [r() * 2 - 1, 0.2 + r(), r() * 2 - 1];
    const l = Math.hypot(v[0], v[1], v[2]);
    for (const c of v) normal.push(Math.round((c / l) * 32767));
  }
  normal.push(0, 0, 0); // a zero vector decodes to straight up
  slope.push(12345);
  return [
    { name: "u16-tile", normal, scale: [3276.75, 65.535, 3276.75], slope, slopeAngle: [Math.PI / 2, 0] },
    { name: "exp-tile", normal, scale: [0.05, 0.001, 0.05], slope, slopeAngle: [Math.PI / 2, 0] },
  ];
}

function storedMesh(c: StoredCase): Mesh {
  const n = c.slope.length;
  const g = new BufferGeometry();
  g.setAttribute("position", new BufferAttribute(new Uint16Array(n * 3), 3, true));
  g.setAttribute("normal", new BufferAttribute(Int16Array.from(c.normal), 3, true));
  g.setAttribute("_slope", new BufferAttribute(Uint16Array.from(c.slope), 1, true));
  const mesh = new Mesh(g);
  mesh.scale.set(c.scale[0], c.scale[1], c.scale[2]);
  mesh.userData.isohypse = { level: 0, x: 0, y: 0, geometricError: 0, hScale: 1, hOffset: 0, fields: [], slopeAngle: c.slopeAngle };
  return mesh;
}

function compute(): Record<string, unknown> {
  const meshes = cases().map((c) => {
    const pos = Float64Array.from(c.positions);
    return { ...c, normals: Array.from(smoothNormals(pos, c.index)), slopes: Array.from(maxIncidentSlope(pos, c.index)) };
  });
  const stored = storedCases().map((c) => {
    const mesh = storedMesh(c);
    const rec = tileRecord(mesh);
    return { ...c, normals: Array.from(storedNormals(mesh) ?? []), slopes: Array.from(rec ? storedSlopes(mesh, rec) ?? [] : []) };
  });
  return {
    comment: "Written by web/test/normals.test.ts with web/src/three/quantised.ts (WRITE_VECTORS=1 npx vitest run web/test/normals.test.ts); "
      + "checked by tests/test_render_normals.py. positions: mesh-local glTF (x, y up, z = -north); normals: tileset frame (x, y, z up).",
    maxSlope: MAX_SLOPE,
    meshes,
    stored,
  };
}

function close(a: number[], b: number[], tol: number, what: string): void {
  expect(a.length, what).toBe(b.length);
  a.forEach((v, i) => expect(Math.abs(v - b[i]), `${what}[${i}]: ${v} vs ${b[i]}`).toBeLessThanOrEqual(tol * Math.max(1, Math.abs(b[i]))));
}

describe("per-vertex shading data: smoothNormals, maxIncidentSlope, stored NORMAL/_SLOPE", () => {
  const now = compute();
  if (process.env.WRITE_VECTORS === "1") writeFileSync(FILE, JSON.stringify(now, null, 1) + "\n");
  const file = JSON.parse(readFileSync(FILE, "utf-8")) as typeof now & { meshes: { name: string; normals: number[]; slopes: number[] }[]; stored: { name: string; normals: number[]; slopes: number[] }[] };
  const ours = now as typeof file;

  it("computes what tests/vectors/normals.json holds", () => {
    expect(ours.meshes.map((m) => m.name)).toEqual(file.meshes.map((m) => m.name));
    ours.meshes.forEach((m, i) => {
      close(m.normals, file.meshes[i].normals, 1e-7, `${m.name} normals`);
      close(m.slopes, file.meshes[i].slopes, 1e-7, `${m.name} slopes`);
    });
    ours.stored.forEach((m, i) => {
      close(m.normals, file.stored[i].normals, 1e-7, `${m.name} normals`);
      close(m.slopes, file.stored[i].slopes, 1e-7, `${m.name} slopes`);
    });
  });

  it("sums faces with their sign: outward normals on a closed surface, a fold subtracts", () => {
    const octa = ours.meshes.find((m) => m.name === "octahedron")!;
    // vertex 3 is glTF (0, -1, 0): tileset (0, 0, -1), straight down
    close(octa.normals.slice(9, 12), [0, 0, -1], 1e-6, "lowest vertex");
    close(octa.normals.slice(6, 9), [0, 0, 1], 1e-6, "highest vertex");
  });

  it("gives a vertical face MAX_SLOPE and a vertex of no face 0", () => {
    const wall = ours.meshes.find((m) => m.name === "wall")!;
    expect(wall.slopes[2]).toBe(Math.fround(MAX_SLOPE));
    expect(wall.slopes[6]).toBe(0);
    close(wall.normals.slice(18, 21), [0, 0, 1], 0, "unused vertex");
  });

  it("decodes stored normals through the node scale (inverse transpose) to unit data-frame normals", () => {
    for (const m of ours.stored) {
      for (let i = 0; i < m.normals.length; i += 3) {
        expect(Math.hypot(m.normals[i], m.normals[i + 1], m.normals[i + 2])).toBeCloseTo(1, 6);
      }
      // slope 65535 is vertical, 0 flat
      expect(m.slopes[2]).toBe(Math.fround(MAX_SLOPE));
      expect(m.slopes[0]).toBe(0);
    }
  });

  it("tiles without NORMAL or _SLOPE decode to null (the viewer rebuilds them)", () => {
    const g = new BufferGeometry();
    g.setAttribute("position", new BufferAttribute(new Uint16Array(9), 3, true));
    const mesh = new Mesh(g);
    mesh.userData.isohypse = { hScale: 1, hOffset: 0 };
    const rec = tileRecord(mesh)!;
    expect(storedNormals(mesh)).toBeNull();
    expect(storedSlopes(mesh, rec)).toBeNull();
  });
});
