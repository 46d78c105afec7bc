"""Fuzz every reader with atheris: any file gives a Surface or a one-line InputError.

The first byte of each input picks the format (its extension, one per
reader of :data:`isohypse.readers.formats.FORMATS`); the rest is the file.
A crash is any other exception, a message of more than one line, or an
input that takes more than ``-timeout`` seconds or ``-rss_limit_mb``.

Short run (the test command runs this, about a few seconds per reader)::

    .venv/bin/python tests/fuzz/fuzz_readers.py -max_total_time=30 -timeout=10 \
        -rss_limit_mb=2048 tests/fuzz/seeds-tmp

Longer run (by hand, an hour; crashes are written as ``crash-*`` files)::

    .venv/bin/python tests/fuzz/fuzz_readers.py -max_total_time=3600 -timeout=10 \
        -rss_limit_mb=2048 -artifact_prefix=/tmp/fuzz- /tmp/fuzz-corpus

``--seeds DIR`` writes one seed per format (from the hostile corpus) into
DIR and exits (``ISOHYPSE_FUZZ_SEEDS=DIR`` does it before fuzzing, in the
same process); the fuzzer so starts from real headers, not from nothing.
"""

from __future__ import annotations

import os
import sys
import tempfile
import warnings
from pathlib import Path

import atheris

with atheris.instrument_imports(include=["isohypse"]):
    from isohypse.errors import InputError, UnsupportedFormat
    from isohypse.readers import read
    from isohypse.readers.formats import FORMATS

# Import the readers' libraries up front: importing is not what is fuzzed.
import netCDF4  # noqa: E402, F401
import tifffile  # noqa: E402, F401
import trimesh  # noqa: E402, F401
from pxr import Usd  # noqa: E402, F401

EXTENSIONS = [f.extensions[0] for f in FORMATS]
SCRATCH = Path(tempfile.mkdtemp(prefix="isohypse-fuzz-"))


def test_one_input(data: bytes) -> None:
    if not data:
        return
    ext = EXTENSIONS[data[0] % len(EXTENSIONS)]
    path = SCRATCH / ("fort" + ext if ext == ".14" else "f" + ext)
    path.write_bytes(data[1:])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            read(path)
    except (InputError, UnsupportedFormat) as exc:
        message = str(exc)
        if "\n" in message or len(message) > 400:
            raise AssertionError(f"not one short line: {message[:1000]!r}") from None
    finally:
        path.unlink(missing_ok=True)


def write_seeds(folder: Path) -> None:
    """One seed per format: a byte picking it, then a corpus file of that format."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from hostile.make_corpus import FILE_CASES

    folder.mkdir(parents=True, exist_ok=True)
    for case in FILE_CASES:
        if case.name.endswith(("4999", "2500")) or case.name == "npz-unused-member":
            continue  # large to mutate; the small cases cover the same headers
        ext = "." + case.filename.rsplit(".", 1)[-1]
        if ext not in EXTENSIONS:
            continue
        (folder / case.name).write_bytes(bytes([EXTENSIONS.index(ext)]) + case.make())


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--seeds":
        write_seeds(Path(sys.argv[2]))
        sys.exit(0)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if os.environ.get("ISOHYPSE_FUZZ_SEEDS"):  # one process: seeds, then fuzzing
        write_seeds(Path(os.environ["ISOHYPSE_FUZZ_SEEDS"]))
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()
