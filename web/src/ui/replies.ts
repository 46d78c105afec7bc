// The reply thread of one mark: author, time, text (oldest first), a box to
// reply and, for writers, delete. Replies by others arrive live.
import { LIMITS } from "../collab/categories";
import { button, h, when } from "../collab/dom";
import type { CollabSession } from "../collab/session";

export class RepliesThread {
  readonly el: HTMLElement;
  private readonly list: HTMLOListElement;
  private readonly message: HTMLParagraphElement;
  private readonly off: () => void;

  constructor(private readonly session: CollabSession, private readonly markId: string,
              private readonly askName: () => Promise<boolean>) {
    this.list = h("ol", { class: "replies" });
    this.message = h("p", { class: "message", role: "alert", hidden: true });
    this.el = h("div", { class: "thread" }, this.list, this.message);
    if (session.canWrite) this.el.append(this.form());
    this.off = session.store.subscribe((what, id) => {
      if (what === "replies" && id === markId) this.render();
    });
    this.list.append(h("li", { class: "loading" }, "loading replies…"));
    session.loadReplies(markId).then(() => this.render(), (e: Error) => this.say(e.message));
  }

  dispose(): void {
    this.off();
    this.el.remove();
  }

  private say(text: string): void {
    this.message.textContent = text;
    this.message.hidden = text === "";
  }

  private form(): HTMLFormElement {
    const text = h("textarea", { name: "reply-text", rows: "2", maxlength: String(LIMITS.reply), placeholder: "reply" });
    const send = h("button", { type: "submit", name: "reply-send" }, "Reply");
    const f = h("form", { class: "reply-form", "aria-label": "reply" }, text, send);
    f.addEventListener("submit", (e) => {
      e.preventDefault();
      const value = text.value.trim();
      if (!value) return;
      void (async () => {
        if (!(await this.askName())) return;
        send.disabled = true;
        try {
          await this.session.reply(this.markId, value);
          text.value = "";
          this.say("");
        } catch (err) {
          this.say((err as Error).message);
        } finally {
          send.disabled = false;
        }
      })();
    });
    return f;
  }

  private render(): void {
    const replies = this.session.store.replies.get(this.markId) ?? [];
    const items = replies.map((r) => {
      const li = h("li", { class: "reply", "data-id": r.id },
        h("p", { class: "meta" }, h("b", { class: "author" }, r.author), " · ", when(r.created_at)),
        h("p", { class: "text" }, r.text),
      );
      if (this.session.canWrite) {
        li.querySelector(".meta")!.append(button("×", () => {
          this.session.deleteReply(this.markId, r.id).catch((e: Error) => this.say(e.message));
        }, { class: "link", name: "reply-delete", title: "delete this reply (anyone who may edit may)" }));
      }
      return li;
    });
    if (!items.length) items.push(h("li", { class: "empty" }, "No replies yet."));
    this.list.replaceChildren(...items);
  }
}
