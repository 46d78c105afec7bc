import { describe, expect, it } from "vitest";
import { classifyTwoFinger, midpoint, pinchStep, withinSlop, wrapDeg } from "../src/core/gestures";

const p = (x: number, y: number) => ({ x, y });

describe("pinchStep", () => {
  it("spreading fingers scale by the distance ratio about the midpoint", () => {
    const s = pinchStep(p(100, 100), p(200, 100), p(50, 100), p(250, 100));
    expect(s.scale).toBeCloseTo(2, 12);
    expect(s.twist).toBeCloseTo(0, 12);
    expect(s.from).toEqual(p(150, 100));
    expect(s.to).toEqual(p(150, 100));
    expect(s.dy).toBe(0);
  });

  it("a clockwise twist on screen (y down) is positive", () => {
    // b goes from east of a to south of a: a quarter turn clockwise as seen
    const s = pinchStep(p(0, 0), p(100, 0), p(0, 0), p(0, 100));
    expect(s.twist).toBeCloseTo(90, 12);
    expect(s.scale).toBeCloseTo(1, 12);
    const back = pinchStep(p(0, 0), p(0, 100), p(0, 0), p(100, 0));
    expect(back.twist).toBeCloseTo(-90, 12);
  });

  it("twist across the +-180 line stays small", () => {
    // line pointing west, turned 10 degrees either way
    const r = 100;
    const at = (deg: number) => p(r * Math.cos((deg * Math.PI) / 180), r * Math.sin((deg * Math.PI) / 180));
    expect(pinchStep(p(0, 0), at(175), p(0, 0), at(-175)).twist).toBeCloseTo(10, 9);
    expect(pinchStep(p(0, 0), at(-175), p(0, 0), at(175)).twist).toBeCloseTo(-10, 9);
  });

  it("the shared vertical move is what both fingers do alike", () => {
    expect(pinchStep(p(0, 0), p(100, 0), p(0, 30), p(100, 20)).dy).toBe(20);
    expect(pinchStep(p(0, 0), p(100, 0), p(0, -30), p(100, -50)).dy).toBe(-30);
    // opposite vertical moves: a pinch, no tilt
    expect(pinchStep(p(0, 0), p(0, 100), p(0, -20), p(0, 120)).dy).toBe(0);
  });

  it("fingers on one spot change neither scale nor angle", () => {
    const s = pinchStep(p(5, 5), p(5, 5), p(10, 10), p(20, 10));
    expect(s.scale).toBe(1);
    expect(s.twist).toBe(0);
    expect(s.to).toEqual(midpoint(p(10, 10), p(20, 10)));
  });
});

describe("classifyTwoFinger", () => {
  const a0 = p(100, 400);
  const b0 = p(250, 400);

  it("waits until both fingers have moved", () => {
    expect(classifyTwoFinger(a0, b0, p(103, 402), p(252, 398))).toBe("pending");
    // one finger's event came first: not yet a pinch
    expect(classifyTwoFinger(a0, b0, a0, p(250, 385))).toBe("pending");
    // one finger moving far alone about the other held still: a pinch
    expect(classifyTwoFinger(a0, b0, a0, p(290, 400))).toBe("pinch");
  });

  it("side by side fingers going up together tilt", () => {
    expect(classifyTwoFinger(a0, b0, p(101, 360), p(251, 362))).toBe("tilt");
    expect(classifyTwoFinger(a0, b0, p(99, 440), p(250, 445))).toBe("tilt");
  });

  it("spreading, twisting or sideways moves pinch", () => {
    expect(classifyTwoFinger(a0, b0, p(60, 400), p(290, 400))).toBe("pinch"); // spread
    expect(classifyTwoFinger(a0, b0, p(100, 400), p(240, 340))).toBe("pinch"); // twist
    expect(classifyTwoFinger(a0, b0, p(140, 400), p(290, 400))).toBe("pinch"); // two-finger pan sideways
    // one above the other, both going up: a pan of the map, not a tilt
    expect(classifyTwoFinger(p(200, 300), p(210, 500), p(200, 260), p(210, 460))).toBe("pinch");
  });
});

describe("press helpers", () => {
  it("wrapDeg keeps angles in (-180, 180]", () => {
    expect(wrapDeg(190)).toBe(-170);
    expect(wrapDeg(-190)).toBe(170);
    expect(wrapDeg(-180)).toBe(180);
    expect(wrapDeg(180)).toBe(180);
    expect(wrapDeg(720 + 5)).toBe(5);
  });

  it("a press stays a press within the slop", () => {
    expect(withinSlop(p(0, 0), p(3, 4))).toBe(true);
    expect(withinSlop(p(0, 0), p(6, 4))).toBe(false);
  });
});
