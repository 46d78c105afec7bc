// The Share dialog of one owned dataset: make a link (view or edit, label,
// expiry), copy it while its key is shown (this once), list the links with
// their state, revoke one (after a confirmation). Labels are people's text:
// set as text only.
import type { KeyRing } from "../collab/keys";
import { inert } from "../core/inert";
import { type Dataset, type Share, createShare, listShares, revokeShare } from "./api";
import { EXPIRY_CHOICES, absoluteLink, formatWhen, shareState } from "./format";

const ROLE_TEXT: Record<Share["role"], string> = { view: "view only", edit: "view and mark", owner: "owner key" };

function el<K extends keyof HTMLElementTagNameMap>(tag: K, className: string, text?: string): HTMLElementTagNameMap[K] {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text !== undefined) node.textContent = inert(text);
  return node;
}

export class ShareDialog {
  private readonly dialog: HTMLDialogElement;
  private readonly form: HTMLFormElement;
  private readonly list: HTMLUListElement;
  private readonly fresh: HTMLElement;
  private readonly freshLink: HTMLInputElement;
  private readonly copied: HTMLElement;
  private readonly error: HTMLElement;
  private dataset: Dataset | null = null;

  constructor(private readonly doc: Document, private readonly ring: KeyRing) {
    const $ = <T extends HTMLElement>(sel: string) => doc.querySelector(sel) as T;
    this.dialog = $<HTMLDialogElement>("#share-dialog");
    this.form = $<HTMLFormElement>("#share-form");
    this.list = $<HTMLUListElement>("#share-list");
    this.fresh = $("#share-new");
    this.freshLink = $<HTMLInputElement>("#share-link");
    this.copied = $("#share-copied");
    this.error = $("#share-error");
    const expires = this.form.elements.namedItem("expires") as HTMLSelectElement;
    expires.replaceChildren(...EXPIRY_CHOICES.map((c, i) => {
      const o = el("option", "", c.label);
      o.value = String(i);
      return o;
    }));
    this.form.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.create();
    });
    $<HTMLButtonElement>("#share-copy").addEventListener("click", () => void this.copy());
    $<HTMLButtonElement>("#share-close").addEventListener("click", () => this.dialog.close());
    this.freshLink.addEventListener("focus", () => this.freshLink.select());
  }

  open(d: Dataset): void {
    this.dataset = d;
    (this.doc.getElementById("share-name") as HTMLElement).textContent = inert(d.name);
    this.form.reset();
    this.fresh.hidden = true;
    this.freshLink.value = "";
    this.copied.textContent = "";
    this.showError(null);
    this.list.replaceChildren();
    this.dialog.showModal();
    void this.refresh();
  }

  private showError(message: string | null): void {
    this.error.hidden = message === null;
    this.error.textContent = message ?? "";
  }

  private async refresh(): Promise<void> {
    const d = this.dataset;
    if (!d) return;
    try {
      const shares = await listShares(this.ring, d.id);
      if (this.dataset === d) this.renderList(shares);
    } catch (e) {
      this.showError(`Could not list the links: ${(e as Error).message}`);
    }
  }

  private renderList(shares: Share[]): void {
    // the owner key is this browser's own, not a link handed out
    const links = shares.filter((s) => s.role !== "owner");
    if (!links.length) {
      this.list.replaceChildren(el("li", "none", "No links yet."));
      return;
    }
    this.list.replaceChildren(...links.map((s) => {
      const li = el("li", "share");
      li.dataset.id = s.id;
      const state = shareState(s);
      li.dataset.state = state;
      const label = el("div", "label", s.label);
      const facts = [ROLE_TEXT[s.role], `created ${formatWhen(s.created_at)}`,
        s.expires_at ? `${state === "expired" ? "expired" : "expires"} ${formatWhen(s.expires_at)}` : "never expires",
        state];
      const meta = el("div", "meta", facts.join(" · "));
      li.append(label, meta);
      if (state === "active") {
        const revoke = el("button", "revoke", "Revoke");
        revoke.type = "button";
        revoke.onclick = async () => {
          if (!confirm(`Revoke the link "${inert(s.label)}"? Whoever holds it loses access at once.`)) return;
          revoke.disabled = true;
          try {
            await revokeShare(this.ring, this.dataset!.id, s.id);
          } catch (e) {
            this.showError(`Could not revoke: ${(e as Error).message}`);
          }
          await this.refresh();
        };
        li.append(revoke);
      }
      return li;
    }));
  }

  private async create(): Promise<void> {
    const d = this.dataset;
    if (!d) return;
    const f = this.form.elements;
    const label = (f.namedItem("label") as HTMLInputElement).value.trim();
    const role = (f.namedItem("role") as HTMLSelectElement).value === "edit" ? "edit" : "view";
    const expiry = EXPIRY_CHOICES[Number((f.namedItem("expires") as HTMLSelectElement).value)] ?? EXPIRY_CHOICES[0];
    if (!label) {
      this.showError("Give the link a label (who it is for).");
      return;
    }
    const submit = this.form.querySelector("button[type=submit]") as HTMLButtonElement;
    submit.disabled = true;
    this.showError(null);
    try {
      const made = await createShare(this.ring, d.id, { role, label, expires_in_s: expiry.seconds });
      this.freshLink.value = absoluteLink(location.origin, made.link);
      this.copied.textContent = "";
      this.fresh.hidden = false;
      this.form.reset();
      await this.refresh();
    } catch (e) {
      this.showError(`Could not create the link: ${(e as Error).message}`);
    } finally {
      submit.disabled = false;
    }
  }

  private async copy(): Promise<void> {
    const link = this.freshLink.value;
    if (!link) return;
    try {
      await navigator.clipboard.writeText(link);
      this.copied.textContent = "copied";
    } catch {
      // no clipboard (an insecure origin, or refused): leave it selected to copy by hand
      this.freshLink.focus();
      this.freshLink.select();
      this.copied.textContent = "selected: copy it with Ctrl+C";
    }
  }
}
