// Exact measurement on a triangle mesh: profiles and distances along a path,
// areas and cut/fill volumes inside a polygon. Engine-free; the viewer hands
// it the drawn tiles, the server (Python twin server/isohypse/readoff/kernel.py,
// tests/vectors/readoff.json) the full-resolution leaves.
//
// Along a straight segment a piecewise-linear surface is linear inside each
// triangle, so the profile is exact when the segment is split at every
// triangle edge it crosses: each piece is a straight 3D segment. Inside a
// triangle the height is a plane, so the volume between it and a level is the
// integral of a linear function over the part of the polygon in that
// triangle, on either side of the line where the plane meets the level:
// closed forms from the clipped polygon's area and first moments.
//
// Coordinates are taken relative to the path's (polygon's) first vertex
// before anything else: projected frames reach 10^7 m.

export type XY = [number, number];

/** Triangles in the tileset frame (x east, y north, z up, metres). */
export interface TriangleMesh {
  /** (n * 3) vertex coordinates. */
  positions: ArrayLike<number>;
  /** (m * 3) vertex indices, counter-clockwise seen from above. */
  triangles: ArrayLike<number>;
}

/** One vertex of a profile: at a path vertex or where the path crosses a triangle edge. */
export interface ProfilePoint {
  /** Horizontal distance from the path's start (m). */
  d: number;
  x: number;
  y: number;
  z: number;
  /** Distance along the surface from the start (m), gaps off the surface not counted. */
  s: number;
}

export interface LineMeasure {
  /** Horizontal length of the path (m). */
  horizontal: number;
  /** Horizontal length of the parts over the surface (m). */
  covered: number;
  /** Length along the surface (m). */
  surface: number;
  /** The profile: one run per stretch over the surface, in path order. */
  runs: ProfilePoint[][];
}

export interface PolygonMeasure {
  /** Horizontal area of the polygon (m²). */
  area: number;
  /** Horizontal area of the part over the surface (m²). */
  covered: number;
  /** Area of the surface inside the polygon (m²). */
  surfaceArea: number;
  /** Volume of the surface above the level inside the polygon (m³, cut). */
  above: number;
  /** Volume between the surface and the level where the surface is below it (m³, fill). */
  below: number;
  /** The reference level (m). */
  level: number;
}

/** Triangles the horizontal box [x0, x1] × [y0, y1] may touch (each once). */
type Candidates = (x0: number, y0: number, x1: number, y1: number, visit: (mesh: number, tri: number) => void) => void;

/**
 * A uniform bucket grid over the triangles of several meshes, so that a
 * short segment or a small polygon visits only the triangles near it.
 */
