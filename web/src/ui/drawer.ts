// The side panel as a drawer on small screens (view.css: narrow, or a phone on its side):
// the button toggles it (aria-expanded says which), Escape and a tap on the
// map beside it close it, and focus goes into it and back to the button.
// On a large screen the panel is always there and this does nothing.

/** The media query of view.css's drawer layout (keep the two alike). */
export const SMALL_SCREEN = "(max-width: 700px), (max-height: 500px) and (pointer: coarse)";

export class Drawer {
  private readonly abort = new AbortController();
  private readonly small: MediaQueryList;

  /**
   * @param onChange called after the drawer opens or closes or the layout
   *   switches between small and large (the legend redraws its colour bar
   *   for the width it now has)
   */
  constructor(
    private readonly side: HTMLElement,
    private readonly toggle: HTMLButtonElement,
    scrim: HTMLElement,
    private readonly onChange: () => void,
    win: Window = window,
  ) {
    const o = { signal: this.abort.signal };
    this.small = win.matchMedia(SMALL_SCREEN);
    toggle.addEventListener("click", () => this.setOpen(!this.isOpen), o);
    scrim.addEventListener("click", () => this.setOpen(false), o);
    win.document.addEventListener("keydown", (e) => {
      if (e.key === "Escape" && this.isOpen) {
        e.preventDefault();
        this.setOpen(false);
      }
    }, o);
    this.small.addEventListener("change", () => {
      if (!this.small.matches) this.setOpen(false, false);
      this.onChange();
    }, o);
  }

  get isOpen(): boolean {
    return this.toggle.getAttribute("aria-expanded") === "true";
  }

  setOpen(open: boolean, moveFocus = true): void {
    if (open === this.isOpen) return;
    this.toggle.setAttribute("aria-expanded", String(open));
    this.side.ownerDocument.body.classList.toggle("drawer-open", open);
    if (moveFocus) (open ? this.side : this.toggle).focus();
    this.onChange();
  }

  dispose(): void {
    this.abort.abort();
  }
}
