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
