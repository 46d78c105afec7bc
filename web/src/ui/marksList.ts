// The side list of marks, filterable by category and author; each entry has
// fly-to, its reply thread and, for writers, edit and delete. Entries are
// kept per id and updated in place, so an open thread or a half-typed reply
// survives a change arriving live.
import { ConflictError, type Mark, type MarkKind } from "../collab/api";
import { CATEGORIES, category } from "../collab/categories";
import { button, h, when } from "../collab/dom";
import type { CollabSession } from "../collab/session";
import { RepliesThread } from "./replies";

const KIND_NAME: Record<MarkKind, string> = { point: "point", polyline: "line", polygon: "area" };
const PAGE = 200;

export interface MarksListHost {
  flyTo(m: Mark): void;
  edit(m: Mark): void;
  select(id: string | null): void;
  /** Ask for a display name if none is known; false when the person declined. */
  askName(): Promise<boolean>;
}

interface Entry {
  li: HTMLLIElement;
  mark: Mark;
  thread: RepliesThread | null;
}

export class MarksList {
  readonly el: HTMLElement;
  private readonly ul: HTMLUListElement;
  private readonly catSel: HTMLSelectElement;
  private readonly authorSel: HTMLSelectElement;
  private readonly summary: HTMLParagraphElement;
  private readonly entries = new Map<string, Entry>();
  private selected: string | null = null;
  /** Entries in the DOM at most (10,000 marks would be 100,000 nodes): more on request. */
  private limit = PAGE;

  constructor(private readonly session: CollabSession, private readonly host: MarksListHost) {
    this.catSel = h("select", { name: "filter-category", "aria-label": "category" },
      h("option", { value: "" }, "all categories"),
      ...CATEGORIES.map((c) => h("option", { value: c.id }, c.label)));
    this.authorSel = h("select", { name: "filter-author", "aria-label": "author" }, h("option", { value: "" }, "all authors"));
    this.catSel.addEventListener("change", () => this.applyFilter());
    this.authorSel.addEventListener("change", () => this.applyFilter());
    this.summary = h("p", { class: "summary" });
    this.ul = h("ul", { class: "marks" });
    this.el = h("div", { class: "marks-list" },
      h("div", { class: "filters" }, this.catSel, this.authorSel),
      this.summary, this.ul);
    session.store.subscribe((what, id) => {
      if (what === "marks") this.render(id);
    });
    this.render(null);
  }

  private applyFilter(): void {
    const c = this.catSel.value;
    const a = this.authorSel.value;
    this.session.store.setFilter({ categories: c ? new Set([c]) : null, authors: a ? new Set([a]) : null });
  }

  /** Clear the category and author filters (e.g. when a saved view sets its own set). */
  clearFilters(): void {
    this.catSel.value = "";
    this.authorSel.value = "";
  }

  setSelected(id: string | null): void {
    this.selected = id;
    if (id && !this.entries.has(id)) this.render(null); // selected on the map beyond the listed page
    for (const [mid, e] of this.entries) e.li.classList.toggle("selected", mid === id);
    if (id) this.entries.get(id)?.li.scrollIntoView({ block: "nearest" });
  }

  private authors(): void {
    const current = this.authorSel.value;
    const names = this.session.store.authors();
    const have = [...this.authorSel.options].slice(1).map((o) => o.value);
    if (have.join("\n") === names.join("\n")) return;
    this.authorSel.replaceChildren(h("option", { value: "" }, "all authors"), ...names.map((n) => h("option", { value: n }, n)));
    this.authorSel.value = names.includes(current) ? current : "";
  }

