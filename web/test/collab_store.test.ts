import { describe, expect, it } from "vitest";
import type { Mark, Reply, SavedView } from "../src/collab/api";
import { CollabStore, type ChangeEvent } from "../src/collab/store";
import { bounds, flyToView } from "../src/collab/fly";
import { utf8Bytes } from "../src/collab/keys";

function mark(id: string, over: Partial<Mark> = {}): Mark {
  return {
    id, kind: "point", coordinates: [[1, 2, 3]], title: `t${id}`, note: "", category: "note", colour: "#1f6feb",
    properties: {}, author: "ana", created_at: `2026-01-01T00:00:0${id.length}Z`, updated_at: "2026-01-01T00:00:00Z",
    version: 1, replies: 0, ...over,
  };
}

function ev(seq: number, kind: ChangeEvent["kind"], data: unknown, id = ""): ChangeEvent {
  return { seq, kind, id: id || String((data as { id?: string }).id ?? ""), data, author: "x", at: "2026-01-01T00:00:00Z" };
}

const reply = (id: string, mid: string, at = "2026-01-01T00:00:01Z"): Reply => ({ id, annotation_id: mid, author: "bo", text: id, created_at: at });
const view = (id: string, version = 1): SavedView => ({ id, name: `v${id}`, state: "v1;p:m", marks: null, author: "ana", created_at: "", updated_at: "", version });

describe("CollabStore", () => {
  it("applies changes in seq order, once", () => {
    const s = new CollabStore();
    s.load([mark("a")], 5);
    expect(s.apply(ev(5, "mark.created", mark("b")))).toBe(false); // at the loaded seq: already in the answer
    expect(s.marks.has("b")).toBe(false);
    expect(s.apply(ev(6, "mark.created", mark("b")))).toBe(true);
    expect(s.apply(ev(6, "mark.created", mark("b")))).toBe(false);
    expect(s.apply(ev(7, "mark.updated", mark("b", { title: "new", version: 2 })))).toBe(true);
    expect(s.marks.get("b")!.title).toBe("new");
    expect(s.seq).toBe(7);
    // a replay after a reconnect (Last-Event-ID overlap) changes nothing
    expect(s.apply(ev(6, "mark.created", mark("b")))).toBe(false);
    expect(s.marks.get("b")!.version).toBe(2);
  });

  it("never goes back to an older version nor brings a deleted mark back", () => {
    const s = new CollabStore();
    s.load([], 0);
    s.upsertMark(mark("a", { version: 3, title: "mine" })); // the answer of our own write, before its event
    s.apply(ev(1, "mark.updated", mark("a", { version: 2, title: "older" })));
    expect(s.marks.get("a")!.title).toBe("mine");
    s.removeMark("a");
    s.apply(ev(2, "mark.updated", mark("a", { version: 4 })));
    expect(s.marks.has("a")).toBe(false);
    s.load([mark("a", { version: 4 })], 2); // a stale full answer either
    expect(s.marks.has("a")).toBe(false);
    expect(s.apply(ev(3, "mark.deleted", { id: "a" }))).toBe(true);
  });

  it("keeps threads and reply counts without double counting our own reply", () => {
    const s = new CollabStore();
    s.load([mark("a")], 0);
    s.setReplies("a", [reply("r1", "a")]);
    expect(s.marks.get("a")!.replies).toBe(1);
    s.addReply(reply("r2", "a", "2026-01-01T00:00:02Z")); // our POST's answer
    s.apply(ev(1, "reply.created", reply("r2", "a", "2026-01-01T00:00:02Z"))); // its event
    expect(s.replies.get("a")!.map((r) => r.id)).toEqual(["r1", "r2"]);
    expect(s.marks.get("a")!.replies).toBe(2);
    s.apply(ev(2, "reply.deleted", { id: "r1", annotation_id: "a" }));
    s.removeReply("a", "r1");
    expect(s.replies.get("a")!.map((r) => r.id)).toEqual(["r2"]);
    expect(s.marks.get("a")!.replies).toBe(1);
    // a reply to a thread not opened yet still counts
    s.load([mark("a", { replies: 1 }), mark("b")], 2);
    s.apply(ev(3, "reply.created", reply("r3", "b")));
    expect(s.marks.get("b")!.replies).toBe(1);
    // a fetch of b's thread that left before r3 was written keeps r3
    s.setReplies("b", [reply("r0", "b", "2026-01-01T00:00:00Z")]);
    expect(s.replies.get("b")!.map((r) => r.id)).toEqual(["r0", "r3"]);
    expect(s.marks.get("b")!.replies).toBe(2);
  });

  it("filters by category, author and a saved view's set", () => {
    const s = new CollabStore();
    s.load([mark("a"), mark("bb", { category: "error", author: "bo" }), mark("ccc", { author: "bo" })], 0);
    expect(s.visible().map((m) => m.id)).toEqual(["ccc", "bb", "a"]); // newest first
    expect(s.authors()).toEqual(["ana", "bo"]);
    s.setFilter({ authors: new Set(["bo"]) });
    expect(s.visible().map((m) => m.id)).toEqual(["ccc", "bb"]);
    s.setFilter({ categories: new Set(["error"]) });
    expect(s.visible().map((m) => m.id)).toEqual(["bb"]);
    s.setFilter({ categories: null, authors: null, ids: new Set(["a", "ccc"]) });
    expect(s.visible().map((m) => m.id)).toEqual(["ccc", "a"]);
  });

  it("tracks saved views and the dataset's deletion, and tells listeners", () => {
    const s = new CollabStore();
    const heard: string[] = [];
    s.subscribe((what, id) => heard.push(`${what}:${id}`));
    s.load([], 0, [view("x")]);
    s.apply(ev(1, "view.created", view("y")));
    s.apply(ev(2, "view.updated", { ...view("y", 2), name: "renamed" }));
    s.apply(ev(3, "view.deleted", { id: "x" }));
    expect(s.savedViews().map((v) => v.name)).toEqual(["renamed"]);
    s.apply(ev(4, "dataset.deleted", {}, "d1"));
    expect(s.deleted).toBe(true);
    s.apply(ev(5, "something.new" as ChangeEvent["kind"], {}));
    expect(s.seq).toBe(5);
    expect(heard).toContain("views:y");
    expect(heard).toContain("dataset:d1");
  });
});

