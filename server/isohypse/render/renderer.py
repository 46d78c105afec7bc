"""Drawing a tileset with the shared terrain program into an offscreen framebuffer.

One :class:`TerrainRenderer` owns one GL context (see :mod:`.pool`). Per
frame: camera matrices from the view (:mod:`.camera`), tiles from the
viewer's level-of-detail rule (:mod:`.select`), uniforms from core's
``isohypse.shading.uniforms`` through ``shaders/terrain.uniforms.json``, the
program from ``shaders/`` through core's include resolver. GL state follows
what three.js sets for the viewer's ``RawShaderMaterial``: depth test and
write on, both faces drawn, no blending while the surface is opaque, normal
(non-premultiplied) blending while it is not, a transparent black clear.
The framebuffer then holds premultiplied colour, which is composited over
the viewer page's background exactly as the browser composites its canvas.
"""

from __future__ import annotations

import io
import json
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import moderngl
import numpy as np
import numpy.typing as npt

from ..errors import InvalidParameter
from ..shading import includes, levels, tiers, uniforms
from ..shading import params as shading_params
from .camera import Camera, CameraView, build_camera
from .context import DESKTOP_VERSION, create_context, supports_es3_shaders
from .marks import Heights, Mark, MarkPainter
from .select import select_for_view
from .tileset import TileMesh, TileNode, Tileset, TileStore

#: Background of the viewer's map (``#view`` in web/src/view.css); the canvas is transparent over it.
VIEWER_BACKGROUND = (0xF4, 0xF2, 0xEE)
MAX_SIDE = 4096

UNIFORM_MAP = json.loads((includes.SHADERS_DIR / "terrain.uniforms.json").read_text("utf-8"))


@dataclass
class Scene:
    """Everything one picture depends on.

    Attributes
    ----------
    tileset : Tileset
    view : dict
        Core's ``View`` (projection, target, distance, heading, tilt).
    params : dict
        Core's ``Params``.
    width, height : int
        Pixels.
    background : (3,) ints or None
        Opaque background to composite over; None keeps alpha (RGBA PNG).
    marks : tuple of Mark
        Drawn over the surface (:mod:`.marks`), in this order.
    heights : callable, optional
        Surface elevation at (n, 2) dataset points, for marks' edges in 3D.
    """

    tileset: Tileset
    view: dict[str, Any]
    params: dict[str, Any]
    width: int
    height: int
    background: tuple[int, int, int] | None = VIEWER_BACKGROUND
    marks: tuple[Mark, ...] = ()
    heights: Heights | None = None


@dataclass
class _Pass:
    """What one GL pass leaves: the picture, and what drawing marks over it needs."""

    image: npt.NDArray[np.uint8]
    camera: Camera
    group: npt.NDArray[np.float64]
    depth: npt.NDArray[np.float32] | None
    slack: float


@dataclass
class RenderStats:
    """What the last picture drew: tiles, triangles, their levels, and the base interval in force."""

    tiles: int = 0
    triangles: int = 0
    levels: list[int] = field(default_factory=list)
    base_interval: float = 0.0


def group_matrix(origin: tuple[float, float, float], exaggeration: float) -> npt.NDArray[np.float64]:
    """Tileset frame -> world: the viewer's tiles group (position -origin, z scaled by E)."""
    g = np.diag([1.0, 1.0, exaggeration, 1.0])
    g[:3, 3] = (-origin[0], -origin[1], -origin[2] * exaggeration)
    return g


def camera_for(scene: Scene) -> tuple[Camera, npt.NDArray[np.float64]]:
    meta = scene.tileset.meta
    o = [float(v) for v in (meta.get("origin") or [])] + [0.0, 0.0, 0.0]
    origin = (o[0], o[1], o[2])
    lo, hi = scene.tileset.bounds()
    extent = max(float(hi[0] - lo[0]), float(hi[1] - lo[1]), 1e-6)
    ex = float(scene.params["exaggeration"])
    v = scene.view
    cam = build_camera(
        CameraView(
            target=(float(v["target"][0]), float(v["target"][1]), float(v["target"][2])),
            distance=float(v["distance"]), heading=float(v.get("heading", 0.0)),
            tilt=float(v.get("tilt", 0.0)), projection=str(v.get("projection", "map")),
        ),
        scene.width, scene.height, origin, extent, (float(lo[2]), float(hi[2])), ex,
    )
    return cam, group_matrix(origin, ex)


