// Pure helpers of the start page (unit-tested without a DOM).
import type { Dataset, Role, Share } from "./api";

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

/** Delete: the owner, or the operator (everyone with --public). */
export function canDelete(role: Role | null | undefined): boolean {
  return role === "owner" || role === "admin";
}

/** Share links are the owner's to make (the operator manages them through the API). */
export function canShare(role: Role | null | undefined): boolean {
  return role === "owner";
}

/** A dataset update from its event stream keeps the role the list gave (events carry none). */
export function mergeDataset(old: Dataset | undefined, u: Dataset): Dataset {
  return { ...u, role: u.role ?? old?.role ?? null };
}

export const EXPIRY_CHOICES: readonly { label: string; seconds: number | null }[] = [
  { label: "never", seconds: null },
  { label: "in 1 day", seconds: 86400 },
  { label: "in 7 days", seconds: 7 * 86400 },
  { label: "in 30 days", seconds: 30 * 86400 },
];

/** An ISO time as "2026-12-16 15:04 UTC" (one clock for a team in several offices). */
export function formatWhen(iso: string | null): string {
  if (!iso) return "";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return `${d.toISOString().slice(0, 16).replace("T", " ")} UTC`;
}

/** What a share link's line says of its state. */
export function shareState(s: Pick<Share, "active" | "revoked_at" | "expires_at">): "active" | "revoked" | "expired" {
  if (s.active) return "active";
  return s.revoked_at ? "revoked" : "expired";
}

/** The link to hand out: the answer's `/view/<id>#key=...` made absolute. */
export function absoluteLink(origin: string, link: string): string {
  return origin.replace(/\/$/, "") + (link.startsWith("/") ? link : `/${link}`);
}
