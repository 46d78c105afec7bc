/**
 * The view-state encoding, version 1 (`docs/view-state.md`): camera,
 * projection and every shading parameter in one compact, URL-safe string,
 * shared by the URL hash, the thumbnail API, `isohypse render --view` and
 * saved views. Python twin: `server/isohypse/shading/viewstate.py`; both are
 * tested on `tests/vectors/view_state.json` and must write identical strings.
 */
import type { FadingMode, MappingKind, Params, Tier, View } from "./params";
import { cloneParams } from "./params";
import { LUT_PRESETS, LUT_SIZE } from "./lut";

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

// ---------------------------------------------------------------- encode

const bool = (b: boolean): string => (b ? "1" : "0");
const auto = (x: number | null): string => (x === null ? "a" : formatNumber(x));
const colour = (hex: string): string => {
  const m = /^#?([0-9a-fA-F]{6})$/.exec(hex);
  if (!m) throw new ViewStateError(`cannot encode the colour '${hex}'`);
  return m[1].toLowerCase();
};
const MAPPING_CODE: Record<MappingKind, string> = { linear: "l", atan: "a", histogram: "h" };
const FADING_CODE: Record<FadingMode, string> = { paper: "p", screen: "s" };

/** Heading in [0, 360), rounded to 0.01 degrees. */
function normaliseHeading(h: number): number {
  let r = roundTo((((h % 360) + 360) % 360), 2);
  if (r >= 360) r -= 360;
  return r;
}

/**
 * Encode a view and its parameters. Every key is written (in the order of
 * `docs/view-state.md`) so the picture survives a change of defaults; the
 * camera is rounded to 1 mm and 0.01 degrees.
 */
export function encodeViewState(view: View, params: Params): string {
  const n = formatNumber;
  const entries: [string, string[]][] = [
    ["p", [view.projection === "map" ? "m" : "3"]],
    ["t", view.target.map((x) => n(roundTo(x, 3)))],
    ["d", [n(roundTo(view.distance, 3))]],
    ["h", [n(normaliseHeading(view.heading))]],
    ["i", [n(roundTo(view.tilt, 2))]],
    ["s", [n(params.seaLevel)]],
    ["x", [n(params.exaggeration)]],
    ["f", [escapeName(params.field ?? ""), auto(params.pivot)]],
    ["m", [MAPPING_CODE[params.mapping.kind], n(params.mapping.power), n(params.mapping.scale)]],
    ["l", [escapeName(params.lut.preset), params.lut.stepped ? "s" : "c", ...(params.lut.colors ?? []).map(colour)]],
    ["b", [auto(params.baseInterval)]],
    ["c", [bool(params.contours)]],
    ...params.tiers.map(
      (t, i): [string, string[]] => [
        String(i + 1),
        [bool(t.enabled), auto(t.interval), auto(t.offset), colour(t.color), auto(t.halfThickness)],
      ],
    ),
    ["o", [n(params.smoothing)]],
    ["g", [n(params.gradientExponent)]],
    ["v", [FADING_CODE[params.fading.mode], n(params.fading.v0), n(params.fading.k)]],
    ["n", [bool(params.density.enabled), n(params.density.minPx), n(params.density.maxPx)]],
    ["w", [n(params.water.shininess), n(params.water.specular)]],
    ["e", [n(params.land.shininess), n(params.land.specular)]],
    ["a", [n(params.light.azimuth), n(params.light.elevation), n(params.light.ambient)]],
    ["q", [n(params.opacity)]],
  ];
  return [VERSION, ...entries.map(([k, v]) => `${k}:${v.join(",")}`)].join(";");
}

// ---------------------------------------------------------------- decode

type Reader = (key: string, values: string[], state: ViewState) => void;

function count(key: string, values: string[], ...allowed: number[]): void {
  if (!allowed.includes(values.length)) {
    throw new ViewStateError(`${key}: expected ${allowed.join(" or ")} values, got ${values.length}`);
  }
}

function num(key: string, s: string, check?: (x: number) => boolean, what?: string): number {
  const x = parseNumber(key, s);
  if (check && !check(x)) throw new ViewStateError(`${key}: ${s} is out of range (${what})`);
  return x;
}

function autoNum(key: string, s: string, check?: (x: number) => boolean, what?: string): number | null {
  return s === "a" ? null : num(key, s, check, what);
}

function flag(key: string, s: string): boolean {
  if (s !== "0" && s !== "1") throw new ViewStateError(`${key}: expected 0 or 1, got '${s}'`);
  return s === "1";
}

function hex(key: string, s: string): string {
  if (!/^[0-9a-fA-F]{6}$/.test(s)) throw new ViewStateError(`${key}: malformed colour '${s}'`);
  return "#" + s.toLowerCase();
}

/** `table` as pairs, not an object: the reason lists the codes in this order (objects put "3" first). */
function choice<T>(key: string, s: string, table: [string, T][]): T {
  const hit = table.find(([code]) => code === s);
  if (!hit) throw new ViewStateError(`${key}: unknown value '${s}' (one of ${table.map(([c]) => c).join(", ")})`);
  return hit[1];
}

const positive = (x: number): boolean => x > 0;
const nonNegative = (x: number): boolean => x >= 0;
const unit = (x: number): boolean => x >= 0 && x <= 1;

