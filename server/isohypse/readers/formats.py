"""The one table of input formats: where each reader lives and how a file is recognised.

A new format needs its module (a ``read_*(path, *, elevation_up, name)``
function returning a Surface) and one :class:`Format` entry here: its
extensions, and either signature bytes or a header test. Nothing else in
:mod:`isohypse.readers` names formats.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

_NUM = rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?"
_INT_PAIR = re.compile(rb"^\s*\d+\s+\d+\b")
_NODE_LINE = re.compile(rb"^\s*\d+\s+" + _NUM + rb"\s+" + _NUM + rb"\s+" + _NUM)
_OBJ_VERTEX = re.compile(rb"(?m)^v\s+" + _NUM)
_OBJ_OTHER = re.compile(rb"(?m)^(f|o|g|vn|vt|mtllib)\s")


@dataclass(frozen=True)
class Format:
    """One input format.

    Parameters
    ----------
    key : str
        Format name (``meta["format"]`` may be more precise, e.g. ``schism-gr3``).
    module, reader : str
        ``isohypse.readers.<module>.<reader>`` reads it.
    extensions : tuple of str
        Lower-case file name suffixes that suggest it.
    magic : tuple of bytes
        Signatures a file of this format starts with.
    header : callable, optional
        ``header(head) -> bool`` on the first 4 KiB, for formats without a
        signature; tried in table order after every signature.
    signed : bool
        The format always carries a signature: a file named like it that does
        not start like it is refused rather than guessed.
    check : str, optional
        Function of the module run by ``detect`` to refuse, from the header
        alone, what the reader would refuse after decoding everything.
    estimate : str, optional
        Function of the module, ``estimate(path) -> isohypse.limits.Estimate``,
        telling from the header alone what the build would cost.
    """

    key: str
    module: str
    reader: str
    extensions: tuple[str, ...] = ()
    magic: tuple[bytes, ...] = ()
    header: Callable[[bytes], bool] | None = None
    signed: bool = False
    check: str | None = None
    estimate: str | None = None


def _start(head: bytes) -> bytes:
    return head.lstrip()[:64].lower()


def _stl_ascii(head: bytes) -> bool:
    return _start(head).startswith(b"solid") and b"facet" in head.lower()


def _off(head: bytes) -> bool:
    words = _start(head)[:4].split()
    return bool(words) and words[0] in (b"off", b"coff", b"noff")


def _asc(head: bytes) -> bool:
    return _start(head).startswith((b"ncols", b"nrows"))


def _sms2dm(head: bytes) -> bool:
    return _start(head).startswith(b"mesh2d")


def _gltf(head: bytes) -> bool:
    return head.lstrip().startswith(b"{") and b'"asset"' in head


def _adcirc(head: bytes) -> bool:
    # Title line (may be blank), "elements nodes", then a node line "id x y z".
    lines = head.replace(b"\r", b"").split(b"\n")
    return len(lines) >= 4 and bool(_INT_PAIR.match(lines[1]) and _NODE_LINE.match(lines[2]))


def _obj(head: bytes) -> bool:
    return bool(_OBJ_VERTEX.search(head) and _OBJ_OTHER.search(head))


FORMATS: tuple[Format, ...] = (
    Format("ply", "ply", "read_ply", (".ply",), (b"ply\n", b"ply\r\n"), signed=True,
           estimate="estimate_ply"),
    Format("glb", "trimesh_io", "read_glb", (".glb",), (b"glTF",), signed=True),
    Format("geotiff", "geotiff", "read_geotiff", (".tif", ".tiff", ".gtiff"),
           (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"), signed=True, check="check_geotiff",
           estimate="estimate_geotiff"),
    Format("netcdf", "netcdf", "read_netcdf", (".nc", ".nc4", ".cdf", ".netcdf"),
           (b"\x89HDF\r\n\x1a\n", b"CDF\x01", b"CDF\x02", b"CDF\x05"), signed=True,
           estimate="estimate_netcdf"),
    Format("usd", "usd", "read_usd", (".usd", ".usda", ".usdc"), (b"PXR-USDC", b"#usda")),
    Format("usdz", "usd", "read_usd", (".usdz",), signed=True),  # a zip: see readers._zip_kind
    Format("npy", "npy", "read_npy", (".npy",), (b"\x93NUMPY",), signed=True,
           estimate="estimate_npy"),
    Format("npz", "npy", "read_npz", (".npz",), signed=True,  # a zip of .npy members
           estimate="estimate_npz"),
    Format("stl", "stl", "read_stl", (".stl",), header=_stl_ascii,  # binary: by its size
           estimate="estimate_stl"),
    Format("off", "off", "read_off", (".off",), header=_off, estimate="estimate_off"),
    Format("asc", "asc", "read_asc", (".asc",), header=_asc, estimate="estimate_asc"),
    Format("2dm", "sms2dm", "read_2dm", (".2dm",), header=_sms2dm),
    Format("gltf", "trimesh_io", "read_gltf", (".gltf",), header=_gltf),
    Format("adcirc", "adcirc", "read_adcirc", (".14", ".grd", ".gr3", ".ll"), header=_adcirc,
           estimate="estimate_adcirc"),
    Format("obj", "trimesh_io", "read_obj", (".obj",), header=_obj),
    Format("xyz", "xyz", "read_xyz", (".xyz", ".csv", ".txt", ".pts", ".dat")),
)  # fmt: skip

BY_KEY: dict[str, Format] = {f.key: f for f in FORMATS}
BY_EXTENSION: dict[str, str] = {ext: f.key for f in FORMATS for ext in f.extensions}
