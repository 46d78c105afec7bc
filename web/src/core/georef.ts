// The map back from a georeferenced tileset's earth-centred frame F to the
// projected frame the viewer draws in (docs/contracts.md §3,
// `asset.extras.isohypse.georef.backMap`). Twin of
// server/isohypse/tiling/georef.py `monomials` and
// server/isohypse/render/tileset.py `BackMap`: same terms, same order.

/** `asset.extras.isohypse.georef.backMap`. */
export interface BackMapJson {
  degree: number;
  unit: number;
  x: number[];
  y: number[];
  residual?: number;
  /** `georef.frameStep`: F positions are snapped to it first (seam vertices map alike to the bit). */
  step?: [number, number, number];
}

/** A checked back-map, or null when `doc` is not one. */
export function parseBackMap(doc: unknown, frameStep?: unknown): BackMapJson | null {
  const d = doc as Partial<BackMapJson> | null | undefined;
  if (!d || !Number.isInteger(d.degree) || typeof d.unit !== "number" || !(d.unit > 0)) return null;
  const k = termCount(d.degree as number);
  const ok = (a: unknown): a is number[] => Array.isArray(a) && a.length === k && a.every(Number.isFinite);
  if ((d.degree as number) < 1 || (d.degree as number) > 8 || !ok(d.x) || !ok(d.y)) return null;
  const st = Array.isArray(frameStep) && frameStep.length === 3 && frameStep.every((v) => Number.isFinite(v) && v > 0)
    ? (frameStep as [number, number, number]) : undefined;
  return { degree: d.degree as number, unit: d.unit, x: d.x, y: d.y, residual: d.residual, step: st };
}

/** Number of terms of a back-map of `degree`. */
export function termCount(degree: number): number {
  let n = 0;
  for (let k = 0; k < 3; k++) if (degree - k >= 0) n += ((degree - k + 1) * (degree - k + 2)) / 2;
  return n;
}

/**
 * Tileset-local projected x, y (metres) of F positions, in float64.
 *
 * Terms (u, v, w = F / unit): w^k u^i v^j for k = 0, 1, 2 and
 * i + j <= degree - k, by k, then total degree, then falling power of u.
 *
 * @param map the back-map
 * @param f (n * 3) F positions, z up, metres
 * @returns (n * 2) x, y
 */
export function applyBackMap(map: BackMapJson, f: ArrayLike<number>): Float64Array {
  const n = Math.floor(f.length / 3);
  const out = new Float64Array(n * 2);
  const deg = map.degree;
  for (let i = 0; i < n; i++) {
    const s = map.step;
    const fx = s ? Math.round(f[3 * i] / s[0]) * s[0] : f[3 * i];
    const fy = s ? Math.round(f[3 * i + 1] / s[1]) * s[1] : f[3 * i + 1];
    const fz = s ? Math.round(f[3 * i + 2] / s[2]) * s[2] : f[3 * i + 2];
    const u = fx / map.unit, v = fy / map.unit, w = fz / map.unit;
    let x = 0, y = 0, k = 0;
    for (let p = 0; p < 3; p++) {
      const b = w ** p;
      const top = deg - p;
      for (let d = 0; d <= top; d++) {
        for (let j = 0; j <= d; j++) {
          const t = b * u ** (d - j) * v ** j;
          x += map.x[k] * t;
          y += map.y[k] * t;
          k++;
        }
      }
    }
    out[2 * i] = x;
    out[2 * i + 1] = y;
  }
  return out;
}
