// Entry of the viewer page (/view/<id> or ?tileset=URL): wires the three.js
// viewer, the panel, the legend, the map furniture, the URL hash and the
// automation API window.isohypse (docs/viewer.md).
import "./view.css";
import { defaultParams, defaultView, type DeepPartial, type Params, type View } from "./core/params";
import { encodeViewState, tryDecodeViewState } from "./core/viewState";
import { resolveTiers } from "./core/tiers";
import { LUT_PRESETS } from "./core/lut";
import { Viewer, type TilesetMeta } from "./three/viewer";
import type { PickResult } from "./three/pick";
import { Panel } from "./ui/panel";
import { Legend } from "./ui/legend";
import { NorthArrow, Pins, Progress, ScaleBar, describePick, showError } from "./ui/overlay";
import { Drawer } from "./ui/drawer";
import { LONG_PRESS_EVENT, type LongPressDetail } from "./three/controls";
import { MarksLayer } from "./ui/marksLayer";
import { KeyRing, adoptFragmentKey, parseFragment } from "./collab/keys";
import type { SavedView } from "./collab/api";
import { CollabSession } from "./collab/session";
import { annotationsApi, type AnnotationsApi } from "./collab/automation";
import { flyToView } from "./collab/fly";
import { CollabPanel } from "./ui/collab";
import { inert } from "./core/inert";
import { MeasureTool, type ReadoffApi } from "./ui/measure";

export interface IsohypseApi {
  /** Resolves once the tiles for the current view are in (see docs/viewer.md). */
  readonly ready: Promise<void>;
  getParams(): Params;
  setParams(partial: DeepPartial<Params>): void;
  getView(): View;
  setView(view: Partial<View>): void;
  pick(x: number, y: number): PickResult | null;
  measureFrames(n: number): { msPerFrame: number; triangles: number; frames: number[] };
  project(x: number, y: number, z: number): [number, number] | null;
  /** The view state string of the current picture (the URL hash without '#'). */
  getState(): string;
  readonly meta: TilesetMeta | null;
  /** The marks drawn over the map and the annotate mode (docs/viewer.md "Marks"). */
  marksLayer?: MarksLayer;
  /** Marks, replies, saved views and the live stream (null without a dataset id: ?tileset= pages). */
  readonly annotations: AnnotationsApi | null;
  /** Profiles and measurement on the drawn tiles (docs/viewer.md "Read-off"), once the tileset is in. */
  readoff?: ReadoffApi;
}

declare global {
  interface Window {
    isohypse: IsohypseApi;
  }
}

/** Property of the polyline mark that keeps a profile with a saved view. */
const PROFILE_MARK = "isohypse:profile";

const $ = <T extends HTMLElement>(sel: string) => document.querySelector(sel) as T;

/** The dataset of a /view/<id> page (null for ?tileset=<url>). */
function datasetId(): string | null {
  if (new URLSearchParams(location.search).get("tileset")) return null;
  const m = /\/view\/([^/]+)\/?$/.exec(location.pathname);
  return m ? decodeURIComponent(m[1]) : null;
}

function tilesetUrl(id: string | null): string | null {
  const q = new URLSearchParams(location.search).get("tileset");
  if (q) return q;
  return id ? `/tiles/${encodeURIComponent(id)}/tileset.json` : null;
}

// Marks over the map (viewer-marks-draw): the layer draws what it is given and
// runs the annotate mode; the collaboration wiring feeds it marks, reacts to
// onSelect/onDrawn and decides setEditable.
function wireMarks(viewer: Viewer, api: IsohypseApi): MarksLayer {
  const layer = new MarksLayer(viewer, $("#view"));
  api.marksLayer = layer;
  return layer;
}

