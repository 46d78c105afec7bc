// Map-like navigation: drag pans (the ground point under the cursor stays under
// it), wheel zooms to the cursor, right drag (or shift drag) rotates and tilts,
// keyboard: arrows pan, +/- zoom, q/e rotate, w/s tilt, m switches map/3D,
// n turns north up, 0 fits the data.
import { Plane, Raycaster, Vector2, Vector3 } from "three";
import type { CameraRig } from "./camera";

export interface ControlsHost {
  rig: CameraRig;
  /** World point of the surface under a canvas pixel, or null. */
  surfacePoint(px: number, py: number): Vector3 | null;
  changed(): void;
  fit(): void;
  toggleProjection(): void;
}

export class MapControls {
  private readonly raycaster = new Raycaster();
  private drag: { mode: "pan" | "rotate"; x: number; y: number; anchor: Vector3 | null; z: number } | null = null;
  private readonly abort = new AbortController();

  constructor(private readonly el: HTMLElement, private readonly host: ControlsHost) {
    const o = { signal: this.abort.signal };
    el.addEventListener("pointerdown", (e) => this.down(e), o);
    el.addEventListener("pointermove", (e) => this.move(e), o);
    el.addEventListener("pointerup", (e) => this.up(e), o);
    el.addEventListener("pointercancel", (e) => this.up(e), o);
    el.addEventListener("wheel", (e) => this.wheel(e), { ...o, passive: false });
    el.addEventListener("contextmenu", (e) => e.preventDefault(), o);
    el.addEventListener("keydown", (e) => this.key(e), o);
    if (!el.hasAttribute("tabindex")) el.tabIndex = 0;
  }

  dispose(): void {
    this.abort.abort();
  }

  /** True between pointerdown and pointerup after the pointer moved: not a click. */
  moved = false;

  private local(e: { clientX: number; clientY: number }): [number, number] {
    const r = this.el.getBoundingClientRect();
    return [e.clientX - r.left, e.clientY - r.top];
  }

  /** World point where the ray through a pixel meets the plane z = zWorld. */
  planePoint(px: number, py: number, zWorld: number): Vector3 | null {
    const rig = this.host.rig;
    const ndc = new Vector2((px / rig.width) * 2 - 1, -(py / rig.height) * 2 + 1);
    this.raycaster.setFromCamera(ndc, rig.camera);
    const hit = new Vector3();
    return this.raycaster.ray.intersectPlane(new Plane(new Vector3(0, 0, 1), -zWorld), hit);
  }

  private down(e: PointerEvent): void {
    this.el.focus();
    const [x, y] = this.local(e);
    const rotate = e.button === 2 || (e.button === 0 && (e.shiftKey || e.ctrlKey));
    const rig = this.host.rig;
    const anchor = rotate ? null : this.host.surfacePoint(x, y);
    const z = anchor ? anchor.z : rig.view.target[2] - rig.origin[2];
    this.drag = { mode: rotate ? "rotate" : "pan", x, y, anchor: anchor ?? this.planePoint(x, y, z), z };
    this.moved = false;
    this.el.setPointerCapture(e.pointerId);
  }

  private move(e: PointerEvent): void {
    if (!this.drag) return;
    const [x, y] = this.local(e);
    const d = this.drag;
    if (Math.abs(x - d.x) + Math.abs(y - d.y) > 2) this.moved = true;
    const v = this.host.rig.view;
    if (d.mode === "rotate") {
      v.heading -= (x - d.x) * 0.4;
      if (v.projection === "3d") v.tilt -= (y - d.y) * 0.3;
      d.x = x; d.y = y;
    } else {
      const p = this.planePoint(x, y, d.z);
      if (p && d.anchor) {
        v.target[0] -= p.x - d.anchor.x;
        v.target[1] -= p.y - d.anchor.y;
      }
    }
    this.host.rig.apply();
    this.host.changed();
  }

  private up(e: PointerEvent): void {
    if (this.drag && this.el.hasPointerCapture(e.pointerId)) this.el.releasePointerCapture(e.pointerId);
    this.drag = null;
  }

  /** Zoom by `factor` (< 1 zooms in) keeping the ground under (px, py) fixed. */
  zoomAt(px: number, py: number, factor: number): void {
    const rig = this.host.rig;
    const v = rig.view;
    const before = this.host.surfacePoint(px, py) ??
      this.planePoint(px, py, v.target[2] - rig.origin[2]);
    rig.mpp = Math.min(1e6, Math.max(1e-5, rig.mpp * factor));
    rig.apply();
    if (before) {
      const after = this.planePoint(px, py, before.z);
      if (after) {
        v.target[0] += before.x - after.x;
        v.target[1] += before.y - after.y;
        rig.apply();
      }
    }
    this.host.changed();
  }

  private wheel(e: WheelEvent): void {
    e.preventDefault();
    const [x, y] = this.local(e);
    const lines = e.deltaMode === 1 ? e.deltaY * 33 : e.deltaMode === 2 ? e.deltaY * 400 : e.deltaY;
    this.zoomAt(x, y, Math.exp(lines * 0.002));
  }

  private key(e: KeyboardEvent): void {
    const rig = this.host.rig;
    const v = rig.view;
    const step = 60 * rig.mpp;
    const psi = (v.heading * Math.PI) / 180;
    const pan = (right: number, up: number) => {
      // screen right/up in the tileset frame, from the heading
      v.target[0] += right * Math.cos(psi) * step + up * Math.sin(psi) * step;
      v.target[1] += -right * Math.sin(psi) * step + up * Math.cos(psi) * step;
    };
    let handled = true;
    switch (e.key) {
      case "ArrowLeft": if (e.shiftKey) v.heading += 10; else pan(-1, 0); break;
      case "ArrowRight": if (e.shiftKey) v.heading -= 10; else pan(1, 0); break;
      case "ArrowUp": if (e.shiftKey) v.tilt -= 5; else pan(0, 1); break;
      case "ArrowDown": if (e.shiftKey) v.tilt += 5; else pan(0, -1); break;
      case "+": case "=": this.zoomAt(rig.width / 2, rig.height / 2, 1 / 1.25); return e.preventDefault();
      case "-": case "_": this.zoomAt(rig.width / 2, rig.height / 2, 1.25); return e.preventDefault();
      case "q": v.heading += 10; break;
      case "e": v.heading -= 10; break;
      case "w": v.tilt -= 5; break;
      case "s": v.tilt += 5; break;
      case "n": v.heading = 0; break;
      case "m": this.host.toggleProjection(); return e.preventDefault();
      case "0": this.host.fit(); return e.preventDefault();
      default: handled = false;
    }
    if (!handled) return;
    e.preventDefault();
    rig.apply();
    this.host.changed();
  }
}
