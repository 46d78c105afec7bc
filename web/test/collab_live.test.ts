import { describe, expect, it } from "vitest";
import { ApiError, CollabApi, ConflictError } from "../src/collab/api";
import { LiveStream, SseParser, backoff, type LiveState, type SseEvent } from "../src/collab/live";

describe("SseParser", () => {
  it("parses events split anywhere, with ids, comments and CRLF", () => {
    const p = new SseParser();
    const text = "retry: 2000\n\n: keepalive\n\nevent: hello\ndata: {\"seq\": 3}\n\nid: 4\r\nevent: change\r\ndata: a\r\ndata: b\r\n\r\n";
    const out: SseEvent[] = [];
    for (let i = 0; i < text.length; i += 3) out.push(...p.push(text.slice(i, i + 3)));
    expect(out).toEqual([
      { event: "hello", data: "{\"seq\": 3}", id: null },
      { event: "change", data: "a\nb", id: "4" },
    ]);
    expect(p.retry).toBe(2000);
    expect(new SseParser().push("data:x\n\n")).toEqual([{ event: "message", data: "x", id: null }]);
  });
});

describe("backoff", () => {
  it("doubles up to the ceiling", () => {
    const no = () => 0;
    expect([0, 1, 2, 3, 10].map((a) => backoff(a, 250, 2000, no))).toEqual([250, 500, 1000, 2000, 2000]);
    expect(backoff(0, 1000, 8000, () => 1)).toBe(800);
  });
});

/** A fetch whose answers the test scripts: each call gets the next stream (or status). */
function scriptedFetch(answers: (string[] | number | Error)[]) {
  const calls: { headers: Record<string, string> }[] = [];
  const fn = (async (_url: string, init: RequestInit) => {
    calls.push({ headers: init.headers as Record<string, string> });
    const a = answers.shift();
    if (a === undefined) return new Promise<Response>(() => undefined); // hangs: connection stays open
    if (a instanceof Error) throw a;
    if (typeof a === "number") return new Response("{}", { status: a });
    const body = new ReadableStream<Uint8Array>({
      start(c) {
        for (const chunk of a) c.enqueue(new TextEncoder().encode(chunk));
        c.close(); // the server (or the network) ends the stream
      },
    });
    return new Response(body, { status: 200, headers: { "Content-Type": "text/event-stream" } });
  }) as unknown as typeof fetch;
  return { fn, calls };
}

const tick = () => new Promise((r) => setTimeout(r, 0));

describe("LiveStream", () => {
  it("reconnects with Last-Event-ID after a drop, backing off, and is live on hello", async () => {
    const { fn, calls } = scriptedFetch([
      ["event: hello\ndata: {\"seq\":0}\n\n", "id: 1\nevent: change\ndata: {\"seq\":1}\n\n"],
      new TypeError("network down"),
      ["event: hello\ndata: {\"seq\":1}\n\nid: 2\nevent: change\ndata: {\"seq\":2}\n\n"],
    ]);
    const states: LiveState[] = [];
    const events: SseEvent[] = [];
    const delays: number[] = [];
    let seq = 0;
    const pending: (() => void)[] = [];
    const live = new LiveStream({
      url: "/changes", headers: () => ({ Authorization: "Bearer k" }), lastSeq: () => seq, fetchFn: fn,
      onEvent: (e) => {
        events.push(e);
        if (e.event === "change") seq = JSON.parse(e.data).seq;
      },
      onState: (s) => states.push(s),
      minDelayMs: 100, maxDelayMs: 1000,
      setTimer: (f, ms) => {
        if (ms < 10_000) { delays.push(ms); pending.push(f); }
        return ms;
      },
      clearTimer: () => undefined,
    });
    live.start();
    for (let i = 0; i < 20; i++) await tick();
    expect(events.map((e) => e.id)).toEqual([null, "1"]);
    expect(states).toEqual(["connecting", "live", "reconnecting"]);
    expect(calls[0].headers["Last-Event-ID"]).toBe("0"); // from the loaded state's seq, even 0
    pending.shift()!(); // first retry: the network is still down
    for (let i = 0; i < 20; i++) await tick();
    expect(calls[1].headers["Last-Event-ID"]).toBe("1");
    pending.shift()!();
    for (let i = 0; i < 20; i++) await tick();
    expect(calls[2].headers["Last-Event-ID"]).toBe("1");
    expect(calls[2].headers.Authorization).toBe("Bearer k");
    expect(events.map((e) => e.id)).toEqual([null, "1", null, "2"]);
    expect(delays[1]).toBeGreaterThan(delays[0]); // backed off between the failed tries
    expect(states).toContain("live");
    live.stop();
    expect(live.state).toBe("closed");
  });

  it("stops for good on 404 (revoked key)", async () => {
    const { fn, calls } = scriptedFetch([404]);
    const states: [LiveState, string][] = [];
    const live = new LiveStream({
      url: "/changes", headers: () => ({}), lastSeq: () => 0, fetchFn: fn,
      onEvent: () => undefined, onState: (s, d) => states.push([s, d]),
      setTimer: () => { throw new Error("must not retry"); }, clearTimer: () => undefined,
    });
    live.start();
    for (let i = 0; i < 10; i++) await tick();
    expect(states.at(-1)![0]).toBe("closed");
    expect(states.at(-1)![1]).toMatch(/revoked/);
    expect(calls.length).toBe(1);
  });
});

describe("CollabApi", () => {
  const answer = (status: number, body: unknown) => (async () => new Response(body === null ? null : JSON.stringify(body), { status })) as unknown as typeof fetch;

  it("throws Error(detail), and ConflictError with both versions on 409", async () => {
    const api403 = new CollabApi("d", () => ({}), answer(403, { detail: "this link may only view", error: "Forbidden" }));
    await expect(api403.createMark({ kind: "point", coordinates: [[0, 0, 0]], title: "x" })).rejects.toThrow("this link may only view");
    await expect(api403.createMark({ kind: "point", coordinates: [[0, 0, 0]], title: "x" })).rejects.toBeInstanceOf(ApiError);
    const current = { id: "m", version: 3, title: "theirs" };
    const api409 = new CollabApi("d", () => ({}), answer(409, { detail: "stale version", error: "Conflict", current }));
    const err = await api409.updateMark("m", { title: "mine" }, 2).catch((e: unknown) => e);
    expect(err).toBeInstanceOf(ConflictError);
    expect((err as ConflictError<unknown>).current).toEqual(current);
    expect((err as ConflictError<unknown>).attempted).toEqual({ title: "mine", version: 2 });
    const none = new CollabApi("d", () => ({}), answer(204, null));
    await expect(none.deleteMark("m", 1)).resolves.toBeUndefined();
  });

  it("sends the key headers and JSON to the dataset's paths", async () => {
    const seen: [string, RequestInit][] = [];
    const f = (async (url: string, init: RequestInit) => {
      seen.push([url, init]);
      return new Response(JSON.stringify({ replies: [] }), { status: 200 });
    }) as unknown as typeof fetch;
    const api = new CollabApi("a/b", () => ({ Authorization: "Bearer k" }), f);
    await api.replies("m 1");
    await api.createReply("m", "hi");
    expect(seen[0][0]).toBe("/api/datasets/a%2Fb/annotations/m%201/replies");
    expect((seen[1][1].headers as Record<string, string>).Authorization).toBe("Bearer k");
    expect(seen[1][1].body).toBe(JSON.stringify({ text: "hi" }));
  });
});
