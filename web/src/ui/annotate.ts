// Annotate mode: clicks (or a long press on touch) place vertices on the
// picked surface with its exact float64 elevation; a rubber band follows the
// cursor; double-click or Enter finishes, Escape cancels, Backspace removes
// the last vertex. Drags still pan: a click after a drag places nothing.
import type { Viewer } from "../three/viewer";
import { MAX_VERTICES, MIN_VERTICES, type MarkKind, type Vertex } from "../core/marks";
import { LONG_PRESS_EVENT, type LongPressDetail } from "../three/controls";
import type { MarksOverlay } from "./marksOverlay";

/** A second click this close (px) and soon (ms) after a placed vertex is a double-click's, not a vertex. */
const DOUBLE_PX = 5;
const DOUBLE_MS = 500;

interface Drawing {
  kind: MarkKind;
  vertices: Vertex[];
  resolve(v: Vertex[] | null): void;
  last: { x: number; y: number; t: number } | null;
}

export class Annotator {
  private current: Drawing | null = null;
  private readonly abort = new AbortController();
  /** Called whenever drawing starts, changes or ends (toolbar state). */
  onChange: () => void = () => {};

  /**
   * @param viewer the viewer whose canvas is drawn on
   * @param container element around the canvas (clicks are caught there, before the canvas' own listeners)
   * @param overlay where the draft is drawn
   * @param colour colour of the draft
   */
  constructor(
    private readonly viewer: Viewer,
    private readonly container: HTMLElement,
    private readonly overlay: MarksOverlay,
    private readonly colour: () => string,
  ) {
    const o = { signal: this.abort.signal };
    const canvas = viewer.canvas;
    container.addEventListener("click", (e) => this.click(e), { ...o, capture: true });
    container.addEventListener("dblclick", (e) => {
      if (!this.current || e.target !== canvas) return;
      e.stopPropagation();
      e.preventDefault();
      this.finish();
    }, { ...o, capture: true });
    canvas.addEventListener(LONG_PRESS_EVENT, (e) => {
      const d = (e as CustomEvent<LongPressDetail>).detail;
      if (!this.current || !d || !Number.isFinite(d.x) || !Number.isFinite(d.y)) return;
      // the press is the tool's: no pinned read-off (the page's default)
      e.preventDefault();
      this.place(d.x, d.y);
    }, o);
    canvas.addEventListener("pointermove", (e) => {
      if (!this.current || !this.overlay.draft) return;
      this.overlay.draft.cursor = this.local(e);
      this.overlay.requestDraw();
    }, o);
    canvas.addEventListener("pointerleave", () => {
      if (this.overlay.draft) { this.overlay.draft.cursor = null; this.overlay.requestDraw(); }
    }, o);
    window.addEventListener("keydown", (e) => this.key(e), { ...o, capture: true });
  }

  get drawing(): MarkKind | null {
    return this.current?.kind ?? null;
  }

  get vertices(): readonly Vertex[] {
    return this.current?.vertices ?? [];
  }

  /** Start drawing a mark of `kind` (an unfinished one is cancelled): its vertices, or null if cancelled. */
  start(kind: MarkKind): Promise<Vertex[] | null> {
    this.end(null);
    return new Promise((resolve) => {
      this.current = { kind, vertices: [], resolve, last: null };
      this.overlay.draft = { kind, vertices: this.current.vertices, cursor: null, colour: this.colour() };
      this.container.classList.add("annotating");
      this.viewer.canvas.focus();
      this.update();
    });
  }

  /** Finish if there are enough vertices for the kind; false otherwise (drawing goes on). */
  finish(): boolean {
    const d = this.current;
    if (!d || d.vertices.length < MIN_VERTICES[d.kind]) return false;
    this.end(d.vertices.map((v) => [v[0], v[1], v[2]] as Vertex));
    return true;
  }

  cancel(): void {
    this.end(null);
  }

  /** Remove the last vertex. */
  undo(): void {
    if (!this.current || this.current.vertices.length === 0) return;
    this.current.vertices.pop();
    this.current.last = null;
    this.update();
  }

  dispose(): void {
    this.end(null);
    this.abort.abort();
  }

  private end(result: Vertex[] | null): void {
    const d = this.current;
    if (!d) return;
    this.current = null;
    this.overlay.draft = null;
    this.container.classList.remove("annotating");
    this.update();
    d.resolve(result);
  }

  private update(): void {
    this.overlay.requestDraw();
    this.onChange();
  }

  private local(e: { clientX: number; clientY: number }): [number, number] {
    const b = this.viewer.canvas.getBoundingClientRect();
    return [e.clientX - b.left, e.clientY - b.top];
  }

  private click(e: MouseEvent): void {
    if (!this.current || e.target !== this.viewer.canvas) return;
    // the viewer's own click (a pinned read-off) does not happen while annotating
    e.stopPropagation();
    if (this.viewer.controls.moved || e.button !== 0) return;
    const [x, y] = this.local(e);
    const last = this.current.last;
    if (last && Math.hypot(x - last.x, y - last.y) <= DOUBLE_PX && e.timeStamp - last.t <= DOUBLE_MS) return;
    this.place(x, y, e.timeStamp);
  }

  /** Place a vertex at canvas pixel (x, y) on the picked surface; nothing off the surface. */
  place(x: number, y: number, t = performance.now()): boolean {
    const d = this.current;
    if (!d || d.vertices.length >= MAX_VERTICES) return false;
    const r = this.viewer.pick(x, y);
    if (!r) return false;
    d.vertices.push([r.x, r.y, r.z]);
    d.last = { x, y, t };
    if (d.kind === "point") this.finish();
    else this.update();
    return true;
  }

  private key(e: KeyboardEvent): void {
    if (!this.current) return;
    const t = e.target as HTMLElement | null;
    if (t && (t.isContentEditable || ["INPUT", "TEXTAREA", "SELECT"].includes(t.tagName))) return;
    if (e.key === "Enter") this.finish();
    else if (e.key === "Escape") this.cancel();
    else if (e.key === "Backspace") this.undo();
    else return;
    e.preventDefault();
    e.stopPropagation();
  }
}
