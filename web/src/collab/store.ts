// The collaboration state of one open dataset, without DOM or network: marks
// and saved views by id, the last change seq applied, reply counts, and the
// list filter (category, author). Change events (docs/collaboration.md, "Live
// changes") apply in seq order and idempotently: an event at or below the last
// seq is ignored, a mark or view is never replaced by an older version, and a
// deleted id never comes back (ids are random and never reused).
import type { Mark, Reply, SavedView } from "./api";

export type ChangeKind =
  | "mark.created" | "mark.updated" | "mark.deleted"
  | "reply.created" | "reply.deleted"
  | "view.created" | "view.updated" | "view.deleted"
  | "dataset.deleted";

export interface ChangeEvent {
  seq: number;
  kind: ChangeKind;
  id: string;
  data: unknown;
  author: string;
  at: string;
}

export interface MarkFilter {
  /** Categories shown; null: all. */
  categories: ReadonlySet<string> | null;
  /** Authors shown; null: all. */
  authors: ReadonlySet<string> | null;
  /** Marks shown (a saved view's set); null: all. */
  ids: ReadonlySet<string> | null;
}

export type StoreListener = (what: "marks" | "views" | "replies" | "dataset", id: string | null) => void;

export class CollabStore {
  readonly marks = new Map<string, Mark>();
  readonly views = new Map<string, SavedView>();
  /** Replies known per mark: threads fetched, and replies written or received since (a thread is fetched when opened). */
  readonly replies = new Map<string, Reply[]>();
  seq = 0;
  deleted = false;
  filter: MarkFilter = { categories: null, authors: null, ids: null };
  private readonly gone = new Set<string>();
  private readonly seenReplies = new Set<string>();
  private readonly listeners = new Set<StoreListener>();

