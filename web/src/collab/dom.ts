// DOM building for the collaboration panel. Text from people goes in as text
// nodes only (append of a string), never through innerHTML, and inert (bidi
// overrides and control characters shown as their codes: core/inert.ts).

import { inert } from "../core/inert";

type Attrs = Record<string, string | boolean | undefined>;

/** An element with attributes (false/undefined left out) and children (strings become text nodes). */
export function h<K extends keyof HTMLElementTagNameMap>(tag: K, attrs: Attrs = {}, ...kids: (Node | string | null)[]): HTMLElementTagNameMap[K] {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === false || v === undefined) continue;
    // The Content-Security-Policy refuses style attributes; the CSSOM is allowed.
    if (k === "style" && typeof v === "string") e.style.cssText = v;
    else e.setAttribute(k, v === true ? "" : k === "title" ? inert(v) : v);
  }
  for (const k of kids) if (k !== null) e.append(typeof k === "string" ? inert(k) : k);
  return e;
}

/** A button that runs `fn` on click (type=button, so it never submits a form). */
export function button(label: string, fn: (e: MouseEvent) => void, attrs: Attrs = {}): HTMLButtonElement {
  const b = h("button", { type: "button", ...attrs }, label);
  b.addEventListener("click", fn);
  return b;
}

/** Short local date and time of an ISO string. */
export function when(iso: string): string {
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return d.toLocaleString(undefined, { dateStyle: "short", timeStyle: "short" });
}
