import { describe, expect, it } from "vitest";
import { BufferAttribute, BufferGeometry, Group, Mesh, Vector3 } from "three";
import { SurfaceHeights } from "../src/three/surfaceHeight";

/**
 * A tile as the viewer gets it: glTF y-up positions (x, height, -y), the
 * height normalized 0..1 with z = hScale * POSITION.y + hOffset, under a
 * group turning y-up into z-up (what 3d-tiles-renderer does).
 */
function tile(n: number, size: number, height: (x: number, y: number) => number, zmin: number, zmax: number): Group {
  const pos: number[] = [];
  const index: number[] = [];
  for (let j = 0; j <= n; j++) {
    for (let i = 0; i <= n; i++) {
      const x = (i / n) * size, y = (j / n) * size;
      pos.push(x, (height(x, y) - zmin) / (zmax - zmin), -y);
    }
  }
  for (let j = 0; j < n; j++) {
    for (let i = 0; i < n; i++) {
      const a = j * (n + 1) + i;
      index.push(a, a + 1, a + n + 2, a, a + n + 2, a + n + 1);
    }
  }
  const g = new BufferGeometry();
  g.setAttribute("position", new BufferAttribute(new Float32Array(pos), 3));
  g.setIndex(index);
  const mesh = new Mesh(g);
  mesh.scale.set(1, zmax - zmin, 1);
  mesh.position.set(0, zmin, 0);
  mesh.userData.isohypse = { level: 3, hScale: zmax - zmin, hOffset: zmin };
  const root = new Group();
  const up = new Group();
  up.rotation.x = Math.PI / 2;
  up.add(mesh);
  root.add(up);
  root.updateMatrixWorld(true);
  return root;
}

describe("SurfaceHeights", () => {
  const origin: [number, number, number] = [1000, 2000, 0];
  const plane = (x: number, y: number) => 2 + 0.01 * x - 0.02 * y;

  it("reads the plane a tile lies on, exactly, in the tileset frame", () => {
    const s = new SurfaceHeights(tile(20, 100, plane, -5, 5), origin);
    for (const [x, y] of [[1, 1], [37.3, 62.9], [99, 50], [50, 0.5]]) {
      expect(s.height(origin[0] + x, origin[1] + y)).toBeCloseTo(plane(x, y), 5); // float32 storage of the synthetic heights
    }
    expect(s.height(origin[0] - 1, origin[1] + 10)).toBeNull();
    expect(s.height(origin[0] + 10, origin[1] + 101)).toBeNull();
  });

  it("finds hidden points behind a ridge and visible ones before it", () => {
    const ridge = (x: number) => (Math.abs(x - 50) < 5 ? 30 : 0);
    const s = new SurfaceHeights(tile(100, 100, (x) => ridge(x), -1, 31), origin);
    const eye = new Vector3(150, 50, 20); // world frame (tileset minus origin), east of the ridge, low
    const bounds: [number[], number[]] = [[origin[0], origin[1], -1], [origin[0] + 100, origin[1] + 100, 31]];
    expect(s.hidden(origin[0] + 20, origin[1] + 50, 0, eye, bounds, 0.5, 0.01)).toBe(true);
    expect(s.hidden(origin[0] + 80, origin[1] + 50, 0, eye, bounds, 0.5, 0.01)).toBe(false);
    // from high above, nothing is hidden
    expect(s.hidden(origin[0] + 20, origin[1] + 50, 0, new Vector3(30, 50, 5000), bounds, 0.5, 0.01)).toBe(false);
  });

  it("finds a ridge far narrower than the line's length (no fixed number of samples)", () => {
    // one 10 m cell of ridge across 4 km: 64 evenly spaced samples step over it
    const ridge = (x: number) => (Math.abs(x - 2000) < 1 ? 30 : 0);
    const s = new SurfaceHeights(tile(400, 4000, (x) => ridge(x), -1, 31), origin);
    const bounds: [number[], number[]] = [[origin[0], origin[1], -1], [origin[0] + 4000, origin[1] + 4000, 31]];
    const eye = new Vector3(6000, 1700, 20);
    expect(s.hidden(origin[0] + 100, origin[1] + 1000, 0, eye, bounds, 0.5, 0.01)).toBe(true);
    // the same line, lifted clear of the crest
    expect(s.hidden(origin[0] + 100, origin[1] + 1000, 0, new Vector3(6000, 1700, 100), bounds, 0.5, 0.01)).toBe(false);
  });

  it("agrees with dense sampling on random lines over rough ground", () => {
    let seed = 7;
    const rnd = () => ((seed = (seed * 16807) % 2147483647) / 2147483647);
    const bumps = Array.from({ length: 30 }, () => [rnd() * 500, rnd() * 500, 5 + rnd() * 30, rnd() * 20]);
    const ground = (x: number, y: number) =>
      bumps.reduce((h, [cx, cy, r, a]) => h + a * Math.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r)), 0);
    const s = new SurfaceHeights(tile(50, 500, ground, -1, 60), origin);
    const bounds: [number[], number[]] = [[origin[0], origin[1], -1], [origin[0] + 500, origin[1] + 500, 60]];
    let agree = 0, total = 0, hiddenCount = 0;
    for (let k = 0; k < 300; k++) {
      const px = 20 + rnd() * 460, py = 20 + rnd() * 460;
      const pz = s.height(origin[0] + px, origin[1] + py) ?? 0;
      const eye = new Vector3(-200 + rnd() * 900, -200 + rnd() * 900, 5 + rnd() * 40);
      const exact = s.hidden(origin[0] + px, origin[1] + py, pz, eye, bounds, 2, 0.05);
      // brute force on the same drawn triangles: the line sampled every 5 cm, 1 cm either side of tol
      const dx = eye.x - px, dy = eye.y - py, dz = eye.z - pz, hl = Math.hypot(dx, dy);
      let over = false, near = false;
      for (let t = 2 / hl; t <= 1; t += 0.05 / hl) {
        const h = s.height(origin[0] + px + t * dx, origin[1] + py + t * dy);
        if (h === null) continue;
        if (h > pz + t * dz + 0.06) over = true;
        if (h > pz + t * dz + 0.04) near = true;
      }
      total++;
      if (exact) hiddenCount++;
      if ((!over || exact) && (!exact || near)) agree++;
    }
    expect(hiddenCount).toBeGreaterThan(30);
    expect(hiddenCount).toBeLessThan(270);
    expect(agree).toBe(total);
  });

  it("forgets the drawn tiles when told", () => {
    const root = tile(4, 10, plane, -5, 5);
    const s = new SurfaceHeights(root, origin);
    expect(s.height(origin[0] + 5, origin[1] + 5)).not.toBeNull();
    root.visible = false;
    expect(s.height(origin[0] + 5, origin[1] + 5)).not.toBeNull(); // cached set
    s.invalidate();
    expect(s.height(origin[0] + 5, origin[1] + 5)).toBeNull();
  });
});