export function triangleIndex(meshes: TriangleMesh[]): Candidates {
  let xmin = Infinity, ymin = Infinity, xmax = -Infinity, ymax = -Infinity;
  let total = 0;
  for (const m of meshes) {
    const p = m.positions;
    for (let i = 0; i + 2 < p.length; i += 3) {
      xmin = Math.min(xmin, p[i]); xmax = Math.max(xmax, p[i]);
      ymin = Math.min(ymin, p[i + 1]); ymax = Math.max(ymax, p[i + 1]);
    }
    total += Math.floor(m.triangles.length / 3);
  }
  if (total === 0) return () => undefined;
  const cells = Math.max(1, Math.min(2048, Math.floor(Math.sqrt(total))));
  const sx = Math.max(xmax - xmin, 1e-12) / cells, sy = Math.max(ymax - ymin, 1e-12) / cells;
  const cx = (x: number) => Math.min(cells - 1, Math.max(0, Math.floor((x - xmin) / sx)));
  const cy = (y: number) => Math.min(cells - 1, Math.max(0, Math.floor((y - ymin) / sy)));
  // bucket lists in one array (counted, then filled): no per-cell arrays on a million triangles
  const base: number[] = [];
  const start = new Int32Array(cells * cells + 1);
  const span = (m: TriangleMesh, f: number): [number, number, number, number] => {
    const p = m.positions, t = m.triangles;
    const a = 3 * t[3 * f], b = 3 * t[3 * f + 1], c = 3 * t[3 * f + 2];
    return [cx(Math.min(p[a], p[b], p[c])), cx(Math.max(p[a], p[b], p[c])),
      cy(Math.min(p[a + 1], p[b + 1], p[c + 1])), cy(Math.max(p[a + 1], p[b + 1], p[c + 1]))];
  };
  for (const m of meshes) {
    for (let f = 0; 3 * f + 2 < m.triangles.length; f++) {
      const [i0, i1, j0, j1] = span(m, f);
      for (let j = j0; j <= j1; j++) for (let i = i0; i <= i1; i++) start[j * cells + i + 1]++;
    }
  }
  for (let k = 0; k < cells * cells; k++) start[k + 1] += start[k];
  const fill = start.slice(0, cells * cells);
  const items = new Int32Array(start[cells * cells]);
  let offset = 0;
  for (const m of meshes) {
    base.push(offset);
    for (let f = 0; 3 * f + 2 < m.triangles.length; f++) {
      const [i0, i1, j0, j1] = span(m, f);
      for (let j = j0; j <= j1; j++) for (let i = i0; i <= i1; i++) items[fill[j * cells + i]++] = offset + f;
    }
    offset += Math.floor(m.triangles.length / 3);
  }
  const seen = new Uint32Array(total);
  let stamp = 0;
  const meshOf = (g: number): number => {
    let lo = 0, hi = base.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (base[mid] <= g) lo = mid; else hi = mid - 1;
    }
    return lo;
  };
  return (x0, y0, x1, y1, visit) => {
    if (x1 < xmin || x0 > xmax || y1 < ymin || y0 > ymax) return;
    stamp++;
    for (let j = cy(y0); j <= cy(y1); j++) {
      for (let i = cx(x0); i <= cx(x1); i++) {
        for (let q = start[j * cells + i]; q < start[j * cells + i + 1]; q++) {
          const g = items[q];
          if (seen[g] === stamp) continue;
          seen[g] = stamp;
          const k = meshOf(g);
          visit(k, g - base[k]);
        }
      }
    }
  };
}

/** Corner coordinates of triangle f relative to (ox, oy): [x0, y0, z0, x1, ...]. */
function corners(m: TriangleMesh, f: number, ox: number, oy: number, out: Float64Array): void {
  for (let k = 0; k < 3; k++) {
    const v = m.triangles[3 * f + k];
    out[3 * k] = m.positions[3 * v] - ox;
    out[3 * k + 1] = m.positions[3 * v + 1] - oy;
    out[3 * k + 2] = m.positions[3 * v + 2];
  }
}

/**
 * The plane z = a x + b y + c through a triangle's corners, and the sign of
 * its map area (0: degenerate, no plane).
 */
function plane(c: Float64Array): [number, number, number, number] {
  const ux = c[3] - c[0], uy = c[4] - c[1], uz = c[5] - c[2];
  const vx = c[6] - c[0], vy = c[7] - c[1], vz = c[8] - c[2];
  const det = ux * vy - vx * uy;
  if (det === 0) return [0, 0, 0, 0];
  const a = (uz * vy - vz * uy) / det;
  const b = (ux * vz - vx * uz) / det;
  return [a, b, c[2] - a * c[0] - b * c[1], Math.sign(det)];
}

/**
 * Edge function of edge (p, q) of a triangle at point (x, y), computed from
 * the edge's lower vertex (by x, then y) so that the two triangles sharing an
 * edge, in one tile or two, get the same number with opposite signs: a path
 * crosses the edge at the same parameter in both, and no sliver gap or
 * overlap opens between them.
 */
function edgeFn(c: Float64Array, p: number, q: number, x: number, y: number): number {
  const flip = c[3 * p] > c[3 * q] || (c[3 * p] === c[3 * q] && c[3 * p + 1] > c[3 * q + 1]);
  const i = flip ? q : p, j = flip ? p : q;
  const ex = c[3 * j] - c[3 * i], ey = c[3 * j + 1] - c[3 * i + 1];
  const v = ex * (y - c[3 * i + 1]) - ey * (x - c[3 * i]);
  return flip ? -v : v;
}

/** A triangle's edges as corner pairs. */
const EDGES: [number, number][] = [[0, 1], [1, 2], [2, 0]];

/** Parameter slack below which pieces of a path join (a crossing, computed twice). */
const T_EPS = 1e-12;