def _col(m: npt.NDArray[np.float64]) -> list[float]:
    """Column-major flat list (three's ``elements``)."""
    return [float(x) for x in np.asarray(m, dtype=np.float64).T.reshape(-1)]


class _GpuTile:
    """Buffers of one tile in one context."""

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program, mesh: TileMesh) -> None:
        p32 = np.ascontiguousarray(mesh.position, dtype=np.float32)
        self.ctx = ctx
        self.vbo_pos = ctx.buffer(p32.tobytes())
        self.vbo_nrm = ctx.buffer(np.ascontiguousarray(mesh.normal, dtype=np.float32).tobytes())
        self.vbo_slope = ctx.buffer(np.ascontiguousarray(mesh.slope, dtype=np.float32).tobytes())
        self.ibo = ctx.buffer(np.ascontiguousarray(mesh.indices, dtype=np.uint32).tobytes())
        self.program = program
        self.fields: list[moderngl.Buffer] = []
        for values, _normalized in mesh.fields:
            self.fields.append(ctx.buffer(np.ascontiguousarray(values, dtype=np.float32).tobytes()))
        self.vaos: dict[int, moderngl.VertexArray] = {}
        self.count = int(mesh.indices.size)
        self.nbytes = self.vbo_pos.size + self.vbo_nrm.size + self.vbo_slope.size + self.ibo.size + sum(b.size for b in self.fields)

    def vao(self, field_index: int) -> moderngl.VertexArray:
        key = field_index if 0 <= field_index < len(self.fields) else -1
        vao = self.vaos.get(key)
        if vao is None:
            content: list[Any] = [(self.vbo_pos, "3f", "a_position"), (self.vbo_nrm, "3f", "a_normal")]
            if "a_slope" in self.program:
                content.append((self.vbo_slope, "1f", "a_slope"))
            if key >= 0 and "a_field" in self.program:
                content.append((self.fields[key], "1f", "a_field"))
            vao = self.ctx.vertex_array(self.program, content, self.ibo, index_element_size=4)
            self.vaos[key] = vao
        return vao

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        for b in [self.vbo_pos, self.vbo_nrm, self.vbo_slope, self.ibo, *self.fields]:
            b.release()


