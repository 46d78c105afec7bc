"""The hostile corpus of issue 10: small bad files, written by code, never committed.

Every file case is a name, the file name it travels under, a function that
writes its bytes, and what the issue asks of it: the words its one-line
message must contain, the CLI exit code, and whether it was one of the 26
cases the issue found mishandled (``issue=True``) or one of the 58 that
already held. ``python tests/hostile/make_corpus.py DIR`` writes them all
into DIR (for a longer look by hand); the tests write them into a temporary
folder. Scenario cases (requests, disk, database, pages) are listed in
:data:`SCENARIOS` and run by the test modules beside this one.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

if not __package__:  # run as a script: python tests/hostile/make_corpus.py DIR
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from hostile.writers import (  # noqa: E402
    GOOD_F,
    GOOD_V,
    HUGE,
    NC_CLASSIC_DIMS_BOMB,
    NODES,
    TRI,
    ZIP_UNKNOWN_VERSION,
    asc,
    asc_good,
    fort14,
    glb,
    gltf_doc,
    nc_all_fill,
    nc_huge_dims,
    nc_truncated,
    npy_huge,
    npz_encrypted,
    npz_unused_member,
    obj_latin1,
    ply,
    ply_element_twice,
    ply_header,
    ply_name_of_controls,
    stl,
    tiff,
    tiff_huge,
    tiff_no_samples,
    tiff_real,
    tiff_samples,
    tiff_strip_bomb,
    usda,
    usdc_truncated,
    usdz_external,
    zip_bomb_declared,
    zip_bomb_npz,
)


@dataclass(frozen=True)
class FileCase:
    """One bad (or merely awkward) input file and what must become of it.

    ``match`` is a lower-case word or phrase the one-line message contains;
    ``ok`` marks a file that must build (exit 0, status ready).
    """

    name: str
    filename: str
    make: Callable[[], bytes]
    match: str
    issue: bool = False
    ok: bool = False
    owner: str = "readers"
    #: Either outcome is right (it builds, or it is refused with ``match``).
    either: bool = False
    #: Only through the API: the estimate is the service's job budget, which
    #: the CLI (a user's own machine and choice) does not have.
    api_only: bool = False


@dataclass(frozen=True)
class Scenario:
    """A case that is not one file: a request, a fault, a start-up check."""

    name: str
    section: str
    issue: bool
    owner: str
    what: str


# -- the file cases ----------------------------------------------------------

FILE_CASES: list[FileCase] = [
    # The readers' guards (held before the issue).
    FileCase("ply-truncated", "m.ply", lambda: ply(GOOD_V, GOOD_F)[:-7], "truncated"),
    FileCase("ply-huge-binary", "m.ply", lambda: ply_header(HUGE, 1) + b"\0" * 100, "claims"),
    FileCase("ply-huge-ascii", "m.ply", lambda: ply_header(HUGE, 1, "ascii") + b"0 0 0\n" * 5,
             "claims"),
    FileCase("ply-huge-faces", "m.ply", lambda: ply_header(3, HUGE) + np.zeros(9, "<f4").tobytes(),
             "claims"),
    FileCase("ply-no-end-header", "m.ply", lambda: ply_header(4, 2)[:-11], "end_header"),
    FileCase("ply-nan", "m.ply", lambda: ply([[0, 0, float("nan")], *GOOD_V[1:]], GOOD_F), "nan"),
    FileCase("ply-inf", "m.ply", lambda: ply([[float("inf"), 0, 0], *GOOD_V[1:]], GOOD_F),
             "infinite"),
    FileCase("ply-index-high", "m.ply", lambda: ply(GOOD_V, [[0, 1, 99]]), "out of range"),
    FileCase("ply-index-negative", "m.ply", lambda: ply(GOOD_V, [[0, -1, 2]]), "out of range"),
    FileCase("ply-zero-faces", "m.ply", lambda: ply(GOOD_V, []), "no faces"),
    FileCase("stl-truncated", "m.stl", lambda: stl(np.repeat(TRI, 4, axis=0))[:-30], "truncated"),
    FileCase("stl-huge", "m.stl", lambda: stl(TRI, claimed=2**32 - 1), "truncated"),
    FileCase("stl-zero", "m.stl", lambda: stl(TRI[:0]), "no facets"),
    FileCase("stl-nan", "m.stl",
             lambda: stl(np.array([[[0, 0, np.nan], [1, 0, 0], [1, 1, 1]]], np.float32)), "nan"),
    FileCase("stl-ascii-empty", "m.stl", lambda: b"solid x\nendsolid x\n", "no complete facets"),
    FileCase("obj-index", "m.obj", lambda: b"v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n",
             "out of bounds"),
    FileCase("obj-no-faces", "m.obj", lambda: b"v 0 0 0\nv 1 0 0\nv 1 1 0\n", "zero faces"),
    FileCase("obj-nan", "m.obj", lambda: b"v 0 0 nan\nv 1 0 0\nv 1 1 0\nf 1 2 3\n", "nan"),
    FileCase("obj-mtllib-outside", "m.obj",
             lambda: b"mtllib ../../../etc/passwd\nv 0 0 0\nv 1 0 0\nv 1 1 0\n", "zero faces"),
    FileCase("off-huge", "m.off", lambda: b"OFF\n1000000000000 1 0\n0 0 0\n", "claims"),
    FileCase("off-zero", "m.off", lambda: b"OFF\n3 0 0\n0 0 0\n1 0 0\n1 1 0\n", "no faces"),
    FileCase("off-truncated", "m.off",
             lambda: b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n", "off"),
    FileCase("glb-truncated", "m.glb", lambda: glb(gltf_doc(3), b"\0" * 36)[:40], "truncated"),
    FileCase("glb-accessor-overrun", "m.glb", lambda: glb(gltf_doc(HUGE), b"\0" * 36), "glb"),
    FileCase("glb-external-abs", "m.glb", lambda: glb(gltf_doc(3, uri="/etc/passwd"), b""),
             "external file"),
    FileCase("gltf-external-rel", "m.gltf",
             lambda: json.dumps(gltf_doc(3, uri="../../secret.bin")).encode(), "external file"),
    FileCase("adcirc-huge-nodes", "fort.14", lambda: fort14(NODES, ["1 3 1 2 3"], nn=HUGE),
             "claims"),
    FileCase("adcirc-huge-elements", "fort.14", lambda: fort14(NODES, ["1 3 1 2 3"], ne=HUGE),
             "claims"),
    FileCase("adcirc-truncated", "fort.14", lambda: fort14(NODES[:2], [], ne=1, nn=3),
             "truncated"),
    FileCase("adcirc-nan", "fort.14", lambda: fort14(["1 0 0 nan", *NODES[1:]], ["1 3 1 2 3"]),
             "nan"),
    FileCase("adcirc-index", "fort.14", lambda: fort14(NODES, ["1 3 1 2 4"]), "out of range"),
    FileCase("adcirc-garbage", "fort.14",
             lambda: fort14(["1 0 0 x", *NODES[1:]], ["1 3 1 2 3"]), "not a number"),
    FileCase("2dm-zero", "m.2dm", lambda: b"MESH2D\nND 1 0 0 0\nND 2 1 0 0\nND 3 1 1 0\n",
             "no elements"),
    FileCase("usd-index", "m.usda", lambda: usda("[(0,0,0),(1,0,0),(1,1,1)]", "[0,1,7]"),
             "out of range"),
    FileCase("usd-counts", "m.usda",
             lambda: usda("[(0,0,0),(1,0,0),(1,1,1)]", "[0,1,2]", "[5]"), "facevertexcounts"),
    FileCase("usd-syntax", "m.usda",
             lambda: b'#usda 1.0\ndef Mesh "M" {\n  int[] faceVertexCounts = [3\n', "usd"),
    FileCase("usd-truncated-crate", "m.usdc", usdc_truncated, "usd"),
    FileCase("usd-sublayer-outside", "m.usda",
             lambda: b"#usda 1.0\n(\n subLayers = [@../../../etc/passwd@]\n)\n", "another file"),
    FileCase("usd-reference-abs", "m.usda",
             lambda: b'#usda 1.0\ndef "R" (references = @/etc/passwd@</X>) {}\n', "another file"),
    FileCase("usdz-reference-abs", "m.usdz", usdz_external, "another file"),
    FileCase("tiff-huge-header", "m.tif", tiff_huge, "limit"),
    FileCase("tiff-truncated", "m.tif", lambda: tiff_real()[:300], "tiff"),
    FileCase("tiff-lzw-truncated", "m.tif", lambda: tiff_real("lzw")[:2000], "tiff"),
    FileCase("nc-all-fill", "m.nc", nc_all_fill, "valid nodes"),
    FileCase("nc-truncated", "m.nc", nc_truncated, "netcdf"),
    FileCase("asc-huge", "m.asc", lambda: asc(10**6, "1 2 3\n"), "limit"),
    FileCase("asc-truncated", "m.asc", lambda: asc(3, "1 2 3 4 5 6\n"), "claims 9"),
    FileCase("npy-huge", "m.npy", npy_huge, "header claims shape"),
    FileCase("npz-corrupt", "m.npz", lambda: b"PK\x03\x04" + b"\0" * 40, "corrupt"),
    FileCase("npz-zip-bomb-header", "m.npz", zip_bomb_npz, "header claims shape"),
    FileCase("npz-zip-bomb-declared", "m.npz", zip_bomb_declared, "npz", either=True),
    # Found by tests/fuzz: a zip whose "version needed" is unknown to zipfile.
    FileCase("zip-unknown-version", "m.usdz", lambda: ZIP_UNKNOWN_VERSION, "zip"),
    # Found by tests/fuzz once the readers were instrumented (see fuzz_readers.py).
    FileCase("nc-classic-dims-bomb", "m.nc", lambda: NC_CLASSIC_DIMS_BOMB, "dimensions",
             owner="hostile"),
    FileCase("tiff-samples-bomb", "m.tif", tiff_samples, "samples", owner="hostile"),
    FileCase("ply-element-twice", "m.ply", ply_element_twice, "declared twice", owner="hostile"),
    FileCase("ply-name-of-controls", "m.ply", ply_name_of_controls, "not printable",
             owner="hostile"),
    FileCase("npz-encrypted", "m.npz", npz_encrypted, "encrypted", owner="hostile"),
    FileCase("tiff-samples-no-value", "m.tif", tiff_no_samples, "cannot read tiff", owner="hostile"),
    FileCase("tiff-strip-bomb", "m.tif", tiff_strip_bomb, "corrupt or truncated", owner="hostile"),
    FileCase("asc-rows-infinite", "m.asc", lambda: b"ncols 4\nnrows 6e036008\ncellsize 1\n1 2 3 4\n",
             "whole number", owner="hostile"),
    FileCase("xyz-nan", "m.xyz", lambda: b"0 0 1\n10 0 nan\n0 10 3\n", "nan"),
    FileCase("xyz-few", "m.xyz", lambda: b"0 0 1\n10 0 2\n", "cannot be triangulated"),
    FileCase("empty", "m.ply", lambda: b"", "empty"),
    FileCase("good-asc", "m.asc", asc_good, "", ok=True),
    # Mishandled before issue 10.
    FileCase("tiff-deflate-4999", "big.tif", lambda: tiff(4999, 4999), "4999 x 4999",
             issue=True, owner="jobres", api_only=True),
    FileCase("tiff-deflate-2500", "mid.tif", lambda: tiff(2500, 2500), "2500 x 2500",
             issue=True, owner="jobres", api_only=True),
    FileCase("nc-dims-4999", "big.nc", nc_huge_dims, "4999 x 4999", issue=True, owner="jobres",
             api_only=True),
    FileCase("npz-unused-member", "m.npz", lambda: npz_unused_member(256), "", ok=True,
             issue=True, owner="jobres"),
    FileCase("obj-latin1", "m.obj", obj_latin1, "", ok=True, issue=True, owner="hostile"),
]

#: Peak resident memory a file case's process may reach, beyond the same
#: process's size before it read anything (MiB). Every file here is < 1 MB;
#: the estimate must refuse the grids that would need gigabytes.
PEAK_MIB = 400

SCENARIOS: list[Scenario] = [
    # Held before the issue.
    Scenario("upload-filename-traversal", "paths", False, "api",
             "an upload named ../../x.ply is stored inside the data directory"),
    Scenario("dataset-id-traversal", "paths", False, "api",
             "a dataset id of ..%2f..%2fetc is a 404, never a read outside"),
    Scenario("tile-path-traversal", "paths", False, "api",
             "a tile path of ../../ is refused, never a read outside the tileset"),
    Scenario("delete-during-build", "service", False, "api",
             "DELETE while building: 204, the files go, the dataset never comes back"),
    Scenario("kill-9-during-build", "service", False, "api",
             "kill -9 of the server during a build: the restart fails or re-runs it, nothing half-written is served"),
    Scenario("sse-under-load", "service", False, "api",
             "50 event streams open: health still answers within a second"),
    # Mishandled before issue 10.
    Scenario("queue-per-client", "resources", True, "jobres",
             "one client's queued uploads are bounded (429 with the reason)"),
    Scenario("cli-sigterm", "resources", True, "jobres",
             "SIGTERM of isohypse build: no .OUT.tmp-*, no orphaned pool workers"),
    Scenario("multipart-many-fields", "requests", True, "requests",
             "20,000 text fields: 413, server memory barely moves"),
    Scenario("multipart-big-field", "requests", True, "requests",
             "a 2 MiB text field: 413"),
    Scenario("header-huge", "requests", True, "requests", "a 1 MiB header: 431"),
    Scenario("header-many", "requests", True, "requests", "20,000 headers: 431"),
    Scenario("body-stalled", "requests", True, "requests",
             "Content-Length 2 GB, 59 KB sent then silence: 408 in bounded time, no .partial, descriptors back"),
    Scenario("listing-paginated", "requests", True, "requests",
             "GET /api/datasets?limit=1 gives one item and a next_cursor"),
    Scenario("listing-etag", "requests", True, "requests",
             "GET /api/datasets with If-None-Match of its ETag: 304"),
    Scenario("disk-free-margin", "disk", True, "requests",
             "free space below the margin: upload 507 with the reason"),
    Scenario("delete-when-refusing", "disk", True, "disk",
             "with uploads refused for space, DELETE still frees a dataset (204)"),
    Scenario("partial-swept-at-start", "disk", True, "disk",
             ".partial uploads left by kill -9 are removed at start"),
    Scenario("scratch-swept-at-start", "disk", True, "disk",
             ".tileset.tmp-* left by a killed build is removed at start"),
    Scenario("thumbnail-cache-bound", "disk", True, "disk",
             "distinct thumbnails asking 3x ISOHYPSE_THUMBNAIL_CACHE_MB=1: the cache stays under 1 MiB"),
    Scenario("db-corrupt", "database", True, "database",
             "a corrupt SQLite file: one line naming it, exit 2"),
    Scenario("db-foreign", "database", True, "database",
             "a foreign SQLite file: one line, exit 2"),
    Scenario("db-zero-bytes", "database", True, "database",
             "a 0-byte database beside stored data: refused with one line, exit 2"),
    Scenario("db-damaged-page", "database", True, "database",
             "a damaged page (quick_check): one line, exit 2"),
    Scenario("db-url-password", "database", True, "database",
             "a bad --database-url: one line without the password, exit 2"),
    Scenario("origin-evil", "pages", True, "hostile",
             "POST with Origin: http://evil.example: 403"),
    Scenario("host-rebinding", "pages", True, "hostile",
             "Host: evil.example (DNS rebinding): refused"),
    Scenario("security-headers", "pages", True, "hostile",
             "CSP with frame-ancestors and X-Content-Type-Options: nosniff"),
    Scenario("validation-error-contract", "errors", True, "hostile",
             "?h=abc: one-line JSON {detail, error}, not FastAPI's list"),
    Scenario("unknown-route-contract", "errors", True, "hostile",
             "an unknown API route: one-line JSON, no server path"),
    Scenario("view-extreme", "errors", True, "hostile",
             "view=v1;t:-1e308,1e308,0: a 4xx with the reason, not a 500"),
    Scenario("aborted-upload-log", "errors", True, "hostile",
             "an upload aborted by the client: at most one log line, no traceback"),
    Scenario("render-queue-full", "errors", True, "hostile",
             "120 thumbnails at once, past the render queue: 503 with Retry-After at once, the rest drawn"),
    Scenario("egl-missing", "errors", True, "hostile",
             "libEGL cannot be loaded: thumbnail 503, one line of JSON, no path; isohypse render exit 2"),
    Scenario("bidi-names-browser", "pages", True, "hostile",
             "a dataset named with U+202E: start page and viewer title show [U+202E], no CSP violation"),
]


def write_corpus(root: Path) -> dict[str, Path]:
    """Write every file case into ``root/<case>/<filename>``; returns case name -> path."""
    out = {}
    for case in FILE_CASES:
        folder = root / case.name
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / case.filename
        path.write_bytes(case.make())
        out[case.name] = path
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python tests/hostile/make_corpus.py DIR")
    paths = write_corpus(Path(sys.argv[1]))
    total = sum(p.stat().st_size for p in paths.values())
    print(f"{len(paths)} files, {total / 1024:.0f} KiB, in {sys.argv[1]}")
