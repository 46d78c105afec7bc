// The live change stream of a dataset (GET /api/datasets/{id}/changes,
// text/event-stream) read with fetch: EventSource cannot send the key header.
// On a dropped connection it reconnects with exponential back-off and sends
// Last-Event-ID, so the server replays every change missed meanwhile.

/** One server-sent event. */
export interface SseEvent {
  event: string;
  data: string;
  id: string | null;
}

/**
 * Incremental text/event-stream parser (the WHATWG rules that matter here:
 * fields `event`, `data` (joined by newlines), `id`, `retry`; comments
 * ignored; an event ends at a blank line; CRLF, CR or LF line ends).
 */
export class SseParser {
  private buffer = "";
  private event = "";
  private data: string[] = [];
  private id: string | null = null;
  /** The server's `retry:` in ms, if it sent one. */
  retry: number | null = null;

  /** Feed a chunk of text; returns the events it completed. */
  push(chunk: string): SseEvent[] {
    this.buffer += chunk;
    const out: SseEvent[] = [];
    for (;;) {
      const m = /\r\n|\r|\n/.exec(this.buffer);
      if (!m) break;
      // a lone CR at the end of a chunk may be the first half of CRLF
      if (m[0] === "\r" && m.index === this.buffer.length - 1) break;
      const line = this.buffer.slice(0, m.index);
      this.buffer = this.buffer.slice(m.index + m[0].length);
      this.line(line, out);
    }
    return out;
  }

  private line(line: string, out: SseEvent[]): void {
    if (line === "") {
      if (this.data.length) out.push({ event: this.event || "message", data: this.data.join("\n"), id: this.id });
      this.event = "";
      this.data = [];
      return;
    }
    if (line.startsWith(":")) return;
    const colon = line.indexOf(":");
    const field = colon < 0 ? line : line.slice(0, colon);
    let value = colon < 0 ? "" : line.slice(colon + 1);
    if (value.startsWith(" ")) value = value.slice(1);
    if (field === "event") this.event = value;
    else if (field === "data") this.data.push(value);
    else if (field === "id" && !value.includes("\0")) this.id = value;
    else if (field === "retry" && /^\d+$/.test(value)) this.retry = Number(value);
  }
}

export type LiveState = "connecting" | "live" | "reconnecting" | "closed";

/** A stream that stayed up this long (ms) resets the back-off. */
const STABLE_MS = 10_000;

export interface LiveOptions {
  url: string;
  headers: () => Record<string, string>;
  /** The seq to resume after (Last-Event-ID), read at every (re)connection: the seq of the state loaded, then of the last event. */
  lastSeq: () => number;
  onEvent(e: SseEvent): void;
  onState(state: LiveState, detail: string): void;
  fetchFn?: typeof fetch;
  /** First back-off delay (ms); doubles per failed try up to maxDelayMs. */
  minDelayMs?: number;
  maxDelayMs?: number;
  /** Reconnect when nothing (not even a keepalive) came for this long (ms). */
  idleMs?: number;
  /** Timer functions (tests pass fakes). */
  setTimer?: (fn: () => void, ms: number) => unknown;
  clearTimer?: (t: unknown) => void;
}

/** Next back-off delay: doubling from min to max, with up to 20 % jitter against herds. */
export function backoff(attempt: number, minMs: number, maxMs: number, random: () => number = Math.random): number {
  const base = Math.min(maxMs, minMs * 2 ** Math.max(0, attempt));
  return Math.round(base * (1 - 0.2 * random()));
}

/**
 * A change stream that stays connected. A 404 (no key, revoked key, dataset
 * gone) or 403 stops it in state "closed": retrying cannot help.
 */
export class LiveStream {
  state: LiveState = "closed";
  private abort: AbortController | null = null;
  private attempt = 0;
  private timer: unknown = null;
  private idleTimer: unknown = null;
  private stopped = true;
  private liveSince: number | null = null;
  private readonly o: Required<Omit<LiveOptions, "fetchFn" | "setTimer" | "clearTimer">> & Pick<LiveOptions, "fetchFn">;
  private readonly setTimer: (fn: () => void, ms: number) => unknown;
  private readonly clearTimer: (t: unknown) => void;

