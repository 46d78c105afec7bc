"""USD stages generated with pxr: transforms, units, up axis, external references."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isohypse.errors import InputError
from isohypse.readers import detect, read


def stage(path: Path, *, up: str = "Z", mpu: float | None = 1.0, ext: str = "usda"):
    from pxr import Gf, Sdf, Usd, UsdGeom

    st = Usd.Stage.CreateNew(str(path.with_suffix("." + ext)))
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
    if mpu is not None:
        UsdGeom.SetStageMetersPerUnit(st, mpu)
    xf = UsdGeom.Xform.Define(st, "/World")
    xf.AddTranslateOp().Set(Gf.Vec3d(1000, 2000, 0) if up == "Z" else Gf.Vec3d(1000, 0, -2000))
    mesh = UsdGeom.Mesh.Define(st, "/World/Terrain")
    if up == "Z":
        pts = [(0, 0, 1), (10, 0, 2), (10, 10, 3), (0, 10, 4)]
    else:  # y up, -z north
        pts = [(0, 1, 0), (10, 2, 0), (10, 3, -10), (0, 4, -10)]
    mesh.GetPointsAttr().Set(pts)
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    pv = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
        "salinity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex
    )
    pv.Set([30.0, 31.0, 32.0, 33.0])
    st.GetRootLayer().Save()
    return st


def test_usda_world_transform_and_primvar(tmp_path: Path) -> None:
    stage(tmp_path / "t")
    p = tmp_path / "t.usda"
    assert detect(p) == "usd"
    s = read(p)
    assert (s.n_vertices, s.n_faces) == (4, 2)
    assert s.bounds().tolist() == [[1000, 2000, 1], [1010, 2010, 4]]
    np.testing.assert_allclose(s.fields["salinity"], [30, 31, 32, 33])


def test_usdc_y_up_centimetres(tmp_path: Path) -> None:
    stage(tmp_path / "c", up="Y", mpu=0.01, ext="usdc")
    p = tmp_path / "c.usdc"
    assert p.read_bytes()[:8] == b"PXR-USDC"
    s = read(p)
    # y-up (x, y, z) -> z-up (x, -z, y), then centimetres to metres.
    assert s.bounds() == pytest.approx(np.array([[10.0, 20.0, 0.01], [10.1, 20.1, 0.04]]))
    assert s.meta["upAxis"] == "Y" and s.meta["metersPerUnit"] == 0.01


def test_references_and_sublayers_refused(tmp_path: Path) -> None:
    from pxr import Usd

    stage(tmp_path / "inner")
    outer = Usd.Stage.CreateNew(str(tmp_path / "ref.usda"))
    outer.DefinePrim("/R").GetReferences().AddReference("./inner.usda")
    outer.GetRootLayer().Save()
    with pytest.raises(InputError, match="another file"):
        read(tmp_path / "ref.usda")
    sub = Usd.Stage.CreateNew(str(tmp_path / "sub.usda"))
    sub.GetRootLayer().subLayerPaths.append("/etc/passwd")
    sub.GetRootLayer().Save()
    with pytest.raises(InputError, match="another file"):
        read(tmp_path / "sub.usda")
    pay = Usd.Stage.CreateNew(str(tmp_path / "pay.usda"))
    pay.DefinePrim("/P").GetPayloads().AddPayload("./inner.usda")
    pay.GetRootLayer().Save()
    with pytest.raises(InputError, match="another file"):
        read(tmp_path / "pay.usda")


def test_usdz_package(tmp_path: Path) -> None:
    from pxr import UsdUtils

    stage(tmp_path / "z")
    out = tmp_path / "z.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(tmp_path / "z.usda"), str(out))
    (tmp_path / "z.usda").unlink()  # the package must not need the loose file
    assert detect(out) == "usdz"
    s = read(out)
    assert s.meta["format"] == "usdz" and s.n_faces == 2


def test_stage_without_mesh(tmp_path: Path) -> None:
    from pxr import Usd, UsdGeom

    st = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    UsdGeom.Xform.Define(st, "/Nothing")
    st.GetRootLayer().Save()
    with pytest.raises(InputError, match="zero faces"):
        read(tmp_path / "empty.usda")
