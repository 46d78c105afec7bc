// Reading the tiles' quantised attributes in float64, and what is built from
// them: smooth data-space normals and steepest slopes (stored by the pipeline
// over the whole level, or rebuilt from the tile alone for older tilesets),
// and exact elevation on a triangle.
import { Float32BufferAttribute, type BufferAttribute, type InterleavedBufferAttribute, type Mesh } from "three";
import { applyBackMap, type BackMapJson } from "../core/georef";

/** Node extras of a tile mesh (`userData.isohypse`, docs/contracts.md §3). */
export interface TileRecord {
  level: number;
  x: number;
  y: number;
  geometricError: number;
  /** z_data = hScale * POSITION.y + hOffset (POSITION.y as the shader gets it). */
  hScale: number;
  hOffset: number;
  fields: [number, number][];
  /** angle = slopeAngle[0] * _SLOPE + slopeAngle[1] (radians), when the tile stores `_SLOPE`. */
  slopeAngle: [number, number] | null;
}

type AnyAttribute = BufferAttribute | InterleavedBufferAttribute;

export function tileRecord(mesh: Mesh): TileRecord | null {
  const r = mesh.userData?.isohypse as Partial<TileRecord> | undefined;
  if (!r || typeof r.hScale !== "number" || typeof r.hOffset !== "number") return null;
  return {
    level: r.level ?? 0,
    x: r.x ?? 0,
    y: r.y ?? 0,
    geometricError: r.geometricError ?? 0,
    hScale: r.hScale,
    hOffset: r.hOffset,
    fields: Array.isArray(r.fields) ? r.fields : [],
    slopeAngle: Array.isArray(r.slopeAngle) && r.slopeAngle.length === 2 && r.slopeAngle.every(Number.isFinite) ? r.slopeAngle : null,
  };
}

function normaliser(array: ArrayLike<number>, normalized: boolean): number {
  if (!normalized) return 1;
  if (array instanceof Uint16Array) return 1 / 65535;
  if (array instanceof Uint8Array) return 1 / 255;
  if (array instanceof Int16Array) return 1 / 32767;
  if (array instanceof Int8Array) return 1 / 127;
  if (array instanceof Uint32Array) return 1 / 4294967295;
  return 1;
}

/**
 * Attribute values as the shader receives them (normalized integers mapped to
 * 0..1), in float64: (count * itemSize) values, item-major.
 */
export function attributeValues(attr: AnyAttribute): Float64Array {
  const n = attr.count;
  const k = attr.itemSize;
  const out = new Float64Array(n * k);
  let array: ArrayLike<number>;
  let stride: number;
  let offset: number;
  if ((attr as InterleavedBufferAttribute).isInterleavedBufferAttribute) {
    const ia = attr as InterleavedBufferAttribute;
    array = ia.data.array as ArrayLike<number>;
    stride = ia.data.stride;
    offset = ia.offset;
  } else {
    array = (attr as BufferAttribute).array as ArrayLike<number>;
    stride = k;
    offset = 0;
  }
  const s = normaliser(array, attr.normalized);
  for (let i = 0; i < n; i++) {
    const base = i * stride + offset;
    for (let j = 0; j < k; j++) out[i * k + j] = array[base + j] * s;
  }
  return out;
}

/**
 * Mesh-local glTF positions (node scale and translation applied: metres
 * relative to the tile's origin, glTF y up), float64, (count * 3).
 */
export function localPositions(mesh: Mesh): Float64Array {
  const attr = mesh.geometry.getAttribute("position") as AnyAttribute;
  const v = attributeValues(attr);
  const s = mesh.scale;
  const t = mesh.position;
  for (let i = 0; i < v.length; i += 3) {
    v[i] = v[i] * s.x + t.x;
    v[i + 1] = v[i + 1] * s.y + t.y;
    v[i + 2] = v[i + 2] * s.z + t.z;
  }
  return v;
}

/**
 * Area-weighted smooth vertex normals of the true (unexaggerated) surface in the
 * tileset frame (x east, y north, z up): glTF (x, y, z) = tileset (X, Z, -Y).
 *
 * @param pos  (count * 3) mesh-local glTF positions from localPositions
 * @param index triangle vertex indices (3 * triangles), or null for a soup
 * @returns (count * 3) float32 unit normals
 */
