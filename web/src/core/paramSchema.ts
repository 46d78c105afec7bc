/**
 * The parameter schema, `shaders/params.json`: every shading parameter and
 * the camera once (type, default, range, enum codes, view-state slots,
 * uniform codes, panel labels). Defaults, validation, the view-state codec
 * and the panel read it here; the Python twin is
 * `server/isohypse/shading/schema.py`. Pure data and pure functions.
 */
import raw from "../../../shaders/params.json";

/** A bound: a number, or another parameter's value (`{ref: "density.minPx"}`). */
export type Bound = number | { ref: string };

/** One value of an enum parameter. */
export interface EnumValue {
  value: string | boolean;
  /** View-state code. */
  code: string;
  /** The value the shader receives, where it receives one. */
  uniform?: number;
  label: string;
}

/** One parameter (`parameters[path]` of the schema). */
export interface ParamSpec {
  type: "number" | "bool" | "enum" | "name" | "colour";
  default: unknown;
  doc: string;
  label?: string;
  unit?: string;
  gt?: Bound;
  ge?: Bound;
  le?: Bound;
  /** Several values (a vector, a list of colours). */
  size?: number;
  /** Decimals the encoder keeps. */
  round?: number;
  /** Modulus applied on encode and decode (heading). */
  wrap?: number;
  /** View-state words standing for non-numbers (`a`: null). */
  special?: Record<string, string | null>;
  values?: EnumValue[];
  /** The value an empty name stands for. */
  emptyIs?: string | null;
  /** Name of a registry of allowed names (`lutPresets`). */
  oneOf?: string;
  /** The whole value may be null (a list of colours). */
  nullable?: boolean;
  /** A uniform taking the value as it is. */
  uniform?: string;
  /** The panel's input: its `name`, and `range` for a slider. */
  panel?: { name: string; control?: "range"; step?: number };
}

/** One view-state key: its values are these parameters, in order. */
export interface KeySpec {
  key: string;
  values: string[];
  /** Values that must be present (the rest are optional); default all. */
  required?: number;
  /** Tier index for `tiers[].*` paths. */
  tier?: number;
  meaning: string;
}

interface SchemaFile {
  version: number;
  parameters: Record<string, ParamSpec>;
  viewState: KeySpec[];
}

const SCHEMA = raw as unknown as SchemaFile;

/** Parameter path -> specification. */
export const PARAMETERS: Readonly<Record<string, ParamSpec>> = SCHEMA.parameters;
/** The view-state keys in encoding order. */
export const KEYS: readonly KeySpec[] = SCHEMA.viewState;

/** Named lists of allowed names (for `oneOf`), given by the caller. */
export type Registries = Readonly<Record<string, readonly string[]>>;

/** The uniforms that take a parameter as it is (`"uniform"` of a number in the schema). */
export function directUniforms(params: object): Record<string, number> {
  const out: Record<string, number> = {};
  for (const [path, s] of Object.entries(PARAMETERS)) {
    if (s.uniform !== undefined) out[s.uniform] = Number(getAt({ params }, path));
  }
  return out;
}

/** A value that breaks the schema; `message` is the one-line reason. */
export class ParamError extends Error {
  constructor(message: string) {
    super(message);
    this.name = "ParamError";
  }
}

/** The specification of `path`; throws for a path the schema lacks (a programming error). */
export function spec(path: string): ParamSpec {
  const s = Object.prototype.hasOwnProperty.call(PARAMETERS, path) ? PARAMETERS[path] : undefined;
  if (!s) throw new Error(`no parameter '${path}' in shaders/params.json`);
  return s;
}

/** The enum entry of `value` for `path`. */
export function enumEntry(path: string, value: unknown): EnumValue {
  const hit = (spec(path).values ?? []).find((v) => v.value === value);
  if (!hit) throw new ParamError(`${path}: unknown value '${String(value)}'`);
  return hit;
}

/** The shader's code of an enum value. */
export function uniformCode(path: string, value: unknown): number {
  const u = enumEntry(path, value).uniform;
  if (u === undefined) throw new Error(`${path}: '${String(value)}' has no uniform code`);
  return u;
}

