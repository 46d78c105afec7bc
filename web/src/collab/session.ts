// One open dataset's collaboration: who this page is (role, display name),
// the API client, the state and the live stream feeding it. The panel
// (ui/collab.ts) and window.isohypse.annotations both work through it, so a
// write from automation shows in the page like one made by hand.
import { CollabApi, type DatasetInfo, type Mark, type MarkPatch, type NewMark, type NewView, type Reply, type Role, type SavedView } from "./api";
import type { KeyRing } from "./keys";
import { LiveStream, type LiveState, type SseEvent } from "./live";
import { CollabStore, type ChangeEvent } from "./store";

const WRITERS: ReadonlySet<Role> = new Set(["edit", "owner", "admin"]);

/** A change as this page received it (for automation: delivery times). */
export interface Received {
  seq: number;
  kind: string;
  id: string;
  /** Date.now() when the page applied it. */
  receivedAt: number;
}

export class CollabSession {
  readonly api: CollabApi;
  readonly store = new CollabStore();
  readonly live: LiveStream;
  role: Role = "view";
  /** The name the server takes from a trusted sign-on header; null: the page's own. */
  trustedUser: string | null = null;
  liveState: LiveState = "closed";
  liveDetail = "";
  readonly received: Received[] = [];
  private readonly stateListeners = new Set<() => void>();
  private liveWaiters: (() => void)[] = [];

  constructor(readonly datasetId: string, private readonly ring: KeyRing) {
    this.api = new CollabApi(datasetId, () => ring.headers(datasetId));
    this.live = new LiveStream({
      url: `/api/datasets/${encodeURIComponent(datasetId)}/changes`,
      headers: () => ring.headers(datasetId),
      lastSeq: () => this.store.seq,
      onEvent: (e) => this.onEvent(e),
      onState: (s, detail) => {
        this.liveState = s;
        this.liveDetail = detail;
        if (s === "live") {
          const w = this.liveWaiters;
          this.liveWaiters = [];
          w.forEach((f) => f());
        }
        this.changed();
      },
    });
  }

  get canWrite(): boolean {
    return WRITERS.has(this.role);
  }

  /** The name writes are recorded under. */
  get user(): string {
    return this.trustedUser ?? this.ring.user();
  }

  /** Whether the page must ask for a display name before a write. */
  get needsName(): boolean {
    return this.trustedUser === null && this.ring.user() === "";
  }

  setUser(name: string): void {
    this.ring.setUser(name);
    this.changed();
  }

  onChange(fn: () => void): () => void {
    this.stateListeners.add(fn);
    return () => this.stateListeners.delete(fn);
  }

  private changed(): void {
    for (const f of this.stateListeners) f();
  }

  /** Resolves once the live stream is connected (now, if it is). */
  whenLive(): Promise<void> {
    if (this.liveState === "live") return Promise.resolve();
    return new Promise((resolve) => this.liveWaiters.push(resolve));
  }

  /** Role and name from the dataset, then marks and views, then the live stream. */
  async open(): Promise<DatasetInfo> {
    const info = await this.api.dataset();
    this.role = info.role ?? "view";
    this.trustedUser = typeof info.user === "string" && info.user_source === "header" ? info.user : null;
    await this.refresh();
    this.live.start();
    // a fetch stream can hang on without error when the network goes: say so at once, resume when back
    window.addEventListener("offline", this.offline);
    window.addEventListener("online", this.online);
    this.changed();
    return info;
  }

  /**
   * Fetch everything. The stream then starts after the seq of this answer, so
   * nothing between the two is missed (changes missed while disconnected come
   * back through Last-Event-ID).
   */
  async refresh(): Promise<void> {
    const [marks, views] = await Promise.all([this.api.marks(), this.api.views()]);
    this.store.load(marks.annotations, marks.seq, views);
  }

  close(): void {
    window.removeEventListener("offline", this.offline);
    window.removeEventListener("online", this.online);
    this.live.stop();
  }

  private readonly offline = () => this.live.drop("offline");
  private readonly online = () => this.live.reconnectNow();

  private onEvent(e: SseEvent): void {
    if (e.event !== "change") return;
    let change: ChangeEvent;
    try {
      change = JSON.parse(e.data) as ChangeEvent;
    } catch {
      console.warn("change event ignored: not JSON");
      return;
    }
    if (this.store.apply(change)) {
      this.received.push({ seq: change.seq, kind: change.kind, id: change.id, receivedAt: Date.now() });
      if (this.received.length > 1000) this.received.splice(0, this.received.length - 1000);
      if (change.kind === "dataset.deleted") this.live.stop();
    }
  }

  // ------------------------------------------------------------------ writes (the answer is applied at once; its event later is a no-op)

  async createMark(m: NewMark): Promise<Mark> {
    const out = await this.api.createMark(m);
    this.store.upsertMark(out);
    return out;
  }

  async updateMark(id: string, patch: MarkPatch, version: number): Promise<Mark> {
    const out = await this.api.updateMark(id, patch, version);
    this.store.upsertMark(out);
    return out;
  }

  async deleteMark(id: string, version: number): Promise<void> {
    await this.api.deleteMark(id, version);
    this.store.removeMark(id);
  }

  async loadReplies(markId: string): Promise<Reply[]> {
    const list = await this.api.replies(markId);
    this.store.setReplies(markId, list);
    return this.store.replies.get(markId) ?? list;
  }

  async reply(markId: string, text: string): Promise<Reply> {
    const out = await this.api.createReply(markId, text);
    this.store.addReply(out);
    return out;
  }

  async deleteReply(markId: string, replyId: string): Promise<void> {
    await this.api.deleteReply(markId, replyId);
    this.store.removeReply(markId, replyId);
  }

  async saveView(v: NewView): Promise<SavedView> {
    const out = await this.api.createView(v);
    this.store.upsertView(out);
    return out;
  }

  async deleteView(id: string): Promise<void> {
    await this.api.deleteView(id);
    this.store.removeView(id);
  }

  async savedView(id: string): Promise<SavedView> {
    const known = this.store.views.get(id);
    if (known) return known;
    const v = await this.api.view(id);
    this.store.upsertView(v);
    return v;
  }
}
