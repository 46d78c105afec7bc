// The marks over the map, for the page wiring: the overlay that draws them,
// the annotate mode, clicking a mark to select it, fly-to, and a tiny tool
// bar (point, line, polygon; finish and cancel while drawing, for touch).
import "./marks.css";
import type { Viewer } from "../three/viewer";
import {
  CATEGORIES, DEFAULT_CATEGORY, frameBounds, hitTest, markColour, unionBounds,
  type Bounds, type MarkKind, type MarkLike, type Rect, type Vertex,
} from "../core/marks";
import { MarksOverlay, overlayMark, type OverlayMark } from "./marksOverlay";
import { Annotator } from "./annotate";
import { LONG_PRESS_EVENT, type LongPressDetail } from "../three/controls";

export interface MarksLayerStats {
  /** Marks given (after setMarks). */
  marks: number;
  /** Marks with something on screen in the last overlay draw. */
  drawn: number;
  /** Labels placed in the last overlay draw, and their boxes (canvas CSS px). */
  labels: number;
  labelRects: Rect[];
  /** Duration of the last overlay draw (ms). */
  ms: number;
  /** Whether draping left work for the next frames. */
  pending: boolean;
  /** The kind being drawn in annotate mode, and its vertices so far. */
  drawing: MarkKind | null;
  vertices: Vertex[];
}

/** Map furniture labels keep clear of (where it lies over the map). */
const FURNITURE = "#north, #scalebar, #legend, #drawer-toggle, [data-map-furniture]";

const TOOLS: { kind: MarkKind; label: string; icon: string }[] = [
  { kind: "point", label: "Add a point", icon: "●" },
  { kind: "polyline", label: "Add a line", icon: "⟋" },
  { kind: "polygon", label: "Add a polygon", icon: "⬠" },
];

function sameCoordinates(a: readonly Vertex[], b: readonly Vertex[]): boolean {
  if (a === b) return true;
  if (a.length !== b.length) return false;
  for (let i = 0; i < a.length; i++) {
    if (a[i][0] !== b[i][0] || a[i][1] !== b[i][1] || a[i][2] !== b[i][2]) return false;
  }
  return true;
}

export class MarksLayer {
  /** A mark was clicked outside drawing (null: the map was clicked away from the selected one). */
  onSelect: (id: string | null) => void = () => {};
  /** A mark was drawn with the tool bar (startDrawing's callers get the promise instead). */
  onDrawn: ((kind: MarkKind, coordinates: Vertex[]) => void) | null = null;
  readonly overlay: MarksOverlay;
  readonly annotator: Annotator;
  private readonly toolbar = document.createElement("div");
  private readonly abort = new AbortController();
  private byId = new Map<string, OverlayMark>();
  private category = DEFAULT_CATEGORY;

  /**
   * @param viewer the viewer to draw over
   * @param container the element around the map canvas (`#view`)
   */
  constructor(private readonly viewer: Viewer, private readonly container: HTMLElement = viewer.canvas.parentElement!) {
    this.overlay = new MarksOverlay(viewer, () => this.furniture());
    this.annotator = new Annotator(viewer, container, this.overlay, () => markColour({ category: this.category }));
    this.annotator.onChange = () => this.syncToolbar();
    container.addEventListener("click", (e) => this.click(e), { capture: true, signal: this.abort.signal });
    // on touch, a long press on a mark selects it (instead of pinning a read-off)
    viewer.canvas.addEventListener(LONG_PRESS_EVENT, (e) => {
      if (this.annotator.drawing || e.defaultPrevented) return;
      const d = (e as CustomEvent<LongPressDetail>).detail;
      const id = d ? this.hitTest(d.x, d.y) : null;
      if (id) { e.preventDefault(); this.onSelect(id); }
    }, { signal: this.abort.signal });
    this.buildToolbar();
  }

  /** Replace the marks drawn (list order is draw and label order). */
  setMarks(marks: readonly MarkLike[]): void {
    const old = this.byId;
    this.byId = new Map();
    this.overlay.marks = marks.map((m) => {
      const prev = old.get(m.id);
      // keep the draped heights of a mark whose vertices did not change
      const om = prev && sameCoordinates(prev.mark.coordinates, m.coordinates) && prev.mark.kind === m.kind
        ? { ...overlayMark(m), drape: prev.drape } : overlayMark(m);
      this.byId.set(m.id, om);
      return om;
    });
    this.overlay.requestDraw();
  }

  setSelected(id: string | null): void {
    this.overlay.selected = id;
    this.overlay.requestDraw();
  }

  get selected(): string | null {
    return this.overlay.selected;
  }

  /** Show only the marks `fn` accepts (null: all). */
  setFilter(fn: ((m: MarkLike) => boolean) | null): void {
    this.overlay.filter = fn;
    this.overlay.requestDraw();
  }

  /** Category (its colour) of the draft while drawing. */
  setDraftCategory(category: string): void {
    this.category = CATEGORIES.some((c) => c.id === category) ? category : DEFAULT_CATEGORY;
  }

  /** Annotate mode: the vertices drawn (tileset frame, z = picked elevation), or null if cancelled. */
  startDrawing(kind: MarkKind): Promise<Vertex[] | null> {
    return this.annotator.start(kind);
  }

  cancelDrawing(): void {
    this.annotator.cancel();
  }

  get drawing(): MarkKind | null {
    return this.annotator.drawing;
  }

  /** Show or hide the tool bar (hide it for a view-only link). */
  setEditable(on: boolean): void {
    this.toolbar.hidden = !on;
    if (!on) this.annotator.cancel();
  }

