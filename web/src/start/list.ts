// The dataset list: one row per dataset this browser holds a key for (or a
// public demo), kept live through server-sent events. Thumbnails come with
// the key header, as blobs: an <img src> cannot send headers.
import type { KeyRing } from "../collab/keys";
import { inert } from "../core/inert";
import { type Dataset, type Role, deleteDataset, fetchThumbnail, followDataset } from "./api";
import { TERMINAL, canDelete, canShare, formatBytes, mergeDataset, statusText, summaryText } from "./format";

interface Row {
  dataset: Dataset;
  el: HTMLLIElement;
  stop: (() => void) | null;
  /** The thumbnail being fetched or shown: aborted and revoked when the row is redrawn or goes. */
  thumb: { abort: AbortController; url: string | null } | null;
}

const ROLE_TEXT: Record<Role, string> = {
  owner: "yours",
  edit: "shared with you: can mark",
  view: "shared with you: view only",
  public: "public demo",
  admin: "", // the operator, or everyone on a --public server: nothing to say
};

function el<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  className: string,
  text?: string,
): HTMLElementTagNameMap[K] {
  const node = document.createElement(tag);
  node.className = className;
  if (text !== undefined) node.textContent = inert(text);
  return node;
}

export class DatasetList {
  private rows = new Map<string, Row>();

  constructor(
    private readonly list: HTMLUListElement,
    private readonly empty: HTMLElement,
    private readonly ring: KeyRing,
    private readonly onShare: (d: Dataset) => void,
  ) {}

  /** Replace the whole list (first load). */
  setAll(datasets: Dataset[]): void {
    for (const row of this.rows.values()) this.release(row);
    this.rows.clear();
    this.list.replaceChildren();
    for (const d of datasets) this.upsert(d, false);
    this.updateEmpty();
  }

  /** Add a dataset at the top, or update its row in place. */
  upsert(d: Dataset, atTop = true): void {
    let row = this.rows.get(d.id);
    if (!row) {
      const li = el("li", "dataset");
      li.dataset.id = d.id;
      row = { dataset: d, el: li, stop: null, thumb: null };
      this.rows.set(d.id, row);
      if (atTop) this.list.prepend(li);
      else this.list.append(li);
    }
    const was = row.dataset.status;
    row.dataset = mergeDataset(row.dataset, d);
    this.render(row, was !== d.status || !row.el.hasChildNodes());
    if (!TERMINAL.has(d.status) && !row.stop) {
      row.stop = followDataset(
        this.ring,
        d.id,
        (u) => this.upsert(u),
        () => this.remove(d.id),
      );
    } else if (TERMINAL.has(d.status) && row.stop) {
      row.stop();
      row.stop = null;
    }
    this.updateEmpty();
  }

  remove(id: string): void {
    const row = this.rows.get(id);
    if (!row) return;
    this.release(row);
    row.el.remove();
    this.rows.delete(id);
    this.updateEmpty();
  }

  /**
   * Run `load` once `el` comes near the screen (each thumbnail is a server
   * render: a long list should not ask for all of them at once), unless
   * `signal` aborts first.
   */
  private whenSeen(el: HTMLElement, signal: AbortSignal, load: () => void): void {
    if (typeof IntersectionObserver === "undefined") return load();
    const seen = new IntersectionObserver((entries) => {
      if (!entries.some((e) => e.isIntersecting)) return;
      seen.disconnect();
      if (!signal.aborted) load();
    }, { rootMargin: "300px" });
    seen.observe(el);
    signal.addEventListener("abort", () => seen.disconnect());
  }

  private release(row: Row): void {
    row.stop?.();
    row.stop = null;
    this.dropThumb(row);
  }

  private dropThumb(row: Row): void {
    if (!row.thumb) return;
    row.thumb.abort.abort();
    if (row.thumb.url) URL.revokeObjectURL(row.thumb.url);
    row.thumb = null;
  }

  private updateEmpty(): void {
    this.empty.hidden = this.rows.size > 0;
  }

  private render(row: Row, full: boolean): void {
    const d = row.dataset;
    const li = row.el;
    li.dataset.status = d.status;
    if (full) {
      li.replaceChildren();
      this.dropThumb(row);
      // Shown once the picture has loaded; a missing thumbnail (404, or no
      // renderer on this server) leaves no empty box behind.
      const thumb = el("div", "thumb loading");
      if (d.status === "ready") {
        const img = el("img", "");
        img.alt = "";
        img.onload = () => thumb.classList.remove("loading");
        img.onerror = () => thumb.remove();
        const state = { abort: new AbortController(), url: null as string | null };
        row.thumb = state;
        const load = () => fetchThumbnail(this.ring, d, 240, 160, state.abort.signal).then((blob) => {
          if (state.abort.signal.aborted) return;
          state.url = URL.createObjectURL(blob);
          img.src = state.url;
        }, () => {
          if (!state.abort.signal.aborted) thumb.remove();
        });
        this.whenSeen(thumb, state.abort.signal, load);
        thumb.append(img);
      } else {
        thumb.hidden = true;  // no picture before the tiles exist
      }
      const body = el("div", "body");
      const title = el("a", "title", d.name);
      title.href = d.links.view;
      if (d.status !== "ready") title.classList.add("pending");
      const meta = el("div", "meta", `${d.filename} · ${formatBytes(d.size_bytes)}`);
      const status = el("div", "status");
      const bar = el("progress", "bar");
      bar.max = 1;
      const text = el("span", "text");
      status.append(bar, text);
      const summary = el("div", "summary");
      const role = row.dataset.role;
      const access = el("div", "access", role ? ROLE_TEXT[role] : "");
      const actions = el("div", "actions");
      if (canShare(role)) {
        const share = el("button", "share", "Share");
        share.type = "button";
        share.onclick = () => this.onShare(row.dataset);
        actions.append(share);
      }
      if (canDelete(role)) {
        const del = el("button", "delete", "Delete");
        del.type = "button";
        del.onclick = async () => {
          if (!confirm(`Delete ${inert(d.name)}?`)) return;
          del.disabled = true;
          try {
            await deleteDataset(this.ring, d.id);
            this.ring.forget(d.id);
            this.remove(d.id);
          } catch (e) {
            del.disabled = false;
            alert((e as Error).message);
          }
        };
        actions.append(del);
      }
      body.append(title, meta, access, status, summary);
      li.append(thumb, body, actions);
    }
    const bar = li.querySelector<HTMLProgressElement>("progress.bar");
    const text = li.querySelector<HTMLSpanElement>(".status .text");
    const summary = li.querySelector<HTMLDivElement>(".summary");
    if (bar) {
      bar.hidden = TERMINAL.has(d.status);
      if (d.status === "queued") bar.removeAttribute("value");
      else bar.value = d.progress;
    }
    if (text) text.textContent = statusText(d);
    if (summary) summary.textContent = d.status === "ready" ? summaryText(d.summary) : "";
  }
}