const READERS: Record<string, Reader> = {
  p: (k, v, s) => {
    count(k, v, 1);
    s.view.projection = choice<View["projection"]>(k, v[0], [["m", "map"], ["3", "3d"]]);
  },
  t: (k, v, s) => {
    count(k, v, 3);
    s.view.target = [num(k, v[0]), num(k, v[1]), num(k, v[2])];
  },
  d: (k, v, s) => {
    count(k, v, 1);
    s.view.distance = num(k, v[0], positive, "> 0");
  },
  h: (k, v, s) => {
    count(k, v, 1);
    s.view.heading = normaliseHeading(num(k, v[0]));
  },
  i: (k, v, s) => {
    count(k, v, 1);
    s.view.tilt = num(k, v[0], (x) => x >= 0 && x <= 90, "0..90");
  },
  s: (k, v, s) => {
    count(k, v, 1);
    s.params.seaLevel = num(k, v[0]);
  },
  x: (k, v, s) => {
    count(k, v, 1);
    s.params.exaggeration = num(k, v[0], (x) => x > 0 && x <= 1000, "> 0, <= 1000");
  },
  f: (k, v, s) => {
    count(k, v, 1, 2);
    const name = unescapeName(k, v[0]);
    s.params.field = name === "" ? null : name;
    s.params.pivot = v.length > 1 ? autoNum(k, v[1]) : null;
  },
  m: (k, v, s) => {
    count(k, v, 3);
    s.params.mapping = {
      kind: choice<MappingKind>(k, v[0], [["l", "linear"], ["a", "atan"], ["h", "histogram"]]),
      power: num(k, v[1], (x) => x > 0 && x <= 100, "> 0, <= 100"),
      scale: num(k, v[2], positive, "> 0"),
    };
  },
  l: (k, v, s) => {
    count(k, v, 2, 2 + LUT_SIZE);
    const preset = unescapeName(k, v[0]);
    if (!(preset in LUT_PRESETS)) throw new ViewStateError(`${k}: unknown LUT preset '${preset}'`);
    s.params.lut = {
      preset,
      stepped: choice(k, v[1], [["s", true], ["c", false]]),
      colors: v.length > 2 ? v.slice(2).map((c) => hex(k, c)) : null,
    };
  },
  b: (k, v, s) => {
    count(k, v, 1);
    s.params.baseInterval = autoNum(k, v[0], positive, "> 0");
  },
  c: (k, v, s) => {
    count(k, v, 1);
    s.params.contours = flag(k, v[0]);
  },
  o: (k, v, s) => {
    count(k, v, 1);
    s.params.smoothing = num(k, v[0], nonNegative, ">= 0");
  },
  g: (k, v, s) => {
    count(k, v, 1);
    s.params.gradientExponent = num(k, v[0], (x) => x >= 0 && x <= 64, "0..64");
  },
  v: (k, v, s) => {
    count(k, v, 3);
    s.params.fading = {
      mode: choice<FadingMode>(k, v[0], [["p", "paper"], ["s", "screen"]]),
      v0: num(k, v[1], positive, "> 0"),
      k: num(k, v[2], (x) => x >= 0 && x <= 4, "0..4"),
    };
  },
  n: (k, v, s) => {
    count(k, v, 3);
    const minPx = num(k, v[1], nonNegative, ">= 0");
    const maxPx = num(k, v[2], (x) => x >= minPx, ">= minPx");
    s.params.density = { enabled: flag(k, v[0]), minPx, maxPx };
  },
  w: (k, v, s) => {
    count(k, v, 2);
    s.params.water = { shininess: num(k, v[0], nonNegative, ">= 0"), specular: num(k, v[1], nonNegative, ">= 0") };
  },
  e: (k, v, s) => {
    count(k, v, 2);
    s.params.land = { shininess: num(k, v[0], nonNegative, ">= 0"), specular: num(k, v[1], nonNegative, ">= 0") };
  },
  a: (k, v, s) => {
    count(k, v, 3);
    s.params.light = {
      azimuth: num(k, v[0]),
      elevation: num(k, v[1], (x) => x >= -90 && x <= 90, "-90..90"),
      ambient: num(k, v[2], unit, "0..1"),
    };
  },
  q: (k, v, s) => {
    count(k, v, 1);
    s.params.opacity = num(k, v[0], unit, "0..1");
  },
};

for (let i = 0; i < 5; i++) {
  READERS[String(i + 1)] = (k, v, s) => {
    count(k, v, 5);
    const tier: Tier = {
      enabled: flag(k, v[0]),
      interval: autoNum(k, v[1], positive, "> 0"),
      offset: autoNum(k, v[2]),
      color: hex(k, v[3]),
      halfThickness: autoNum(k, v[4], positive, "> 0"),
    };
    s.params.tiers[i] = tier;
  };
}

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
    const reader = Object.prototype.hasOwnProperty.call(READERS, key) ? READERS[key] : undefined;
    if (!reader) throw new ViewStateError(`unknown key '${key.slice(0, 40)}'`);
    if (seen.has(key)) throw new ViewStateError(`repeated key '${key}'`);
    seen.add(key);
    reader(key, entry.slice(colon + 1).split(","), state);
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