function main(): void {
  if (new URLSearchParams(location.search).get("embed") === "1") document.body.classList.add("embed");
  const id = datasetId();
  const ring = new KeyRing();
  // before anything reads the hash: the key leaves the address bar at once
  const fragment = id ? adoptFragmentKey(id, ring) : parseFragment(location.hash);
  const canvas = $<HTMLCanvasElement>("#map");
  const errorEl = $("#error");
  const progress = new Progress($("#progress"));
  const scaleBar = new ScaleBar($("#scalebar"));
  const north = new NorthArrow($("#north"));
  const readout = $("#readout");
  let panel: Panel | null = null;
  let legend: Legend | null = null;
  let pins: Pins | null = null;
  let uiQueued = false;
  let hashWritten = "";
  let hashTimer = 0;
  let marks: MarksLayer | null = null;
  let measure: MeasureTool | null = null;

  const viewer = new Viewer(canvas, {
    change: () => scheduleUi(),
    progress: (f, idle) => progress.update(f, idle),
    error: (message) => {
      progress.update(1, true);
      showError(errorEl, message);
      console.warn(message);
    },
    frame: () => {
      pins?.update();
      scaleBar.update(viewer.rig.mpp, viewer.meta?.units ?? "m");
      north.update(viewer.rig.view.heading);
      marks?.frame();
      measure?.frame();
    },
  });

  const state = () => (viewer.meta ? encodeViewState(viewer.getView(), viewer.getParams()) : "");

  function scheduleUi(): void {
    if (!uiQueued) {
      uiQueued = true;
      requestAnimationFrame(() => {
        uiQueued = false;
        if (!viewer.meta) return;
        panel?.update(viewer.params, viewer.rig.view.projection);
        const base = viewer.baseInterval();
        if (base) legend?.update(viewer.params, base);
      });
    }
    window.clearTimeout(hashTimer);
    hashTimer = window.setTimeout(() => {
      if (!viewer.meta) return;
      hashWritten = "#" + state();
      if (location.hash !== hashWritten) history.replaceState(null, "", hashWritten);
    }, 120);
  }

  function applyHash(hash: string, what = "view state in the URL"): void {
    if (!viewer.meta || !hash || hash === "#") return;
    const meta = viewer.meta;
    const r = tryDecodeViewState(hash, { view: defaultView(meta), params: defaultParams(meta) });
    if (!r.ok) {
      console.warn(`${what} ignored: ${r.reason}`);
      return;
    }
    viewer.replaceParams(r.state.params);
    viewer.setView(r.state.view);
  }

  // ---------------------------------------------------------------- collaboration
  let session: CollabSession | null = null;
  let collabPanel: CollabPanel | null = null;
  const openView = (v: SavedView) => {
    applyHash(v.state, `saved view "${v.name}"`);
    collabPanel?.list.clearFilters();
    session?.store.setFilter({ categories: null, authors: null, ids: v.marks ? new Set(v.marks) : null });
    collabPanel?.views.setCurrent(v.id);
    // a profile saved with the view is one of its marks (see extraViewMarks)
    const profile = v.marks?.map((m) => session?.store.marks.get(m)).find((m) => m?.properties?.[PROFILE_MARK] === true);
    if (profile) void viewer.ready().then(() => measure?.profile(profile.coordinates.map(([x, y]) => [x, y])));
  };
  const openSavedView = (viewId: string) => {
    session?.savedView(viewId).then(openView, (e: Error) => showError(errorEl, `Cannot open the saved view: ${e.message}`));
  };
  let resolveSession: (s: CollabSession) => void = () => undefined;
  let rejectSession: (e: Error) => void = () => undefined;
  const sessionReady = new Promise<CollabSession>((resolve, reject) => { resolveSession = resolve; rejectSession = reject; });
  sessionReady.catch(() => undefined); // a page without a dataset simply has none
  const flyTo = (coords: [number, number, number][]) => {
    const meta = viewer.meta;
    if (!meta || !coords.length) return;
    const [lo, hi] = meta.bounds;
    viewer.setView(flyToView(coords, Math.max(hi[0] - lo[0], hi[1] - lo[1]) / 20, viewer.rig.width / viewer.rig.height));
  };

  function startCollab(datasetId: string): void {
    const s = new CollabSession(datasetId, ring);
    s.open().then(() => {
      session = s;
      collabPanel = new CollabPanel(s, {
        flyTo: (m) => flyTo(m.coordinates),
        state: () => state(),
        openView,
        // on a phone the panel is a drawer over the map: out of the way to look, back to type
        showMap: () => drawer.setOpen(false, false),
        showPanel: () => drawer.setOpen(true, false),
        extraViewMarks: async () => {
          const path = measure?.profilePath();
          if (!path) return [];
          const m = await s.createMark({ kind: "polyline", coordinates: path, title: "Profile", properties: { [PROFILE_MARK]: true } });
          return [m.id];
        },
      }, marks, $("#view"));
      $("#side").insertBefore(collabPanel.el, $("#panel"));
      resolveSession(s);
      if (fragment.savedView) openSavedView(fragment.savedView);
    }, (e: Error) => {
      // the map still works (a static host without the service, an old server): say it in the console only
      console.warn(`marks not available: ${e.message}`);
      rejectSession(e);
    });
  }

  const api: IsohypseApi = {
    get ready() { return viewer.ready(); },
    getParams: () => viewer.getParams(),
    setParams: (partial) => viewer.setParams(partial),
    getView: () => viewer.getView(),
    setView: (view) => viewer.setView(view),
    pick: (x, y) => {
      const r = viewer.pick(x, y);
      return r ? { ...r } : null;
    },
    measureFrames: (n) => viewer.measureFrames(n),
    project: (x, y, z) => viewer.project(x, y, z),
    getState: () => state(),
    get meta() { return viewer.meta; },
    annotations: id ? annotationsApi(sessionReady, () => session, { state: () => state(), openView }) : null,
  };
  window.isohypse = api;
  marks = wireMarks(viewer, api);
  // for debugging in the console only; not part of the documented API
  (window as unknown as { isohypseViewer: Viewer }).isohypseViewer = viewer;

  // read-off under the cursor (once per frame), click pins it
  let pointer: [number, number] | null = null;
  let pickQueued = false;
  const showPick = () => {
    pickQueued = false;
    if (!pointer) { readout.textContent = ""; return; }
    const r = viewer.pick(pointer[0], pointer[1]);
    readout.textContent = r ? describePick(r, viewer.meta?.units ?? "m") : "";
  };
  canvas.addEventListener("pointermove", (e) => {
    const b = canvas.getBoundingClientRect();
    pointer = [e.clientX - b.left, e.clientY - b.top];
    if (!pickQueued) { pickQueued = true; requestAnimationFrame(showPick); }
  });
  canvas.addEventListener("pointerleave", () => { pointer = null; readout.textContent = ""; });
  canvas.addEventListener("pointerdown", () => { viewer.controls.moved = false; });
  canvas.addEventListener("click", (e) => {
    if (viewer.controls.moved || !pins) return;
    const b = canvas.getBoundingClientRect();
    const r = viewer.pick(e.clientX - b.left, e.clientY - b.top);
    if (r) pins.add(r, viewer.meta?.units ?? "m");
  });
  // A long press (touch) pins a read-off too, unless a tool on the canvas took it (preventDefault).
  document.addEventListener(LONG_PRESS_EVENT, (e) => {
    const { x, y } = (e as CustomEvent<LongPressDetail>).detail;
    const r = e.defaultPrevented || !pins ? null : viewer.pick(x, y);
    if (r) pins?.add(r, viewer.meta?.units ?? "m");
  });
  const drawer = new Drawer($("#side"), $<HTMLButtonElement>("#drawer-toggle"), $("#drawer-scrim"), () => scheduleUi());

  const url = tilesetUrl(id);
  if (!url) {
    showError(errorEl, "No dataset given: open /view/<id> or add ?tileset=<url of tileset.json>.");
    return;
  }
  // the tileset and tiles need the key only (no name: it would only split caches)
  const key = id ? ring.get(id) : null;
  const headers: Record<string, string> = key ? { Authorization: `Bearer ${key}` } : {};
  const statusMessage = (status: number): string | null => {
    if (status !== 404 || !id) return null;
    return headers.Authorization
      ? "This link no longer opens the dataset: it was revoked or has expired, or the dataset was deleted."
      : "This dataset is private (or does not exist): open it with its share link.";
  };
  viewer.load(url, { headers, statusMessage }).then((meta) => {
    $("#title").textContent = inert(meta.name ?? "Isohypse");
    document.title = `${inert(meta.name ?? "dataset")} · Isohypse`;
    pins = new Pins($("#pins"), (x, y, z) => viewer.project(x, y, z));
    measure = new MeasureTool(viewer, $("#view"), canvas, $("#side"));
    api.readoff = measure.api();
    legend = new Legend($("#legend"), meta);
    panel = new Panel($("#panel") as HTMLFormElement, {
      presets: Object.keys(LUT_PRESETS),
      fields: (meta.fields ?? []).map((f) => f.name),
      derived: () => resolveTiers(viewer.params, meta, viewer.visibleBaseInterval),
      derivedBase: () => viewer.baseInterval()?.value ?? NaN,
      units: meta.units ?? "m",
      onChange: (partial) => viewer.setParams(partial),
      onProjection: (p) => viewer.setView({ projection: p, tilt: p === "3d" && viewer.rig.view.tilt === 0 ? 45 : viewer.rig.view.tilt }),
      onFit: () => viewer.fit(),
      onCopyLink: () => {
        const link = location.origin + location.pathname + location.search + "#" + state();
        navigator.clipboard?.writeText(link).catch(() => window.prompt("Copy this link", link));
      },
    });
    applyHash(fragment.state);
    scheduleUi();
    if (id) startCollab(id);
    window.addEventListener("hashchange", () => {
      if (location.hash === hashWritten) return;
      // a pasted or clicked link: #key=... is taken in, #sv=... opens a saved view
      const f = id ? adoptFragmentKey(id, ring) : parseFragment(location.hash);
      if (f.savedView) openSavedView(f.savedView);
      else applyHash(f.state);
    });
  }, () => { /* shown by the error callback */ });
}

main();
