import { describe, expect, it } from "vitest";
import { Matrix4, OrthographicCamera, PerspectiveCamera, Vector3 } from "three";
import annotations from "../../schema/annotations.json";
import {
  CATEGORIES, MARK_STYLE, applyAffine, distToSegment, frameBounds, hitTest, labelAnchor, labelRect, markBounds, markColour,
  pathVertices, placeLabels, pointInPolygon, projectInto, pushDecimated, rectsOverlap, screenAffine, screenBounds, segmentSteps, unionBounds,
  type Projector, type ScreenMark,
} from "../src/core/marks";
import { FOV_DEG } from "../src/core/params";

function projectorOf(cam: OrthographicCamera | PerspectiveCamera, origin: [number, number, number], w: number, h: number): Projector {
  cam.updateMatrixWorld(true);
  cam.updateProjectionMatrix();
  const m = new Matrix4().multiplyMatrices(cam.projectionMatrix, cam.matrixWorldInverse);
  return { m: m.elements, origin, width: w, height: h };
}

describe("style", () => {
  it("comes from schema/annotations.json", () => {
    expect(MARK_STYLE.pointRadiusPx).toBe(annotations.style.pointRadiusPx);
    expect(CATEGORIES.map((c) => c.id)).toEqual(annotations.categories.map((c) => c.id));
  });

  it("colours a mark by its category, else its own colour, else the default category", () => {
    expect(markColour({ category: "error" })).toBe("#d1242f");
    expect(markColour({ category: "nope", colour: "#ABCDEF" })).toBe("#abcdef");
    expect(markColour({ category: "nope", colour: "red" })).toBe("#1f6feb");
  });
});

describe("projection", () => {
  it("matches three's Vector3.project for perspective and orthographic cameras", () => {
    const origin: [number, number, number] = [780000, 3260000, 0];
    const persp = new PerspectiveCamera(FOV_DEG, 640 / 400, 1, 100000);
    persp.position.set(100, -3000, 2000);
    persp.lookAt(0, 0, 0);
    const ortho = new OrthographicCamera(-500, 500, 300, -300, 0, 10000);
    ortho.position.set(10, 20, 5000);
    ortho.lookAt(10, 20, 0);
    for (const cam of [persp, ortho]) {
      const p = projectorOf(cam, origin, 640, 400);
      for (const q of [[780010, 3260020, 5], [779800, 3260300, -30], [780400, 3259900, 12.5]]) {
        const v = new Vector3(q[0] - origin[0], q[1] - origin[1], q[2]).project(cam);
        const out = new Float64Array(3);
        const ok = projectInto(p, q[0], q[1], q[2], out);
        expect(ok).toBe(v.z >= -1 && v.z <= 1);
        expect(out[0]).toBeCloseTo(((v.x + 1) / 2) * 640, 6);
        expect(out[1]).toBeCloseTo(((1 - v.y) / 2) * 400, 6);
      }
    }
  });

  it("refuses points behind a perspective camera, and screenBounds then says so", () => {
    const cam = new PerspectiveCamera(FOV_DEG, 1, 1, 1000);
    cam.position.set(0, 0, 10);
    cam.lookAt(0, 0, 0);
    const p = projectorOf(cam, [0, 0, 0], 100, 100);
    expect(projectInto(p, 0, 0, 20, new Float64Array(3))).toBe(false);
    expect(screenBounds(p, [[-1, -1, 0], [1, 1, 20]])).toBeNull();
    const r = screenBounds(p, [[-1, -1, 0], [1, 1, 0]])!;
    expect(r.x0).toBeLessThan(50);
    expect(r.x1).toBeGreaterThan(50);
  });
});

describe("boxes", () => {
  it("bounds and unions", () => {
    const b = markBounds([[1, 5, -2], [3, 2, 7], [0, 4, 1]]);
    expect(b).toEqual([[0, 2, -2], [3, 5, 7]]);
    expect(unionBounds([b, [[-1, 3, 0], [1, 9, 1]]])).toEqual([[-1, 2, -2], [3, 9, 7]]);
    expect(unionBounds([])).toBeNull();
    expect(rectsOverlap({ x0: 0, y0: 0, x1: 10, y1: 10 }, { x0: 10, y0: 0, x1: 20, y1: 10 })).toBe(false);
    expect(rectsOverlap({ x0: 0, y0: 0, x1: 10, y1: 10 }, { x0: 9, y0: 9, x1: 20, y1: 20 })).toBe(true);
  });

  it("frames bounds: the box fits the canvas with the margin, at any heading", () => {
    const b: [[number, number, number], [number, number, number]] = [[0, 0, 0], [1000, 500, 10]];
    const f = frameBounds(b, 800, 400, 0, 0.1);
    expect(f.target).toEqual([500, 250, 5]);
    const mpp = (2 * f.distance * Math.tan((FOV_DEG * Math.PI) / 360)) / 400;
    expect(mpp).toBeCloseTo((1000 / 800) * 1.2, 9);
    const turned = frameBounds(b, 800, 400, 90, 0.1);
    const mpp90 = (2 * turned.distance * Math.tan((FOV_DEG * Math.PI) / 360)) / 400;
    expect(mpp90).toBeCloseTo((1000 / 400) * 1.2, 9);
    const point = frameBounds([[5, 5, 5], [5, 5, 5]], 100, 100, 0, 0, 50);
    expect((2 * point.distance * Math.tan((FOV_DEG * Math.PI) / 360)) / 100).toBeCloseTo(0.5, 9);
  });
});

