// Pure helpers of the start page (unit-tested without a DOM).
import type { Dataset } from "./api";

const UNITS = ["B", "KB", "MB", "GB", "TB"];

/** Human size with binary multiples, e.g. 1536 -> "1.5 KB". */
export function formatBytes(bytes: number): string {
  if (!Number.isFinite(bytes) || bytes < 0) return "?";
  let value = bytes;
  let unit = 0;
  while (value >= 1024 && unit < UNITS.length - 1) {
    value /= 1024;
    unit += 1;
  }
  const digits = unit === 0 || value >= 100 ? 0 : value >= 10 ? 1 : 2;
  return `${value.toFixed(digits)} ${UNITS[unit]}`;
}

/** Thousands-separated count, e.g. 2000000 -> "2,000,000". */
export function formatCount(n: number): string {
  return Math.round(n).toLocaleString("en-US");
}

/** What the status line of a dataset says. */
export function statusText(d: Pick<Dataset, "status" | "progress" | "stage" | "error">): string {
  switch (d.status) {
    case "queued":
      return "queued";
    case "building":
      return `building ${Math.round(d.progress * 100)} %${d.stage ? ` (${d.stage})` : ""}`;
    case "ready":
      return "ready";
    case "failed":
      return `failed: ${d.error ?? "unknown reason"}`;
  }
}

function plural(n: number, word: string): string {
  return `${formatCount(n)} ${word}${Math.round(n) === 1 ? "" : "s"}`;
}

/** A short description of a ready dataset's tileset from its build summary. */
export function summaryText(summary: Record<string, unknown> | null): string {
  if (!summary) return "";
  const parts: string[] = [];
  const tri = summary["triangles"];
  if (typeof tri === "number") parts.push(plural(tri, "triangle"));
  const tiles = summary["tiles"];
  if (typeof tiles === "number") parts.push(plural(tiles, "tile"));
  const bytes = summary["bytes"];
  if (typeof bytes === "number") parts.push(`${formatBytes(bytes)} of tiles`);
  return parts.join(", ");
}

/** Upload progress as a fraction 0..1 (0 while the total is unknown). */
export function uploadFraction(loaded: number, total: number): number {
  if (!(total > 0)) return 0;
  return Math.min(1, Math.max(0, loaded / total));
}

export const TERMINAL = new Set(["ready", "failed"]);