describe("fly-to", () => {
  it("frames the bounds of a mark, at least minSize across", () => {
    expect(bounds([[0, 0, 1], [10, 4, -1]])).toEqual([[0, 0, -1], [10, 4, 1]]);
    const v = flyToView([[0, 0, 1], [10, 4, -1]], 1);
    expect(v.target).toEqual([5, 2, 0]);
    const half = (45 * Math.PI) / 360;
    expect(2 * v.distance * Math.tan(half) * 0.6).toBeCloseTo(10);
    const p = flyToView([[3, 3, 3]], 50);
    expect(p.target).toEqual([3, 3, 3]);
    expect(2 * p.distance * Math.tan(half) * 0.6).toBeCloseTo(50);
    // a portrait canvas: the width (half the height here) must hold it
    const tall = flyToView([[0, 0, 0], [10, 4, 0]], 1, 0.5);
    expect(2 * tall.distance * Math.tan(half) * 0.5 * 0.6).toBeCloseTo(10);
  });
});

describe("headers", () => {
  it("sends a name as its UTF-8 bytes", () => {
    expect(utf8Bytes("Ana")).toBe("Ana");
    const b = utf8Bytes("Łukasz é");
    expect([...b].every((c) => c.charCodeAt(0) < 256)).toBe(true);
    expect(new TextDecoder().decode(Uint8Array.from([...b].map((c) => c.charCodeAt(0))))).toBe("Łukasz é");
  });
});