describe("densification", () => {
  it("cuts into powers of two no longer than the step, capped", () => {
    expect(segmentSteps(5)).toBe(1);
    expect(segmentSteps(8)).toBe(1);
    expect(segmentSteps(9)).toBe(2);
    expect(segmentSteps(100)).toBe(16);
    expect(segmentSteps(1e6)).toBe(256);
    expect(segmentSteps(NaN)).toBe(1);
  });

  it("drops screen vertices within a pixel of the last kept, never a path's end", () => {
    const run: number[] = [];
    pushDecimated(run, 10, 10, 1);
    pushDecimated(run, 10.4, 10.3, 1);
    pushDecimated(run, 12, 10, 1);
    pushDecimated(run, 12.2, 10.1, 1, true);
    expect(run).toEqual([10, 10, 12, 10, 12.2, 10.1]);
  });

  it("closes a polygon's path, not a polyline's", () => {
    const c: [number, number, number][] = [[0, 0, 0], [1, 0, 0], [1, 1, 0]];
    expect(pathVertices("polygon", c)).toHaveLength(4);
    expect(pathVertices("polyline", c)).toHaveLength(3);
  });
});

describe("hit testing", () => {
  it("distance to a segment and point in polygon", () => {
    expect(distToSegment(5, 3, 0, 0, 10, 0)).toBeCloseTo(3);
    expect(distToSegment(-4, 3, 0, 0, 10, 0)).toBeCloseTo(5);
    expect(distToSegment(1, 1, 2, 2, 2, 2)).toBeCloseTo(Math.SQRT2);
    const ring = [0, 0, 10, 0, 10, 10, 0, 10];
    expect(pointInPolygon(5, 5, ring)).toBe(true);
    expect(pointInPolygon(15, 5, ring)).toBe(false);
    const concave = [0, 0, 10, 0, 10, 10, 5, 2, 0, 10];
    expect(pointInPolygon(5, 8, concave)).toBe(false);
    expect(pointInPolygon(2, 2, concave)).toBe(true);
  });

  it("prefers points, then lines, then the topmost polygon", () => {
    const marks: ScreenMark[] = [
      { index: 0, kind: "polygon", runs: [[0, 0, 100, 0, 100, 100, 0, 100]], closed: true },
      { index: 1, kind: "polygon", runs: [[40, 40, 60, 40, 60, 60, 40, 60]], closed: true },
      { index: 2, kind: "polyline", runs: [[0, 50, 100, 50]] },
      { index: 3, kind: "point", runs: [[58, 58]] },
    ];
    expect(hitTest(marks, 53, 53)).toBe(3);
    expect(hitTest(marks, 20, 51)).toBe(2);
    expect(hitTest(marks, 45, 45)).toBe(1);
    expect(hitTest(marks, 10, 10)).toBe(0);
    expect(hitTest(marks, 200, 200)).toBe(-1);
    // the closing edge of a closed ring counts as outline
    expect(hitTest([{ index: 7, kind: "polygon", runs: [[0, 0, 10, 0, 10, 10]], closed: true }], 5, 5.5, 1)).toBe(7);
    // a partly hidden polygon (not closed) has no interior to hit
    expect(hitTest([{ index: 8, kind: "polygon", runs: [[0, 0, 100, 0, 100, 100]] }], 80, 30)).toBe(-1);
  });
});