  /** Bounds of the given marks (all marks if none given), or null. */
  boundsOf(ids?: readonly string[]): Bounds | null {
    const list = ids ? ids.map((id) => this.byId.get(id)).filter((m): m is OverlayMark => !!m) : [...this.byId.values()];
    return unionBounds(list.map((m) => m.bounds));
  }

  /** Move the camera to frame the marks (keeps projection, heading and tilt); false if none is known. */
  flyTo(ids: string | readonly string[]): boolean {
    const b = this.boundsOf(typeof ids === "string" ? [ids] : ids);
    if (!b) return false;
    const rig = this.viewer.rig;
    // a point (or a tiny mark) is framed with a fiftieth of the data around it
    const f = frameBounds(b, rig.width, rig.height, rig.view.heading, 0.15, rig.extent / 50);
    this.viewer.setView({ target: f.target, distance: f.distance });
    return true;
  }

  /** Ids of the marks with something on screen in the last draw, in list order. */
  drawnIds(): string[] {
    this.overlay.settle();
    return this.overlay.screen.map((sm) => this.overlay.marks[sm.index].mark.id);
  }

  /** Id of the mark drawn under canvas pixel (x, y), or null. */
  hitTest(x: number, y: number): string | null {
    // a picture moved with the view is not where `screen` says: draw it where it is first
    this.overlay.settle();
    const i = hitTest(this.overlay.screen, x, y);
    return i >= 0 ? this.overlay.marks[i].mark.id : null;
  }

  /** Redraw after a viewer frame (the page calls it from the viewer's frame event). */
  frame(): void {
    this.overlay.drawIfChanged();
  }

  stats(): MarksLayerStats {
    const s = this.overlay.stats;
    return {
      marks: this.overlay.marks.length, drawn: s.drawn, labels: s.labels,
      labelRects: this.overlay.labelRects.map((r) => ({ ...r })), ms: s.ms, pending: s.pending,
      drawing: this.annotator.drawing, vertices: this.annotator.vertices.map((v) => [...v] as Vertex),
    };
  }

  dispose(): void {
    this.abort.abort();
    this.annotator.dispose();
    this.overlay.canvas.remove();
    this.toolbar.remove();
  }

  private click(e: MouseEvent): void {
    if (this.annotator.drawing || e.target !== this.viewer.canvas || this.viewer.controls.moved) return;
    const b = this.viewer.canvas.getBoundingClientRect();
    const id = this.hitTest(e.clientX - b.left, e.clientY - b.top);
    if (id) {
      // a mark was clicked: no read-off pin under it
      e.stopPropagation();
      this.onSelect(id);
    } else if (this.overlay.selected !== null) {
      this.onSelect(null);
    }
  }

  private furniture(): Rect[] {
    const map = this.viewer.canvas.getBoundingClientRect();
    const out: Rect[] = [];
    for (const el of this.container.ownerDocument.querySelectorAll<HTMLElement>(FURNITURE)) {
      if (el.hidden || el === this.toolbar) continue;
      const r = el.getBoundingClientRect();
      if (r.width === 0 || r.height === 0) continue;
      if (r.right <= map.left || r.left >= map.right || r.bottom <= map.top || r.top >= map.bottom) continue;
      out.push({ x0: r.left - map.left, y0: r.top - map.top, x1: r.right - map.left, y1: r.bottom - map.top });
    }
    const t = this.toolbar;
    if (!t.hidden) {
      const r = t.getBoundingClientRect();
      out.push({ x0: r.left - map.left, y0: r.top - map.top, x1: r.right - map.left, y1: r.bottom - map.top });
    }
    return out;
  }

  private buildToolbar(): void {
    const t = this.toolbar;
    t.className = "marks-tools";
    t.setAttribute("role", "toolbar");
    t.setAttribute("aria-label", "marks");
    t.hidden = true;
    for (const tool of TOOLS) {
      const b = document.createElement("button");
      b.type = "button";
      b.dataset.kind = tool.kind;
      b.title = tool.label;
      b.setAttribute("aria-label", tool.label);
      b.setAttribute("aria-pressed", "false");
      b.textContent = tool.icon;
      b.addEventListener("click", () => {
        if (this.annotator.drawing === tool.kind) { this.annotator.cancel(); return; }
        this.annotator.start(tool.kind).then((v) => { if (v && this.onDrawn) this.onDrawn(tool.kind, v); });
      });
      t.append(b);
    }
    const finish = document.createElement("button");
    finish.type = "button";
    finish.className = "finish";
    finish.textContent = "Finish";
    finish.title = "Finish the mark (double-click or Enter)";
    finish.addEventListener("click", () => this.annotator.finish());
    const cancel = document.createElement("button");
    cancel.type = "button";
    cancel.className = "cancel";
    cancel.textContent = "Cancel";
    cancel.title = "Cancel (Escape)";
    cancel.addEventListener("click", () => this.annotator.cancel());
    t.append(finish, cancel);
    this.container.append(t);
    this.syncToolbar();
  }

  private syncToolbar(): void {
    const kind = this.annotator.drawing;
    for (const b of this.toolbar.querySelectorAll<HTMLButtonElement>("button[data-kind]")) {
      b.setAttribute("aria-pressed", String(b.dataset.kind === kind));
    }
    const drawingLine = kind !== null && kind !== "point";
    (this.toolbar.querySelector(".finish") as HTMLElement).hidden = !drawingLine;
    (this.toolbar.querySelector(".cancel") as HTMLElement).hidden = kind === null;
  }
}
