"""A cloud read in chunks, never whole: NPY by memory map, LAS/LAZ by laspy's chunk iterator,
text by windows of the parser."""

from __future__ import annotations

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import TILE_CHUNK_POINTS

if cython.compiled:
    from cython.cimports.libc.math import isfinite
else:
    from math import isfinite
from ..errors import InputError


def chunks(path, size=TILE_CHUNK_POINTS):
    """The cloud's (n, 3) float64 rows, about ``size`` at a time: NPY by memory map, LAS/LAZ by
    laspy's chunk iterator, text by the parser's windows (about 30 bytes a point); other formats are
    read whole first (their readers have no chunks)."""
    from ..io.load import sniff
    from ..io.text import text_layout

    kind = sniff(path)
    if kind == "npy":
        yield from _npy_chunks(path, size)
    elif kind == "las":
        from ..io.las import las_chunks

        yield from las_chunks(path, size)
    elif kind == "text":
        from ..io.text_pieces import parse_chunks

        skip, delim, cols = text_layout(path)
        try:
            yield from parse_chunks(path, skip, delim, cols, 30 * size)
        except ValueError as exc:
            raise InputError(f"{path}: not a numeric x y z table that can be streamed ({exc})") from None
    else:
        from ..io.load import read_cloud

        a = read_cloud(path)
        for i in range(0, len(a), size):
            yield a[i : i + size]


def _npy_chunks(path, size):
    """An NPY file's rows read ``size`` at a time (read, not mapped: mapped pages count as memory)."""
    from numpy.lib import format as npf

    with open(path, "rb") as fh:
        try:
            version = npf.read_magic(fh)
            read = npf.read_array_header_1_0 if version == (1, 0) else npf.read_array_header_2_0
            shape, fortran, dtype = read(fh)
        except Exception as exc:
            raise InputError(f"{path}: unreadable NPY file ({exc})") from None
        if len(shape) != 2 or shape[1] < 3 or fortran or dtype.hasobject or dtype.names or dtype.kind not in "iuf":
            raise InputError(f"{path}: a tiled run reads C-ordered NPY arrays of (N, 3) numbers, got {dtype} {shape}")
        row = shape[1] * dtype.itemsize
        for i in range(0, shape[0], size):
            k = min(size, shape[0] - i)
            buf = fh.read(k * row)
            if len(buf) < k * row:
                raise InputError(f"{path}: the NPY file is truncated ({shape[0]:,} rows announced)")
            yield np.frombuffer(buf, dtype).reshape(k, shape[1])[:, :3].astype(np.float64, copy=False)


@cython.ccall
def _non_finite(c: cython.const[cython.double][:, :]) -> cython.Py_ssize_t:
    """How many rows of the (n, 3) chunk c hold a NaN or an infinity (one pass, on the cores)."""
    bad: cython.Py_ssize_t = 0
    p: cython.Py_ssize_t
    for p in prange(c.shape[0], nogil=True, schedule="static"):
        if not (isfinite(c[p, 0]) and isfinite(c[p, 1]) and isfinite(c[p, 2])):
            bad += 1
    return bad


def finite_rows(c):
    """The chunk's finite rows, and how many it dropped."""
    if _non_finite(c) == 0:
        return c, 0
    ok = np.isfinite(c).all(1)
    return c[ok], int((~ok).sum())
