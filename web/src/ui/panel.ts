// The parameter panel: five tier rows and every shading parameter. Every input
// applies at once through onChange(partial); update(params) refreshes it.
import type { DeepPartial, Params } from "../core/params";
import { LUT_SIZE, lutColors } from "../core/lut";
import { getAt, ParamError, patchAt, spec } from "../core/paramSchema";

export interface PanelOptions {
  /** LUT preset names. */
  presets: string[];
  /** Scalar fields of the dataset besides elevation. */
  fields: string[];
  /** Resolved (automatic) tier values, shown as placeholders of empty inputs. */
  derived: () => { interval: number; offset: number; halfThickness: number }[];
  /** Resolved base interval. */
  derivedBase: () => number;
  /** Vertical units of the dataset (labels). */
  units?: string;
  onChange(partial: DeepPartial<Params>): void;
  onProjection(p: "map" | "3d"): void;
  onFit(): void;
  onCopyLink(): void;
}

type Getter = (p: Params) => unknown;
type Binding = { el: HTMLInputElement | HTMLSelectElement; get: Getter; kind: "num" | "auto" | "bool" | "color" | "text" };

function h<K extends keyof HTMLElementTagNameMap>(tag: K, attrs: Record<string, string> = {}, ...kids: (Node | string)[]): HTMLElementTagNameMap[K] {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  for (const k of kids) e.append(k);
  return e;
}

function fmt(x: number): string {
  if (!Number.isFinite(x)) return "";
  return String(Number(x.toPrecision(6)));
}

/** A derived value as a placeholder: 3 significant digits, so that it fits its box. */
function short(x: number): string {
  if (!Number.isFinite(x)) return "";
  return String(Number(x.toPrecision(3)));
}

export class Panel {
  private readonly bindings: Binding[] = [];
  private readonly projButtons: Record<string, HTMLButtonElement> = {};
  private current: Params | null = null;
  private readonly units: string;

  constructor(private readonly form: HTMLFormElement, private readonly o: PanelOptions) {
    this.units = o.units ?? "m";
    form.addEventListener("submit", (e) => e.preventDefault());
    form.replaceChildren(
      this.viewGroup(),
      this.surfaceGroup(),
      this.tierGroup(),
      this.lineGroup(),
      this.lightGroup(),
    );
  }

  private bind(el: HTMLInputElement | HTMLSelectElement, kind: Binding["kind"], get: Getter, set: (v: never) => DeepPartial<Params>): HTMLInputElement | HTMLSelectElement {
    this.bindings.push({ el, get, kind });
    const fire = () => {
      let v: unknown;
      if (kind === "bool") v = (el as HTMLInputElement).checked;
      else if (kind === "num") {
        v = Number(el.value);
        if (el.value.trim() === "" || !Number.isFinite(v)) return;
      } else if (kind === "auto") {
        v = el.value.trim() === "" ? null : Number(el.value);
        if (v !== null && !Number.isFinite(v as number)) return;
      } else v = el.value;
      // What the viewer refuses (the ranges of shaders/params.json, which a
      // link must be able to carry) marks the input instead of applying.
      try {
        this.o.onChange(set(v as never));
        el.removeAttribute("aria-invalid");
        el.title = "";
      } catch (e) {
        if (!(e instanceof ParamError)) throw e;
        el.setAttribute("aria-invalid", "true");
        el.title = e.message;
      }
    };
    el.addEventListener(kind === "bool" || el.tagName === "SELECT" ? "change" : "input", fire);
    return el;
  }

  private range(label: string, min: number, max: number, step: number, get: (p: Params) => number, set: (v: number) => DeepPartial<Params>, name: string): HTMLLabelElement {
    const el = h("input", { type: "range", min: String(min), max: String(max), step: String(step), name }) as HTMLInputElement;
    return h("label", {}, label, this.bind(el, "num", get, set as never));
  }

  private check(label: string, get: (p: Params) => boolean, set: (v: boolean) => DeepPartial<Params>, name: string): HTMLLabelElement {
    const el = h("input", { type: "checkbox", name }) as HTMLInputElement;
    return h("label", {}, label, this.bind(el, "bool", get, set as never));
  }

  private select(label: string, options: [string, string][], get: (p: Params) => string, set: (v: string) => DeepPartial<Params>, name: string): HTMLLabelElement {
    const el = h("select", { name });
    for (const [value, text] of options) el.append(h("option", { value }, text));
    return h("label", {}, label, this.bind(el, "text", get, set as never));
  }