  subscribe(fn: StoreListener): () => void {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  private emit(what: Parameters<StoreListener>[0], id: string | null): void {
    for (const fn of this.listeners) fn(what, id);
  }

  /** The full state from GET .../annotations (and .../views): replaces what was there. */
  load(marks: Mark[], seq: number, views?: SavedView[]): void {
    this.marks.clear();
    for (const m of marks) if (!this.gone.has(m.id)) this.marks.set(m.id, m);
    if (views) {
      this.views.clear();
      for (const v of views) if (!this.gone.has(v.id)) this.views.set(v.id, v);
    }
    this.seq = Math.max(this.seq, seq);
    this.emit("marks", null);
    if (views) this.emit("views", null);
  }

  /** Keep a mark (from an answer or an event) unless a newer version or its deletion is known. */
  upsertMark(m: Mark): boolean {
    if (this.gone.has(m.id)) return false;
    const old = this.marks.get(m.id);
    if (old && old.version > m.version) return false;
    if (old && old.version === m.version && old.updated_at === m.updated_at && old.replies === m.replies) return false;
    this.marks.set(m.id, m);
    this.emit("marks", m.id);
    return true;
  }

  removeMark(id: string): boolean {
    this.gone.add(id);
    this.replies.delete(id);
    if (!this.marks.delete(id)) return false;
    this.emit("marks", id);
    return true;
  }

  upsertView(v: SavedView): boolean {
    if (this.gone.has(v.id)) return false;
    const old = this.views.get(v.id);
    if (old && old.version >= v.version) return false;
    this.views.set(v.id, v);
    this.emit("views", v.id);
    return true;
  }

  removeView(id: string): boolean {
    this.gone.add(id);
    if (!this.views.delete(id)) return false;
    this.emit("views", id);
    return true;
  }

  /** Replies of a thread as fetched (oldest first). */
  setReplies(markId: string, replies: Reply[]): void {
    const known = this.replies.get(markId) ?? [];
    for (const r of replies) this.seenReplies.add(r.id);
    const ids = new Set(replies.map((r) => r.id));
    // a reply that arrived by event while the fetch was on its way is kept
    const merged = [...replies, ...known.filter((r) => !ids.has(r.id) && !this.gone.has(r.id))];
    merged.sort((a, b) => a.created_at.localeCompare(b.created_at));
    const kept = merged.filter((r) => !this.gone.has(r.id));
    this.replies.set(markId, kept);
    const m = this.marks.get(markId);
    if (m && m.replies !== kept.length) {
      this.marks.set(markId, { ...m, replies: kept.length });
      this.emit("marks", markId);
    }
    this.emit("replies", markId);
  }

  addReply(r: Reply): boolean {
    if (this.gone.has(r.id) || this.seenReplies.has(r.id)) return false;
    this.seenReplies.add(r.id);
    // kept even when the thread was not fetched (yet): a fetch on its way may
    // predate this reply, and setReplies merges what it brings with what is here
    const list = this.replies.get(r.annotation_id) ?? [];
    list.push(r);
    list.sort((a, b) => a.created_at.localeCompare(b.created_at));
    this.replies.set(r.annotation_id, list);
    this.bumpReplies(r.annotation_id, +1);
    this.emit("replies", r.annotation_id);
    return true;
  }

  removeReply(markId: string | null, replyId: string): boolean {
    if (this.gone.has(replyId)) return false;
    this.gone.add(replyId);
    let owner = markId;
    for (const [mid, list] of this.replies) {
      const i = list.findIndex((r) => r.id === replyId);
      if (i >= 0) {
        list.splice(i, 1);
        owner = mid;
      }
    }
    if (owner === null) return false;
    this.bumpReplies(owner, -1);
    this.emit("replies", owner);
    return true;
  }

  // The mark's reply count follows its thread (the list shows it).
  private bumpReplies(markId: string, by: number): void {
    const m = this.marks.get(markId);
    if (!m) return;
    this.marks.set(markId, { ...m, replies: Math.max(0, m.replies + by) });
    this.emit("marks", markId);
  }

  /**
   * Apply one change event. Returns false when it was already applied (seq at or
   * below the last one); the caller need not order or deduplicate.
   */
  apply(e: ChangeEvent): boolean {
    if (!(e.seq > this.seq)) return false;
    this.seq = e.seq;
    const data = (e.data ?? {}) as Record<string, unknown>;
    switch (e.kind) {
      case "mark.created":
      case "mark.updated":
        this.upsertMark(data as unknown as Mark);
        break;
      case "mark.deleted":
        this.removeMark(String(data.id ?? e.id));
        break;
      case "reply.created":
        this.addReply(data as unknown as Reply);
        break;
      case "reply.deleted":
        this.removeReply(typeof data.annotation_id === "string" ? data.annotation_id : null, String(data.id ?? e.id));
        break;
      case "view.created":
      case "view.updated":
        this.upsertView(data as unknown as SavedView);
        break;
      case "view.deleted":
        this.removeView(String(data.id ?? e.id));
        break;
      case "dataset.deleted":
        this.deleted = true;
        this.emit("dataset", e.id);
        break;
      default:
        // a kind this page does not know (a newer server): skipped, the seq still counts
        break;
    }
    return true;
  }

  setFilter(f: Partial<MarkFilter>): void {
    this.filter = { ...this.filter, ...f };
    this.emit("marks", null);
  }

  /** Whether a mark passes the filter. */
  shows(m: Mark): boolean {
    const f = this.filter;
    return (!f.categories || f.categories.has(m.category))
      && (!f.authors || f.authors.has(m.author))
      && (!f.ids || f.ids.has(m.id));
  }

  /** Every mark, newest first. */
  all(): Mark[] {
    return [...this.marks.values()].sort((a, b) => b.created_at.localeCompare(a.created_at) || a.id.localeCompare(b.id));
  }

  /** The marks that pass the filter, newest first. */
  visible(): Mark[] {
    return this.all().filter((m) => this.shows(m));
  }

  /** Authors of the marks, sorted. */
  authors(): string[] {
    return [...new Set([...this.marks.values()].map((m) => m.author))].sort((a, b) => a.localeCompare(b));
  }

  /** Saved views by name. */
  savedViews(): SavedView[] {
    return [...this.views.values()].sort((a, b) => a.name.localeCompare(b.name) || a.id.localeCompare(b.id));
  }
}
