/**
 * The view-state encoding, version 1 (`docs/view-state.md`): camera,
 * projection and every shading parameter in one compact, URL-safe string,
 * shared by the URL hash, the thumbnail API, `isohypse render --view` and
 * saved views. The keys, their values, ranges and codes are those of
 * `shaders/params.json` (`paramSchema.ts`). Python twin: `server/isohypse/shading/viewstate.py`; both are
 * tested on `tests/vectors/view_state.json` and must write identical strings.
 */
import type { Params, View } from "./params";
import { cloneParams } from "./params";
import { LUT_PRESETS } from "./lut";
import { getAt, inRange, KEYS, type KeySpec, type ParamSpec, rangeText, type Registries, setAt, spec } from "./paramSchema";

/** The version token every state starts with. */
export const VERSION = "v1";
/** Longest state accepted, characters. */
export const MAX_LENGTH = 4000;
/** Longest name (field, preset) accepted, characters. */
export const MAX_NAME = 200;

/** Malformed view state; `message` is the one-line reason. */
export class ViewStateError extends Error {
  constructor(message: string) {
    super(message);
    this.name = "ViewStateError";
  }
}

/** A view and the parameters drawn with it. */
export interface ViewState {
  view: View;
  params: Params;
}

// ---------------------------------------------------------------- numbers

/** Canonical number: JavaScript's shortest round-trip form, `e+` as `e`, `-0` as `0`. */
export function formatNumber(x: number): string {
  if (!Number.isFinite(x)) throw new ViewStateError(`cannot encode the number ${x}`);
  if (x === 0) return "0";
  return String(x).replace("e+", "e");
}

/** `floor(x * 10^n + 0.5) / 10^n`: the same float64 steps in both languages. */
export function roundTo(x: number, n: number): number {
  const f = Math.pow(10, n);
  const r = Math.floor(x * f + 0.5) / f;
  return r === 0 ? 0 : r;
}

const NUMBER = /^-?\d+(\.\d+)?(e-?\d+)?$/;

function parseNumber(key: string, s: string): number {
  if (!NUMBER.test(s)) throw new ViewStateError(`${key}: malformed number '${s}'`);
  const x = Number(s);
  if (!Number.isFinite(x)) throw new ViewStateError(`${key}: number out of range '${s}'`);
  return x === 0 ? 0 : x;
}

// ---------------------------------------------------------------- strings

const PLAIN = /^[A-Za-z0-9._-]$/;

/** Every UTF-8 byte outside `A-Z a-z 0-9 . _ -` as `%XX`. */
export function escapeName(s: string): string {
  let out = "";
  for (const ch of s) {
    if (PLAIN.test(ch)) out += ch;
    else for (const b of new TextEncoder().encode(ch)) out += "%" + b.toString(16).toUpperCase().padStart(2, "0");
  }
  return out;
}

function unescapeName(key: string, s: string): string {
  if (!/^([A-Za-z0-9._-]|%[0-9A-Fa-f]{2})*$/.test(s)) throw new ViewStateError(`${key}: malformed name '${s}'`);
  const bytes: number[] = [];
  for (let i = 0; i < s.length; i++) {
    if (s[i] === "%") {
      bytes.push(parseInt(s.slice(i + 1, i + 3), 16));
      i += 2;
    } else bytes.push(s.charCodeAt(i));
  }
  let text: string;
  try {
    text = new TextDecoder("utf-8", { fatal: true }).decode(new Uint8Array(bytes));
  } catch {
    throw new ViewStateError(`${key}: name is not UTF-8`);
  }
  if ([...text].length > MAX_NAME) throw new ViewStateError(`${key}: name longer than ${MAX_NAME} characters`);
  return text;
}

// ---------------------------------------------------------------- slots

/** The named lists the schema's `oneOf` refers to (the setParams check uses the same). */
export const REGISTRIES: Registries = { lutPresets: Object.keys(LUT_PRESETS) };

const colour = (hex: string): string => {
  const m = /^#?([0-9a-fA-F]{6})$/.exec(hex);
  if (!m) throw new ViewStateError(`cannot encode the colour '${hex}'`);
  return m[1].toLowerCase();
};

/** `x` modulo `m` in [0, m), rounded to `n` decimals (heading). */
function wrapTo(x: number, m: number, n: number): number {
  let r = roundTo(((x % m) + m) % m, n);
  if (r >= m) r -= m;
  return r;
}

/** How many strings a parameter takes in a state. */
function width(s: ParamSpec): number {
  return s.size ?? 1;
}

function encodeSlot(path: string, value: unknown): string[] {
  const s = spec(path);
  const word = s.special ? Object.entries(s.special).find(([, v]) => v === value) : undefined;
  if (word) return [word[0]];
  switch (s.type) {
    case "number": {
      const xs = (s.size ? value : [value]) as number[];
      return xs.map((x) =>
        formatNumber(s.wrap !== undefined ? wrapTo(x, s.wrap, s.round ?? 0) : s.round !== undefined ? roundTo(x, s.round) : x),
      );
    }
    case "bool":
      return [value ? "1" : "0"];
    case "enum": {
      const hit = (s.values ?? []).find((v) => v.value === value);
      if (!hit) throw new ViewStateError(`cannot encode ${path} '${String(value)}'`);
      return [hit.code];
    }
    case "name":
      return [escapeName((value as string | null) ?? "")];
    case "colour":
      if (value === null) return [];
      return s.size ? (value as string[]).map(colour) : [colour(value as string)];
  }
}

// ---------------------------------------------------------------- encode