  private render(changed: string | null): void {
    const store = this.session.store;
    this.authors();
    const visible = store.visible();
    const sel = this.selected ? visible.findIndex((m) => m.id === this.selected) : -1;
    const shown = visible.slice(0, Math.max(this.limit, sel + 1));
    const ids = new Set(shown.map((m) => m.id));
    for (const [id, e] of this.entries) {
      if (!ids.has(id)) {
        e.thread?.dispose();
        e.li.remove();
        this.entries.delete(id);
      }
    }
    let prev: HTMLLIElement | null = null;
    for (const m of shown) {
      let e = this.entries.get(m.id);
      if (!e) {
        e = this.entry(m);
        this.entries.set(m.id, e);
      } else if (changed === null || changed === m.id) {
        this.fill(e, m);
      }
      // keep DOM order without moving nodes that are already in place (a move blurs a focused reply box)
      const want: ChildNode | null = prev ? prev.nextSibling : this.ul.firstChild;
      if (want !== e.li) this.ul.insertBefore(e.li, want);
      prev = e.li;
    }
    const total = store.marks.size;
    this.summary.replaceChildren(total === 0 ? "No marks yet." : visible.length === total ? `${total} mark${total === 1 ? "" : "s"}` : `${visible.length} of ${total} marks shown`);
    if (shown.length < visible.length) {
      this.summary.append(` (first ${shown.length} listed) `, button("list more", () => {
        this.limit += PAGE;
        this.render(null);
      }, { class: "link", name: "list-more" }));
    }
    if (store.filter.ids) {
      // a saved view's own set of marks: say so, and offer the way back
      this.summary.append(" (the saved view's marks) ", button("show all", () => {
        this.clearFilters();
        store.setFilter({ ids: null, categories: null, authors: null });
      }, { class: "link", name: "filter-show-all" }));
    }
  }

  private entry(m: Mark): Entry {
    const li = h("li", { class: "mark" });
    const e: Entry = { li, mark: m, thread: null };
    this.fill(e, m);
    return e;
  }

  private fill(e: Entry, m: Mark): void {
    e.mark = m;
    const li = e.li;
    li.dataset.id = m.id;
    li.dataset.kind = m.kind;
    li.dataset.version = String(m.version);
    li.classList.toggle("selected", m.id === this.selected);
    const c = category(m.category);
    const head = h("div", { class: "head" },
      h("i", { class: `swatch kind-${m.kind}`, style: `background:${c.colour}`, title: c.label }),
      button(m.title || "(untitled)", () => this.host.select(m.id), { class: "title link", name: "mark-select" }),
    );
    const meta = h("p", { class: "meta" },
      `${KIND_NAME[m.kind]} · ${c.label} · `, h("span", { class: "author" }, m.author), ` · ${when(m.updated_at)}`);
    const note = m.note ? h("p", { class: "note" }, m.note) : null;
    const repliesBtn = button(`Replies (${m.replies})`, () => this.toggleThread(e), {
      name: "mark-replies", "aria-expanded": String(e.thread !== null) });
    const actions = h("div", { class: "actions" },
      button("Fly to", () => this.host.flyTo(m), { name: "mark-fly" }), repliesBtn);
    if (this.session.canWrite) {
      actions.append(
        button("Edit", () => this.host.edit(m), { name: "mark-edit" }),
        button("Delete", () => this.confirmDelete(e), { name: "mark-delete", title: "anyone who may edit this dataset may delete a mark" }),
      );
    }
    const keep = [...li.querySelectorAll(":scope > .thread, :scope > .confirm")];
    li.replaceChildren(head, meta, ...(note ? [note] : []), actions, ...keep);
  }

  private toggleThread(e: Entry): void {
    if (e.thread) {
      e.thread.dispose();
      e.thread = null;
    } else {
      e.thread = new RepliesThread(this.session, e.mark.id, () => this.host.askName());
      e.li.append(e.thread.el);
    }
    e.li.querySelector("button[name=mark-replies]")?.setAttribute("aria-expanded", String(e.thread !== null));
  }

  /** Delete asks once more in place (no window.confirm: a page dialog is what injected script would open). */
  private confirmDelete(e: Entry): void {
    if (e.li.querySelector(":scope > .confirm")) return;
    const m = e.mark;
    const msg = h("span", {}, "Delete this mark and its replies?");
    const box = h("div", { class: "confirm" }, msg);
    const yes = button("Delete", () => {
      void (async () => {
        if (!(await this.host.askName())) return;
        try {
          await this.session.deleteMark(m.id, e.mark.version);
        } catch (err) {
          if (err instanceof ConflictError) {
            const cur = err.current as Mark;
            this.session.store.upsertMark(cur);
            msg.textContent = `Changed meanwhile (version ${cur.version}, ${when(cur.updated_at)}): look again, then delete.`;
          } else {
            msg.textContent = (err as Error).message;
          }
        }
      })();
    }, { name: "mark-delete-confirm", class: "danger" });
    const no = button("Keep", () => box.remove(), { name: "mark-delete-cancel" });
    box.append(yes, no);
    e.li.append(box);
  }
}