export function smoothNormals(pos: Float64Array, index: ArrayLike<number> | null): Float32Array {
  const n = pos.length / 3;
  const acc = new Float64Array(n * 3);
  const m = index ? index.length : n;
  for (let f = 0; f + 2 < m; f += 3) {
    const a = index ? index[f] : f;
    const b = index ? index[f + 1] : f + 1;
    const c = index ? index[f + 2] : f + 2;
    // tileset coordinates of the three corners
    const ax = pos[3 * a], ay = -pos[3 * a + 2], az = pos[3 * a + 1];
    const bx = pos[3 * b] - ax, by = -pos[3 * b + 2] - ay, bz = pos[3 * b + 1] - az;
    const cx = pos[3 * c] - ax, cy = -pos[3 * c + 2] - ay, cz = pos[3 * c + 1] - az;
    // cross product, length = twice the area: area weighting for free
    // (winding is counter-clockwise seen from outside: Surface guarantees it,
    // and glTF (X, Z, -Y) is a proper rotation, so it survives the tiling).
    // Summed with its sign: the vertex normal is its one-ring's vector area,
    // so a fold left by quantisation subtracts its plan area (docs/contracts.md §3).
    const nx = by * cz - bz * cy;
    const ny = bz * cx - bx * cz;
    const nz = bx * cy - by * cx;
    for (const v of [a, b, c]) {
      acc[3 * v] += nx;
      acc[3 * v + 1] += ny;
      acc[3 * v + 2] += nz;
    }
  }
  const out = new Float32Array(n * 3);
  for (let i = 0; i < n; i++) {
    const x = acc[3 * i], y = acc[3 * i + 1], z = acc[3 * i + 2];
    const l = Math.hypot(x, y, z);
    if (l > 0) {
      out[3 * i] = x / l; out[3 * i + 1] = y / l; out[3 * i + 2] = z / l;
    } else {
      out[3 * i + 2] = 1;
    }
  }
  return out;
}

/** Slope given to vertical faces (rise over run): every tier fades there, and it stays finite. */
export const MAX_SLOPE = 1e4;
/**
 * A face counts for a vertex's slope only if its map area is at least this
 * share of the vertex's largest incident face's: simplified levels hold
 * slivers standing on edge, which cover no pixel seen from above.
 */
export const SLIVER_SHARE = 0.05;

/**
 * Per vertex, the largest slope (rise over run) of its triangles: the
 * contour lines' density-fading measure (`a_slope`), never below the slope
 * of a triangle that places lines, continuous across triangle edges. The
 * fallback for tiles without a stored `_SLOPE`: a vertex on the tile's
 * border misses its neighbours' faces. Python twin: `max_incident_slope` in
 * `server/isohypse/render/normals.py`.
 *
 * @param pos  (count * 3) mesh-local glTF positions from localPositions
 * @param index triangle vertex indices (3 * triangles), or null for a soup
 * @returns (count) float32 slopes, 0 for vertices of no face
 */
export function maxIncidentSlope(pos: Float64Array, index: ArrayLike<number> | null): Float32Array {
  const n = pos.length / 3;
  const m = index ? index.length - (index.length % 3) : n - (n % 3);
  const faces = m / 3;
  const run = new Float64Array(faces);
  const slope = new Float64Array(faces);
  const largest = new Float64Array(n);
  const corner = (f: number, k: number): number => (index ? index[3 * f + k] : 3 * f + k);
  for (let f = 0; f < faces; f++) {
    const a = corner(f, 0), b = corner(f, 1), c = corner(f, 2);
    // tileset coordinates (x, y, z up) = glTF (x, -z, y)
    const ax = pos[3 * a], ay = -pos[3 * a + 2], az = pos[3 * a + 1];
    const bx = pos[3 * b] - ax, by = -pos[3 * b + 2] - ay, bz = pos[3 * b + 1] - az;
    const cx = pos[3 * c] - ax, cy = -pos[3 * c + 2] - ay, cz = pos[3 * c + 1] - az;
    const nx = by * cz - bz * cy;
    const ny = bz * cx - bx * cz;
    const r = Math.abs(bx * cy - by * cx); // twice the map area
    const rise = Math.hypot(nx, ny);
    run[f] = r;
    slope[f] = rise > 0 ? (rise < MAX_SLOPE * r ? rise / r : MAX_SLOPE) : 0;
    for (const v of [a, b, c]) if (r > largest[v]) largest[v] = r;
  }
  const out = new Float32Array(n);
  for (let f = 0; f < faces; f++) {
    for (let k = 0; k < 3; k++) {
      const v = corner(f, k);
      if (run[f] >= SLIVER_SHARE * largest[v] && slope[f] > out[v]) out[v] = slope[f];
    }
  }
  return out;
}

/**
 * The tile's stored smooth normals (glTF `NORMAL`, three.js `normal`), in the
 * data frame (x east, y north, z up) as `smoothNormals` returns them, or null
 * when the tile stores none. The pipeline computed them over the whole level
 * mesh, so a vertex on a tile border has the same normal in every tile.
 *
 * `NORMAL` is in the space of the stored positions (the node's
 * dequantisation scale S applies to it through the inverse transpose, as
 * glTF says): the true normal is normalize(NORMAL / S), in glTF axes.
 *
 * @returns (count * 3) float32 unit normals
 */
