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

export class NorthArrow {
  constructor(private readonly el: HTMLElement) {}

  /** @param heading degrees clockwise from north of the screen's up direction */
  update(heading: number): void {
    this.el.style.transform = `rotate(${-heading}deg)`;
  }
}

export function describePick(p: PickResult, units = "m"): string {
  return `x ${p.x.toFixed(2)}  y ${p.y.toFixed(2)}\nz ${formatValue(p.z)} ${units}  h ${formatValue(p.h)} ${units}`;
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
