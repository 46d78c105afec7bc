// Touch gesture maths (pure, unit-tested): what two fingers moving from one
// pair of positions to the next mean for the camera, which of the two
// two-finger gestures (pinch-and-twist, or the vertical tilt drag) a touch
// is, and when a press is a long press.

export interface Pt {
  x: number;
  y: number;
}

/** One step of a two-finger gesture, from positions (a0, b0) to (a1, b1). */
export interface PinchStep {
  /** Midpoint of the fingers before and after (canvas px). */
  from: Pt;
  to: Pt;
  /** Finger distance after / before: above 1 when they spread (zoom in). */
  scale: number;
  /**
   * Twist of the line between the fingers in degrees, clockwise on screen
   * positive (canvas y points down), in (-180, 180].
   */
  twist: number;
  /** Vertical move both fingers share (px, down positive): the tilt drag. */
  dy: number;
}

export const midpoint = (a: Pt, b: Pt): Pt => ({ x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 });

const dist = (a: Pt, b: Pt): number => Math.hypot(b.x - a.x, b.y - a.y);

/** Angle difference wrapped into (-180, 180]. */
export function wrapDeg(d: number): number {
  const w = ((((d + 180) % 360) + 360) % 360) - 180;
  return w === -180 ? 180 : w;
}

export function pinchStep(a0: Pt, b0: Pt, a1: Pt, b1: Pt): PinchStep {
  const d0 = dist(a0, b0);
  const d1 = dist(a1, b1);
  // Fingers on top of each other carry no scale or angle: leave both alone.
  const degenerate = d0 < 1e-6 || d1 < 1e-6;
  const angle = (p: Pt, q: Pt) => (Math.atan2(q.y - p.y, q.x - p.x) * 180) / Math.PI;
  const da = a1.y - a0.y;
  const db = b1.y - b0.y;
  return {
    from: midpoint(a0, b0),
    to: midpoint(a1, b1),
    scale: degenerate ? 1 : d1 / d0,
    twist: degenerate ? 0 : wrapDeg(angle(a1, b1) - angle(a0, b0)),
    // Only what both fingers do alike: opposite vertical moves are a pinch.
    dy: Math.sign(da) === Math.sign(db) ? Math.sign(da) * Math.min(Math.abs(da), Math.abs(db)) : 0,
  };
}

export type TwoFingerMode = "pending" | "pinch" | "tilt";

/**
 * Which gesture two fingers make, from where they went down (a0, b0) to
 * where they are (a1, b1). "pending" until both have moved `threshold` px
 * (so the first jitter decides nothing); then "tilt" when both went the
 * same way vertically, mostly vertically, side by side (the line between
 * them within 45 degrees of horizontal) and without spreading or twisting
 * much; else "pinch" (pan, zoom and twist together). Callers lock the
 * answer for the rest of the touch.
 */
export function classifyTwoFinger(a0: Pt, b0: Pt, a1: Pt, b1: Pt, threshold = 10): TwoFingerMode {
  const ma = dist(a0, a1);
  const mb = dist(b0, b1);
  // Each finger's moves arrive as events of their own: wait for both, unless
  // one moves far on its own (a pinch or twist about a finger held still).
  if (Math.min(ma, mb) < threshold && Math.max(ma, mb) < 3 * threshold) return "pending";
  const s = pinchStep(a0, b0, a1, b1);
  const side = Math.abs(b0.x - a0.x) >= Math.abs(b0.y - a0.y);
  const vertical = (p: Pt, q: Pt) => Math.abs(q.y - p.y) > 2 * Math.abs(q.x - p.x);
  const spread = Math.abs(dist(a1, b1) - dist(a0, b0));
  const together = Math.abs(s.dy) > threshold * 0.75 && vertical(a0, a1) && vertical(b0, b1);
  if (side && together && spread < Math.abs(s.dy) * 0.5 && Math.abs(s.twist) < 10) return "tilt";
  return "pinch";
}

/** A press still counts as one (for a tap or a long press) while it stays within this (CSS px). */
export const PRESS_SLOP_PX = 6;
export const LONG_PRESS_MS = 500;

/** True while a finger pressed at `start` and now at `now` has not moved off its press. */
export function withinSlop(start: Pt, now: Pt, slop = PRESS_SLOP_PX): boolean {
  return dist(start, now) <= slop;
}
