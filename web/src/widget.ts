// The viewer as a Jupyter widget (anywidget's module format): the same Viewer
// as /view/<id>, drawn into the notebook cell, its parameters and camera
// synchronised with the Python object's traits (isohypse.show, docs/python-api.md).
import { Viewer } from "./three/viewer";
import type { DeepPartial, Params, View } from "./core/params";
import { encodeViewState } from "./core/viewState";

/** The part of anywidget's model this widget uses. */
export interface WidgetModel {
  get(name: string): unknown;
  set(name: string, value: unknown): void;
  save_changes(): void;
  on(event: string, callback: (...args: unknown[]) => void): void;
  off(event?: string | null, callback?: ((...args: unknown[]) => void) | null): void;
  send(content: unknown): void;
}

interface PickRequest {
  kind: "pick";
  x: number;
  y: number;
}

const isEmpty = (o: unknown): boolean => !o || (typeof o === "object" && Object.keys(o).length === 0);

/** Mount the viewer in `el`; returns the clean-up anywidget calls when the cell's output goes. */
function render({ model, el }: { model: WidgetModel; el: HTMLElement }): () => void {
  const box = document.createElement("div");
  box.className = "isohypse-widget";
  box.style.position = "relative";
  box.style.width = "100%";
  box.style.height = `${Number(model.get("height")) || 480}px`;
  const canvas = document.createElement("canvas");
  canvas.tabIndex = 0;
  canvas.setAttribute("aria-label", "elevation map: drag to pan, wheel to zoom, right drag to rotate and tilt");
  Object.assign(canvas.style, { width: "100%", height: "100%", display: "block", touchAction: "none" });
  box.append(canvas);
  el.append(box);

  let loaded = false;
  // What was last sent to or taken from the model, so a change is never echoed back.
  let synced = { params: "", view: "" };
  let timer = 0;
  const report = (key: string, value: unknown) => {
    model.set(key, value);
    model.save_changes();
  };
  const push = () => {
    if (!loaded) return;
    const params = viewer.getParams();
    const view = viewer.getView();
    const next = { params: JSON.stringify(params), view: JSON.stringify(view) };
    if (next.params === synced.params && next.view === synced.view) return;
    synced = next;
    model.set("params", params);
    model.set("view", view);
    model.set("state", encodeViewState(view, params));
    model.save_changes();
  };
  const viewer = new Viewer(canvas, {
    change: () => {
      window.clearTimeout(timer);
      timer = window.setTimeout(push, 60);
    },
    error: (message) => report("error", message),
  });
  const fromModel = () => {
    if (!loaded) return;
    const params = model.get("params");
    const view = model.get("view");
    try {
      if (!isEmpty(params) && JSON.stringify(params) !== synced.params) viewer.setParams(params as DeepPartial<Params>);
      if (!isEmpty(view) && JSON.stringify(view) !== synced.view) viewer.setView(view as Partial<View>);
    } catch (e) {
      report("error", (e as Error).message);
    }
    push();
  };
  const onMessage = (msg: unknown) => {
    const m = msg as PickRequest;
    if (m?.kind !== "pick") return;
    const r = viewer.pick(Number(m.x), Number(m.y));
    const picked = { x: m.x, y: m.y, result: r ? { ...r } : null };
    report("picked", picked);
    model.send({ kind: "pick", ...picked });
  };
  model.on("change:params", fromModel);
  model.on("change:view", fromModel);
  model.on("msg:custom", onMessage);
  viewer.load(String(model.get("url"))).then((meta) => {
    loaded = true;
    report("meta", meta);
    fromModel();
  }, () => { /* reported by the error callback */ });

  return () => {
    window.clearTimeout(timer);
    model.off("change:params", fromModel);
    model.off("change:view", fromModel);
    model.off("msg:custom", onMessage);
    viewer.stop();
    box.remove();
  };
}

// Only the default export: anywidget deprecates a module that also exports render by name.
export default { render };