  /**
   * The input of one parameter, as `shaders/params.json` describes it:
   * label and unit, a select for an enum, a checkbox for a flag, a number
   * (or slider) with the schema's bounds.
   */
  private control(path: string): HTMLLabelElement {
    const s = spec(path);
    const name = s.panel?.name ?? path;
    const unit = s.unit === "data" ? this.units : s.unit;
    const label = (s.label ?? path) + (unit ? ` (${unit})` : "");
    const get = (p: Params) => getAt({ params: p }, path);
    const set = (v: unknown) => patchAt(path, v) as DeepPartial<Params>;
    if (s.type === "bool" || (s.type === "enum" && s.values?.every((v) => typeof v.value === "boolean"))) {
      return this.check(label, (p) => Boolean(get(p)), set, name);
    }
    if (s.type === "enum") {
      const options = (s.values ?? []).map((v): [string, string] => [String(v.value), v.label]);
      return this.select(label, options, (p) => String(get(p)), set, name);
    }
    const attrs: Record<string, string> = {};
    const lo = typeof s.ge === "number" ? s.ge : typeof s.gt === "number" ? s.gt : undefined;
    if (lo !== undefined) attrs.min = String(lo);
    if (typeof s.le === "number") attrs.max = String(s.le);
    if (s.panel?.control === "range") {
      return this.range(label, lo ?? 0, typeof s.le === "number" ? s.le : 1, s.panel.step ?? 0.01, get as (p: Params) => number, set, name);
    }
    const el = h("input", { type: "number", step: "any", name, ...attrs }) as HTMLInputElement;
    return h("label", {}, label, this.bind(el, "num", get, set as never));
  }

  private viewGroup(): HTMLFieldSetElement {
    const map = h("button", { type: "button", name: "map" }, "Map");
    const d3 = h("button", { type: "button", name: "3d" }, "3D");
    map.addEventListener("click", () => this.o.onProjection("map"));
    d3.addEventListener("click", () => this.o.onProjection("3d"));
    this.projButtons.map = map;
    this.projButtons["3d"] = d3;
    const fit = h("button", { type: "button", name: "fit" }, "Fit");
    fit.addEventListener("click", () => this.o.onFit());
    const link = h("button", { type: "button", name: "copy-link" }, "Copy link");
    link.addEventListener("click", () => this.o.onCopyLink());
    const fields: [string, string][] = [["", "elevation"], ...this.o.fields.map((f): [string, string] => [f, f])];
    return h("fieldset", {}, h("legend", {}, "View"),
      h("div", { class: "buttons" }, map, d3, fit, link),
      this.select("Value", fields, (p) => p.field ?? "", (v) => ({ field: v === "" ? null : v }), "field"),
      this.control("seaLevel"),
      this.control("exaggeration"),
    );
  }

  private surfaceGroup(): HTMLFieldSetElement {
    return h("fieldset", {}, h("legend", {}, "Tint"),
      this.control("mapping.kind"),
      this.control("mapping.power"),
      this.control("mapping.scale"),
      this.select("LUT", this.o.presets.map((n): [string, string] => [n, n]), (p) => p.lut.preset, (v) => ({ lut: { preset: v, colors: null } }), "lut"),
      this.control("lut.stepped"),
      this.lutEditor(),
      this.control("opacity"),
    );
  }

  /** The 20 LUT colours, deep sea to peaks; editing one makes the LUT custom (kept in the link). */
  private lutEditor(): HTMLDivElement {
    const half = LUT_SIZE / 2;
    const row = (from: number, label: string) => {
      const cells: HTMLElement[] = [];
      for (let i = from; i < from + half; i++) {
        const el = h("input", { type: "color", name: `lut-color-${i}`, title: `${label} ${i - from + 1}` }) as HTMLInputElement;
        this.bind(el, "color", (p) => lutColors(p)[i], ((v: string) => {
          const colors = lutColors(this.current ?? ({ lut: { preset: "classic", colors: null } } as Params));
          colors[i] = v.toLowerCase();
          return { lut: { colors } };
        }) as never);
        cells.push(el);
      }
      return h("div", { class: "lut-row", title: label }, ...cells);
    };
    const reset = h("button", { type: "button", name: "lut-reset", title: "back to the preset's colours" }, "Preset colours");
    reset.addEventListener("click", () => this.o.onChange({ lut: { colors: null } } as DeepPartial<Params>));
    return h("div", { class: "lut-editor" }, row(0, "bathymetric"), row(half, "hypsometric"), reset);
  }

