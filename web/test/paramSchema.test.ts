import { describe, expect, it } from "vitest";
import vectors from "../../tests/vectors/view_state.json";
import { LUT_PRESETS } from "../src/core/lut";
import { defaultParams, defaultView, mergeParams, type DatasetMeta, type DeepPartial, type Params } from "../src/core/params";
import { getAt, KEYS, PARAMETERS, paramSlots, ParamError, rangeText, spec, validateParams } from "../src/core/paramSchema";

const meta = vectors.meta as unknown as DatasetMeta;
const registries = { lutPresets: Object.keys(LUT_PRESETS) };

/** Leaf paths of a plain object, tiers collapsed to `tiers[]`. */
function leaves(o: unknown, prefix = ""): string[] {
  if (o === null || typeof o !== "object" || Array.isArray(o)) return [prefix];
  return Object.entries(o as Record<string, unknown>).flatMap(([k, v]) => {
    if (k === "tiers") return leaves((v as unknown[])[0], `${prefix}tiers[].`);
    if (k === "colors" || k === "target") return [`${prefix}${k}`];
    return leaves(v, `${prefix}${k}.`);
  }).map((p) => p.replace(/\.$/, ""));
}

describe("the schema", () => {
  it("describes exactly the parameters and the view, no more, no less", () => {
    const fromDefaults = [...leaves(defaultParams(meta)), ...leaves(defaultView(meta), "view.")].sort();
    expect(fromDefaults).toEqual(Object.keys(PARAMETERS).sort());
  });
  it("puts every parameter in exactly one view-state slot", () => {
    const used = KEYS.flatMap((k) => k.values.map((p) => (p.includes("[]") ? `${p}#${k.tier}` : p)));
    const expected = Object.keys(PARAMETERS).flatMap((p) => (p.includes("[]") ? [0, 1, 2, 3, 4].map((i) => `${p}#${i}`) : [p]));
    expect(used.sort()).toEqual(expected.sort());
  });
  it("gives each enum value a distinct code", () => {
    for (const [path, s] of Object.entries(PARAMETERS)) {
      if (s.type !== "enum") continue;
      const codes = (s.values ?? []).map((v) => v.code);
      expect(new Set(codes).size, path).toBe(codes.length);
    }
  });
  it("states ranges as the reasons do", () => {
    expect(rangeText(spec("exaggeration"))).toBe("> 0, <= 1000");
    expect(rangeText(spec("view.tilt"))).toBe("0..90");
    expect(rangeText(spec("density.maxPx"))).toBe("minPx..1000000");
    expect(rangeText(spec("seaLevel"))).toBe("-1000000000..1000000000");
  });
  it("fails loudly for a path it lacks", () => {
    expect(() => spec("no.such")).toThrow(/no parameter/);
  });
});

describe("validateParams", () => {
  it("accepts the defaults", () => {
    expect(() => validateParams(defaultParams(meta), registries)).not.toThrow();
  });
  for (const c of vectors.validate) {
    it(`${c.reason === null ? "accepts" : "rejects"} ${c.name} (same reason as Python)`, () => {
      const p = mergeParams(defaultParams(meta), c.patch as unknown as DeepPartial<Params>);
      if (c.reason === null) expect(() => validateParams(p, registries)).not.toThrow();
      else expect(() => validateParams(p, registries)).toThrow(new ParamError(c.reason));
    });
  }
  it("reads every slot it checks", () => {
    const p = defaultParams(meta);
    for (const [path, tier] of paramSlots()) expect(getAt({ params: p }, path, tier), path).not.toBeUndefined();
  });
});
