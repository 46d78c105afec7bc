import { describe, expect, it } from "vitest";

import { inert } from "../src/core/inert";

describe("inert", () => {
  it("shows a right-to-left override as its code, so a name cannot reverse itself", () => {
    expect(inert("report\u202Egpj.exe")).toBe("report[U+202E]gpj.exe");
  });
  it("shows isolates, embeddings, marks and control characters", () => {
    expect(inert("a\u2066b\u2069c\u202Ad\u200Fe\u061Cf")).toBe("a[U+2066]b[U+2069]c[U+202A]d[U+200F]e[U+061C]f");
    expect(inert("x\u0000y\u001Bz\u007F\u0085")).toBe("x[U+0000]y[U+001B]z[U+007F][U+0085]");
  });
  it("keeps ordinary text, right-to-left scripts, tabs and newlines", () => {
    for (const s of ["Salish Sea", "Baie-Comeau é ü ß", "שלום عربى", "line 1\nline 2\tend", "👩‍🔬 team"]) {
      expect(inert(s)).toBe(s);
    }
  });
});
