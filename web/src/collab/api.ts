// Typed client of the collaboration API (docs/collaboration.md): the dataset's
// role, marks, replies, saved views. Every request carries the dataset's key
// headers; a failed request throws Error(detail), a stale version throws
// ConflictError with both versions.

export type MarkKind = "point" | "polyline" | "polygon";
export type Role = "view" | "edit" | "owner" | "admin" | "public";
/** A vertex in the dataset's projected frame (metres; z = data elevation). */
export type Vertex = [number, number, number];

export interface Mark {
  id: string;
  kind: MarkKind;
  coordinates: Vertex[];
  title: string;
  note: string;
  category: string;
  colour: string;
  properties: Record<string, unknown>;
  author: string;
  created_at: string;
  updated_at: string;
  version: number;
  replies: number;
}

export interface NewMark {
  kind: MarkKind;
  coordinates: Vertex[];
  title: string;
  note?: string;
  category?: string;
  properties?: Record<string, unknown>;
}

/** The fields of a mark a person edits. */
export type MarkPatch = Partial<Pick<Mark, "title" | "note" | "category" | "coordinates" | "properties">>;

export interface Reply {
  id: string;
  annotation_id: string;
  author: string;
  text: string;
  created_at: string;
}

export interface SavedView {
  id: string;
  name: string;
  /** A view state "v1;..." (docs/view-state.md). */
  state: string;
  /** null: every mark; else the ids of the marks shown. */
  marks: string[] | null;
  author: string;
  created_at: string;
  updated_at: string;
  version: number;
}

export interface NewView {
  name: string;
  state: string;
  marks?: string[] | null;
}

/** What the viewer reads of GET /api/datasets/{id}. */
export interface DatasetInfo {
  id: string;
  name: string;
  role?: Role;
  /** The name the caller's writes record; from the sign-on header when user_source is "header". */
  user?: string | null;
  user_source?: "header" | "page" | null;
  [k: string]: unknown;
}

/** An HTTP failure: the server's one-line `detail`, its status and error name. */
export class ApiError extends Error {
  constructor(message: string, readonly status: number, readonly error: string | null) {
    super(message);
  }
}

/** 409: someone changed the object since the version edited. */
export class ConflictError<T> extends ApiError {
  constructor(message: string, readonly current: T, readonly attempted: unknown) {
    super(message, 409, "Conflict");
  }
}

type Fetch = typeof fetch;

export class CollabApi {
  private readonly base: string;

  /**
   * @param datasetId the dataset
   * @param headers the key (and display name) headers, read for every request so a
   *   name typed later is sent
   */
  constructor(readonly datasetId: string, private readonly headers: () => Record<string, string>,
              private readonly fetchFn: Fetch = (...a) => fetch(...a)) {
    this.base = `/api/datasets/${encodeURIComponent(datasetId)}`;
  }

  private async request<T>(method: string, path: string, body?: unknown): Promise<T> {
    const headers: Record<string, string> = { Accept: "application/json", ...this.headers() };
    if (body !== undefined) headers["Content-Type"] = "application/json";
    const res = await this.fetchFn(this.base + path, {
      method, headers, body: body === undefined ? undefined : JSON.stringify(body),
    });
    if (res.status === 204) return undefined as T;
    let data: unknown = null;
    try {
      data = await res.json();
    } catch {
      // no JSON body: judged by the status below
    }
    if (res.ok) return data as T;
    const b = (data ?? {}) as { detail?: unknown; error?: unknown; current?: unknown };
    const detail = typeof b.detail === "string" ? b.detail : `${res.status} ${res.statusText}`.trim();
    const error = typeof b.error === "string" ? b.error : null;
    if (res.status === 409 && b.current !== undefined) throw new ConflictError(detail, b.current, body);
    throw new ApiError(detail, res.status, error);
  }

  dataset(): Promise<DatasetInfo> {
    return this.request("GET", "");
  }

  async marks(): Promise<{ annotations: Mark[]; seq: number }> {
    return this.request("GET", "/annotations");
  }

  mark(id: string): Promise<Mark> {
    return this.request("GET", `/annotations/${encodeURIComponent(id)}`);
  }

  createMark(m: NewMark): Promise<Mark> {
    return this.request("POST", "/annotations", m);
  }

  /** @throws ConflictError<Mark> when `version` is not the stored one */
  updateMark(id: string, patch: MarkPatch, version: number): Promise<Mark> {
    return this.request("PATCH", `/annotations/${encodeURIComponent(id)}`, { ...patch, version });
  }

  /** @throws ConflictError<Mark> when `version` is not the stored one */
  deleteMark(id: string, version: number): Promise<void> {
    return this.request("DELETE", `/annotations/${encodeURIComponent(id)}?version=${version}`);
  }

  async replies(markId: string): Promise<Reply[]> {
    const r = await this.request<{ replies: Reply[] }>("GET", `/annotations/${encodeURIComponent(markId)}/replies`);
    return r.replies;
  }

  createReply(markId: string, text: string): Promise<Reply> {
    return this.request("POST", `/annotations/${encodeURIComponent(markId)}/replies`, { text });
  }

  deleteReply(markId: string, replyId: string): Promise<void> {
    return this.request("DELETE", `/annotations/${encodeURIComponent(markId)}/replies/${encodeURIComponent(replyId)}`);
  }

  async views(): Promise<SavedView[]> {
    const r = await this.request<{ views: SavedView[] }>("GET", "/views");
    return r.views;
  }

  view(id: string): Promise<SavedView> {
    return this.request("GET", `/views/${encodeURIComponent(id)}`);
  }

  createView(v: NewView): Promise<SavedView> {
    return this.request("POST", "/views", v);
  }

  /** @throws ConflictError<SavedView> when `version` is not the stored one */
  updateView(id: string, patch: Partial<NewView>, version: number): Promise<SavedView> {
    return this.request("PATCH", `/views/${encodeURIComponent(id)}`, { ...patch, version });
  }

  deleteView(id: string): Promise<void> {
    return this.request("DELETE", `/views/${encodeURIComponent(id)}`);
  }
}
