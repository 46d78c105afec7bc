// Where to put the camera to show a mark: its bounds centred, with a margin,
// never closer than a small part of the dataset (a point has no extent).
import { FOV_DEG, type View } from "../core/params";
import type { Vertex } from "./api";

/** [[xmin, ymin, zmin], [xmax, ymax, zmax]] of vertices (n >= 1). */
export function bounds(coords: readonly Vertex[]): [Vertex, Vertex] {
  const lo: Vertex = [Infinity, Infinity, Infinity];
  const hi: Vertex = [-Infinity, -Infinity, -Infinity];
  for (const v of coords) {
    for (let i = 0; i < 3; i++) {
      lo[i] = Math.min(lo[i], v[i]);
      hi[i] = Math.max(hi[i], v[i]);
    }
  }
  return [lo, hi];
}

/**
 * The view that frames a mark: target at the centre of its bounds, distance
 * such that the larger side spans about 60 % of the picture's shorter side
 * (any heading), at least `minSize` metres across (a point has no extent).
 *
 * @param aspect the canvas' width over its height
 */
export function flyToView(coords: readonly Vertex[], minSize: number, aspect = 1): Pick<View, "target" | "distance"> {
  const [lo, hi] = bounds(coords);
  const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], minSize);
  const half = (FOV_DEG * Math.PI) / 360;
  // the picture's height is 2 d tan(half) and its width that times the aspect
  const height = size / Math.min(1, aspect > 0 ? aspect : 1);
  return {
    target: [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2],
    distance: height / 0.6 / (2 * Math.tan(half)),
  };
}
