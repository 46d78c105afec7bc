// Map furniture over the canvas: scale bar, north arrow, read-off under the
// cursor, pinned read-offs, loading progress and the error message.
import type { PickResult } from "../three/pick";

function niceLength(x: number): number {
  const p = Math.pow(10, Math.floor(Math.log10(x)));
  const m = x / p;
  return (m >= 5 ? 5 : m >= 2 ? 2 : 1) * p;
}

export function formatLength(m: number): string {
  if (m >= 1000) return `${+(m / 1000).toPrecision(3)} km`;
  if (m >= 1) return `${+m.toPrecision(3)} m`;
  if (m >= 0.01) return `${+(m * 100).toPrecision(3)} cm`;
  return `${+(m * 1000).toPrecision(3)} mm`;
}

/** A value with as many decimals as the data resolution suggests (mm for metres). */
export function formatValue(v: number, decimals = 3): string {
  return v.toFixed(decimals);
}

export class ScaleBar {
  constructor(private readonly el: HTMLElement) {}

  /** @param mpp metres per CSS pixel at the view centre */
  update(mpp: number, units = "m"): void {
    if (!(mpp > 0) || !Number.isFinite(mpp)) return;
    const len = niceLength(mpp * 120);
    const bar = this.el.querySelector<HTMLElement>(".bar")!;
    bar.style.width = `${Math.round(len / mpp)}px`;
    this.el.querySelector(".label")!.textContent = units === "m" ? formatLength(len) : `${+len.toPrecision(3)} ${units}`;
  }
}

const SVG_NS = "http://www.w3.org/2000/svg";

/**
 * The north arrow's picture, centred on (0, 0) (its pivot): a compass needle,
 * dark half to the north, light half to the south, with an "N" beyond its
 * north tip. Symmetric about its axis and about its pivot, so that it never
 * reads as a mouse pointer.
 */
export function northArrowSvg(): SVGSVGElement {
  const svg = document.createElementNS(SVG_NS, "svg");
  svg.setAttribute("viewBox", "-14 -22 28 44");
  svg.setAttribute("width", "28");
  svg.setAttribute("height", "44");
  svg.setAttribute("aria-hidden", "true");
  const el = (tag: string, attrs: Record<string, string>, text?: string) => {
    const e = document.createElementNS(SVG_NS, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text) e.textContent = text;
    svg.append(e);
  };
  el("circle", { cx: "0", cy: "0", r: "2" });
  el("path", { class: "needle-n", d: "M0 -13 L4 0 L-4 0 Z" });
  el("path", { class: "needle-s", d: "M0 13 L4 0 L-4 0 Z" });
  el("circle", { cx: "0", cy: "0", r: "1.3" });
  el("text", { x: "0", y: "-14.5", "text-anchor": "middle" }, "N");
  return svg;
}

export class NorthArrow {
  constructor(private readonly el: HTMLElement) {
    el.replaceChildren(northArrowSvg());
  }

  /** @param heading degrees clockwise from north of the screen's up direction */
  update(heading: number): void {
    this.el.style.transform = `rotate(${-heading}deg)`;
  }
}

export function describePick(p: PickResult, units = "m"): string {
  return `x ${p.x.toFixed(2)}  y ${p.y.toFixed(2)}\nz ${formatValue(p.z)} ${units}  h ${formatValue(p.h)} ${units}`
    + `\n± ${formatValue(p.error)} ${units} (level ${p.level})`;
}

export interface Pin {
  result: PickResult;
  el: HTMLElement;
}

export class Pins {
  readonly pins: Pin[] = [];

  constructor(private readonly el: HTMLElement, private readonly project: (x: number, y: number, z: number) => [number, number] | null) {}

  add(result: PickResult, units = "m"): void {
    const el = document.createElement("div");
    el.className = "pin";
    const dot = document.createElement("i");
    const label = document.createElement("span");
    label.textContent = `${formatValue(result.z)} ${units}`;
    label.title = describePick(result, units);
    const close = document.createElement("button");
    close.type = "button";
    close.textContent = "×";
    close.title = "remove";
    close.addEventListener("click", () => this.remove(el));
    label.append(close);
    el.append(dot, label);
    this.el.append(el);
    this.pins.push({ result, el });
    this.update();
  }

  remove(el: HTMLElement): void {
    const i = this.pins.findIndex((p) => p.el === el);
    if (i >= 0) this.pins.splice(i, 1);
    el.remove();
  }

  update(): void {
    for (const p of this.pins) {
      const s = this.project(p.result.x, p.result.y, p.result.z);
      p.el.hidden = !s;
      if (s) {
        p.el.style.left = `${s[0]}px`;
        p.el.style.top = `${s[1]}px`;
      }
    }
  }
}

export class Progress {
  constructor(private readonly el: HTMLElement) {}

  update(fraction: number, idle: boolean): void {
    if (idle) {
      this.el.hidden = true;
      return;
    }
    this.el.hidden = false;
    (this.el.querySelector(".fill") as HTMLElement).style.width = `${Math.round(fraction * 100)}%`;
    this.el.querySelector(".label")!.textContent = `loading tiles ${Math.round(fraction * 100)} %`;
  }
}

export function showError(el: HTMLElement, message: string): void {
  el.textContent = message;
  el.hidden = false;
}
