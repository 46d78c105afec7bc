// Saved views: a name, the view state of the URL hash (camera, projection,
// every shading parameter) and the set of marks shown. Listed to switch
// between; each has a link /view/<id>#sv=<view id> that opens it.
import type { SavedView } from "../collab/api";
import { LIMITS } from "../collab/categories";
import { button, h, when } from "../collab/dom";
import type { CollabSession } from "../collab/session";

export interface SavedViewsHost {
  /** The view state string of the picture now. */
  state(): string;
  /** Ids of the marks the list shows now, or null when no filter hides any. */
  shownMarks(): string[] | null;
  open(v: SavedView): void;
  askName(): Promise<boolean>;
  /** Marks the view must show besides those listed (a profile shown now, kept as a mark). */
  extraMarks?(): Promise<string[]>;
}

/** The link that opens a saved view (the key is not in it: the receiver needs their own). */
export function savedViewLink(origin: string, datasetId: string, viewId: string): string {
  return `${origin}/view/${encodeURIComponent(datasetId)}#sv=${encodeURIComponent(viewId)}`;
}

export class SavedViews {
  readonly el: HTMLElement;
  private readonly ul: HTMLUListElement;
  private readonly message: HTMLParagraphElement;
  private current: string | null = null;

  constructor(private readonly session: CollabSession, private readonly host: SavedViewsHost) {
    this.ul = h("ul", { class: "views" });
    this.message = h("p", { class: "message", role: "status", hidden: true });
    this.el = h("div", { class: "saved-views" }, h("h3", {}, "Saved views"));
    if (session.canWrite) this.el.append(this.form());
    this.el.append(this.ul, this.message);
    session.store.subscribe((what) => {
      if (what === "views") this.render();
    });
    this.render();
  }

  /** Mark a view as the one shown (after opening it from a link). */
  setCurrent(id: string | null): void {
    this.current = id;
    this.render();
  }

  private say(text: string): void {
    this.message.textContent = text;
    this.message.hidden = text === "";
  }

  private form(): HTMLFormElement {
    const name = h("input", { name: "view-name", maxlength: String(LIMITS.viewName), placeholder: "name of this view", required: true });
    const save = h("button", { type: "submit", name: "view-save" }, "Save view");
    const f = h("form", { class: "view-form", "aria-label": "save the current view", autocomplete: "off" }, name, save);
    f.addEventListener("submit", (e) => {
      e.preventDefault();
      const n = name.value.trim();
      if (!n) return;
      void (async () => {
        if (!(await this.host.askName())) return;
        save.disabled = true;
        try {
          const extra = (await this.host.extraMarks?.()) ?? [];
          let marks = this.host.shownMarks();
          // "all marks" would leave the extra ones out of nothing: list them all with it
          if (extra.length) marks = [...(marks ?? this.session.store.visible().map((m) => m.id).filter((id) => !extra.includes(id))), ...extra];
          const v = await this.session.saveView({ name: n, state: this.host.state(), marks });
          name.value = "";
          this.current = v.id;
          this.render();
          this.say(`Saved “${v.name}”.`);
        } catch (err) {
          this.say((err as Error).message);
        } finally {
          save.disabled = false;
        }
      })();
    });
    return f;
  }

  private render(): void {
    const views = this.session.store.savedViews();
    const items = views.map((v) => {
      const link = savedViewLink(location.origin, this.session.datasetId, v.id);
      const open = button(v.name, () => {
        this.current = v.id;
        this.host.open(v);
        this.render();
      }, { class: "link name", name: "view-open", title: `open this view (saved by ${v.author}, ${when(v.updated_at)})` });
      const copy = button("Copy link", () => {
        const done = () => this.say("Link copied (it opens the view for anyone holding a key to this dataset).");
        if (navigator.clipboard) navigator.clipboard.writeText(link).then(done, () => this.say(link));
        else this.say(link);
      }, { name: "view-copy-link" });
      const a = h("a", { href: link, class: "view-link", name: "view-link" }, "link");
      const li = h("li", { class: "view", "data-id": v.id }, open,
        h("span", { class: "meta" }, `${v.marks === null ? "all marks" : `${v.marks.length} mark${v.marks.length === 1 ? "" : "s"}`} · `, h("span", { class: "author" }, v.author)),
        h("span", { class: "actions" }, copy, a));
      if (v.id === this.current) li.classList.add("current");
      if (this.session.canWrite) {
        li.querySelector(".actions")!.append(button("Delete", () => {
          this.session.deleteView(v.id).catch((e: Error) => this.say(e.message));
        }, { name: "view-delete" }));
      }
      return li;
    });
    if (!items.length) items.push(h("li", { class: "empty" }, "No saved views."));
    this.ul.replaceChildren(...items);
  }
}
