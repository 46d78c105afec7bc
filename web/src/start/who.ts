// The display name this browser signs marks and replies with (kept by the
// key ring in localStorage): asked for once, then shown with a way to change it.
import type { KeyRing } from "../collab/keys";

export function setupName(doc: Document, ring: KeyRing): void {
  const form = doc.getElementById("who") as HTMLFormElement;
  const input = doc.getElementById("user-name") as HTMLInputElement;
  const set = doc.getElementById("who-set") as HTMLElement;
  const name = doc.getElementById("who-name") as HTMLElement;
  const show = () => {
    const user = ring.user();
    form.hidden = user !== "";
    set.hidden = user === "";
    name.textContent = user;
  };
  form.addEventListener("submit", (e) => {
    e.preventDefault();
    if (!input.value.trim()) return;
    ring.setUser(input.value);
    show();
  });
  (doc.getElementById("who-change") as HTMLButtonElement).addEventListener("click", () => {
    input.value = ring.user();
    form.hidden = false;
    set.hidden = true;
    input.focus();
  });
  show();
}
