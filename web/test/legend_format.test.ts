import { describe, expect, it } from "vitest";
import { caption, describeBase, fmt, layoutTicks } from "../src/ui/legend";
import { defaultParams, mergeParams, type DatasetMeta, type DeepPartial, type Params } from "../src/core/params";
import { makeMapping, tickCandidates, valueToT } from "../src/core/lut";

describe("legend number format", () => {
  it("prints intervals and ticks as a map does", () => {
    expect(fmt(1000)).toBe("1000");
    expect(fmt(-1437)).toBe("-1437");
    expect(fmt(2205.4)).toBe("2205");
    expect(fmt(500)).toBe("500");
    expect(fmt(0.25)).toBe("0.25");
    expect(fmt(0.005)).toBe("0.005");
    expect(fmt(0)).toBe("0");
    expect(fmt(1 / 3)).toBe("0.3333");
  });
  it("falls back to exponents only far out", () => {
    expect(fmt(2.5e7)).toBe("2.50e+7");
    expect(fmt(1e-5)).toBe("1.00e-5");
  });
});

describe("legend ticks", () => {
  // 10 px system-ui: about 5.6 px per digit or minus sign; a fixed width per character keeps the test exact
  const measure = (s: string) => 5.6 * s.length;
  const bar = (meta: DatasetMeta, patch: DeepPartial<Params> = {}, width = 280) => {
    const p = mergeParams(defaultParams(meta), patch);
    const m = makeMapping(p, meta);
    const tmin = valueToT(m, m.domain.min), tmax = valueToT(m, m.domain.max);
    const x0 = 2, x1 = width - 16;
    const ticks = layoutTicks(tickCandidates(m, null, p.field === null ? 0 : m.domain.zero), {
      xOf: (v) => x0 + ((x1 - x0) * (valueToT(m, v) - tmin)) / (tmax - tmin),
      text: (v) => fmt(v),
      measure,
      bounds: [0, x1 + 2],
      gap: 6,
    });
    return { m, ticks, x1 };
  };
  const meta = (lo: number, hi: number, extra: Partial<DatasetMeta> = {}): DatasetMeta => ({
    bounds: [[0, 0, lo], [100000, 100000, hi]], elevation: { min: lo, max: hi }, seaLevel: 0, ...extra,
  });
  const check = (ticks: ReturnType<typeof bar>["ticks"], x1: number) => {
    for (let i = 1; i < ticks.length; i++) expect(ticks[i].left, `${ticks[i - 1].text} | ${ticks[i].text}`).toBeGreaterThanOrEqual(ticks[i - 1].right + 6);
    for (const t of ticks) {
      expect(t.left).toBeGreaterThanOrEqual(0);
      expect(t.right).toBeLessThanOrEqual(x1 + 2);
      expect(t.left).toBeLessThanOrEqual(t.x); // the label stands over its tick
      expect(t.right).toBeGreaterThanOrEqual(t.x);
    }
  };

  it("never overlap, even on a deep ocean with a little land (Alaska: -6000 and 1000 ran together)", () => {
    for (const kind of ["absolute", "linear", "atan"] as const) {
      const { ticks, x1 } = bar(meta(-7200, 1100), { mapping: { kind } });
      check(ticks, x1);
      expect(ticks.length, kind).toBeGreaterThanOrEqual(4);
      expect(ticks.map((t) => t.text)).toContain("0");
    }
  });
  it("label a bay with several round values, not a single one (Chesapeake: '-800')", () => {
    for (const kind of ["absolute", "linear", "histogram"] as const) {
      const { ticks, x1 } = bar(meta(-820, 12, { histogram: { edges: [-820, -100, -20, 0, 12], counts: [10, 50, 400, 40] } }), { mapping: { kind } });
      check(ticks, x1);
      expect(ticks.length, kind).toBeGreaterThanOrEqual(3);
    }
  });
  it("stay round after a sea-level change (not -48, -28)", () => {
    const { ticks } = bar(meta(-60, 20), { seaLevel: 2, mapping: { kind: "linear" } });
    expect(ticks.length).toBeGreaterThanOrEqual(4);
    for (const t of ticks) expect(Math.abs(Number(t.text) % 5)).toBe(0);
  });
  it("label the absolute bands of a prairie and of the Alps at their edges", () => {
    const prairie = bar(meta(120, 180)).ticks.map((t) => t.text);
    expect(prairie).toEqual(expect.arrayContaining(["150"]));
    const alps = bar(meta(600, 4800));
    check(alps.ticks, alps.x1);
    expect(alps.ticks.map((t) => t.text)).toEqual(expect.arrayContaining(["1000", "2000", "3000"]));
  });
  it("keep a narrow bar readable", () => {
    for (const width of [120, 160, 200]) {
      const { ticks, x1 } = bar(meta(-5035, 4086), {}, width);
      check(ticks, x1);
      expect(ticks.length).toBeGreaterThanOrEqual(2);
    }
  });
});

describe("legend captions", () => {
  const m: DatasetMeta = { bounds: [[0, 0, -30], [1, 1, 10]], units: "m" };
  it("state the unit and the sea-level reference when sea level is not 0", () => {
    expect(caption(mergeParams(defaultParams(m), {}), m)).toEqual(["Height (m) above sea level"]);
    expect(caption(mergeParams(defaultParams(m), { seaLevel: 2 }), m)).toEqual(["Height (m) above sea level", "heights from sea level at +2 m"]);
    expect(caption(mergeParams(defaultParams(m), { seaLevel: -0.5 }), m)[1]).toBe("heights from sea level at -0.5 m");
  });
  it("say which base interval is in force", () => {
    expect(describeBase({ value: 10, source: "visible" }, "m")).toBe("Base interval 10 m (automatic, from the heights in view)");
    expect(describeBase({ value: 100, source: "dataset" }, "m")).toContain("whole dataset");
    expect(describeBase({ value: 5, source: "manual" }, "m")).toBe("Base interval 5 m (fixed)");
  });
});
