import { describe, expect, it } from "vitest";
import { fmt } from "../src/ui/legend";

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