  private tierGroup(): HTMLFieldSetElement {
    const base = h("input", { type: "number", step: "any", name: "baseInterval", title: "a fixed base interval (empty: automatic)" }) as HTMLInputElement;
    this.bind(base, "auto", (p) => (typeof p.baseInterval === "number" ? p.baseInterval : null), (v: number | null) => ({ baseInterval: v }) as DeepPartial<Params>);
    const mode = this.select("Base interval", [["visible", "from the view"], ["dataset", "whole dataset"], ["fixed", "fixed"]],
      (p) => (p.baseInterval === "visible" ? "visible" : p.baseInterval === null ? "dataset" : "fixed"),
      (v) => ({ baseInterval: v === "visible" ? "visible" : v === "dataset" ? null : this.o.derivedBase() }), "baseIntervalMode");
    const u = this.units;
    const heads = ["", "on", `interval (${u})`, `offset (${u})`, "colour", `half-width (${u})`];
    const table = h("table", { class: "tiers" }, h("tr", {}, ...heads.map((t) => h("th", {}, t))));
    for (let i = 0; i < 5; i++) {
      const tier = (patch: object): DeepPartial<Params> => {
        const tiers: unknown[] = [];
        tiers[i] = patch;
        return { tiers } as DeepPartial<Params>;
      };
      const on = h("input", { type: "checkbox", name: `tier${i + 1}-enabled`, title: `tier ${i + 1} on` }) as HTMLInputElement;
      const iv = h("input", { type: "number", step: "any", name: `tier${i + 1}-interval`, title: "interval (empty: automatic)" }) as HTMLInputElement;
      const of = h("input", { type: "number", step: "any", name: `tier${i + 1}-offset`, title: "offset (empty: automatic)" }) as HTMLInputElement;
      const co = h("input", { type: "color", name: `tier${i + 1}-color`, title: "colour" }) as HTMLInputElement;
      const wd = h("input", { type: "number", step: "any", min: "0", name: `tier${i + 1}-width`, title: "half-thickness (empty: automatic)" }) as HTMLInputElement;
      this.bind(on, "bool", (p) => p.tiers[i].enabled, ((v: boolean) => tier({ enabled: v })) as never);
      this.bind(iv, "auto", (p) => p.tiers[i].interval, ((v: number | null) => tier({ interval: v })) as never);
      this.bind(of, "auto", (p) => p.tiers[i].offset, ((v: number | null) => tier({ offset: v })) as never);
      this.bind(co, "color", (p) => p.tiers[i].color, ((v: string) => tier({ color: v.toLowerCase() })) as never);
      this.bind(wd, "auto", (p) => p.tiers[i].halfThickness, ((v: number | null) => tier({ halfThickness: v })) as never);
      table.append(h("tr", { "data-tier": String(i + 1) }, h("td", {}, String(i + 1)), ...[on, iv, of, co, wd].map((e) => h("td", {}, e))));
    }
    return h("fieldset", {}, h("legend", {}, "Contours"),
      this.control("contours"),
      mode,
      h("label", {}, `Fixed base interval (${u})`, base),
      table,
    );
  }

  private lineGroup(): HTMLFieldSetElement {
    return h("fieldset", {}, h("legend", {}, "Lines"),
      ...["smoothing", "gradientExponent", "fading.mode", "fading.v0", "fading.k"].map((p) => this.control(p)),
      ...["density.enabled", "density.minPx", "density.maxPx"].map((p) => this.control(p)),
    );
  }

  private lightGroup(): HTMLFieldSetElement {
    return h("fieldset", {}, h("legend", {}, "Light"),
      ...["water.shininess", "water.specular", "land.shininess", "land.specular"].map((p) => this.control(p)),
      ...["light.azimuth", "light.elevation", "light.ambient"].map((p) => this.control(p)),
    );
  }

  /** Show `params` (inputs being edited keep what the user typed). */
  update(params: Params, projection: "map" | "3d"): void {
    this.current = params;
    const derived = this.o.derived();
    for (const b of this.bindings) {
      if (document.activeElement === b.el && b.kind !== "bool") continue;
      const v = b.get(params);
      if (b.kind === "bool") (b.el as HTMLInputElement).checked = Boolean(v);
      else if (b.kind === "auto") b.el.value = v === null || v === undefined ? "" : fmt(v as number);
      else if (b.kind === "num") b.el.value = fmt(v as number);
      else b.el.value = String(v ?? "");
    }
    // placeholders: the automatic values in use
    const base = this.form.querySelector<HTMLInputElement>("input[name=baseInterval]");
    if (base) base.placeholder = `auto ${short(this.o.derivedBase())}`;
    derived.forEach((d, i) => {
      const set = (name: string, x: number) => {
        const el = this.form.querySelector<HTMLInputElement>(`input[name=tier${i + 1}-${name}]`);
        if (el) el.placeholder = short(x);
      };
      set("interval", d.interval);
      set("offset", d.offset);
      set("width", d.halfThickness);
    });
    for (const [k, b] of Object.entries(this.projButtons)) b.setAttribute("aria-pressed", String(k === projection));
  }
}
