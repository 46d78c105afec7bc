// The keys this browser holds (docs/collaboration.md, "The page and the
// fragment"): one per dataset, in localStorage, sent in a header and never in
// a URL that servers log. A share link brings its key in the fragment; the
// page moves it here and takes it out of the address bar.

const KEYS = "isohypse.keys";
const USER = "isohypse.user";
const KEY_RE = /^ihk_[A-Za-z0-9_-]{43}$/;

/** What a viewer fragment holds besides the key: a saved view id or a view state. */
export interface Fragment {
  key: string | null;
  savedView: string | null;
  /** The rest of the fragment (a view state "v1;..."), without '#'; "" when none. */
  state: string;
}

/** Split `#key=...&sv=...&v1;...` (any order; unknown parts kept in `state`). */
export function parseFragment(hash: string): Fragment {
  const out: Fragment = { key: null, savedView: null, state: "" };
  const rest: string[] = [];
  for (const part of hash.replace(/^#/, "").split("&")) {
    if (!part) continue;
    if (part.startsWith("key=")) out.key = decodeURIComponent(part.slice(4));
    else if (part.startsWith("sv=")) out.savedView = decodeURIComponent(part.slice(3));
    else rest.push(part);
  }
  out.state = rest.join("&");
  return out;
}

/**
 * A string's UTF-8 bytes as a byte string (one char per byte): a header value
 * must be bytes (fetch throws on "Łukasz"), and the service reads the bytes
 * back as UTF-8 (access.display_name).
 */
export function utf8Bytes(s: string): string {
  let out = "";
  for (const b of new TextEncoder().encode(s)) out += String.fromCharCode(b);
  return out;
}

export function isKey(key: string): boolean {
  return KEY_RE.test(key);
}

function read(storage: Storage): Record<string, string> {
  try {
    const v = JSON.parse(storage.getItem(KEYS) ?? "{}") as unknown;
    if (v && typeof v === "object" && !Array.isArray(v)) {
      const out: Record<string, string> = {};
      for (const [id, key] of Object.entries(v as Record<string, unknown>)) {
        if (typeof key === "string" && isKey(key)) out[id] = key;
      }
      return out;
    }
  } catch {
    // a corrupt entry is the same as none
  }
  return {};
}

export class KeyRing {
  constructor(private readonly storage: Storage = window.localStorage) {}

  all(): Record<string, string> {
    return read(this.storage);
  }

  get(datasetId: string): string | null {
    return this.all()[datasetId] ?? null;
  }

  set(datasetId: string, key: string): void {
    if (!isKey(key)) return;
    const all = this.all();
    all[datasetId] = key;
    this.storage.setItem(KEYS, JSON.stringify(all));
  }

  forget(datasetId: string): void {
    const all = this.all();
    delete all[datasetId];
    this.storage.setItem(KEYS, JSON.stringify(all));
  }

  /** Headers for a request about one dataset (none when this browser has no key for it). */
  headers(datasetId: string): Record<string, string> {
    const key = this.get(datasetId);
    const h: Record<string, string> = key ? { Authorization: `Bearer ${key}` } : {};
    const user = this.user();
    if (user) h["X-Isohypse-User"] = utf8Bytes(user);
    return h;
  }

  /** Headers for the dataset list: every key this browser holds. */
  listHeaders(): Record<string, string> {
    const keys = Object.values(this.all());
    return keys.length ? { "X-Isohypse-Key": keys.join(",") } : {};
  }

  user(): string {
    return (this.storage.getItem(USER) ?? "").slice(0, 80);
  }

  setUser(name: string): void {
    this.storage.setItem(USER, name.trim().slice(0, 80));
  }
}

/**
 * Take the key out of the page's fragment: keep it, and rewrite the address
 * bar without it so that copying the URL cannot leak the key.
 */
export function adoptFragmentKey(datasetId: string, ring: KeyRing, loc: Location = location): Fragment {
  const frag = parseFragment(loc.hash);
  if (frag.key !== null) {
    ring.set(datasetId, frag.key);
    const parts = [frag.savedView ? `sv=${encodeURIComponent(frag.savedView)}` : "", frag.state].filter(Boolean);
    history.replaceState(null, "", loc.pathname + loc.search + (parts.length ? "#" + parts.join("&") : ""));
  }
  return frag;
}
