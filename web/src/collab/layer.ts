// What the collaboration panel needs of the marks drawing layer
// (ui/marksLayer.ts, MarksLayer): drawing the marks, selection, fly-to, and
// the annotate mode that places the vertices of a new mark.
import type { Mark, MarkKind, Vertex } from "./api";

export interface MarksDrawing {
  setMarks(marks: Mark[]): void;
  setSelected(id: string | null): void;
  setFilter(fn: ((m: { id: string }) => boolean) | null): void;
  /** Annotate mode: resolves with the placed vertices, or null when cancelled. */
  startDrawing(kind: MarkKind): Promise<Vertex[] | null>;
  /** Show the drawing tools (hidden for a view-only link). */
  setEditable(on: boolean): void;
  /** Frame the marks; false when none is known. */
  flyTo(ids: string | readonly string[]): boolean;
  /** A mark was clicked on the map (null: clicked away). */
  onSelect: (id: string | null) => void;
  /** A mark was drawn with the layer's own tool bar. */
  onDrawn: ((kind: MarkKind, coordinates: Vertex[]) => void) | null;
}
