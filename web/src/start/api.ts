// The service's dataset and sharing API, as the start page uses it. Every
// request about one dataset carries this browser's key for it (KeyRing);
// the list carries all of them (docs/collaboration.md, "Keys").
import type { KeyRing } from "../collab/keys";
import { SseParser } from "./sse";

export type Status = "queued" | "building" | "ready" | "failed";
/** The caller's role on a dataset ("admin": the operator, or everyone with --public). */
export type Role = "public" | "view" | "edit" | "owner" | "admin";

export interface Dataset {
  id: string;
  name: string;
  filename: string;
  size_bytes: number;
  status: Status;
  progress: number;
  stage: string | null;
  error: string | null;
  summary: Record<string, unknown> | null;
  origin: string;
  visibility?: "private" | "public";
  /** Absent or null in progress events: keep the role the list gave. */
  role?: Role | null;
  created_at: string | null;
  links: { view: string; tileset: string; events: string; thumbnail: string; share?: string | null };
}

/** The upload answer: the dataset plus its owner key, this once. */
export interface Uploaded extends Dataset {
  owner_key: string;
}

export interface Share {
  id: string;
  role: "view" | "edit" | "owner";
  label: string;
  created_at: string;
  expires_at: string | null;
  revoked_at: string | null;
  active: boolean;
}

/** A new share link: its key (and the link holding it) are shown this once. */
export interface ShareCreated extends Share {
  key: string;
  link: string;
}

async function failure(res: Response): Promise<Error> {
  try {
    const body = (await res.json()) as { detail?: unknown };
    if (typeof body.detail === "string") return new Error(body.detail);
  } catch {
    // not JSON: fall through to the status line
  }
  return new Error(`${res.status} ${res.statusText}`);
}

/**
 * The key header of one dataset. Only the key: nothing the start page sends
 * is attributed to a person, and a display name outside Latin-1 cannot be a
 * header value as it stands.
 */
export function keyHeaders(ring: KeyRing, id: string): Record<string, string> {
  const key = ring.get(id);
  return key ? { Authorization: `Bearer ${key}` } : {};
}

const dsUrl = (id: string) => `/api/datasets/${encodeURIComponent(id)}`;

/** Datasets per listing page the start page asks for, and the most pages it reads. */
export const LIST_PAGE = 100;
export const LIST_MAX_PAGES = 50;

/**
 * Every dataset the ring's keys open, newest first: the listing is paginated
 * (`?limit=&cursor=`, `next_cursor` null on the last page), so follow it, up
 * to LIST_MAX_PAGES pages.
 */
export async function listDatasets(ring: KeyRing): Promise<Dataset[]> {
  const all: Dataset[] = [];
  let cursor: string | null = null;
  for (let page = 0; page < LIST_MAX_PAGES; page++) {
    const query = new URLSearchParams({ limit: String(LIST_PAGE) });
    if (cursor) query.set("cursor", cursor);
    const res = await fetch(`/api/datasets?${query.toString()}`, {
      headers: { Accept: "application/json", ...ring.listHeaders() },
    });
    if (!res.ok) throw await failure(res);
    const body = (await res.json()) as { datasets: Dataset[]; next_cursor?: string | null };
    all.push(...body.datasets);
    cursor = body.next_cursor ?? null;
    if (!cursor) break;
  }
  return all;
}

export async function deleteDataset(ring: KeyRing, id: string): Promise<void> {
  const res = await fetch(dsUrl(id), { method: "DELETE", headers: keyHeaders(ring, id) });
  if (!res.ok && res.status !== 404) throw await failure(res);
}

/** The dataset's thumbnail as a Blob (an <img src> could not send the key header). */
export async function fetchThumbnail(ring: KeyRing, d: Dataset, w: number, h: number,
  signal: AbortSignal): Promise<Blob> {
  const res = await fetch(`${d.links.thumbnail}?w=${w}&h=${h}`, { headers: keyHeaders(ring, d.id), signal });
  if (!res.ok) throw await failure(res);
  return res.blob();
}

