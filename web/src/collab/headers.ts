// Request headers of one dataset: the key ring's, with the display name made
// sendable. A header value must be a byte string (fetch throws on "Łukasz"),
// so the name travels as its UTF-8 bytes, which the service decodes back
// (access.display_name: latin-1 bytes read as UTF-8).
import type { KeyRing } from "./keys";

/** A string's UTF-8 bytes as a byte string (one char per byte). */
export function utf8Bytes(s: string): string {
  let out = "";
  for (const b of new TextEncoder().encode(s)) out += String.fromCharCode(b);
  return out;
}

export function datasetHeaders(ring: KeyRing, datasetId: string): Record<string, string> {
  const h = ring.headers(datasetId);
  if (h["X-Isohypse-User"]) h["X-Isohypse-User"] = utf8Bytes(h["X-Isohypse-User"]);
  return h;
}
