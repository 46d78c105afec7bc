// The error bound every read-off states (pick, profile, measurement).
// Python twin: server/isohypse/readoff/error.py (tests/vectors/readoff.json).
//
// A tile's heights are the source heights within its vertical error, but its
// vertices also moved horizontally onto the quantisation grid (up to the
// build's largest horizontal deviation, 4.9 cm for the default 6.9 cm step).
// Read at a fixed x, y, a vertex moved by d on a slope s changes the height
// there by up to d * s: on a 1:1 alpine slope that is 50 times the 1 mm
// vertical error. The slope that counts is the steepest around the triangle
// the value is read on (its vertices' steepest incident slopes), since the
// source triangle under the point can be a neighbour of the drawn one.

/** What a read-off's heights are within, and where that comes from. */
export interface ReadoffError {
  /** Tile level the value was read at (0 = root; the leaves are full resolution). */
  level: number;
  /** Vertical error of that tile (m): its measured deviation from the source. */
  vertical: number;
  /** Largest horizontal deviation of a decoded vertex from the source (m). */
  horizontal: number;
  /** Steepest slope (rise over run) around the triangle(s) read. */
  slope: number;
  /** vertical + horizontal * slope (m): the height read is within this of the source. */
  bound: number;
}

/** The bound: vertical + horizontal * slope (m). */
export function readoffBound(vertical: number, horizontal: number, slope: number): number {
  return vertical + horizontal * slope;
}

export function readoffError(level: number, vertical: number, horizontal: number, slope: number): ReadoffError {
  return { level, vertical, horizontal, slope, bound: readoffBound(vertical, horizontal, slope) };
}

/** asset.extras.isohypse as far as the horizontal error needs it. */
export interface QuantisationMeta {
  quantization?: { step?: number[] };
  summary?: { max_leaf_horizontal_error_m?: number };
}

/**
 * Largest horizontal deviation of a decoded vertex from the source (m): the
 * build's measured figure, else half the grid cell's diagonal (the most that
 * rounding to the grid can move a vertex), else 0 for tilesets that store
 * unquantised positions.
 */
export function horizontalError(meta: QuantisationMeta | null | undefined): number {
  const measured = meta?.summary?.max_leaf_horizontal_error_m;
  if (typeof measured === "number" && Number.isFinite(measured) && measured >= 0) return measured;
  const step = meta?.quantization?.step;
  if (Array.isArray(step) && step.length >= 2 && Number.isFinite(step[0]) && Number.isFinite(step[1])) {
    return 0.5 * Math.hypot(step[0], step[1]);
  }
  return 0;
}
