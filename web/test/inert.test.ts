import { describe, expect, it } from "vitest";

import vectors from "../../tests/vectors/inert.json";
import { inert } from "../src/core/inert";

// Shared with the server renderer's twin (isohypse.shading.inert, tests/test_inert.py).
const hazards = vectors.hazards as [number, number][];

describe("inert", () => {
  it("shows a right-to-left override as its code, so a name cannot reverse itself", () => {
    expect(inert("report\u202Egpj.exe")).toBe("report[U+202E]gpj.exe");
  });
  it("gives what tests/vectors/inert.json holds, alone and as a trimmed label", () => {
    for (const c of vectors.cases) {
      expect(inert(c.text)).toBe(c.inert);
      expect(inert(c.text.trim())).toBe(c.label);
    }
  });
  it("makes inert exactly the code points of the shared ranges, over the whole BMP", () => {
    const wrong: number[] = [];
    for (let cp = 0; cp <= 0xffff; cp++) {
      if (cp >= 0xd800 && cp <= 0xdfff) continue; // lone surrogates are not text
      const ch = String.fromCharCode(cp);
      const hazard = hazards.some(([a, b]) => cp >= a && cp <= b);
      const shown = inert(ch);
      const expected = hazard ? `[U+${cp.toString(16).toUpperCase().padStart(4, "0")}]` : ch;
      if (shown !== expected) wrong.push(cp);
    }
    expect(wrong).toEqual([]);
  });
});
