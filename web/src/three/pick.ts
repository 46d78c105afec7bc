// Exact read-off: raycast against the drawn tiles, then interpolate the
// elevation on the hit triangle from the quantised heights in float64.
import { Matrix4, Mesh, Raycaster, Vector2, Vector3, type Camera, type Object3D } from "three";
import { attributeValues, heightOnTriangle, localPositions, maxIncidentSlope, tileRecord } from "./quantised";
import { readoffError, type ReadoffError } from "../core/readoff";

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

function isDrawn(o: Object3D | null): boolean {
  for (; o; o = o.parent) if (!o.visible) return false;
  return true;
}