/**
 * Encode a view and its parameters. Every key is written (in the order of
 * `shaders/params.json`) so the picture survives a change of defaults; the
 * camera is rounded to 1 mm and 0.01 degrees.
 */
export function encodeViewState(view: View, params: Params): string {
  const state = { view, params };
  const entries = KEYS.map((k) => `${k.key}:${k.values.flatMap((path) => encodeSlot(path, getAt(state, path, k.tier))).join(",")}`);
  return [VERSION, ...entries].join(";");
}

// ---------------------------------------------------------------- decode

function num(key: string, s: string, ps: ParamSpec, state: ViewState, tier?: number): number {
  const x = parseNumber(key, s);
  if (!inRange(ps, x, state, tier)) throw new ViewStateError(`${key}: ${s} is out of range (${rangeText(ps) ?? ""})`);
  return ps.wrap !== undefined ? wrapTo(x, ps.wrap, ps.round ?? 0) : x;
}

function hex(key: string, s: string): string {
  if (!/^[0-9a-fA-F]{6}$/.test(s)) throw new ViewStateError(`${key}: malformed colour '${s}'`);
  return "#" + s.toLowerCase();
}

function decodeSlot(key: string, path: string, strs: string[], state: ViewState, tier?: number): unknown {
  const s = spec(path);
  if (strs.length === 0) return null; // an optional slot left out
  if (s.special && Object.prototype.hasOwnProperty.call(s.special, strs[0])) return s.special[strs[0]];
  switch (s.type) {
    case "number": {
      const xs = strs.map((x) => num(key, x, s, state, tier));
      return s.size ? xs : xs[0];
    }
    case "bool":
      if (strs[0] !== "0" && strs[0] !== "1") throw new ViewStateError(`${key}: expected 0 or 1, got '${strs[0]}'`);
      return strs[0] === "1";
    case "enum": {
      const values = s.values ?? [];
      const hit = values.find((v) => v.code === strs[0]);
      if (!hit) throw new ViewStateError(`${key}: unknown value '${strs[0]}' (one of ${values.map((v) => v.code).join(", ")})`);
      return hit.value;
    }
    case "name": {
      const name = unescapeName(key, strs[0]);
      if (s.oneOf && !(REGISTRIES[s.oneOf] ?? []).includes(name)) throw new ViewStateError(`${key}: unknown ${s.doc} '${name}'`);
      return name === "" && s.emptyIs !== undefined ? s.emptyIs : name;
    }
    case "colour": {
      const cs = strs.map((c) => hex(key, c));
      return s.size ? cs : cs[0];
    }
  }
}

/** Read one entry's values into `state`, slot by slot, as the schema lays them out. */
function readEntry(k: KeySpec, values: string[], state: ViewState): void {
  const widths = k.values.map((path) => width(spec(path)));
  const allowed: number[] = [];
  for (let r = k.required ?? k.values.length; r <= k.values.length; r++) allowed.push(widths.slice(0, r).reduce((a, b) => a + b, 0));
  if (!allowed.includes(values.length)) {
    throw new ViewStateError(`${k.key}: expected ${allowed.join(" or ")} values, got ${values.length}`);
  }
  let at = 0;
  k.values.forEach((path, i) => {
    const strs = values.slice(at, at + widths[i]);
    at += widths[i];
    setAt(state, path, decodeSlot(k.key, path, strs, state, k.tier), k.tier);
  });
}

const BY_KEY: ReadonlyMap<string, KeySpec> = new Map(KEYS.map((k) => [k.key, k]));

/**
 * Decode a view state; keys it does not contain keep the given defaults.
 *
 * @param text the state, with or without a leading `#`
 * @param defaults `defaultView(meta)` and `defaultParams(meta)` of the dataset
 * @throws ViewStateError with a one-line reason if the state is malformed
 */
export function decodeViewState(text: string, defaults: ViewState): ViewState {
  const s = text.startsWith("#") ? text.slice(1) : text;
  if (s.length > MAX_LENGTH) throw new ViewStateError(`view state longer than ${MAX_LENGTH} characters`);
  const entries = s.split(";");
  if (entries[0] !== VERSION) {
    const v = /^v\d+$/.test(entries[0]) ? `unsupported view-state version '${entries[0]}'` : `view state must start with '${VERSION}'`;
    throw new ViewStateError(v);
  }
  const state: ViewState = {
    view: { ...defaults.view, target: [...defaults.view.target] },
    params: cloneParams(defaults.params),
  };
  const seen = new Set<string>();
  for (const entry of entries.slice(1)) {
    const colon = entry.indexOf(":");
    if (colon <= 0) throw new ViewStateError(`malformed entry '${entry.slice(0, 40)}' (expected key:values)`);
    const key = entry.slice(0, colon);
    const k = BY_KEY.get(key);
    if (!k) throw new ViewStateError(`unknown key '${key.slice(0, 40)}'`);
    if (seen.has(key)) throw new ViewStateError(`repeated key '${key}'`);
    seen.add(key);
    readEntry(k, entry.slice(colon + 1).split(","), state);
  }
  if (state.view.projection === "map") state.view.tilt = 0;
  return state;
}

/** Like `decodeViewState`, but returns the reason instead of throwing. */
export function tryDecodeViewState(
  text: string,
  defaults: ViewState,
): { ok: true; state: ViewState } | { ok: false; reason: string } {
  try {
    return { ok: true, state: decodeViewState(text, defaults) };
  } catch (e) {
    if (e instanceof ViewStateError) return { ok: false, reason: e.message };
    throw e;
  }
}
