// Text from people (dataset and file names, share labels, mark titles,
// authors, replies) shown inert: a bidirectional override (U+202E) would
// reverse what follows it, and isolates, embeddings and control characters
// would reorder or hide text, so that "gpj.exe" reads "exe.jpg" or a name
// impersonates another. Each such character is shown as its code instead,
// visibly; tabs and newlines (notes, replies) stay.

// Bidi embeddings, overrides, isolates and marks; C0 and C1 controls but tab,
// line feed and carriage return; DEL.
// eslint-disable-next-line no-control-regex
const HAZARDS = /[\u0000-\u0008\u000b\u000c\u000e-\u001f\u007f-\u009f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]/g;

/** `text` with every bidi control and control character written as `[U+XXXX]`. */
export function inert(text: string): string {
  return text.replace(HAZARDS, (c) => `[U+${c.charCodeAt(0).toString(16).toUpperCase().padStart(4, "0")}]`);
}
