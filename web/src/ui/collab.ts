// The collaboration section of the side panel: who you are and what you may
// do, the live stream's state, the mark editor (a mark drawn with the marks
// layer's tool bar opens it), the marks list and the saved views. A view-only
// key gets no write control at all (not disabled ones: none).
import "./collab.css";
import type { Mark, SavedView } from "../collab/api";
import { button, h } from "../collab/dom";
import type { MarksDrawing } from "../collab/layer";
import type { LiveState } from "../collab/live";
import type { CollabSession } from "../collab/session";
import { MarkEditor, type EditTarget } from "./markEditor";
import { MarksList } from "./marksList";
import { SavedViews } from "./savedViews";

export interface CollabPanelHost {
  flyTo(m: Mark): void;
  state(): string;
  openView(v: SavedView): void;
  /** Make the map visible (after a fly-to; the panel may be a drawer over it). */
  showMap?(): void;
  /** Make the panel visible (the editor opens in it). */
  showPanel?(): void;
  /** Marks a saved view must show besides the listed ones (SavedViewsHost.extraMarks). */
  extraViewMarks?(): Promise<string[]>;
}

const ROLE_TEXT: Record<string, string> = {
  view: "view only",
  public: "view only (public dataset)",
  edit: "may mark, reply and save views",
  owner: "owner",
  admin: "operator",
};

const LIVE_TEXT: Record<LiveState, string> = {
  connecting: "connecting…",
  live: "live",
  reconnecting: "reconnecting…",
  closed: "not live",
};

export class CollabPanel {
  readonly el: HTMLElement;
  readonly list: MarksList;
  readonly views: SavedViews;
  private readonly who: HTMLParagraphElement;
  private readonly liveEl: HTMLSpanElement;
  private readonly mapBadge: HTMLDivElement;
  private readonly nameSlot: HTMLDivElement;
  private readonly editorSlot: HTMLDivElement;
  private editor: { ed: MarkEditor; id: string | null } | null = null;
  private pendingName: ((ok: boolean) => void) | null = null;

  private readonly host: CollabPanelHost;

  constructor(private readonly session: CollabSession, host: CollabPanelHost,
              private readonly layer: MarksDrawing | null, mapEl: HTMLElement) {
    this.host = host;
    this.who = h("p", { class: "who" });
    this.liveEl = h("span", { class: "live", role: "status" });
    this.mapBadge = h("div", { class: "collab-live-badge", role: "status", hidden: true });
    mapEl.append(this.mapBadge);
    this.nameSlot = h("div", { class: "name-slot" });
    this.editorSlot = h("div", { class: "editor-slot" });
    this.list = new MarksList(session, {
      flyTo: (m) => this.flyTo(m),
      edit: (m) => this.edit({ mark: m }),
      select: (id) => this.select(id),
      askName: () => this.askName(),
    });
    this.views = new SavedViews(session, {
      state: () => host.state(),
      shownMarks: () => {
        const s = session.store;
        const f = s.filter;
        return f.categories || f.authors || f.ids ? s.visible().map((m) => m.id) : null;
      },
      open: (v) => host.openView(v),
      askName: () => this.askName(),
      extraMarks: host.extraViewMarks ? () => host.extraViewMarks!() : undefined,
    });
    this.el = h("section", { id: "collab", "aria-label": "marks and saved views" },
      h("div", { class: "collab-head" }, h("h2", {}, "Marks"), this.liveEl),
      this.who, this.nameSlot);
    this.el.append(this.editorSlot, this.list.el, this.views.el);

    session.onChange(() => this.status());
    session.store.subscribe((what, id) => {
      if (what === "marks") this.marksChanged(id);
      if (what === "dataset") this.datasetGone();
    });
    this.status();
    this.marksChanged(null);
    if (layer) {
      // the layer's tool bar over the map places vertices; the editor here names the mark
      layer.setEditable(session.canWrite);
      layer.onSelect = (id) => this.select(id, false);
      layer.onDrawn = (kind, coordinates) => {
        void this.askName().then((ok) => { if (ok) this.edit({ kind, coordinates }); });
      };
    }
  }

  /** Frame a mark: the layer knows its drawn bounds; else its vertices. */
  flyTo(m: Mark): void {
    if (!this.layer?.flyTo(m.id)) this.host.flyTo(m);
    this.host.showMap?.();
  }

