// The dataset list: one row per dataset, kept live through server-sent events.
import { type Dataset, deleteDataset, followDataset } from "./api";
import { TERMINAL, formatBytes, statusText, summaryText } from "./format";

interface Row {
  dataset: Dataset;
  el: HTMLLIElement;
  stop: (() => void) | null;
}

function el<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  className: string,
  text?: string,
): HTMLElementTagNameMap[K] {
  const node = document.createElement(tag);
  node.className = className;
  if (text !== undefined) node.textContent = text;
  return node;
}

export class DatasetList {
  private rows = new Map<string, Row>();

  constructor(
    private readonly list: HTMLUListElement,
    private readonly empty: HTMLElement,
  ) {}

  /** Replace the whole list (first load). */
  setAll(datasets: Dataset[]): void {
    for (const row of this.rows.values()) row.stop?.();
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
      row = { dataset: d, el: li, stop: null };
      this.rows.set(d.id, row);
      if (atTop) this.list.prepend(li);
      else this.list.append(li);
    }
    const was = row.dataset.status;
    row.dataset = d;
    this.render(row, was !== d.status || !row.el.hasChildNodes());
    if (!TERMINAL.has(d.status) && !row.stop) {
      row.stop = followDataset(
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
    row.stop?.();
    row.el.remove();
    this.rows.delete(id);
    this.updateEmpty();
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
      // Shown once the picture has loaded; a missing thumbnail (404, or no
      // renderer on this server) leaves no empty box behind. Invisible, not
      // display:none, while loading: a lazy image that takes no room never
      // loads.
      const thumb = el("div", "thumb loading");
      if (d.status === "ready") {
        const img = el("img", "");
        img.alt = "";
        img.loading = "lazy";
        img.onload = () => {
          thumb.classList.remove("loading");
        };
        img.onerror = () => {
          thumb.remove();
        };
        img.src = `${d.links.thumbnail}?w=240&h=160`;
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
      const actions = el("div", "actions");
      const del = el("button", "delete", "Delete");
      del.type = "button";
      del.onclick = async () => {
        if (!confirm(`Delete ${d.name}?`)) return;
        del.disabled = true;
        try {
          await deleteDataset(d.id);
          this.remove(d.id);
        } catch (e) {
          del.disabled = false;
          alert((e as Error).message);
        }
      };
      actions.append(del);
      body.append(title, meta, status, summary);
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
