import { describe, expect, it } from "vitest";
import { KeyRing, parseFragment } from "../src/collab/keys";

class MemoryStorage implements Storage {
  private m = new Map<string, string>();
  get length(): number { return this.m.size; }
  clear(): void { this.m.clear(); }
  getItem(k: string): string | null { return this.m.get(k) ?? null; }
  key(i: number): string | null { return [...this.m.keys()][i] ?? null; }
  removeItem(k: string): void { this.m.delete(k); }
  setItem(k: string, v: string): void { this.m.set(k, v); }
}

const KEY = "ihk_" + "A".repeat(42) + "b";

describe("parseFragment", () => {
  it("splits key, saved view and view state", () => {
    expect(parseFragment(`#key=${KEY}&sv=abc&v1;p:m;d:10`)).toEqual({ key: KEY, savedView: "abc", state: "v1;p:m;d:10" });
    expect(parseFragment("#v1;p:3")).toEqual({ key: null, savedView: null, state: "v1;p:3" });
    expect(parseFragment("")).toEqual({ key: null, savedView: null, state: "" });
  });
});

describe("KeyRing", () => {
  it("keeps well-formed keys per dataset and builds headers", () => {
    const ring = new KeyRing(new MemoryStorage());
    ring.set("d1", KEY);
    ring.set("d2", "not a key");
    expect(ring.all()).toEqual({ d1: KEY });
    expect(ring.headers("d1")).toEqual({ Authorization: `Bearer ${KEY}` });
    expect(ring.headers("d2")).toEqual({});
    ring.setUser("  Ana  ");
    expect(ring.headers("d1")["X-Isohypse-User"]).toBe("Ana");
    expect(ring.listHeaders()).toEqual({ "X-Isohypse-Key": KEY });
    ring.forget("d1");
    expect(ring.listHeaders()).toEqual({});
  });

  it("treats a corrupt store as empty", () => {
    const s = new MemoryStorage();
    s.setItem("isohypse.keys", "{not json");
    expect(new KeyRing(s).all()).toEqual({});
  });
});