  /** Open the editor on a mark (or a new one from placed vertices). */
  edit(target: EditTarget): void {
    if (!this.session.canWrite) return;
    void this.askName().then((ok) => {
      if (!ok) return;
      const id = "mark" in target ? target.mark.id : null;
      const ed = new MarkEditor(this.session, target, (saved) => {
        this.editor = null;
        this.editorSlot.replaceChildren();
        if (saved) this.select(saved.id, false);
      });
      this.editor = { ed, id };
      this.editorSlot.replaceChildren(ed.el);
      this.host.showPanel?.();
      ed.el.scrollIntoView({ block: "nearest" });
      ed.focus();
    });
  }

  /** Select a mark in the list and on the map (and frame it when chosen in the list). */
  select(id: string | null, fly = true): void {
    this.list.setSelected(id);
    this.layer?.setSelected(id);
    const m = id ? this.session.store.marks.get(id) : undefined;
    if (fly && m) this.flyTo(m);
  }

  private marksChanged(id: string | null): void {
    const store = this.session.store;
    if (this.layer) {
      this.layer.setFilter((m) => {
        const mark = store.marks.get(m.id);
        return mark !== undefined && store.shows(mark);
      });
      this.layer.setMarks(store.all());
    }
    if (this.editor?.id && (id === null || id === this.editor.id)) {
      this.editor.ed.remoteChange(store.marks.get(this.editor.id) ?? null);
    }
  }

  private datasetGone(): void {
    this.editorSlot.replaceChildren(h("p", { class: "message", role: "alert" }, "This dataset was deleted."));
    this.layer?.setEditable(false);
  }

  private status(): void {
    const s = this.session;
    this.liveEl.textContent = LIVE_TEXT[s.liveState];
    this.liveEl.dataset.state = s.liveState;
    this.liveEl.title = s.liveDetail;
    const badge = s.liveState === "reconnecting" ? `Live updates: reconnecting… (${s.liveDetail})`
      : s.liveState === "closed" && s.liveDetail && s.liveDetail !== "stopped" ? `Live updates stopped: ${s.liveDetail}` : "";
    this.mapBadge.textContent = badge;
    this.mapBadge.hidden = badge === "";
    this.mapBadge.dataset.state = s.liveState;
    const role = ROLE_TEXT[s.role] ?? s.role;
    const kids: (Node | string)[] = [];
    if (s.trustedUser !== null) {
      kids.push("You are ", h("b", { class: "user" }, s.trustedUser), " (from the sign-on)");
    } else if (s.user) {
      kids.push("You are ", h("b", { class: "user" }, s.user));
      if (s.canWrite) kids.push(" ", button("change", () => void this.askName(true), { class: "link", name: "user-change" }));
    } else if (s.canWrite) {
      kids.push("You have not given a name yet");
    }
    kids.push(h("span", { class: "role", "data-role": s.role }, kids.length ? ` · ${role}` : role[0].toUpperCase() + role.slice(1)));
    this.who.replaceChildren(...kids);
  }

  /**
   * The display name, asked once (kept in this browser) before the first
   * write, unless the server takes names from the sign-on. Inline, not
   * window.prompt. Resolves false when the person cancels.
   */
  askName(force = false): Promise<boolean> {
    if (!force && !this.session.needsName) return Promise.resolve(true);
    if (this.session.trustedUser !== null) return Promise.resolve(true);
    this.pendingName?.(false);
    return new Promise((resolve) => {
      const input = h("input", { name: "user-name", maxlength: "80", placeholder: "your name", required: true });
      input.value = this.session.user;
      const finish = (ok: boolean) => {
        this.pendingName = null;
        this.nameSlot.replaceChildren();
        resolve(ok);
      };
      const f = h("form", { class: "name-form", "aria-label": "your name" },
        h("label", {}, "Your name, shown on what you write", input),
        h("div", { class: "buttons" }, h("button", { type: "submit", name: "user-save" }, "OK"),
          button("Cancel", () => finish(false), { name: "user-cancel" })));
      f.addEventListener("submit", (e) => {
        e.preventDefault();
        const name = input.value.trim();
        if (!name) return;
        this.session.setUser(name);
        finish(true);
      });
      this.pendingName = finish;
      this.nameSlot.replaceChildren(f);
      this.host.showPanel?.();
      input.focus();
    });
  }
}