  constructor(options: LiveOptions) {
    this.o = { minDelayMs: 250, maxDelayMs: 15_000, idleMs: 40_000, ...options };
    this.setTimer = options.setTimer ?? ((fn, ms) => setTimeout(fn, ms));
    this.clearTimer = options.clearTimer ?? ((t) => clearTimeout(t as ReturnType<typeof setTimeout>));
  }

  start(): void {
    if (!this.stopped) return;
    this.stopped = false;
    this.attempt = 0;
    this.connect();
  }

  stop(): void {
    this.stopped = true;
    this.abort?.abort();
    this.abort = null;
    if (this.timer !== null) this.clearTimer(this.timer);
    if (this.idleTimer !== null) this.clearTimer(this.idleTimer);
    this.timer = this.idleTimer = null;
    this.setState("closed", "stopped");
  }

  /** Drop the connection now and reconnect at once (the network came back). */
  reconnectNow(): void {
    if (this.stopped) return;
    this.abort?.abort();
    this.abort = null;
    if (this.timer !== null) this.clearTimer(this.timer);
    this.timer = null;
    this.attempt = 0;
    this.connect();
  }

  /** Drop the connection (the network went away); reconnects with back-off. */
  drop(reason: string): void {
    if (this.stopped || !this.abort) return;
    this.abort.abort();
    this.abort = null;
    this.retryLater(reason);
  }

  private setState(state: LiveState, detail: string): void {
    this.state = state;
    this.o.onState(state, detail);
  }

  private retryLater(reason: string): void {
    if (this.stopped) return;
    // back-off starts over only after a stream that held; one that ends at once
    // (a proxy cutting it, a server restarting) keeps backing off
    if (this.liveSince !== null && Date.now() - this.liveSince > STABLE_MS) this.attempt = 0;
    this.liveSince = null;
    if (this.idleTimer !== null) this.clearTimer(this.idleTimer);
    this.idleTimer = null;
    const delay = backoff(this.attempt++, this.o.minDelayMs, this.o.maxDelayMs);
    this.setState("reconnecting", `${reason}; retrying in ${(delay / 1000).toFixed(1)} s`);
    if (this.timer !== null) this.clearTimer(this.timer);
    this.timer = this.setTimer(() => {
      this.timer = null;
      this.connect();
    }, delay);
  }

  private armIdle(ctrl: AbortController): void {
    if (this.idleTimer !== null) this.clearTimer(this.idleTimer);
    this.idleTimer = this.setTimer(() => {
      if (this.abort === ctrl) this.drop("no data from the server");
    }, this.o.idleMs);
  }

  private connect(): void {
    if (this.stopped) return;
    const ctrl = new AbortController();
    this.abort = ctrl;
    if (this.state !== "reconnecting") this.setState("connecting", "");
    void this.run(ctrl);
  }

  private async run(ctrl: AbortController): Promise<void> {
    const seq = this.o.lastSeq();
    const headers: Record<string, string> = { Accept: "text/event-stream", ...this.o.headers() };
    // always, 0 included: without it the stream starts at the server's end and
    // whatever happened since the marks were fetched (or while away) is lost
    headers["Last-Event-ID"] = String(seq);
    const fetchFn = this.o.fetchFn ?? ((...a: Parameters<typeof fetch>) => fetch(...a));
    let reason = "connection closed";
    try {
      const res = await fetchFn(this.o.url, { headers, signal: ctrl.signal, cache: "no-store" });
      if (res.status === 404 || res.status === 403) {
        this.stopped = true;
        this.abort = null;
        this.setState("closed", res.status === 404 ? "this dataset is not open to this link (revoked or deleted)" : "not allowed");
        return;
      }
      if (!res.ok || !res.body) throw new Error(`HTTP ${res.status}`);
      const parser = new SseParser();
      const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
      this.armIdle(ctrl);
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        if (this.abort !== ctrl) return;
        this.armIdle(ctrl);
        for (const e of parser.push(value)) {
          if (e.event === "hello" && this.state !== "live") {
            this.liveSince = Date.now();
            this.setState("live", "");
          }
          this.o.onEvent(e);
        }
      }
    } catch (e) {
      if (this.abort !== ctrl) return; // aborted on purpose; whoever aborted decides what next
      reason = (e as Error).message || "network error";
    }
    if (this.abort === ctrl) {
      this.abort = null;
      this.retryLater(reason);
    }
  }
}