class TerrainRenderer:
    """Renders scenes in one GL context; use from the thread that created it.

    Parameters
    ----------
    store : TileStore
        Decoded tiles, shared between renderers.
    ctx : moderngl.Context, optional
        Created (EGL) when not given.
    gpu_bytes : int
        Budget for tile buffers kept on the GPU of this context.
    """

    def __init__(self, store: TileStore, ctx: moderngl.Context | None = None,
                 shaders_dir: Path = includes.SHADERS_DIR, gpu_bytes: int = 768 << 20) -> None:
        self.ctx = ctx or create_context()
        self.store = store
        self.gpu_bytes = gpu_bytes
        self.thread = threading.get_ident()
        es = supports_es3_shaders(self.ctx)
        vs, fs = includes.load_program(shaders_dir, None if es else DESKTOP_VERSION)
        self.program = self.ctx.program(vertex_shader=vs, fragment_shader=fs)
        self._specs: dict[str, dict[str, Any]] = UNIFORM_MAP["uniforms"]
        self._gpu: OrderedDict[str, _GpuTile] = OrderedDict()
        self._gpu_used = 0
        self._fbos: OrderedDict[tuple[int, int], tuple[moderngl.Framebuffer, list[Any]]] = OrderedDict()
        self._painter: MarkPainter | None = None
        self._cells: OrderedDict[str, levels.HeightCells] = OrderedDict()
        self.last = RenderStats()

    def warm_up(self) -> None:
        """Draw one triangle with the real program and state, so that the driver's
        lazy work (llvmpipe compiles shader variants at their first draw) is done
        before the first request rather than during it."""
        meta = {"bounds": [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], "elevation": {"min": 0.0, "max": 1.0}}
        p = shading_params.default_params(meta)
        v = shading_params.default_view(meta)
        fbo = self._fbo(16, 16)
        fbo.use()
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE)
        self.ctx.disable(moderngl.BLEND)
        self.ctx.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
        cam = build_camera(CameraView(tuple(v["target"]), v["distance"]), 16, 16, (0.0, 0.0, 0.0), 1.0, (0.0, 1.0), 1.0)
        for name, val in uniforms.frame_uniforms(p, meta, _col(cam.projection), _col(cam.view), (16, 16)).items():
            self._set(name, val)
        rec = {"hScale": 1.0, "hOffset": 0.0, "geometricError": 0.0, "fields": []}
        for name, val in uniforms.tile_uniforms(p, meta, rec, _col(cam.view)).items():
            self._set(name, val)
        pos = self.ctx.buffer(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1]], dtype=np.float32).tobytes())
        nrm = self.ctx.buffer(np.array([[0, 0, 1]] * 3, dtype=np.float32).tobytes())
        vao = self.ctx.vertex_array(self.program, [(pos, "3f", "a_position"), (nrm, "3f", "a_normal")])
        vao.render(moderngl.TRIANGLES)
        fbo.read(components=3, alignment=1)
        vao.release()
        pos.release()
        nrm.release()

    # ------------------------------------------------------------ resources

    def _tile(self, mesh: TileMesh) -> _GpuTile:
        g = self._gpu.get(mesh.key)
        if g is not None:
            self._gpu.move_to_end(mesh.key)
            return g
        g = _GpuTile(self.ctx, self.program, mesh)
        self._gpu[mesh.key] = g
        self._gpu_used += g.nbytes
        while self._gpu_used > self.gpu_bytes and len(self._gpu) > 1:
            _, old = self._gpu.popitem(last=False)
            self._gpu_used -= old.nbytes
            old.release()
        return g

    def _fbo(self, w: int, h: int) -> moderngl.Framebuffer:
        hit = self._fbos.get((w, h))
        if hit is not None:
            self._fbos.move_to_end((w, h))
            return hit[0]
        color = self.ctx.renderbuffer((w, h), components=4)
        depth = self.ctx.depth_renderbuffer((w, h))
        fbo = self.ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
        self._fbos[(w, h)] = (fbo, [color, depth])
        while len(self._fbos) > 3:
            _, (old, parts) = self._fbos.popitem(last=False)
            old.release()
            for p in parts:
                p.release()
        return fbo

    def close(self) -> None:
        for g in self._gpu.values():
            g.release()
        self._gpu.clear()
        for fbo, parts in self._fbos.values():
            fbo.release()
            for p in parts:
                p.release()
        self._fbos.clear()
        self.program.release()
        self.ctx.release()

    # ------------------------------------------------------------ uniforms

    def _set(self, name: str, value: Any) -> None:
        if name not in self.program:
            return  # optimised away by this compiler
        spec = self._specs.get(name)
        if spec is None:
            raise RuntimeError(f"uniform {name} is not in terrain.uniforms.json")
        u = self.program[name]
        typ = spec["type"]
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
        if typ == "int":
            u.value = int(arr[0])  # type: ignore[union-attr]
            return
        dims = {"float": 1, "vec2": 2, "vec3": 3, "vec4": 4, "mat3": 9, "mat4": 16}[typ]
        n = int(spec.get("count", 1))
        if arr.size != dims * n:
            raise RuntimeError(f"uniform {name}: {arr.size} values for {n} x {typ}")
        u.write(arr.astype(np.float32).tobytes())  # type: ignore[union-attr]

    # ------------------------------------------------------------ drawing

    def render_rgba(self, scene: Scene) -> npt.NDArray[np.uint8]:
        """The framebuffer after drawing: (h, w, 4) uint8, premultiplied, top row first (no marks)."""
        return self._draw(scene, None).image

    def _draw(self, scene: Scene, background: tuple[int, int, int] | None, read_depth: bool = False) -> _Pass:
        """Draw; with ``background`` the clear colour is it and RGB is read back.

        ``read_depth`` also reads the depth buffer back (window depth, top row first).

        Clearing to an opaque background gives, with the same blend function,
        exactly ``premultiplied + (1 - a) * background``: what compositing the
        transparent canvas over the page yields, without a pass over the pixels.
        """
        if threading.get_ident() != self.thread:
            raise RuntimeError("a TerrainRenderer is bound to the thread that created it")
        w, h = int(scene.width), int(scene.height)
        if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
            raise InvalidParameter(f"image size {w}x{h} is outside 1..{MAX_SIDE} per side")
        meta = scene.tileset.meta
        params = scene.params
        cam, group = camera_for(scene)
        nodes, _, visible_base = select_for_view(
            scene.tileset.root, cam, group, params, meta, lambda drawn: self._heights_in_view(scene.tileset, drawn, cam, group)
        )
        meshes = self.store.get_many(scene.tileset, nodes)

        fbo = self._fbo(w, h)
        fbo.use()
        ctx = self.ctx
        ctx.viewport = (0, 0, w, h)
        if background is None:
            ctx.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        else:
            red, green, blue = (c / 255.0 for c in background)
            ctx.clear(red, green, blue, 1.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)  # DoubleSide
        ctx.depth_func = "<="  # three's LessEqualDepth
        transparent = float(params["opacity"]) < 1.0
        if transparent:
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = (  # type: ignore[assignment]
                moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA,
            )
        else:
            ctx.disable(moderngl.BLEND)

        view_slope = self._slope_in_view(meshes, cam, group)
        values = uniforms.frame_uniforms(params, meta, _col(cam.projection), _col(cam.view), (w, h), visible_base,
                                         view_slope)
        for name, v in values.items():
            self._set(name, v)
        field_index = uniforms.field_index(params, meta)

        items = []
        for node, mesh in zip(nodes, meshes, strict=True):
            model_view = cam.view @ group @ mesh.model
            depth = float(model_view[2, 3])  # view z of the mesh origin, as three sorts by
            items.append((depth, node, mesh, model_view))
        # three: opaque front to back, transparent back to front (view-space z is negative ahead)
        items.sort(key=lambda t: t[0], reverse=not transparent)
        stats = RenderStats(base_interval=tiers.resolve_base_interval(params, meta, visible_base))
        for _, node, mesh, model_view in items:
            record = {
                "hScale": float(mesh.extras.get("hScale", 0.0)),
                "hOffset": float(mesh.extras.get("hOffset", 0.0)),
                "geometricError": mesh.geometric_error,
                "fields": mesh.extras.get("fields", []),
            }
            for name, v in uniforms.tile_uniforms(params, meta, record, _col(model_view)).items():
                self._set(name, v)
            g = self._tile(mesh)
            g.vao(field_index).render(moderngl.TRIANGLES)
            stats.tiles += 1
            stats.triangles += g.count // 3
            stats.levels.append(node.depth)
        k = 4 if background is None else 3
        data = fbo.read(components=k, alignment=1)
        self.last = stats
        img = np.frombuffer(data, dtype=np.uint8).reshape(h, w, k)
        zbuf = None
        if read_depth:
            raw = fbo.read(components=1, attachment=-1, alignment=1, dtype="f4")
            zbuf = np.ascontiguousarray(np.frombuffer(raw, dtype=np.float32).reshape(h, w)[::-1])
        # how far below the full-resolution surface the drawn tiles may lie (world metres)
        slack = max((m.geometric_error for m in meshes), default=0.0) * float(params["exaggeration"])
        return _Pass(np.ascontiguousarray(img[::-1]), cam, group, zbuf, slack)

    def _height_cells(self, mesh: TileMesh) -> levels.HeightCells:
        cells = self._cells.get(mesh.key)
        if cells is None:
            cells = levels.height_cells(mesh.position, mesh.indices)
            self._cells[mesh.key] = cells
            while len(self._cells) > 4096:
                self._cells.popitem(last=False)
        return cells

    def _slope_in_view(self, meshes: list[TileMesh], cam: Camera, group: npt.NDArray[np.float64]) -> float:
        """The view's slope (``levels.view_slope``) over the drawn tiles' height cells in view (as the viewer)."""
        clip = cam.projection @ cam.view @ group
        slopes, weights = [], []
        for mesh in meshes:
            # the model maps stored x and z to the tileset's horizontal metres (y up -> z up)
            s, wt = levels.visible_cell_slopes(
                self._height_cells(mesh), clip @ mesh.model, float(mesh.extras.get("hScale", 0.0)),
                float(np.linalg.norm(mesh.model[:3, 0])), float(np.linalg.norm(mesh.model[:3, 2])),
            )
            slopes.append(s)
            weights.append(wt)
        if not slopes:
            return levels.view_slope([], [])
        return levels.view_slope(np.concatenate(slopes), np.concatenate(weights))

    def _heights_in_view(
        self, tileset: Tileset, nodes: list[TileNode], cam: Camera, group: npt.NDArray[np.float64]
    ) -> tuple[float, float] | None:
        """Heights in view of the drawn tiles: their height grids' cells inside the frustum (as the viewer)."""
        lo, hi = math.inf, -math.inf
        clip = cam.projection @ cam.view @ group
        for mesh in self.store.get_many(tileset, nodes):
            cells = self._height_cells(mesh)
            rng = levels.visible_cell_range(
                cells, clip @ mesh.model, float(mesh.extras.get("hScale", 0.0)), float(mesh.extras.get("hOffset", 0.0))
            )
            if rng is not None:
                lo, hi = min(lo, rng[0]), max(hi, rng[1])
        return (lo, hi) if lo <= hi else None

    def render(self, scene: Scene) -> npt.NDArray[np.uint8]:
        """The picture with its marks: (h, w, 3) over ``scene.background``, or (h, w, 4) straight alpha."""
        perspective = str(scene.view.get("projection", "map")) != "map"
        done = self._draw(scene, scene.background, read_depth=bool(scene.marks) and perspective)
        img = done.image if scene.background is not None else composite(done.image, None)
        if not scene.marks:
            return img
        if self._painter is None:
            self._painter = MarkPainter()
        return self._painter.draw(img, scene.marks, done.camera, done.group, done.depth, scene.heights, done.slack)


