// Map-like navigation: drag pans (the ground point under the cursor stays under
// it), wheel zooms to the cursor, right drag (or shift drag) rotates and tilts,
// keyboard: arrows pan, +/- zoom, q/e rotate, w/s tilt, m switches map/3D,
// n turns north up, 0 fits the data.
// Touch: one finger pans, two fingers pinch-zoom and twist about their
// midpoint (the ground under it follows the fingers), a vertical two-finger
// drag tilts in 3D, and a long press dispatches "isohypse:longpress".
import { Plane, Raycaster, Vector2, Vector3 } from "three";
import type { CameraRig } from "./camera";
import {
  LONG_PRESS_MS, type Pt, type TwoFingerMode, classifyTwoFinger, midpoint, pinchStep, withinSlop,
} from "../core/gestures";

/**
 * Detail of the "isohypse:longpress" event dispatched on the canvas (it
 * bubbles and is cancelable: a tool that uses the press, like the annotate
 * mode placing a vertex, calls preventDefault() so the page's default, a
 * pinned read-off, does not happen too).
 */
export interface LongPressDetail {
  /** Canvas CSS px. */
  x: number;
  y: number;
}

export const LONG_PRESS_EVENT = "isohypse:longpress";

interface Touch2 {
  mode: TwoFingerMode;
  /** Where the two fingers went down (or where the two-finger phase began). */
  start: [Pt, Pt];
  /** Their positions at the last step. */
  last: [Pt, Pt];
  /** Height of the plane the gesture moves (the surface under the first midpoint). */
  z: number;
}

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
  /** Touch points down on the canvas, in the order they went down. */
  private readonly touches = new Map<number, Pt>();
  private touch2: Touch2 | null = null;
  private press: { id: number; start: Pt; timer: number } | null = null;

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
    this.cancelPress();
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
    if (e.pointerType === "touch") return this.touchDown(e);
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
    if (e.pointerType === "touch") return this.touchMove(e);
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
    if (e.pointerType === "touch") return this.touchUp(e);
    if (this.drag && this.el.hasPointerCapture(e.pointerId)) this.el.releasePointerCapture(e.pointerId);
    this.drag = null;
  }

  // ---------------------------------------------------------------- touch

  private touchDown(e: PointerEvent): void {
    const [x, y] = this.local(e);
    this.touches.set(e.pointerId, { x, y });
    this.el.setPointerCapture(e.pointerId);
    this.cancelPress();
    if (this.touches.size === 1) {
      this.moved = false;
      this.beginPan(x, y);
      const id = e.pointerId;
      this.press = {
        id, start: { x, y },
        timer: window.setTimeout(() => this.longPress(id), LONG_PRESS_MS),
      };
    } else {
      // A second finger: the one-finger pan ends, the two-finger gesture begins.
      this.drag = null;
      this.begin2();
    }
  }

  private touchMove(e: PointerEvent): void {
    const p = this.touches.get(e.pointerId);
    if (!p) return;
    [p.x, p.y] = this.local(e);
    if (this.press && (this.press.id !== e.pointerId || !withinSlop(this.press.start, p))) this.cancelPress();
    if (this.touches.size === 1) {
      if (this.press === null) this.moved = true;
      this.panTo(p.x, p.y);
    } else {
      this.moved = true;
      this.step2();
    }
  }

  private touchUp(e: PointerEvent): void {
    if (!this.touches.delete(e.pointerId)) return;
    if (this.el.hasPointerCapture(e.pointerId)) this.el.releasePointerCapture(e.pointerId);
    this.cancelPress();
    this.touch2 = null;
    this.drag = null;
    if (this.touches.size === 1) {
      // Back to one finger: pan from where it is now, without a jump.
      const [p] = this.touches.values();
      this.beginPan(p.x, p.y);
    } else if (this.touches.size >= 2) {
      this.begin2();
    }
  }

  private cancelPress(): void {
    if (this.press) window.clearTimeout(this.press.timer);
    this.press = null;
  }

  private longPress(id: number): void {
    const p = this.touches.get(id);
    this.press = null;
    if (!p || this.touches.size !== 1) return;
    // What follows the press (lifting the finger, a click) is not a tap.
    this.moved = true;
    const detail: LongPressDetail = { x: p.x, y: p.y };
    this.el.dispatchEvent(new CustomEvent(LONG_PRESS_EVENT, { detail, bubbles: true, cancelable: true }));
  }

  /** Two fingers: the first two down, in order. */
  private pair(): [Pt, Pt] {
    const [a, b] = this.touches.values();
    return [{ ...a }, { ...b }];
  }

  private begin2(): void {
    const [a, b] = this.pair();
    const m = midpoint(a, b);
    const rig = this.host.rig;
    const hit = this.host.surfacePoint(m.x, m.y);
    this.touch2 = { mode: "pending", start: [a, b], last: [a, b], z: hit ? hit.z : rig.view.target[2] - rig.origin[2] };
  }

  private step2(): void {
    const g = this.touch2;
    if (!g) return;
    const [a, b] = this.pair();
    const v = this.host.rig.view;
    if (g.mode === "pending") {
      const mode = classifyTwoFinger(g.start[0], g.start[1], a, b);
      if (mode === "pending") return;
      // A tilt drag in map view would do nothing: treat it as a pinch there.
      g.mode = mode === "tilt" && v.projection !== "3d" ? "pinch" : mode;
      // The gesture's first step covers the motion since the fingers went down.
      g.last = g.start;
    }
    const s = pinchStep(g.last[0], g.last[1], a, b);
    g.last = [a, b];
    if (g.mode === "tilt") {
      // As the mouse: dragging up tilts towards the horizon. The midpoint's
      // move, since each event moves one finger only.
      v.tilt -= (s.to.y - s.from.y) * 0.3;
      this.host.rig.apply();
      this.host.changed();
      return;
    }
    this.keepUnder(s.from, s.to, g.z, () => {
      const rig = this.host.rig;
      rig.mpp = Math.min(1e6, Math.max(1e-5, rig.mpp / s.scale));
      // The map turns with the fingers: a clockwise twist turns the view's heading anticlockwise.
      v.heading -= s.twist;
    });
  }

  // ---------------------------------------------------------------- shared moves

  private beginPan(x: number, y: number): void {
    const rig = this.host.rig;
    const anchor = this.host.surfacePoint(x, y);
    const z = anchor ? anchor.z : rig.view.target[2] - rig.origin[2];
    this.drag = { mode: "pan", x, y, anchor: anchor ?? this.planePoint(x, y, z), z };
  }

  /** Move the view so that the drag's anchor lies under (x, y). */
  private panTo(x: number, y: number): void {
    const d = this.drag;
    if (!d || d.mode !== "pan") return;
    const v = this.host.rig.view;
    const p = this.planePoint(x, y, d.z);
    if (p && d.anchor) {
      v.target[0] -= p.x - d.anchor.x;
      v.target[1] -= p.y - d.anchor.y;
    }
    this.host.rig.apply();
    this.host.changed();
  }

  /**
   * Change the camera with `change`, then shift the target so that the
   * ground point (on the plane z) that was under pixel `from` is under
   * pixel `to`: the zoom, twist and pan of two fingers in one step.
   */
  private keepUnder(from: Pt, to: Pt, z: number, change: () => void): void {
    const rig = this.host.rig;
    const v = rig.view;
    const before = this.planePoint(from.x, from.y, z);
    change();
    rig.apply();
    if (before) {
      const after = this.planePoint(to.x, to.y, z);
      if (after) {
        v.target[0] += before.x - after.x;
        v.target[1] += before.y - after.y;
        rig.apply();
      }
    }
    this.host.changed();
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
