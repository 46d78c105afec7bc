"""Fuzz every reader with atheris: any file gives a Surface or a one-line InputError.

The first byte of each input picks the format (its extension, one per
reader of :data:`isohypse.readers.formats.FORMATS`); the rest is the file.
A crash is any other exception, a message of more than one line, or an
input that takes more than ``-timeout`` seconds or ``-rss_limit_mb``.

Short run (the test command runs this: 3000 inputs from seed 1, a few seconds)::

    .venv/bin/python tests/fuzz/fuzz_readers.py -runs=3000 -seed=1 -timeout=10 \
        -rss_limit_mb=2048 tests/fuzz/seeds-tmp

Longer run (by hand; crashes are written as ``crash-*`` files). Run it under an
address-space limit, as a job runs, and with several seeds: the native crash
this found (netCDF-C, see ``readers/netcdf/classic.py``) only showed as a
SIGSEGV where an allocation failed::

    for s in 1 2 3 4; do ISOHYPSE_FUZZ_SEEDS=/tmp/fuzz-$s prlimit --as=4000000000 \
        .venv/bin/python tests/fuzz/fuzz_readers.py -max_total_time=600 -seed=$s \
        -timeout=10 -rss_limit_mb=2048 -artifact_prefix=/tmp/fuzz-$s- /tmp/fuzz-$s; done

Each input is first estimated against :data:`JOB_BUDGET`, as the service and
the CLI do, then read.

``--seeds DIR`` writes one seed per format (from the hostile corpus) into
DIR and exits (``ISOHYPSE_FUZZ_SEEDS=DIR`` does it before fuzzing, in the
same process); the fuzzer so starts from real headers, not from nothing.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
import tempfile
import traceback
import warnings
from pathlib import Path

import atheris

# Every reader module is imported here, inside the hook: a module imported
# later (the readers load lazily) would run uninstrumented, and the fuzzer,
# blind to its branches, would shrink the corpus to a few tiny inputs.
# tifffile is pure Python: instrumenting it lets mutations find their way
# through TIFF headers.
with atheris.instrument_imports(include=["isohypse", "tifffile"]):
    import tifffile  # noqa: F401

    from isohypse.errors import InputError, LimitExceeded, UnsupportedFormat
    from isohypse.limits import refuse_over
    from isohypse.readers import estimate, read
    from isohypse.readers.formats import FORMATS

    for _fmt in FORMATS:
        importlib.import_module(f"isohypse.readers.{_fmt.module}")

# The other libraries are imported up front: importing is not what is fuzzed.
import netCDF4  # noqa: E402, F401
import trimesh  # noqa: E402, F401
from pxr import Usd  # noqa: E402, F401

#: Job memory budget an input is estimated against before it is read (bytes).
JOB_BUDGET = 1 << 30
#: ``ISOHYPSE_FUZZ_FORMATS=usd,netcdf`` fuzzes only those formats' readers.
ONLY = [k for k in os.environ.get("ISOHYPSE_FUZZ_FORMATS", "").split(",") if k]
EXTENSIONS = [f.extensions[0] for f in FORMATS if not ONLY or f.key in ONLY]
SCRATCH = Path(tempfile.mkdtemp(prefix="isohypse-fuzz-"))


#: ``ISOHYPSE_FUZZ_KEEP_GOING=DIR``: a Python-level finding (an exception
#: other than InputError, a long message) is written to DIR as ``py-<sha1>``
#: with its traceback beside it, and fuzzing goes on; only a native crash (a
#: signal), a timeout or running out of memory stops the run. For hunting
#: native crashes past shallower findings.
KEEP_GOING = os.environ.get("ISOHYPSE_FUZZ_KEEP_GOING")


def test_one_input(data: bytes) -> None:
    if not data:
        return
    if KEEP_GOING:
        try:
            _one_input(data)
        except Exception:  # noqa: BLE001 - recorded, not raised: see KEEP_GOING
            name = Path(KEEP_GOING) / f"py-{hashlib.sha1(data).hexdigest()}"
            name.write_bytes(data)
            name.with_suffix(".txt").write_text(traceback.format_exc()[-3000:])
        return
    _one_input(data)


def _one_input(data: bytes) -> None:
    ext = EXTENSIONS[data[0] % len(EXTENSIONS)]
    path = SCRATCH / ("fort" + ext if ext == ".14" else "f" + ext)
    path.write_bytes(data[1:])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # As the service and the CLI do before a job: a 330-byte TIFF of
            # 16384 x 1024 nodes is a fair grid, refused by the budget, not a bug.
            refuse_over(estimate(path), JOB_BUDGET)
            read(path)
    except (InputError, UnsupportedFormat, LimitExceeded) as exc:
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
