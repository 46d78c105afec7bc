"""Demo datasets, queued at the first start so a new user sees something at once.

Both come from packages already installed, nothing is downloaded:

* the Salish Sea topo-bathymetry grid of matplotlib's sample data
  (``topobathy.npz``: ``topo`` (91, 120) float32 elevations -1437..2205 m on
  ``longitude`` 234..238 degrees east and ``latitude`` 48..50 degrees north),
  written as a CF/COARDS NetCDF grid so the regular reader (and its
  geographic projection) handles it like any uploaded grid;
* trimesh's icosahedron, scaled to a 1 km radius, as a PLY file.

They go through the same queue and worker processes as uploads.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import Any

import numpy as np

from .store import Stores

SEEDED_KEY = "demo_seeded"


def write_salish_sea(path: Path) -> None:
    """Write matplotlib's ``topobathy.npz`` as a NetCDF lon/lat grid at ``path``."""
    import netCDF4
    from matplotlib import cbook

    data: Any = cbook.get_sample_data("topobathy.npz")
    topo = np.asarray(data["topo"], dtype=np.float32)  # (lat, lon)
    lon = np.asarray(data["longitude"], dtype=np.float64)
    lat = np.asarray(data["latitude"], dtype=np.float64)
    lon = np.where(lon > 180.0, lon - 360.0, lon)  # 234..238 E -> -126..-122
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        nc.title = "Salish Sea topography and bathymetry (matplotlib sample data topobathy.npz)"
        nc.Conventions = "COARDS, CF-1.5"
        nc.createDimension("lon", lon.size)
        nc.createDimension("lat", lat.size)
        vlon = nc.createVariable("lon", "f8", ("lon",))
        vlon.units, vlon.long_name = "degrees_east", "longitude"
        vlon[:] = lon
        vlat = nc.createVariable("lat", "f8", ("lat",))
        vlat.units, vlat.long_name = "degrees_north", "latitude"
        vlat[:] = lat
        vz = nc.createVariable("z", "f4", ("lat", "lon"))
        vz.units, vz.long_name = "m", "elevation"
        vz[:] = topo


def write_icosahedron(path: Path, radius_m: float = 1000.0) -> None:
    import trimesh

    mesh = trimesh.creation.icosahedron()
    mesh.apply_scale(radius_m)  # type: ignore[no-untyped-call]  # trimesh is untyped
    mesh.export(path)


DEMOS = (
    ("Salish Sea topo-bathymetry", "salish-sea-topobathy.nc", write_salish_sea),
    ("Icosahedron", "icosahedron.ply", write_icosahedron),
)


def seed_demo(stores: Stores, scratch: Path) -> list[str]:
    """Queue the demo datasets unless this database has had them before.

    ``scratch`` is a folder for writing the files before they go into the
    file store. Returns the new dataset ids (empty when already seeded).
    """
    repo = stores.datasets
    if repo.get_state(SEEDED_KEY) is not None:
        return []
    ids = []
    scratch.mkdir(parents=True, exist_ok=True)
    for name, filename, write in DEMOS:
        local = scratch / filename
        write(local)
        dataset_id = uuid.uuid4().hex
        writer = stores.files.open_upload(dataset_id, filename)
        try:
            with open(local, "rb") as fh:
                while block := fh.read(1 << 20):
                    writer.write(block)
            size = writer.commit()
        except BaseException:
            writer.abort()
            raise
        finally:
            local.unlink(missing_ok=True)
        repo.create(dataset_id, name=name, filename=filename, size_bytes=size, origin="demo",
                    visibility="public")
        ids.append(dataset_id)
    repo.set_state(SEEDED_KEY, ",".join(ids))
    return ids
