// The camera twin's vectors, made by the real three.js: CameraRig (three's
// lookAt, makeOrthographic, makePerspective, the scaled parent) for a set of
// views. tests/test_render_camera.py checks render/camera.py on the same file.
// ISOHYPSE_WRITE_VECTORS=1 npx vitest run web/test/cameraVectors.test.ts rewrites it.
import { readFileSync, writeFileSync } from "node:fs";
import { fileURLToPath } from "node:url";
import { describe, expect, it } from "vitest";
import { Matrix4 } from "three";
import { CameraRig } from "../src/three/camera";
import type { View } from "../src/core/params";

const FILE = fileURLToPath(new URL("../../tests/vectors/camera.json", import.meta.url));

interface Case {
  name: string;
  view: View;
  width: number;
  height: number;
  origin: [number, number, number];
  extent: number;
  zRange: [number, number];
  exaggeration: number;
}

const BASE = { origin: [780000, 3260000, 0] as [number, number, number], extent: 40000, zRange: [-22.4, 8.2] as [number, number] };
const CASES: Case[] = [
  { name: "map, north up", view: { projection: "map", target: [780000, 3260000, -3], distance: 48000, heading: 0, tilt: 0 }, width: 800, height: 600, exaggeration: 1, ...BASE },
  { name: "map, rotated, exaggerated, wide", view: { projection: "map", target: [781234.5, 3261000.25, 2.5], distance: 1200, heading: 123.45, tilt: 0 }, width: 1280, height: 400, exaggeration: 50, ...BASE },
  { name: "map ignores tilt", view: { projection: "map", target: [780000, 3260000, 0], distance: 5000, heading: 10, tilt: 60 }, width: 512, height: 512, exaggeration: 2, ...BASE },
  { name: "3d oblique", view: { projection: "3d", target: [779000, 3259000, -10], distance: 8000, heading: 315, tilt: 55 }, width: 800, height: 600, exaggeration: 20, ...BASE },
  { name: "3d straight down (lookAt nudges)", view: { projection: "3d", target: [780000, 3260000, 0], distance: 300, heading: 0, tilt: 0 }, width: 640, height: 400, exaggeration: 1, ...BASE },
  { name: "3d horizon, heading wraps", view: { projection: "3d", target: [780500, 3260500, 5], distance: 20000, heading: -30, tilt: 90 }, width: 300, height: 900, exaggeration: 5, ...BASE },
  { name: "3d near the origin, tiny", view: { projection: "3d", target: [1, 2, 3], distance: 0.5, heading: 45, tilt: 30 }, width: 256, height: 256, exaggeration: 1, origin: [0, 0, 0], extent: 10, zRange: [0, 5] },
];

function compute(c: Case) {
  const rig = new CameraRig();
  rig.origin = c.origin;
  rig.extent = c.extent;
  rig.zRange = c.zRange;
  rig.exaggeration = c.exaggeration;
  rig.view = { ...c.view, target: [...c.view.target] };
  rig.setSize(c.width, c.height);
  const cam = rig.camera;
  cam.updateMatrixWorld(true);
  return {
    view: rig.rigidViewMatrix(new Matrix4()).elements.slice(),
    projection: cam.projectionMatrix.elements.slice(),
    position: [cam.position.x, cam.position.y, cam.position.z],
    worldInverse: cam.matrixWorldInverse.elements.slice(),
  };
}

describe("camera vectors (three.js)", () => {
  const results = CASES.map((c) => ({ ...c, result: compute(c) }));
  if (process.env.ISOHYPSE_WRITE_VECTORS === "1") {
    const comment = "CameraRig of web/src/three/camera.ts with the real three.js (web/test/cameraVectors.test.ts); matrices column-major. view: world -> camera without the exaggeration (rigidViewMatrix, = render/camera.py Camera.view); worldInverse: three's matrixWorldInverse (exaggeration included); position: in the drawn frame.";
    writeFileSync(FILE, JSON.stringify({ comment, cases: results }, null, 1) + "\n");
  }
  const stored = JSON.parse(readFileSync(FILE, "utf8")) as { cases: typeof results };
  it("are what three.js computes today (a three.js upgrade that moves them fails here)", () => {
    expect(stored.cases.length).toBe(results.length);
    stored.cases.forEach((s, i) => {
      const r = results[i].result;
      for (const key of ["view", "projection", "position", "worldInverse"] as const) {
        s.result[key].forEach((x, j) => expect(Math.abs(x - r[key][j]), `${s.name} ${key}[${j}]`).toBeLessThanOrEqual(1e-9 * Math.max(1, Math.abs(x))));
      }
    });
  });
});
