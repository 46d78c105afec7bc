// window.isohypse.annotations (docs/viewer.md): the collaboration state and
// the page's own API client, for automation and tests. Writes go through the
// session, so they show in the page exactly like writes made by hand.
import type { Mark, MarkPatch, NewMark, Reply, Role, SavedView } from "./api";
import type { LiveState } from "./live";
import type { CollabSession, Received } from "./session";

export interface AnnotationsApi {
  /** Resolves once the marks are loaded and the live stream is connected (a new promise per read). */
  readonly ready: Promise<void>;
  /** Live stream state: "connecting" | "live" | "reconnecting" | "closed". */
  readonly live: LiveState;
  /** The last change seq applied. */
  readonly seq: number;
  readonly role: Role | null;
  readonly canWrite: boolean;
  /** The display name writes are recorded under. */
  readonly user: string;
  /** Every mark, newest first. */
  list(): Mark[];
  /** The marks the list and the map show (filters applied). */
  visible(): Mark[];
  views(): SavedView[];
  /** Changes received on the stream, with Date.now() when each was applied. */
  received(): Received[];
  create(m: NewMark): Promise<Mark>;
  update(id: string, patch: MarkPatch, version: number): Promise<Mark>;
  remove(id: string, version: number): Promise<void>;
  replies(id: string): Promise<Reply[]>;
  reply(id: string, text: string): Promise<Reply>;
  deleteReply(markId: string, replyId: string): Promise<void>;
  saveView(name: string, marks?: string[] | null): Promise<SavedView>;
  openView(id: string): Promise<void>;
  setUser(name: string): void;
}

/**
 * @param session resolves to the session once the dataset's role and marks
 *   are in (rejects when the page has no dataset or it cannot be opened)
 */
export function annotationsApi(session: Promise<CollabSession>, now: () => CollabSession | null,
                               host: { state(): string; openView(v: SavedView): void }): AnnotationsApi {
  const need = (): CollabSession => {
    const s = now();
    if (!s) throw new Error("annotations are not loaded yet: await window.isohypse.annotations.ready");
    return s;
  };
  return {
    get ready() { return session.then((s) => s.whenLive()); },
    get live() { return now()?.liveState ?? "closed"; },
    get seq() { return now()?.store.seq ?? 0; },
    get role() { return now()?.role ?? null; },
    get canWrite() { return now()?.canWrite ?? false; },
    get user() { return now()?.user ?? ""; },
    list: () => now()?.store.all() ?? [],
    visible: () => now()?.store.visible() ?? [],
    views: () => now()?.store.savedViews() ?? [],
    received: () => [...(now()?.received ?? [])],
    create: (m) => need().createMark(m),
    update: (id, patch, version) => need().updateMark(id, patch, version),
    remove: (id, version) => need().deleteMark(id, version),
    replies: (id) => need().loadReplies(id),
    reply: (id, text) => need().reply(id, text),
    deleteReply: (markId, replyId) => need().deleteReply(markId, replyId),
    saveView: (name, marks = null) => need().saveView({ name, state: host.state(), marks }),
    openView: async (id) => host.openView(await need().savedView(id)),
    setUser: (name) => need().setUser(name),
  };
}