export function storedNormals(mesh: Mesh): Float32Array | null {
  const attr = mesh.geometry.getAttribute("normal") as AnyAttribute | undefined;
  if (!attr || attr.itemSize !== 3) return null;
  const v = attributeValues(attr);
  const s = mesh.scale;
  const n = attr.count;
  const out = new Float32Array(n * 3);
  for (let i = 0; i < n; i++) {
    const gx = v[3 * i] / s.x, gy = v[3 * i + 1] / s.y, gz = v[3 * i + 2] / s.z;
    const l = Math.hypot(gx, gy, gz);
    if (l > 0) {
      // glTF (x, y, z) = tileset (X, Z, -Y)
      out[3 * i] = gx / l; out[3 * i + 1] = -gz / l; out[3 * i + 2] = gy / l;
    } else {
      out[3 * i + 2] = 1;
    }
  }
  return out;
}

/**
 * The tile's stored steepest incident slopes (`_SLOPE`, three.js `_slope`) as
 * rise over run (what `maxIncidentSlope` returns over the whole level), or
 * null when the tile stores
 * none.
 *
 * @returns (count) float32
 */
export function storedSlopes(mesh: Mesh, rec: TileRecord): Float32Array | null {
  const attr = mesh.geometry.getAttribute("_slope") as AnyAttribute | undefined;
  if (!attr || attr.itemSize !== 1 || !rec.slopeAngle) return null;
  const v = attributeValues(attr);
  const [a, b] = rec.slopeAngle;
  const out = new Float32Array(attr.count);
  for (let i = 0; i < attr.count; i++) {
    const angle = Math.min(Math.max(a * v[i] + b, 0), Math.PI / 2);
    out[i] = Math.min(Math.tan(angle), MAX_SLOPE);
  }
  return out;
}

/**
 * Elevation (data z, metres) at horizontal point (lx, lz) of the mesh-local
 * glTF frame, interpolated linearly on triangle (a, b, c) in float64 from the
 * quantised heights: exact to the mesh, not to the float32 GPU pipeline.
 */
export function heightOnTriangle(
  pos: Float64Array,
  qy: (i: number) => number,
  rec: TileRecord,
  a: number, b: number, c: number,
  lx: number, lz: number,
): { z: number; w: [number, number, number] } {
  const x0 = pos[3 * a], z0 = pos[3 * a + 2];
  const x1 = pos[3 * b], z1 = pos[3 * b + 2];
  const x2 = pos[3 * c], z2 = pos[3 * c + 2];
  const det = (z1 - z2) * (x0 - x2) + (x2 - x1) * (z0 - z2);
  let w0: number, w1: number;
  if (Math.abs(det) < 1e-300) {
    w0 = 1 / 3; w1 = 1 / 3;
  } else {
    w0 = ((z1 - z2) * (lx - x2) + (x2 - x1) * (lz - z2)) / det;
    w1 = ((z2 - z0) * (lx - x2) + (x0 - x2) * (lz - z2)) / det;
  }
  const w2 = 1 - w0 - w1;
  const h = (i: number) => rec.hScale * qy(i) + rec.hOffset;
  return { z: w0 * h(a) + w1 * h(b) + w2 * h(c), w: [w0, w1, w2] };
}

/**
 * Redraw a georeferenced tile (one that stores `_H`, docs/contracts.md §3)
 * in the projected frame: its `POSITION` is in the earth-centred frame F, so
 * x, y come from the tileset's back-map (float64) and y of the new position
 * is `_H` as stored, under a mesh scale (1, hScale, 1) and translation
 * (x0, hOffset, z0): everything that reads `position`, `mesh.scale` and
 * `hScale * position.y + hOffset` then works as on a projected tile. Call it
 * after reading the stored normals (they are decoded under the stored scale).
 *
 * @returns false when the tile is not georeferenced (nothing changed)
 */
export function reframeGeoreferenced(mesh: Mesh, map: BackMapJson | null, rec: TileRecord): boolean {
  const geom = mesh.geometry;
  const h = geom.getAttribute("_h") as AnyAttribute | undefined;
  if (!h || !map) return false;
  const g = localPositions(mesh);
  const n = h.count;
  const f = new Float64Array(n * 3);
  for (let i = 0; i < n; i++) {
    // glTF (x, y, z) = frame (X, Z, -Y)
    f[3 * i] = g[3 * i]; f[3 * i + 1] = -g[3 * i + 2]; f[3 * i + 2] = g[3 * i + 1];
  }
  const xy = applyBackMap(map, f);
  const hv = attributeValues(h);
  let x0 = Infinity, y1 = -Infinity;
  for (let i = 0; i < n; i++) {
    x0 = Math.min(x0, xy[2 * i]);
    y1 = Math.max(y1, xy[2 * i + 1]);
  }
  const out = new Float32Array(n * 3);
  for (let i = 0; i < n; i++) {
    out[3 * i] = xy[2 * i] - x0;
    out[3 * i + 1] = hv[i];
    out[3 * i + 2] = -xy[2 * i + 1] + y1;
  }
  geom.setAttribute("position", new Float32BufferAttribute(out, 3));
  geom.deleteAttribute("_h");
  geom.boundingBox = null;
  geom.boundingSphere = null;
  mesh.position.set(x0, rec.hOffset, -y1);
  mesh.scale.set(1, rec.hScale, 1);
  mesh.updateMatrix();
  return true;
}