def composite(premultiplied: npt.NDArray[np.uint8], background: tuple[int, int, int] | None) -> npt.NDArray[np.uint8]:
    """Canvas over page: ``rgb + (1 - a) * bg`` (premultiplied source), or straight RGBA."""
    src = premultiplied.astype(np.float32)
    a = src[..., 3:4] / 255.0
    if background is None:
        with np.errstate(divide="ignore", invalid="ignore"):
            rgb = np.where(a > 0, src[..., :3] / np.maximum(a, 1e-6), 0.0)
        straight = np.concatenate([rgb, src[..., 3:4]], axis=2)
        out: npt.NDArray[np.uint8] = np.clip(np.rint(straight), 0, 255).astype(np.uint8)
        return out
    bg = np.asarray(background, dtype=np.float32)
    rgb = src[..., :3] + (1.0 - a) * bg
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


def encode_png(img: npt.NDArray[np.uint8], compress_level: int = 1) -> bytes:
    """PNG bytes of an (h, w, 3) or (h, w, 4) uint8 image (Pillow).

    zlib level 1: on terrain pictures it is 3-6 times faster than level 6 for
    files under 1 % larger.
    """
    from PIL import Image

    mode = "RGBA" if img.shape[2] == 4 else "RGB"
    buf = io.BytesIO()
    Image.fromarray(img, mode).save(buf, format="PNG", compress_level=compress_level)
    return buf.getvalue()


def scene_defaults(tileset: Tileset) -> tuple[dict[str, Any], dict[str, Any]]:
    """The default view and parameters of a dataset (core's defaults)."""
    meta = tileset.meta
    if "bounds" not in meta:
        meta["bounds"] = tileset.bounds().tolist()
    return shading_params.default_view(meta), shading_params.default_params(meta)


def check_size(width: Any, height: Any) -> tuple[int, int]:
    """Validated picture size (1..4096 per side) or :class:`InvalidParameter`."""
    try:
        w, h = int(width), int(height)
    except (TypeError, ValueError):
        raise InvalidParameter(f"image size must be integers, got {width!r}x{height!r}") from None
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE) or not math.isfinite(w * h):
        raise InvalidParameter(f"image size {w}x{h} is outside 1..{MAX_SIDE} per side")
    return w, h