/** The last segment of a path, as reasons name a referenced bound (`minPx`). */
function shortName(path: string): string {
  return path.slice(path.lastIndexOf(".") + 1);
}

/** A number in a reason as Python's twin writes it (`1e308`, not `1e+308`). */
function shown(x: number): string {
  return String(x).replace("e+", "e");
}

function boundText(b: Bound): string {
  return typeof b === "number" ? shown(b) : shortName(b.ref);
}

/** The range of a number as reasons state it: `0..1`, `> 0, <= 1000`, `>= minPx`; null if unbounded. */
export function rangeText(s: ParamSpec): string | null {
  const lo = s.gt !== undefined ? `> ${boundText(s.gt)}` : s.ge !== undefined ? `>= ${boundText(s.ge)}` : null;
  if (s.le === undefined) return lo;
  if (s.ge !== undefined && s.gt === undefined) return `${boundText(s.ge)}..${boundText(s.le)}`;
  return lo === null ? `<= ${boundText(s.le)}` : `${lo}, <= ${boundText(s.le)}`;
}

/** A state the paths address: `view.*` in `view`, everything else in `params`. */
export interface Addressed {
  view?: object;
  params?: object;
}

function segments(path: string, tier?: number): { root: "view" | "params"; keys: (string | number)[] } {
  const parts = path.split(".");
  const root = parts[0] === "view" ? "view" : "params";
  const rest = root === "view" ? parts.slice(1) : parts;
  const keys: (string | number)[] = [];
  for (const p of rest) {
    if (p.endsWith("[]")) {
      if (tier === undefined) throw new Error(`${path}: a tier index is needed`);
      keys.push(p.slice(0, -2), tier);
    } else keys.push(p);
  }
  return { root, keys };
}

/** The value at `path` (tier index for `tiers[].*`). */
export function getAt(state: Addressed, path: string, tier?: number): unknown {
  const { root, keys } = segments(path, tier);
  let o: unknown = state[root];
  for (const k of keys) o = (o as Record<string | number, unknown> | undefined)?.[k];
  return o;
}

/** Set the value at `path`, creating groups on the way. */
export function setAt(state: Addressed, path: string, value: unknown, tier?: number): void {
  const { root, keys } = segments(path, tier);
  let o = state[root] as Record<string | number, unknown>;
  for (const k of keys.slice(0, -1)) {
    if (o[k] === undefined || o[k] === null) o[k] = {};
    o = o[k] as Record<string | number, unknown>;
  }
  o[keys[keys.length - 1]] = value;
}

function boundValue(b: Bound, state: Addressed, tier?: number): number {
  return typeof b === "number" ? b : Number(getAt(state, b.ref, tier));
}

/** Whether a number lies in the range of `s` (bounds that name parameters read them from `state`). */
export function inRange(s: ParamSpec, x: number, state: Addressed, tier?: number): boolean {
  if (s.gt !== undefined && !(x > boundValue(s.gt, state, tier))) return false;
  if (s.ge !== undefined && !(x >= boundValue(s.ge, state, tier))) return false;
  if (s.le !== undefined && !(x <= boundValue(s.le, state, tier))) return false;
  return true;
}

const HEX = /^#[0-9a-f]{6}$/;

/**
 * Why `value` is not a valid value of `path`, or null if it is. `state`
 * supplies the parameters that bounds name.
 */
