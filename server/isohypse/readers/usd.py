"""USD stages (``.usd``, ``.usda``, ``.usdc``, ``.usdz``) through usd-core.

Every ``UsdGeom.Mesh`` is taken with its local-to-world transform; the
stage's ``metersPerUnit`` scales to metres and a Y ``upAxis`` is turned to Z.
Before the stage is composed, every sublayer, reference and payload is
checked: anything outside the input file (or outside the ``.usdz`` package)
is refused, so composing can never read another file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..surface import Surface
from ._base import default_name, finish
from .polygons import fan

MAX_LAYERS = 64


def _tf_message(exc: Exception, path: Path) -> str:
    """The human part of a Tf error, on one line, without internal names or paths."""
    try:
        text = " ".join(str(exc).split())
    except Exception:  # Tf errors with undecodable bytes fail in __str__
        return "corrupt or not valid USD"
    m = re.search(r" : '(.*)'$", text)
    if m:
        text = m.group(1)
    text = re.sub(r"pxrInternal_[A-Za-z0-9_]*::", "", text)
    text = text.replace(str(path.resolve()), path.name).replace(str(path), path.name)
    return text[:160] or type(exc).__name__


def _check_dependencies(layer: Any, package: str | None) -> None:
    """Refuse composition arcs to files other than the input (or its package)."""
    from pxr import Sdf

    seen: set[str] = set()
    todo = [layer]
    while todo:
        lyr = todo.pop()
        if lyr.identifier in seen:
            continue
        seen.add(lyr.identifier)
        if len(seen) > MAX_LAYERS:
            raise InputError(f"USD package has more than {MAX_LAYERS} layers")
        for dep in lyr.GetCompositionAssetDependencies():
            resolved = Sdf.ComputeAssetPathRelativeToLayer(lyr, dep) if dep else ""
            inside = package is not None and resolved.startswith(package + "[")
            if not inside:
                raise InputError(
                    f"USD refers to another file {dep[:60]!r} (sublayer, reference or payload); "
                    "only self-contained files are read"
                )
            sub = Sdf.Layer.FindOrOpen(resolved)
            if sub is None:
                raise InputError(f"USD package member {dep[:60]!r} cannot be opened")
            todo.append(sub)
        _refuse_clips(lyr)


def _refuse_clips(layer: Any) -> None:
    """Value clips name other files that are opened lazily, outside the composition arcs."""
    from pxr import Sdf

    found: list[str] = []

    def visit(path: Any) -> None:
        if found or not path.IsPrimPath():
            return
        spec = layer.GetPrimAtPath(path)
        if spec is None:
            return
        keys = set(spec.ListInfoKeys())
        if keys & {
            "clips",
            "clipSets",
            "clipAssetPaths",
            "clipTemplateAssetPath",
            "clipManifestAssetPath",
        }:
            found.append(str(path))

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    if found:
        raise InputError(
            f"USD prim {found[0][:60]} uses value clips from other files; they are not read"
        )


def _mesh_arrays(
    prim: Any, time: Any
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]] | None:
    from pxr import Usd, UsdGeom

    mesh = UsdGeom.Mesh(prim)

    def get(attr: Any) -> Any:
        value = attr.Get(time)
        if value is None and attr.GetNumTimeSamples():
            value = attr.Get(Usd.TimeCode.EarliestTime())
        return value

    pts = get(mesh.GetPointsAttr())
    counts = get(mesh.GetFaceVertexCountsAttr())
    indices = get(mesh.GetFaceVertexIndicesAttr())
    if pts is None or counts is None or indices is None or len(pts) == 0 or len(counts) == 0:
        return None
    p = np.array(pts, dtype=np.float64).reshape(-1, 3)
    c = np.array(counts, dtype=np.int64)
    i = np.array(indices, dtype=np.int64)
    path = str(prim.GetPath())
    if int(c.sum()) != i.size or (c < 0).any():
        raise InputError(
            f"USD mesh {path}: faceVertexCounts sum to {int(c.sum())}, {i.size} indices given"
        )
    if i.size and (i.min() < 0 or i.max() >= p.shape[0]):
        raise InputError(f"USD mesh {path}: face indices out of range for {p.shape[0]} points")
    offsets = np.concatenate([[0], np.cumsum(c)[:-1]])
    tris = []
    for k in np.unique(c):
        if k < 3:
            continue
        base = offsets[c == k]
        tris.append(fan(i[base[:, None] + np.arange(k)]))
    if not tris:
        return None
    faces = np.concatenate(tris)
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        faces = faces[:, ::-1]
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time), dtype=np.float64)
    world = p @ m[:3, :3] + m[3, :3]  # USD matrices act on row vectors
    fields: dict[str, np.ndarray] = {}
    for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvars():
        if pv.GetInterpolation() not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
            continue
        if pv.GetTypeName().scalarType.type.typeName not in ("float", "double", "int", "half"):
            continue
        if pv.GetTypeName().isArray is False:
            continue
        values = pv.ComputeFlattened(time)
        if values is None:
            continue
        arr = np.array(values, dtype=np.float64)
        if arr.shape == (p.shape[0],):
            fields[str(pv.GetPrimvarName())] = arr
    return world, faces, fields


def read_usd(path: Path, *, elevation_up: bool = False, name: str | None = None) -> Surface:
    """Read every mesh of a USD stage as one surface.

    Returns
    -------
    Surface
        Vertices (n, 3) in metres, z up; scalar vertex primvars present on
        every mesh as fields.
    """
    from pxr import Sdf, Tf, Usd, UsdGeom

    package = str(path.resolve()) if path.suffix.lower() == ".usdz" else None
    try:
        cached = Sdf.Layer.Find(str(path.resolve()))
        if cached is not None:
            # The layer registry caches by path; a file replaced on disk must be read anew.
            cached.Reload(True)
        layer = Sdf.Layer.FindOrOpen(str(path.resolve()))
        if layer is None:
            raise InputError("USD file cannot be opened (corrupt or truncated)")
        _check_dependencies(layer, package)
        stage = Usd.Stage.Open(layer, Usd.Stage.LoadAll)
        time = Usd.TimeCode.Default()
        mpu_authored = UsdGeom.StageHasAuthoredMetersPerUnit(stage)
        mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
        up = str(UsdGeom.GetStageUpAxis(stage))
        parts = []
        for prim in stage.Traverse():
            if not prim.IsA(UsdGeom.Mesh):
                continue
            if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
                continue
            arrays = _mesh_arrays(prim, time)
            if arrays is not None:
                parts.append((str(prim.GetPath()), *arrays))
    except InputError:
        raise
    except Tf.ErrorException as exc:
        raise InputError(f"cannot read USD: {_tf_message(exc, path)}") from None
    except (RuntimeError, ValueError, TypeError, UnicodeError) as exc:
        raise InputError(f"cannot read USD: {_tf_message(exc, path)}") from None
    if not parts:
        raise InputError("USD stage holds no UsdGeom.Mesh with faces (zero faces)")
    offset = 0
    verts, faces = [], []
    common = set.intersection(*(set(f) for *_, f in parts))
    fields: dict[str, list[np.ndarray]] = {k: [] for k in sorted(common)}
    for _, v, f, fl in parts:
        verts.append(v)
        faces.append(f + offset)
        offset += v.shape[0]
        for k in fields:
            fields[k].append(fl[k])
    vertices = np.concatenate(verts) * mpu
    if up.upper() == "Y":
        vertices = np.column_stack([vertices[:, 0], -vertices[:, 2], vertices[:, 1]])
    meta: dict[str, Any] = {
        "meshes": [p[0] for p in parts][:50],
        "metersPerUnit": mpu,
        "metersPerUnit_authored": bool(mpu_authored),
        "upAxis": up,
    }
    return finish(
        vertices,
        np.concatenate(faces),
        name=name or default_name(path),
        fmt="usdz" if package else "usd",
        fields={k: np.concatenate(v) for k, v in fields.items()},
        meta=meta,
    )