export async function listShares(ring: KeyRing, id: string): Promise<Share[]> {
  const res = await fetch(`${dsUrl(id)}/shares`, { headers: { Accept: "application/json", ...keyHeaders(ring, id) } });
  if (!res.ok) throw await failure(res);
  return ((await res.json()) as { shares: Share[] }).shares;
}

export async function createShare(ring: KeyRing, id: string,
  body: { role: "view" | "edit"; label: string; expires_in_s: number | null }): Promise<ShareCreated> {
  const res = await fetch(`${dsUrl(id)}/shares`, {
    method: "POST",
    headers: { "Content-Type": "application/json", ...keyHeaders(ring, id) },
    body: JSON.stringify(body),
  });
  if (res.status !== 201) throw await failure(res);
  return (await res.json()) as ShareCreated;
}

export async function revokeShare(ring: KeyRing, id: string, shareId: string): Promise<void> {
  const res = await fetch(`${dsUrl(id)}/shares/${encodeURIComponent(shareId)}`, {
    method: "DELETE", headers: keyHeaders(ring, id),
  });
  if (!res.ok) throw await failure(res);
}

/** Upload with progress (fetch cannot report upload progress; XHR can). */
export function uploadDataset(
  file: File,
  fields: { name?: string; seaLevel?: string },
  onProgress: (loaded: number, total: number) => void,
): Promise<Uploaded> {
  return new Promise((resolve, reject) => {
    const form = new FormData();
    form.append("file", file, file.name);
    if (fields.name) form.append("name", fields.name);
    if (fields.seaLevel) form.append("sea_level", fields.seaLevel);
    const xhr = new XMLHttpRequest();
    xhr.open("POST", "/api/datasets");
    xhr.responseType = "json";
    xhr.upload.onprogress = (e) => onProgress(e.loaded, e.lengthComputable ? e.total : 0);
    xhr.onerror = () => reject(new Error("network error during upload"));
    xhr.onload = () => {
      const body = xhr.response as (Uploaded & { detail?: string }) | null;
      if (xhr.status === 202 && body) resolve(body);
      else reject(new Error(body?.detail ?? `upload failed: HTTP ${xhr.status}`));
    };
    xhr.send(form);
  });
}

const RETRY_MS = 2000;

/**
 * Follow a dataset's server-sent events until it is ready, failed or gone.
 * Read with fetch, since EventSource cannot send the key header; a dropped
 * stream is opened again (the first event says where the build is). 404
 * means deleted, or a key revoked meanwhile: gone either way.
 */
export function followDataset(
  ring: KeyRing,
  id: string,
  onUpdate: (d: Dataset) => void,
  onGone: () => void,
): () => void {
  const abort = new AbortController();
  let timer = 0;
  const run = async (): Promise<void> => {
    try {
      const res = await fetch(`${dsUrl(id)}/events`, {
        headers: { Accept: "text/event-stream", ...keyHeaders(ring, id) }, signal: abort.signal,
      });
      if (res.status === 404) return onGone();
      if (res.ok && res.body) {
        const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
        const parser = new SseParser();
        for (;;) {
          const { value, done } = await reader.read();
          if (done) break;
          for (const ev of parser.push(value)) {
            if (ev.event === "deleted") return onGone();
            if (ev.event === "progress" || ev.event === "ready" || ev.event === "failed") {
              onUpdate(JSON.parse(ev.data) as Dataset);
              if (ev.event !== "progress") return;
            }
          }
        }
      }
    } catch {
      // a dropped connection, or stopped: retried below unless stopped
    }
    if (!abort.signal.aborted) timer = window.setTimeout(() => void run(), RETRY_MS);
  };
  void run();
  return () => {
    abort.abort();
    window.clearTimeout(timer);
  };
}
