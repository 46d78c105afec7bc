// The mark editor: title, note (plain text, at most 4,000 characters),
// category. A save against a version someone else has replaced (409) shows
// both versions side by side and lets the person keep theirs, take the other
// or merge by hand: nothing is silently overwritten.
import { ConflictError, type Mark, type MarkKind, type MarkPatch, type Vertex } from "../collab/api";
import { CATEGORIES, DEFAULT_CATEGORY, LIMITS, category } from "../collab/categories";
import { button, h, when } from "../collab/dom";
import type { CollabSession } from "../collab/session";

export type EditTarget = { mark: Mark } | { kind: MarkKind; coordinates: Vertex[] };

const KIND_NAME: Record<MarkKind, string> = { point: "point", polyline: "line", polygon: "area" };

type Fields = Required<Pick<MarkPatch, "title" | "note" | "category">>;

function versionCard(title: string, f: Fields, byline: string): HTMLElement {
  const c = category(f.category);
  return h("div", { class: "version" },
    h("h4", {}, title),
    h("p", { class: "byline" }, byline),
    h("p", { class: "v-title" }, f.title || "(untitled)"),
    h("p", { class: "v-category" }, h("i", { class: "swatch", style: `background:${c.colour}` }), c.label),
    h("pre", { class: "v-note" }, f.note),
  );
}

export class MarkEditor {
  readonly el: HTMLFormElement;
  private readonly title: HTMLInputElement;
  private readonly note: HTMLTextAreaElement;
  private readonly cat: HTMLSelectElement;
  private readonly count: HTMLSpanElement;
  private readonly message: HTMLParagraphElement;
  private readonly conflictEl: HTMLDivElement;
  private readonly saveBtn: HTMLButtonElement;
  /** The version this edit is based on (null: a new mark). */
  private base: Mark | null;
  private busy = false;

  constructor(private readonly session: CollabSession, private readonly target: EditTarget,
              private readonly done: (saved: Mark | null) => void) {
    this.base = "mark" in target ? target.mark : null;
    const m = this.base;
    const kind = "mark" in target ? target.mark.kind : target.kind;
    this.title = h("input", { name: "mark-title", maxlength: String(LIMITS.title), required: true, placeholder: "title" });
    this.title.value = m?.title ?? "";
    this.note = h("textarea", { name: "mark-note", maxlength: String(LIMITS.note), rows: "4", placeholder: "note (plain text)" });
    this.note.value = m?.note ?? "";
    this.cat = h("select", { name: "mark-category" });
    for (const c of CATEGORIES) this.cat.append(h("option", { value: c.id }, c.label));
    this.cat.value = m?.category ?? DEFAULT_CATEGORY;
    this.count = h("span", { class: "count" });
    this.message = h("p", { class: "message", role: "alert", hidden: true });
    this.conflictEl = h("div", { class: "conflict", hidden: true });
    this.saveBtn = h("button", { type: "submit", name: "mark-save" }, m ? "Save" : "Add mark");
    const cancel = button("Cancel", () => this.done(null), { name: "mark-cancel" });
    this.el = h("form", { class: "mark-editor", "aria-label": m ? "edit mark" : "new mark", autocomplete: "off" },
      h("h3", {}, m ? `Edit ${KIND_NAME[kind]}` : `New ${KIND_NAME[kind]}`),
      h("label", {}, "Title", this.title),
      h("label", {}, "Category", this.cat),
      h("label", { class: "note" }, "Note", this.note),
      this.count,
      this.conflictEl,
      this.message,
      h("div", { class: "buttons" }, this.saveBtn, cancel),
    );
    this.note.addEventListener("input", () => this.counter());
    this.counter();
    this.el.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.save();
    });
    this.el.addEventListener("keydown", (e) => {
      if (e.key === "Escape") this.done(null);
    });
  }

  focus(): void {
    this.title.focus();
  }

  /** The mark being edited changed elsewhere (live): say so; saving will show both. */
  remoteChange(m: Mark | null): void {
    if (!this.base) return;
    if (m === null) this.say(`${this.base.title || "This mark"} was deleted meanwhile.`);
    else if (m.version !== this.base.version) this.say(`Changed by someone else meanwhile (version ${m.version}); saving will show both versions.`);
  }

  private counter(): void {
    this.count.textContent = `${this.note.value.length} / ${LIMITS.note}`;
  }

  private fields(): Fields {
    return { title: this.title.value.trim(), note: this.note.value, category: this.cat.value };
  }

  private say(text: string): void {
    this.message.textContent = text;
    this.message.hidden = text === "";
  }

  private async save(fields: Fields = this.fields(), version?: number): Promise<void> {
    if (this.busy) return;
    if (!fields.title) {
      this.say("A mark needs a title.");
      return;
    }
    this.busy = true;
    this.saveBtn.disabled = true;
    this.say("");
    try {
      let saved: Mark;
      if (this.base) {
        saved = await this.session.updateMark(this.base.id, fields, version ?? this.base.version);
      } else {
        const t = this.target as { kind: MarkKind; coordinates: Vertex[] };
        saved = await this.session.createMark({ kind: t.kind, coordinates: t.coordinates, ...fields });
      }
      this.done(saved);
    } catch (e) {
      if (e instanceof ConflictError) this.conflict(fields, e.current as Mark);
      else this.say((e as Error).message);
    } finally {
      this.busy = false;
      this.saveBtn.disabled = false;
    }
  }

  /** 409: both versions side by side, and the three ways out. */
  private conflict(mine: Fields, theirs: Mark): void {
    const keep = button("Keep mine", () => void this.save(mine, theirs.version), { name: "conflict-keep-mine" });
    const take = button("Take theirs", () => {
      this.session.store.upsertMark(theirs);
      this.done(theirs);
    }, { name: "conflict-take-theirs" });
    const merge = button("Merge by hand", () => {
      // edit on top of their version: the form keeps mine, theirs stays beside it
      this.base = theirs;
      choices.remove();
      this.conflictEl.querySelector(".mine")?.remove();
      this.say(`Merging: edit the fields, then Save (based on version ${theirs.version}).`);
      this.focus();
    }, { name: "conflict-merge" });
    const choices = h("div", { class: "buttons" }, keep, take, merge);
    const mineCard = versionCard("Yours", mine, "not saved");
    mineCard.classList.add("mine");
    const theirsCard = versionCard("Theirs", { title: theirs.title, note: theirs.note, category: theirs.category },
      `version ${theirs.version}, ${when(theirs.updated_at)}`);
    theirsCard.classList.add("theirs");
    this.conflictEl.replaceChildren(
      h("p", { class: "conflict-head" }, "Someone saved this mark while you edited it. Nothing was overwritten; choose:"),
      h("div", { class: "versions" }, mineCard, theirsCard),
      choices,
    );
    this.conflictEl.hidden = false;
    this.session.store.upsertMark(theirs);
  }
}
