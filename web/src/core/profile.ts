// An elevation profile (core/measure measureLine) as the chart and the CSV
// need it: value at a distance, the nearest profile point to a map position,
// axis ticks, CSV text. Engine-free.
import type { LineMeasure, ProfilePoint } from "./measure";
import type { ReadoffError } from "./readoff";

/** The point of the profile at horizontal distance d (interpolated inside a piece), or null in a gap. */
export function atDistance(m: LineMeasure, d: number): ProfilePoint | null {
  for (const run of m.runs) {
    if (run.length === 0 || d < run[0].d || d > run[run.length - 1].d) continue;
    let lo = 0, hi = run.length - 1;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (run[mid].d <= d) lo = mid; else hi = mid;
    }
    const a = run[lo], b = run[hi];
    const t = b.d > a.d ? (d - a.d) / (b.d - a.d) : 0;
    const mix = (u: number, v: number) => u + t * (v - u);
    return { d, x: mix(a.x, b.x), y: mix(a.y, b.y), z: mix(a.z, b.z), s: mix(a.s, b.s) };
  }
  return null;
}

/** Horizontal distance along the profile of the point nearest to (x, y), and how far (m) that is from it. */
export function nearestDistance(m: LineMeasure, x: number, y: number): { d: number; off: number } | null {
  let best: { d: number; off: number } | null = null;
  for (const run of m.runs) {
    for (let i = 0; i + 1 < run.length; i++) {
      const a = run[i], b = run[i + 1];
      const ex = b.x - a.x, ey = b.y - a.y;
      const l2 = ex * ex + ey * ey;
      const t = l2 > 0 ? Math.min(1, Math.max(0, ((x - a.x) * ex + (y - a.y) * ey) / l2)) : 0;
      const off = Math.hypot(a.x + t * ex - x, a.y + t * ey - y);
      if (!best || off < best.off) best = { d: a.d + t * (b.d - a.d), off };
    }
  }
  return best;
}

/** Round tick values (1, 2, 5 × 10^k) inside [lo, hi], the step giving the nearest to `count` steps. */
export function niceTicks(lo: number, hi: number, count = 5): number[] {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / Math.max(1, count);
  const p = 10 ** Math.floor(Math.log10(raw));
  const span = hi - lo;
  let step = p;
  for (const k of [1, 2, 5, 10]) if (Math.abs(span / (k * p) - count) < Math.abs(span / step - count)) step = k * p;
  const out: number[] = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

/** Elevation range of the profile (and the sea level, so its line is always on the chart). */
export function elevationRange(m: LineMeasure, seaLevel: number): [number, number] {
  let lo = seaLevel, hi = seaLevel;
  for (const run of m.runs) for (const p of run) { lo = Math.min(lo, p.z); hi = Math.max(hi, p.z); }
  if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
  const pad = 0.05 * (hi - lo);
  return [lo - pad, hi + pad];
}

/**
 * The profile as CSV: one row per profile point (path vertices and every
 * triangle edge crossed), runs separated by an empty row where the path
 * leaves the surface; a header comment states the error bound and level.
 */
export function profileCsv(m: LineMeasure, seaLevel: number, error: ReadoffError | null, units = "m"): string {
  const lines: string[] = [];
  if (error) {
    lines.push(`# heights within ${error.bound.toPrecision(4)} ${units} of the source (level ${error.level}: vertical ${error.vertical.toPrecision(4)} + horizontal ${error.horizontal.toPrecision(4)} x slope ${error.slope.toPrecision(4)})`);
  }
  lines.push(`# horizontal ${m.horizontal.toFixed(4)} ${units}, over the surface ${m.covered.toFixed(4)}, along the surface ${m.surface.toFixed(4)}`);
  lines.push("distance,x,y,z,h,surface_distance");
  m.runs.forEach((run, k) => {
    if (k > 0) lines.push("");
    for (const p of run) {
      lines.push([p.d.toFixed(4), p.x.toFixed(4), p.y.toFixed(4), p.z.toFixed(4), (p.z - seaLevel).toFixed(4), p.s.toFixed(4)].join(","));
    }
  });
  return lines.join("\n") + "\n";
}