describe("labels", () => {
  it("anchors: a point's vertex, a line's middle by length, a polygon's centroid", () => {
    expect(labelAnchor("point", [[1, 2, 3]])).toEqual([1, 2, 3]);
    expect(labelAnchor("polyline", [[0, 0, 0], [10, 0, 10], [10, 30, 40]])).toEqual([10, 10, 20]);
    const a = labelAnchor("polygon", [[780000, 3260000, 1], [780030, 3260000, 2], [780030, 3260030, 3], [780000, 3260030, 6]]);
    expect(a[0]).toBeCloseTo(780015, 6);
    expect(a[1]).toBeCloseTo(3260015, 6);
    expect(a[2]).toBeCloseTo(3, 9);
    // an L: the area centroid, not the vertex mean
    const l = labelAnchor("polygon", [[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]]);
    expect(l[0]).toBeCloseTo(5 / 6, 9);
    expect(l[1]).toBeCloseTo(5 / 6, 9);
  });

  it("a label's box sits at the offset, padded", () => {
    const r = labelRect(100, 100, 40);
    const s = MARK_STYLE;
    expect(r.x0).toBe(100 + s.labelOffsetPx[0] - s.labelPaddingPx);
    expect(r.x1).toBe(100 + s.labelOffsetPx[0] + 40 + s.labelPaddingPx);
    expect((r.y0 + r.y1) / 2).toBe(100 + s.labelOffsetPx[1]);
    expect(r.y1 - r.y0).toBe(s.labelFontPx + 2 * s.labelPaddingPx);
  });

  it("places greedily in order, skipping overlaps, furniture and the edges", () => {
    const bounds = { x0: 0, y0: 0, x1: 400, y1: 300 };
    const cands = [
      { index: 0, ax: 100, ay: 100, width: 50 },
      { index: 1, ax: 110, ay: 102, width: 50 }, // overlaps 0
      { index: 2, ax: 100, ay: 140, width: 50 },
      { index: 3, ax: 390, ay: 100, width: 50 }, // past the right edge
      { index: 4, ax: 10, ay: 280, width: 50 }, // under the scale bar
      { index: 5, ax: 200, ay: 200, width: 30 },
    ];
    const furniture = [{ x0: 0, y0: 260, x1: 130, y1: 300 }];
    const placed = placeLabels(cands, furniture, bounds);
    expect(placed.map((p) => p.index)).toEqual([0, 2, 5]);
    for (let i = 0; i < placed.length; i++) {
      for (let j = i + 1; j < placed.length; j++) expect(rectsOverlap(placed[i].rect, placed[j].rect)).toBe(false);
    }
    expect(placeLabels(cands, furniture, bounds, 2).map((p) => p.index)).toEqual([0, 2]);
  });

  it("never overlaps among thousands of random candidates (the grid finds neighbours across cells)", () => {
    let seed = 1;
    const rnd = () => ((seed = (seed * 16807) % 2147483647) / 2147483647);
    const cands = Array.from({ length: 3000 }, (_, i) => ({ index: i, ax: rnd() * 1000, ay: rnd() * 700, width: 10 + rnd() * 150 }));
    const placed = placeLabels(cands, [], { x0: 0, y0: 0, x1: 1000, y1: 700 });
    expect(placed.length).toBeGreaterThan(50);
    for (let i = 0; i < placed.length; i++) {
      for (let j = i + 1; j < placed.length; j++) expect(rectsOverlap(placed[i].rect, placed[j].rect)).toBe(false);
    }
    // stable: the same input places the same labels
    expect(placeLabels(cands, [], { x0: 0, y0: 0, x1: 1000, y1: 700 })).toEqual(placed);
  });
});

describe("screenAffine", () => {
  const origin: [number, number, number] = [1000, 2000, 0];
  const ortho = (x: number, y: number, halfHeight: number, heading: number) => {
    const cam = new OrthographicCamera(-halfHeight * 1.6, halfHeight * 1.6, halfHeight, -halfHeight, 0.1, 1000);
    cam.position.set(x, y, 100);
    cam.up.set(Math.sin(heading), Math.cos(heading), 0);
    cam.lookAt(x, y, 0);
    return projectorOf(cam, origin, 640, 400);
  };
  const pts = [[1000, 2000, 5], [1040, 1990, 0], [970, 2030, 12], [1010, 2011, 3]];
  const moved = (a: Projector, b: Projector, centre: number[]) => {
    const t = screenAffine(a, b, centre, 10)!;
    expect(t).not.toBeNull();
    const pa = new Float64Array(3), pb = new Float64Array(3);
    for (const p of pts) {
      projectInto(a, p[0], p[1], p[2], pa);
      projectInto(b, p[0], p[1], p[2], pb);
      const [x, y] = applyAffine(t, pa[0], pa[1]);
      expect(x).toBeCloseTo(pb[0], 6);
      expect(y).toBeCloseTo(pb[1], 6);
    }
    return t;
  };

  it("maps a top-down orthographic view's old pixels exactly onto the new ones (pan, zoom, heading)", () => {
    const a = ortho(5, -3, 50, 0);
    expect(moved(a, ortho(12, 4, 50, 0), [1005, 1997, 0]).slice(0, 4)).toEqual([1, 0, 0, 1].map((v) => expect.closeTo(v, 9)));
    moved(a, ortho(-20, 8, 35, 0), [1000, 2000, 0]);
    moved(a, ortho(2, 1, 60, 0.7), [1002, 2001, 0]);
  });

  it("answers null where a fitting point leaves the view's depth range", () => {
    const cam = new PerspectiveCamera(FOV_DEG, 1.6, 0.1, 1000);
    cam.position.set(0, -50, 30);
    cam.lookAt(0, 0, 0);
    const p = projectorOf(cam, origin, 640, 400);
    expect(screenAffine(p, p, [1000, 2000 - 80, 0], 10)).toBeNull();
    expect(screenAffine(p, p, [1000, 2000, 0], 10)).toEqual([1, 0, 0, 1, 0, 0].map((v) => expect.closeTo(v, 9)));
  });
});
