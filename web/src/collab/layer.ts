// What the collaboration panel needs of the marks drawing layer
// (ui/marksLayer.ts, MarksLayer): drawing the marks, selection, and placing
// the vertices of a new one in annotate mode.
import type { Mark, MarkKind, Vertex } from "./api";

export interface MarksDrawing {
  setMarks(marks: Mark[]): void;
  setSelected(id: string | null): void;
  setFilter(fn: (m: Mark) => boolean): void;
  /** Annotate mode: resolves with the placed vertices, or null when cancelled. */
  startDrawing(kind: MarkKind): Promise<Vertex[] | null>;
}