export function problem(path: string, value: unknown, state: Addressed, registries: Registries, tier?: number): string | null {
  const s = spec(path);
  const what = tier === undefined ? path : path.replace("[]", `[${tier}]`);
  if (value === null) {
    const nullable = s.nullable || (s.special && Object.values(s.special).includes(null)) || s.emptyIs === null;
    return nullable ? null : `${what}: may not be empty`;
  }
  if (typeof value === "string" && s.special && Object.values(s.special).includes(value)) return null;
  switch (s.type) {
    case "number": {
      const xs = s.size && s.size > 1 ? value : [value];
      if (!Array.isArray(xs) || xs.length !== (s.size ?? 1)) return `${what}: expected ${s.size ?? 1} numbers`;
      for (const x of xs) {
        if (typeof x !== "number" || !Number.isFinite(x)) return `${what}: '${String(x)}' is not a finite number`;
        if (!inRange(s, x, state, tier)) return `${what}: ${shown(x)} is out of range (${rangeText(s) ?? ""})`;
      }
      return null;
    }
    case "bool":
      return typeof value === "boolean" ? null : `${what}: expected true or false`;
    case "enum":
      return (s.values ?? []).some((v) => v.value === value)
        ? null
        : `${what}: unknown value '${String(value)}' (one of ${(s.values ?? []).map((v) => String(v.value)).join(", ")})`;
    case "name":
      if (typeof value !== "string") return `${what}: expected a name`;
      if (s.oneOf && !(registries[s.oneOf] ?? []).includes(value)) return `${what}: unknown name '${value}'`;
      return null;
    case "colour": {
      const cs = s.size ? value : [value];
      if (!Array.isArray(cs) || cs.length !== (s.size ?? 1)) return `${what}: expected ${s.size ?? 1} colours`;
      for (const c of cs) if (typeof c !== "string" || !HEX.test(c)) return `${what}: malformed colour '${String(c)}'`;
      return null;
    }
  }
}

/** A partial update setting `path` to `value` (`{mapping: {kind: "atan"}}`). */
export function patchAt(path: string, value: unknown, tier?: number): Record<string, unknown> {
  const out: Addressed = { params: {} };
  const { keys } = segments(path, tier);
  let o = out.params as Record<string | number, unknown>;
  keys.forEach((k, i) => {
    if (i === keys.length - 1) o[k] = value;
    else if (typeof keys[i + 1] === "number") {
      o[k] = [];
      o = o[k] as Record<string | number, unknown>;
    } else {
      o[k] = {};
      o = o[k] as Record<string | number, unknown>;
    }
  });
  return out.params as Record<string, unknown>;
}

/** Every parameter path of `Params` with its tier indices (`view.*` left out). */
export function paramSlots(): [string, number | undefined][] {
  const out: [string, number | undefined][] = [];
  for (const path of Object.keys(PARAMETERS)) {
    if (path.startsWith("view.")) continue;
    if (path.includes("[]")) for (let i = 0; i < 5; i++) out.push([path, i]);
    else out.push([path, undefined]);
  }
  return out;
}

/**
 * Throw `ParamError` with the first reason `params` breaks the schema: what
 * `setParams` and the panel accept is exactly what a link can carry.
 */
export function validateParams(params: object, registries: Registries): void {
  const state = { params };
  for (const [path, tier] of paramSlots()) {
    const reason = problem(path, getAt(state, path, tier), state, registries, tier);
    if (reason) throw new ParamError(reason);
  }
}

/** Functions that compute the `{derive: name}` defaults from the dataset metadata. */
export type Derivations<M> = Readonly<Record<string, (meta: M, tier?: number) => unknown>>;

/** The schema's default of `path` for a dataset (`derive` names a function of `derivations`). */
export function defaultOf<M>(path: string, meta: M, derivations: Derivations<M>, tier?: number): unknown {
  const d = spec(path).default;
  if (d !== null && typeof d === "object" && !Array.isArray(d) && "derive" in d) {
    const name = (d as { derive: string }).derive;
    const f = derivations[name];
    if (!f) throw new Error(`${path}: no derivation '${name}'`);
    return f(meta, tier);
  }
  return Array.isArray(d) ? [...(d as unknown[])] : d;
}

/** Fill `state` with the defaults of every parameter under `root` (`view` or `params`). */
export function schemaDefaults<M>(root: "view" | "params", meta: M, derivations: Derivations<M>): Record<string, unknown> {
  const state: Addressed = { view: {}, params: { tiers: [{}, {}, {}, {}, {}] } };
  for (const path of Object.keys(PARAMETERS)) {
    if ((root === "view") !== path.startsWith("view.")) continue;
    if (path.includes("[]")) for (let i = 0; i < 5; i++) setAt(state, path, defaultOf(path, meta, derivations, i), i);
    else setAt(state, path, defaultOf(path, meta, derivations), undefined);
  }
  return state[root] as Record<string, unknown>;
}
