// Exact read-off: raycast against the drawn tiles, then interpolate the
// elevation on the hit triangle from the quantised heights in float64.
import { Matrix4, Mesh, Raycaster, Vector2, Vector3, type Camera, type Object3D } from "three";
import { attributeValues, heightOnTriangle, localPositions, maxIncidentSlope, tileRecord } from "./quantised";
import { readoffError, type ReadoffError } from "../core/readoff";
import type { TriangleMesh } from "../core/measure";

export interface PickResult {
  /** Projected-frame coordinates (metres) of the picked point. */
  x: number;
  y: number;
  /** Elevation of the mesh there (data z, metres). */
  z: number;
  /** Elevation relative to the sea level in use. */
  h: number;
  /** Level of the tile the value was read from. */
  level: number;
  /** The height is within this of the source (m): `bound` of `readoff`. */
  error: number;
  /** Where `error` comes from: vertical + horizontal * slope at that level. */
  readoff: ReadoffError;
}

interface PickCache {
  pos: Float64Array;
  qy: Float64Array;
  /** Steepest incident slope per vertex (the a_slope the viewer binds, else rebuilt). */
  slope: ArrayLike<number>;
}

const caches = new WeakMap<Mesh, PickCache>();

function cacheFor(mesh: Mesh): PickCache {
  let c = caches.get(mesh);
  if (!c) {
    const pos = localPositions(mesh);
    const raw = attributeValues(mesh.geometry.getAttribute("position") as never);
    const n = raw.length / 3;
    const qy = new Float64Array(n);
    for (let i = 0; i < n; i++) qy[i] = raw[3 * i + 1];
    const bound = mesh.geometry.getAttribute("a_slope");
    const index = mesh.geometry.getIndex();
    const slope = bound && bound.itemSize === 1 ? attributeValues(bound as never) : maxIncidentSlope(pos, index ? index.array : null);
    c = { pos, qy, slope };
    caches.set(mesh, c);
  }
  return c;
}

export class Picker {
  private readonly raycaster = new Raycaster();

  /**
   * @param root  the tiles group (only tiles drawn now are its descendants)
   * @param toTileset  world point → tileset-frame coordinates
   * @param horizontalError  largest horizontal deviation of a decoded vertex (m; `horizontalError` of core/readoff)
   */
  constructor(private readonly root: Object3D, private readonly toTileset: (p: Vector3) => [number, number, number],
              private readonly horizontalError = 0) {}

  /** Nearest hit on a drawn terrain mesh, in world coordinates, or null. */
  hit(ndc: Vector2, camera: Camera): { point: Vector3; mesh: Mesh; face: [number, number, number] } | null {
    this.raycaster.setFromCamera(ndc, camera);
    const hits = this.raycaster.intersectObject(this.root, true);
    for (const h of hits) {
      const mesh = h.object as Mesh;
      if (!mesh.isMesh || !h.face || !tileRecord(mesh) || !mesh.visible) continue;
      if (!isDrawn(mesh)) continue;
      return { point: h.point.clone(), mesh, face: [h.face.a, h.face.b, h.face.c] };
    }
    return null;
  }

  /**
   * The drawn tile meshes that meet box [x0, x1] × [y0, y1]
   * (tileset frame), their positions in that frame in float64 (x, y through
   * the tiles' transforms, z from the quantised heights as pick reads it).
   */
  drawnSurface(x0: number, y0: number, x1: number, y1: number): DrawnSurface {
    const meshes: TriangleMesh[] = [];
    let level = Infinity, finest = -Infinity, vertical = 0, slope = 0;
    const world = new Vector3();
    this.root.traverseVisible((o) => {
      const mesh = o as Mesh;
      const rec = mesh.isMesh ? tileRecord(mesh) : null;
      if (!rec || !isDrawn(mesh) || !mesh.parent) return;
      const c = cacheFor(mesh);
      const m = mesh.parent.matrixWorld;
      const key = m.elements.join(",");
      let hit = tilesetCaches.get(mesh);
      if (!hit || hit.key !== key) {
        const n = c.qy.length;
        const positions = new Float64Array(3 * n);
        for (let i = 0; i < n; i++) {
          world.set(c.pos[3 * i], c.pos[3 * i + 1], c.pos[3 * i + 2]).applyMatrix4(m);
          const [x, y] = this.toTileset(world);
          positions[3 * i] = x; positions[3 * i + 1] = y; positions[3 * i + 2] = rec.hScale * c.qy[i] + rec.hOffset;
        }
        const index = mesh.geometry.getIndex();
        const triangles = index ? Array.from(index.array) : Array.from({ length: n - (n % 3) }, (_, i) => i);
        hit = { key, mesh: { positions, triangles } };
        tilesetCaches.set(mesh, hit);
      }
      const p = hit.mesh.positions;
      let bx0 = Infinity, by0 = Infinity, bx1 = -Infinity, by1 = -Infinity, inBox = 0, all = 0;
      for (let i = 0; i + 2 < p.length; i += 3) {
        bx0 = Math.min(bx0, p[i]); bx1 = Math.max(bx1, p[i]);
        by0 = Math.min(by0, p[i + 1]); by1 = Math.max(by1, p[i + 1]);
        all = Math.max(all, c.slope[i / 3]);
        if (p[i] >= x0 && p[i] <= x1 && p[i + 1] >= y0 && p[i + 1] <= y1) inBox = Math.max(inBox, c.slope[i / 3]);
      }
      if (bx1 < x0 || bx0 > x1 || by1 < y0 || by0 > y1) return;
      meshes.push(hit.mesh);
      // triangles larger than the box have no vertex in it: their corners' slopes count
      slope = Math.max(slope, inBox > 0 ? inBox : all);
      level = Math.min(level, rec.level);
      finest = Math.max(finest, rec.level);
      vertical = Math.max(vertical, rec.geometricError);
    });
    if (!Number.isFinite(level)) { level = 0; finest = 0; }
    return { meshes, error: readoffError(level, vertical, this.horizontalError, slope), finest };
  }

  pick(ndc: Vector2, camera: Camera, seaLevel: number): PickResult | null {
    const hit = this.hit(ndc, camera);
    if (!hit) return null;
    const { mesh, face } = hit;
    const rec = tileRecord(mesh)!;
    const c = cacheFor(mesh);
    // Hit point in the mesh's parent frame (node scale/translation not applied),
    // i.e. the frame of localPositions; float64 throughout.
    const parentInv = new Matrix4().copy(mesh.parent!.matrixWorld).invert();
    const local = hit.point.clone().applyMatrix4(parentInv);
    const { z } = heightOnTriangle(c.pos, (i) => c.qy[i], rec, face[0], face[1], face[2], local.x, local.z);
    const [x, y] = this.toTileset(hit.point);
    const slope = Math.max(c.slope[face[0]], c.slope[face[1]], c.slope[face[2]]);
    const readoff = readoffError(rec.level, rec.geometricError, this.horizontalError, slope);
    return { x, y, z, h: z - seaLevel, level: rec.level, error: readoff.bound, readoff };
  }
}

/** The drawn tiles in the tileset frame, for exact measurement (core/measure), and what they are within. */
export interface DrawnSurface {
  meshes: TriangleMesh[];
  /** Over the tiles meeting the box asked for: the coarsest level, the largest vertical error, the steepest slope there. */
  error: ReadoffError;
  /** Finest level among them. */
  finest: number;
}

const tilesetCaches = new WeakMap<Mesh, { key: string; mesh: TriangleMesh }>();

function isDrawn(o: Object3D | null): boolean {
  for (; o; o = o.parent) if (!o.visible) return false;
  return true;
}