/**
 * Profile and lengths along a path, exact on the mesh.
 *
 * @param meshes  the triangles (tiles) to read
 * @param path    (k) path vertices, tileset frame
 * @param index   a triangleIndex of the same meshes (built if absent)
 */
export function measureLine(meshes: TriangleMesh[], path: XY[], index: Candidates = triangleIndex(meshes)): LineMeasure {
  const runs: ProfilePoint[][] = [];
  let horizontal = 0, covered = 0, surface = 0;
  if (path.length === 0) return { horizontal, covered, surface, runs };
  const [ox, oy] = path[0];
  const c = new Float64Array(9);
  let run: ProfilePoint[] | null = null;
  let end = -Infinity; // horizontal distance the current run has reached
  for (let s = 0; s + 1 < path.length; s++) {
    const x0 = path[s][0] - ox, y0 = path[s][1] - oy;
    const x1 = path[s + 1][0] - ox, y1 = path[s + 1][1] - oy;
    const len = Math.hypot(x1 - x0, y1 - y0);
    if (len === 0) continue; // a repeated vertex: nothing to read between
    const pieces: [number, number, number, number, number][] = [];
    index(Math.min(x0, x1) + ox, Math.min(y0, y1) + oy, Math.max(x0, x1) + ox, Math.max(y0, y1) + oy, (k, f) => {
      corners(meshes[k], f, ox, oy, c);
      const [a, b, cc, sign] = plane(c);
      if (sign === 0) return;
      let lo = 0, hi = 1;
      for (const [p, q] of EDGES) {
        const f0 = sign * edgeFn(c, p, q, x0, y0);
        const f1 = sign * edgeFn(c, p, q, x1, y1);
        if (f0 < 0 && f1 < 0) return;
        if (f0 < 0) lo = Math.max(lo, f0 / (f0 - f1));
        else if (f1 < 0) hi = Math.min(hi, f0 / (f0 - f1));
      }
      if (hi - lo > T_EPS) pieces.push([lo, hi, a, b, cc]);
    });
    pieces.sort((p, q) => p[0] - q[0] || p[1] - q[1]);
    const slack = T_EPS * Math.max(len, 1);
    for (const [lo0, hi, a, b, cc] of pieces) {
      const dhi = horizontal + hi * len;
      if (run !== null && dhi <= end + slack) continue; // already read (folded or overlapping triangles)
      const joins: boolean = run !== null && horizontal + lo0 * len <= end + slack;
      const lo: number = joins ? Math.max(lo0, (end - horizontal) / len) : lo0;
      const xa = x0 + lo * (x1 - x0), ya = y0 + lo * (y1 - y0), za = a * xa + b * ya + cc;
      const xb = x0 + hi * (x1 - x0), yb = y0 + hi * (y1 - y0), zb = a * xb + b * yb + cc;
      if (!joins || run === null) {
        run = [{ d: horizontal + lo * len, x: xa + ox, y: ya + oy, z: za, s: surface }];
        runs.push(run);
      }
      const dh = (hi - lo) * len;
      covered += dh;
      surface += Math.hypot(dh, zb - za);
      run.push({ d: dhi, x: xb + ox, y: yb + oy, z: zb, s: surface });
      end = dhi;
    }
    horizontal += len;
  }
  return { horizontal, covered, surface, runs };
}

/** Signed area and first moments (∫x, ∫y) of a closed chain [x0, y0, x1, y1, ...]. */
function moments(p: number[]): [number, number, number] {
  let a = 0, mx = 0, my = 0;
  const n = p.length / 2;
  for (let i = 0; i < n; i++) {
    const j = (i + 1) % n;
    const xi = p[2 * i], yi = p[2 * i + 1], xj = p[2 * j], yj = p[2 * j + 1];
    const cr = xi * yj - xj * yi;
    a += cr;
    mx += (xi + xj) * cr;
    my += (yi + yj) * cr;
  }
  return [a / 2, mx / 6, my / 6];
}

/**
 * Integral of a x + b y + c over a closed chain, as a fan of triangles from
 * its first point, each its signed area times the mean of the three values:
 * exact for a linear function, and free of the cancellation between large
 * moments that a nearly flat piece near the level would suffer.
 */
