import { describe, expect, it } from "vitest";
import type { Dataset } from "../src/start/api";
import {
  EXPIRY_CHOICES, absoluteLink, canDelete, canShare, formatWhen, mergeDataset, shareState,
} from "../src/start/format";
import { SseParser } from "../src/start/sse";

const ds = (over: Partial<Dataset> = {}): Dataset => ({
  id: "a", name: "n", filename: "f", size_bytes: 1, status: "building", progress: 0.5, stage: null,
  error: null, summary: null, origin: "upload", created_at: null,
  links: { view: "/view/a", tileset: "", events: "", thumbnail: "" }, ...over,
});

describe("rights on the start page", () => {
  it("offers delete to the owner and the operator only, share to the owner", () => {
    expect(["owner", "admin", "edit", "view", "public", null, undefined].map((r) => canDelete(r as never)))
      .toEqual([true, true, false, false, false, false, false]);
    expect(["owner", "admin", "edit", "view", "public", null].map((r) => canShare(r as never)))
      .toEqual([true, false, false, false, false, false]);
  });

  it("an event's dataset (no role) keeps the role of the list", () => {
    expect(mergeDataset(ds({ role: "owner" }), ds({ status: "ready", role: null })).role).toBe("owner");
    expect(mergeDataset(ds({ role: "owner" }), ds({ role: "view" })).role).toBe("view");
    expect(mergeDataset(undefined, ds()).role).toBeNull();
  });
});

describe("share links", () => {
  it("expiry choices are none, a day, a week and thirty days", () => {
    expect(EXPIRY_CHOICES.map((c) => c.seconds)).toEqual([null, 86400, 604800, 2592000]);
  });

  it("states: active, revoked, expired", () => {
    expect(shareState({ active: true, revoked_at: null, expires_at: null })).toBe("active");
    expect(shareState({ active: false, revoked_at: "2026-01-01T00:00:00Z", expires_at: null })).toBe("revoked");
    expect(shareState({ active: false, revoked_at: null, expires_at: "2026-01-01T00:00:00Z" })).toBe("expired");
  });

  it("times in UTC to the minute", () => {
    expect(formatWhen("2026-12-16T15:04:59.123+00:00")).toBe("2026-12-16 15:04 UTC");
    expect(formatWhen("2026-12-16T17:04:00+02:00")).toBe("2026-12-16 15:04 UTC");
    expect(formatWhen(null)).toBe("");
    expect(formatWhen("soon")).toBe("soon");
  });

  it("links are made absolute on the page's origin, fragment kept", () => {
    expect(absoluteLink("https://maps.example", "/view/abc#key=ihk_x")).toBe("https://maps.example/view/abc#key=ihk_x");
    expect(absoluteLink("http://127.0.0.1:8000/", "view/abc")).toBe("http://127.0.0.1:8000/view/abc");
  });
});

describe("SseParser", () => {
  it("parses events split anywhere, with comments and retry", () => {
    const p = new SseParser();
    const text = 'retry: 2000\n\n: keepalive\n\nevent: progress\ndata: {"a":1}\n\nevent: ready\r\ndata: {"a":2}\r\n\r\n';
    const out = [];
    for (let i = 0; i < text.length; i += 3) out.push(...p.push(text.slice(i, i + 3)));
    expect(out).toEqual([{ event: "progress", data: '{"a":1}' }, { event: "ready", data: '{"a":2}' }]);
  });

  it("joins data lines, defaults the name to message, waits for the blank line", () => {
    const p = new SseParser();
    expect(p.push("data: one\ndata: two\n")).toEqual([]);
    expect(p.push("\r")).toEqual([]);
    expect(p.push("\n")).toEqual([{ event: "message", data: "one\ntwo" }]);
  });
});
