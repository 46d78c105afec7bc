"""The header of a classic NetCDF file (CDF-1, CDF-2, CDF-5), checked before netCDF-C opens it.

netCDF-C (4.10.1, bundled with netCDF4 1.7) trusts the counts of a classic
header: a 60-byte file claiming 67,108,866 dimensions made ``nc_open`` take
4.9 GB and 33 s, and under an address-space limit (a job's) it crashed the
process with SIGSEGV in ``NC_hashmapadd``, its allocation failure unchecked
(found by tests/fuzz). :func:`check_classic_header` walks the header as
the format specification lays it out, reading only the header, and refuses
any count or length the file's bytes cannot hold, or beyond netCDF's own
documented maxima, with a one-line :class:`~isohypse.errors.InputError`.

The layout (netCDF "Classic Format Spec")::

    header   = magic numrecs dim_list gatt_list var_list
    dim_list = ABSENT | NC_DIMENSION nelems [name dim_length ...]
    att_list = ABSENT | NC_ATTRIBUTE nelems [name nc_type nelems values ...]
    var_list = ABSENT | NC_VARIABLE nelems [name nelems [dimid ...] att_list
                                            nc_type vsize begin ...]

Counts, lengths and dimension ids are 4-byte big-endian integers, 8-byte in
CDF-5; ``begin`` is 8 bytes in CDF-2 and CDF-5; names and values are padded
to 4 bytes.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import BinaryIO

from ...errors import InputError

NC_DIMENSION, NC_VARIABLE, NC_ATTRIBUTE = 0x0A, 0x0B, 0x0C
#: Bytes per value of each external type (NC_BYTE .. NC_DOUBLE; CDF-5 adds the rest).
TYPE_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}
#: netCDF's documented maxima (netcdf.h: NC_MAX_DIMS, NC_MAX_VARS, NC_MAX_ATTRS,
#: NC_MAX_NAME, NC_MAX_VAR_DIMS): real files stay far below them.
MAX_DIMS, MAX_VARS, MAX_ATTRS, MAX_NAME, MAX_VAR_DIMS = 1024, 8192, 8192, 256, 1024


class _Header:
    """Sequential reads of the header, each bounded by the bytes the file has."""

    def __init__(self, fh: BinaryIO, size: int, version: int) -> None:
        self.fh, self.size = fh, size
        self.wide = version == 5  # CDF-5: 8-byte counts
        self.pos = 4

    def _take(self, n: int, what: str) -> bytes:
        if n > self.size - self.pos:
            raise InputError(f"NetCDF header truncated in {what}: corrupt or truncated")
        data = self.fh.read(n)
        self.pos += n
        return data

    def int32(self, what: str) -> int:
        return int(struct.unpack(">i", self._take(4, what))[0])

    def wide_int(self, what: str) -> int:
        """A count, length or dimension id: 4 bytes, 8 in CDF-5."""
        return int(struct.unpack(">q", self._take(8, what))[0]) if self.wide else self.int32(what)

    def count(self, what: str, limit: int, each: int) -> int:
        """A non-negative count of items of at least ``each`` bytes, at most ``limit``."""
        n = self.wide_int(what)
        if n < 0 or n > limit or n * each > self.size - self.pos:
            raise InputError(
                f"NetCDF header claims {n:,} {what}, more than the file holds "
                f"or netCDF allows ({limit:,}): corrupt"
            )
        return n

    def skip(self, n: int, what: str) -> None:
        if n > self.size - self.pos:
            raise InputError(f"NetCDF header truncated in {what}: corrupt or truncated")
        self.fh.seek(n, 1)
        self.pos += n

    def name(self, what: str) -> None:
        n = self.count(f"characters in a {what} name", MAX_NAME, 1)
        if n == 0:
            raise InputError(f"NetCDF header has an empty {what} name: corrupt")
        self.skip(n + (-n % 4), f"a {what} name")

    def tag(self, expected: int, what: str) -> bool:
        """True for the list's tag, False for ABSENT (whose count must be zero)."""
        tag = self.int32(what)
        if tag == 0:
            if self.wide_int(what):
                raise InputError(f"NetCDF header's absent list of {what} has a count: corrupt")
            return False
        if tag != expected:
            raise InputError(f"NetCDF header has tag {tag:#x} where {what} belong: corrupt")
        return True

    def attributes(self, what: str) -> None:
        if not self.tag(NC_ATTRIBUTE, what):
            return
        for _ in range(self.count(what, MAX_ATTRS, 12)):
            self.name("attribute")
            size = self.nc_type("attribute")
            n = self.count("attribute values", self.size, size)
            self.skip(n * size + (-(n * size) % 4), "attribute values")

    def nc_type(self, what: str) -> int:
        code = self.int32(f"a {what} type")
        size = TYPE_SIZES.get(code) if self.wide or code <= 6 else None
        if size is None:
            raise InputError(f"NetCDF header gives a {what} the unknown type {code}: corrupt")
        return size


def check_classic_header(path: Path) -> None:
    """Refuse a classic NetCDF file whose header its bytes (or netCDF's maxima) cannot hold.

    Parameters
    ----------
    path : Path
        A file starting ``CDF`` followed by its version byte (1, 2 or 5).

    Raises
    ------
    InputError
        One line: what the header claims, and that the file is corrupt.
    """
    size = path.stat().st_size
    with open(path, "rb") as fh:
        magic = fh.read(4)
        if len(magic) < 4 or magic[:3] != b"CDF" or magic[3] not in (1, 2, 5):
            raise InputError("not a classic NetCDF file (CDF version 1, 2 or 5): corrupt")
        h = _Header(fh, size, magic[3])
        h.skip(8 if h.wide else 4, "numrecs")
        ndims = 0
        if h.tag(NC_DIMENSION, "dimensions"):
            ndims = h.count("dimensions", MAX_DIMS, 12 if not h.wide else 20)
            for _ in range(ndims):
                h.name("dimension")
                h.skip(8 if h.wide else 4, "a dimension length")
        h.attributes("global attributes")
        if h.tag(NC_VARIABLE, "variables"):
            wide_begin = magic[3] in (2, 5)
            for _ in range(h.count("variables", MAX_VARS, 24)):
                h.name("variable")
                for _ in range(h.count("dimensions of a variable", MAX_VAR_DIMS, 4)):
                    dimid = h.wide_int("a dimension id")
                    if not 0 <= dimid < ndims:
                        raise InputError(
                            f"NetCDF variable refers to dimension {dimid} of {ndims}: corrupt"
                        )
                h.attributes("variable attributes")
                h.nc_type("variable")
                h.skip((8 if h.wide else 4) + (8 if wide_begin else 4), "a variable's size and offset")