function integral(p: number[], a: number, b: number, c: number): number {
  const n = p.length / 2;
  if (n < 3) return 0;
  const x0 = p[0], y0 = p[1];
  const h0 = a * x0 + b * y0 + c;
  let hp = a * p[2] + b * p[3] + c;
  let total = 0;
  for (let i = 1; i < n - 1; i++) {
    const hq = a * p[2 * i + 2] + b * p[2 * i + 3] + c;
    const cr = (p[2 * i] - x0) * (p[2 * i + 3] - y0) - (p[2 * i + 2] - x0) * (p[2 * i + 1] - y0);
    total += cr * (h0 + hp + hq);
    hp = hq;
  }
  return total / 6;
}

/**
 * Sutherland–Hodgman: the part of a closed chain where g(x, y) ≥ 0, g affine.
 * On a chain that is not convex, or not even simple, the result's winding
 * number is the input's inside the half-plane and 0 outside (excursions out
 * are replaced by pieces of the line, which bound nothing), so area
 * integrals over it are exact however degenerate its bridges.
 */
function clipHalf(p: number[], g: (x: number, y: number) => number): number[] {
  const out: number[] = [];
  const n = p.length / 2;
  if (n === 0) return out;
  let px = p[2 * n - 2], py = p[2 * n - 1];
  let gp = g(px, py);
  for (let i = 0; i < n; i++) {
    const qx = p[2 * i], qy = p[2 * i + 1];
    const gq = g(qx, qy);
    if ((gp >= 0) !== (gq >= 0)) {
      const t = gp / (gp - gq);
      out.push(px + t * (qx - px), py + t * (qy - py));
    }
    if (gq >= 0) out.push(qx, qy);
    px = qx; py = qy; gp = gq;
  }
  return out;
}

const INSIDE = 1, OUTSIDE = 0, BORDER = 2;

