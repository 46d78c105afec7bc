import { describe, expect, it } from "vitest";
import vectors from "../../tests/vectors/view_state.json";
import { defaultParams, defaultView, type DatasetMeta, type Params, type View } from "../src/core/params";
import {
  decodeViewState,
  encodeViewState,
  formatNumber,
  roundTo,
  tryDecodeViewState,
  ViewStateError,
  type ViewState,
} from "../src/core/viewState";

const meta = vectors.meta as unknown as DatasetMeta;
const defaults = vectors.defaults as unknown as ViewState;

/** Numbers compared to 1e-12 relative (libm differences across languages), the rest exactly. */
function close(actual: unknown, expected: unknown, path = ""): void {
  if (typeof expected === "number") {
    expect(typeof actual, path).toBe("number");
    const a = actual as number;
    expect(Math.abs(a - expected), `${path}: ${a} vs ${expected}`).toBeLessThanOrEqual(1e-12 * Math.max(1, Math.abs(expected)));
  } else if (Array.isArray(expected)) {
    expect(Array.isArray(actual), path).toBe(true);
    expect((actual as unknown[]).length, path).toBe(expected.length);
    expected.forEach((e, i) => close((actual as unknown[])[i], e, `${path}[${i}]`));
  } else if (expected !== null && typeof expected === "object") {
    expect(Object.keys(actual as object).sort(), path).toEqual(Object.keys(expected).sort());
    for (const [k, e] of Object.entries(expected)) close((actual as Record<string, unknown>)[k], e, `${path}.${k}`);
  } else {
    expect(actual, path).toEqual(expected);
  }
}

describe("defaults", () => {
  it("match the vectors (same defaults as the Python twin)", () => {
    close(defaultParams(meta), defaults.params, "params");
    close(defaultView(meta), defaults.view, "view");
  });
});

describe("encode", () => {
  for (const c of vectors.roundtrip) {
    it(`writes the canonical string: ${c.name}`, () => {
      expect(encodeViewState(c.view as View, c.params as unknown as Params)).toBe(c.encoded);
    });
    it(`round-trips: ${c.name}`, () => {
      const d = decodeViewState(c.encoded, defaults);
      close(d.params, c.params, "params");
      close(d.view, c.decodedView, "view");
      expect(encodeViewState(d.view, d.params)).toBe(c.encoded);
    });
  }
  it("writes every key in the documented order", () => {
    const keys = vectors.roundtrip[0].encoded.split(";").slice(1).map((e) => e.split(":")[0]);
    expect(keys.join(" ")).toBe("p t d h i s x f m l b c 1 2 3 4 5 o g v n w e a q");
  });
  it("uses only URL-safe characters", () => {
    for (const c of vectors.roundtrip) expect(c.encoded).toMatch(/^[A-Za-z0-9,;:.%_-]+$/);
  });
  it("refuses NaN", () => {
    const p = { ...defaults.params, seaLevel: NaN };
    expect(() => encodeViewState(defaults.view, p)).toThrow(ViewStateError);
  });
});

describe("decode", () => {
  for (const c of vectors.decode) {
    it(c.name, () => {
      const d = decodeViewState(c.input, defaults);
      close(d.view, c.view, "view");
      close(d.params, c.params, "params");
    });
  }
  it("does not modify the defaults", () => {
    const before = JSON.stringify(defaults);
    decodeViewState("v1;1:0,1,1,000000,1;t:1,2,3", defaults);
    expect(JSON.stringify(defaults)).toBe(before);
  });
  for (const c of vectors.invalid) {
    it(`rejects ${c.name} with the reason`, () => {
      const r = tryDecodeViewState(c.input, defaults);
      expect(r.ok).toBe(false);
      if (!r.ok) expect(r.reason).toBe(c.reason);
    });
  }
});

describe("numbers", () => {
  it("are JavaScript's shortest form without e+", () => {
    expect(formatNumber(1e21)).toBe("1e21");
    expect(formatNumber(-0)).toBe("0");
    expect(formatNumber(1.5e-7)).toBe("1.5e-7");
    expect(formatNumber(100)).toBe("100");
  });
  it("round half up at the given decimals", () => {
    expect(roundTo(2.5, 0)).toBe(3);
    expect(roundTo(-2.5, 0)).toBe(-2); // half up, not half away from zero
    expect(roundTo(1.0005, 3)).toBe(1.001);
    expect(roundTo(0.285, 2)).toBe(0.28); // 0.285 * 100 is 28.499999999999996 in float64
    expect(roundTo(781234.56789, 3)).toBe(781234.568);
    expect(roundTo(0.0004, 3)).toBe(0);
    expect(Object.is(roundTo(-0.0004, 3), -0)).toBe(false);
  });
});
