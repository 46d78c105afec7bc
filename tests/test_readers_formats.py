"""The format table is the only registration a reader needs, and it is consistent."""

from __future__ import annotations

import importlib
from itertools import combinations

from isohypse.readers.formats import BY_EXTENSION, FORMATS


def test_every_format_names_functions_that_exist() -> None:
    for fmt in FORMATS:
        module = importlib.import_module(f"isohypse.readers.{fmt.module}")
        assert callable(getattr(module, fmt.reader)), fmt.key
        if fmt.check is not None:
            assert callable(getattr(module, fmt.check)), fmt.key


def test_extensions_and_signatures_do_not_collide() -> None:
    extensions = [ext for fmt in FORMATS for ext in fmt.extensions]
    assert len(extensions) == len(set(extensions)) == len(BY_EXTENSION)
    assert all(ext == ext.lower() and ext.startswith(".") for ext in extensions)
    magic = [(fmt.key, m) for fmt in FORMATS for m in fmt.magic]
    for (ka, a), (kb, b) in combinations(magic, 2):
        assert not (a.startswith(b) or b.startswith(a)), (ka, kb)
    # A format marked signed has a signature to check (zip-based ones are told apart by members).
    for fmt in FORMATS:
        assert not fmt.signed or fmt.magic or fmt.key in ("usdz", "npz"), fmt.key
        assert not (fmt.magic and fmt.header), fmt.key