/** Even-odd test of point (x, y) against a closed chain. */
function insideChain(p: number[], x: number, y: number): boolean {
  let inside = false;
  const n = p.length / 2;
  for (let i = 0, j = n - 1; i < n; j = i++) {
    const xi = p[2 * i], yi = p[2 * i + 1], xj = p[2 * j], yj = p[2 * j + 1];
    if ((yi > y) !== (yj > y) && x < ((xj - xi) * (y - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

/**
 * A 128 × 128 grid over the ring's box: cells its edges pass through (and their neighbours) are
 * BORDER, the others wholly INSIDE or OUTSIDE (by their centre). The
 * returned function says which a box is: INSIDE or OUTSIDE only when every
 * cell under it is, and the same.
 */
function ringCells(chain: number[], x0: number, y0: number, x1: number, y1: number): (a: number, b: number, c: number, d: number) => number {
  const g = 128;
  const sx = Math.max(x1 - x0, 1e-300) / g, sy = Math.max(y1 - y0, 1e-300) / g;
  const ci = (x: number) => Math.floor((x - x0) / sx), cj = (y: number) => Math.floor((y - y0) / sy);
  const clampI = (i: number) => Math.min(g - 1, Math.max(0, i));
  const state = new Uint8Array(g * g);
  const n = chain.length / 2;
  for (let k = 0; k < n; k++) {
    const l = (k + 1) % n;
    const ax = chain[2 * k], ay = chain[2 * k + 1], bx = chain[2 * l], by = chain[2 * l + 1];
    // walk the edge in half-cell steps, marking each cell and its neighbours: the
    // margin covers what the steps and rounding at a cell's edge could miss
    const steps = Math.ceil(Math.max(Math.abs(bx - ax) / sx, Math.abs(by - ay) / sy) * 2) + 1;
    for (let t = 0; t <= steps; t++) {
      const i = ci(ax + ((bx - ax) * t) / steps), j = cj(ay + ((by - ay) * t) / steps);
      for (let jj = clampI(j - 1); jj <= clampI(j + 1); jj++) for (let ii = clampI(i - 1); ii <= clampI(i + 1); ii++) state[jj * g + ii] = BORDER;
    }
  }
  for (let j = 0; j < g; j++) {
    for (let i = 0; i < g; i++) {
      if (state[j * g + i] !== BORDER) state[j * g + i] = insideChain(chain, x0 + (i + 0.5) * sx, y0 + (j + 0.5) * sy) ? INSIDE : OUTSIDE;
    }
  }
  return (a, b, c, d) => {
    if (c < x0 || a > x1 || d < y0 || b > y1) return OUTSIDE;
    const i0 = ci(a), i1 = ci(c), j0 = cj(b), j1 = cj(d);
    if (i0 < 0 || j0 < 0 || i1 >= g || j1 >= g) return BORDER; // sticks out of the ring's box: clip it
    const first = state[j0 * g + i0];
    if (first === BORDER) return BORDER;
    for (let j = j0; j <= j1; j++) for (let i = i0; i <= i1; i++) if (state[j * g + i] !== first) return BORDER;
    return first;
  };
}

/** A polygon ring as a closed counter-clockwise chain relative to its first vertex (last vertex dropped if it repeats the first). */
function ringChain(ring: XY[]): { chain: number[]; ox: number; oy: number } {
  let n = ring.length;
  if (n > 1 && ring[0][0] === ring[n - 1][0] && ring[0][1] === ring[n - 1][1]) n--;
  const ox = n ? ring[0][0] : 0, oy = n ? ring[0][1] : 0;
  const chain: number[] = [];
  for (let i = 0; i < n; i++) chain.push(ring[i][0] - ox, ring[i][1] - oy);
  if (moments(chain)[0] < 0) {
    const rev: number[] = [];
    for (let i = n - 1; i >= 0; i--) rev.push(chain[2 * i], chain[2 * i + 1]);
    return { chain: rev, ox, oy };
  }
  return { chain, ox, oy };
}

/**
 * Area, surface area and cut/fill volumes against `level` inside a polygon,
 * exact on the mesh.
 *
 * @param meshes  the triangles (tiles) to read
 * @param ring    (k) polygon vertices, tileset frame, either orientation; simple
 * @param level   reference height (m)
 * @param index   a triangleIndex of the same meshes (built if absent)
 */
export function measurePolygon(meshes: TriangleMesh[], ring: XY[], level: number, index: Candidates = triangleIndex(meshes)): PolygonMeasure {
  const { chain, ox, oy } = ringChain(ring);
  const area = Math.abs(moments(chain)[0]);
  let covered = 0, surfaceArea = 0, above = 0, below = 0;
  if (chain.length >= 6) {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let i = 0; i < chain.length; i += 2) {
      x0 = Math.min(x0, chain[i]); x1 = Math.max(x1, chain[i]);
      y0 = Math.min(y0, chain[i + 1]); y1 = Math.max(y1, chain[i + 1]);
    }
    const c = new Float64Array(9);
    const cellsOf = ringCells(chain, x0, y0, x1, y1);
    index(x0 + ox, y0 + oy, x1 + ox, y1 + oy, (k, f) => {
      corners(meshes[k], f, ox, oy, c);
      const [a, b, cc, sign] = plane(c);
      if (sign === 0) return;
      // away from the ring's edges a triangle is wholly in or out: no clipping
      const where = cellsOf(Math.min(c[0], c[3], c[6]), Math.min(c[1], c[4], c[7]), Math.max(c[0], c[3], c[6]), Math.max(c[1], c[4], c[7]));
      if (where === OUTSIDE) return;
      let piece: number[];
      if (where === INSIDE) {
        piece = sign > 0 ? [c[0], c[1], c[3], c[4], c[6], c[7]] : [c[0], c[1], c[6], c[7], c[3], c[4]];
      } else {
        piece = chain;
        for (const [p, q] of EDGES) {
          piece = clipHalf(piece, (x, y) => sign * edgeFn(c, p, q, x, y));
          if (piece.length < 6) return;
        }
      }
      const [pa] = moments(piece);
      if (pa <= 0) return;
      covered += pa;
      surfaceArea += pa * Math.sqrt(1 + a * a + b * b);
      const d = cc - level;
      above += integral(clipHalf(piece, (x, y) => a * x + b * y + d), a, b, d);
      below += integral(clipHalf(piece, (x, y) => -a * x - b * y - d), -a, -b, -d);
    });
  }
  return { area, covered, surfaceArea, above: Math.max(above, 0), below: Math.max(below, 0), level };
}
