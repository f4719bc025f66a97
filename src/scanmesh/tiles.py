"""Tiled meshing on Dask: a cloud larger than memory, in tiles whose seams conform.

The data flow, every step on the coordinator streaming the input in chunks
(never the whole cloud in memory), the meshing on Dask workers:

1. survey: one pass for the bounds (for LAS/LAZ the header's, when the next
   pass finds them exact), one for the cells' occupancy; from them
   the frame, the point spacing and the start grid lines of the whole cloud,
   exactly what an untiled run computes (``pipeline.Survey``), and the tiles:
   blocks of whole grid rectangles sized for the memory budget;
2. bucket: a third pass writes each tile's points, and each seam strip's (the
   grid columns or rows on both sides of a seam), to temporary files;
3. seams: each seam is decided once, from the points on both sides of it: a
   strip of SEAM_STRIP_CELLS grid rectangles either side is meshed (our
   method without the optimise stage, no triangle crossing the seam line),
   and its vertices on the line, with their heights, are the seam.  Vertical
   seams first; a horizontal strip pins its crossings with them first, so a
   corner where four tiles meet has one height;
4. tiles: each tile is meshed with its seam vertices pinned on its outline
   and its seams locked (``pipeline.Seams``: no split, collapse or height
   move changes them), so two tiles meet on the same vertices and heights,
   and every point of a tile is still held within the precision by its own
   refinement (pins), like an untiled run;
5. merge: the tiles' vertices are welded where they are equal (the seams'
   are, bit for bit) and the facets written as one STL.

The points on a seam line itself are held by the seam's strip, whose mesh
has the seam's sides as sides.
"""

from __future__ import annotations

import dataclasses
import errno
import logging
import math
import os
import shutil
import tempfile
import time
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from . import stats as stats_mod
from .cells import bounds, cell_of, sort_plan
from .errors import InputError, NothingToMesh, ParameterError
from .grid import slab
from .pipeline import (
    METHODS,
    Options,
    Seams,
    Survey,
    Triangulation,
    _refuse_absurd_spread,
    _run,
    default_cells,
    frame_of,
    grid_size,
    line_heights,
    start_lines,
)
from .tolerances import (
    CORNER_MARGIN,
    FILL_CHUNKS,
    FINE_CELLS,
    GRID_PAD_SPACINGS,
    NUMBA_OPTS,
    PIECE_BLOCK,
    PIECE_STAGE,
    SEAM_STRIP_CELLS,
    TILE_BYTES_PER_POINT,
    TILE_CHUNK_POINTS,
    TILE_WORKER_BYTES,
)


class Tiling(NamedTuple):
    """The whole cloud's survey and its tiles: tile (a, b) spans grid columns cols[a]..cols[a+1]
    and rows rows[b]..rows[b+1]; a seam is an inner tile line."""

    survey: Survey
    cols: np.ndarray
    rows: np.ndarray
    points: int
    dropped: int


def parse_memory(text):
    """'4GB', '500MB', '2GiB', or bytes -> bytes."""
    if text is None:
        return None
    s = str(text).strip().upper().replace(" ", "")
    units = {"KB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12, "KIB": 2**10, "MIB": 2**20, "GIB": 2**30, "TIB": 2**40}
    for u in sorted(units, key=len, reverse=True):
        if s.endswith(u):
            s, scale = s[: -len(u)], units[u]
            break
    else:
        s, scale = s.rstrip("B"), 1.0
    try:
        value = float(s) * scale
    except ValueError:
        raise ParameterError(f"--memory must be like 4GB or 500MB, got {text!r}") from None
    if not value > 0:
        raise ParameterError(f"--memory must be > 0, got {text!r}")
    return int(value)


def parse_tiles(text):
    """'AUTO' -> None; 'NXxNY' -> (NX, NY)."""
    if text is None or str(text).strip().upper() == "AUTO":
        return None
    try:
        nx, ny = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ParameterError(f"--tiles must be AUTO or NXxNY, got {text!r}") from None
    if nx < 1 or ny < 1:
        raise ParameterError(f"--tiles must be >= 1 in each direction, got {text!r}")
    return nx, ny


# ---------------------------------------------------------------- reading in chunks


def chunks(path, size=TILE_CHUNK_POINTS):
    """The cloud's (n, 3) float64 rows, about ``size`` at a time: NPY by memory map, LAS/LAZ by
    laspy's chunk iterator, text by read_text's windows (about 30 bytes a point); other formats are
    read whole first (their readers have no chunks)."""
    from .read import _text_layout, sniff

    kind = sniff(path)
    if kind == "npy":
        yield from _npy_chunks(path, size)
    elif kind == "las":
        from .read_las import las_chunks

        yield from las_chunks(path, size)
    elif kind == "text":
        from .read_text import parse_chunks

        skip, delim, cols = _text_layout(path)
        try:
            yield from parse_chunks(path, skip, delim, cols, 30 * size)
        except ValueError as exc:
            raise InputError(f"{path}: not a numeric x y z table that can be streamed ({exc})") from None
    else:
        from .read import read_cloud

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


@njit(parallel=True, **NUMBA_OPTS)
def _non_finite(c):
    """How many rows of the (n, 3) chunk c hold a NaN or an infinity (one pass, on the cores)."""
    bad = 0
    for p in prange(c.shape[0]):
        if not (np.isfinite(c[p, 0]) and np.isfinite(c[p, 1]) and np.isfinite(c[p, 2])):
            bad += 1
    return bad


def _finite(c):
    """The chunk's finite rows, and how many it dropped."""
    if _non_finite(c) == 0:
        return c, 0
    ok = np.isfinite(c).all(1)
    return c[ok], int((~ok).sum())


@njit(parallel=True, **NUMBA_OPTS)
def _count_cells(x, y, cx, cy, x0, y0, wx, wy, nx, ny, counts, chunks_):
    """Add each point's cell (cells.Cells' rule) to counts (chunks_ x cells, summed by the caller)."""
    n = x.shape[0]
    step = (n + chunks_ - 1) // chunks_
    for c in prange(chunks_):
        for p in range(c * step, min(n, (c + 1) * step)):
            counts[c, cell_of(y[p] - cy, y0, wy, ny) * nx + cell_of(x[p] - cx, x0, wx, nx)] += 1


def _counts(c, fr, nx, ny):
    """Points of the chunk c per cell of an nx x ny grid over the frame's box (cells.Cells' rule)."""
    k = max(1, min(8, len(c) // 100000))
    part = np.zeros((k, nx * ny), np.int64)
    w = ((fr.hi[0] - fr.lo[0]) / nx, (fr.hi[1] - fr.lo[1]) / ny)
    _count_cells(c[:, 0], c[:, 1], fr.centre[0], fr.centre[1], fr.lo[0], fr.lo[1], w[0], w[1], nx, ny, part, k)
    return part.sum(0)


class _Scan(NamedTuple):
    """What one pass over the cloud finds: its finite points' bounds and count, the rows dropped, an
    even sample; and with a frame, the cells' counts and the fine counts over it."""

    lo: np.ndarray
    hi: np.ndarray
    n: int
    dropped: int
    sample: np.ndarray
    occ: np.ndarray | None
    fine: np.ndarray | None


def _scan(path, fr=None, cells=None):
    """One pass over the cloud at ``path``; with ``fr``, its cells' counts too (``cells``: the
    --cells option, None for the default)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    n, dropped, sample = 0, 0, []
    occ = fine = None
    if fr is not None:
        ncx, ncy, fx, fy = _count_grids(fr, cells)
        occ, fine = np.zeros(ncx * ncy, np.int64), np.zeros(fx * fy, np.int64)
    for c in chunks(path):
        c, d = _finite(c)
        dropped += d
        if not len(c):
            continue
        c_lo, c_hi = bounds(c)
        lo, hi = np.minimum(lo, c_lo), np.maximum(hi, c_hi)
        n += len(c)
        sample.append(c[:: max(1, len(c) // 20000)].copy())  # a view would keep the chunk
        if fr is not None:
            occ += _counts(c, fr, ncx, ncy)
            fine += _counts(c, fr, fx, fy)
    return _Scan(lo, hi, n, dropped, np.concatenate(sample) if sample else np.empty((0, 3)), occ, fine)


def _count_grids(fr, cells):
    """The survey's two count grids over the frame: the cells (--cells, or the default), whose
    occupancy gives the spacing as untiled, and the fine grid that sizes the tiles."""
    ncx, ncy = default_cells(fr.extent[:2]) if cells is None else _cells(cells)
    return (ncx, ncy, *_fine_cells(fr.extent))


def _header_box(path):
    """A LAS/LAZ file's bounds as its header states them (None for other formats, or a box a frame
    cannot be made of): the survey counts over it at once, and checks it against the points."""
    from .read import sniff

    if sniff(path) != "las":
        return None
    import laspy

    try:
        with laspy.open(path) as f:
            lo, hi = np.asarray(f.header.mins, np.float64), np.asarray(f.header.maxs, np.float64)
    except Exception:  # a damaged header: the passes over the points say what is wrong
        return None
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (hi[:2] > lo[:2]).all() and (hi >= lo).all()):
        return None
    return lo, hi


def _check_scan(path, s):
    if s.n < 3:
        raise InputError(f"{path}: {s.n} finite points; a mesh needs at least 3")
    extent = s.hi - s.lo
    if not (extent[0] > 0 and extent[1] > 0):
        raise InputError("all points lie on one line (or one point) in XY: nothing to triangulate")
    _refuse_absurd_spread(s.sample, s.lo, s.hi)


def survey_file(path, o, memory, tiles, workers):
    """Steps 1 of the module docstring: the whole cloud's Survey and its tiles. Two passes: the bounds,
    then the cells' counts over the frame they give; for LAS/LAZ the header's bounds stand for the
    first pass when the second finds them exact (else it runs again over the true ones)."""
    meth = METHODS[o.method]
    box = _header_box(path)
    s = None if box is not None else _scan(path)
    for _ in range(2):
        if s is not None:  # the points' own bounds
            _check_scan(path, s)
            box = s.lo, s.hi
        fr = frame_of(box[0], box[1], o.precision, o.origin)
        s = _scan(path, fr, o.cells)
        if np.array_equal(s.lo, box[0]) and np.array_equal(s.hi, box[1]):
            break
    else:
        raise InputError(f"{path}: the file changed while it was read")
    _check_scan(path, s)
    n, dropped, occ, fine = s.n, s.dropped, s.occ, s.fine
    ncx, ncy, fx, fy = _count_grids(fr, o.cells)
    occupied_area = np.count_nonzero(occ) * ((fr.hi[0] - fr.lo[0]) / ncx) * ((fr.hi[1] - fr.lo[1]) / ncy)
    spacing = float(np.sqrt(occupied_area / n))
    nsx, nsy = grid_size(fr, o.nseg, o.seg_length, occupied_area, n, check_memory=False)
    cap = tile_points(memory, workers)
    pad = GRID_PAD_SPACINGS * spacing if meth.pins else 0.0
    while True:
        gx, gy = start_lines(fr, nsx, nsy, pad)
        per = _per_rectangle(fine.reshape(fy, fx), fr, gx, gy)
        # a corner's patch is 2 x 2 rectangles, a seam's strip 2 * SEAM_STRIP_CELLS wide: both must fit
        if tiles == (1, 1) or per.max() <= cap / CORNER_MARGIN or o.nseg is not None:
            break
        grow = math.ceil(math.sqrt(per.max() * CORNER_MARGIN / cap))
        nsx, nsy = nsx * grow, nsy * grow  # the start grid's guess, finer: ours barely depends on it
    if tiles != (1, 1) and per.max() > cap / CORNER_MARGIN:
        raise ParameterError(
            f"--nseg {nsx}x{nsy}: a start-grid rectangle holds up to {per.max():,} points, more than a seam's "
            f"strip may hold in --memory; use a finer --nseg (or leave it out)"
        )
    sv = Survey(fr, spacing, occupied_area, n, gx, gy)
    cols, rows = plan_tiles(per, tiles, memory, workers)
    return Tiling(sv, cols, rows, n, dropped)


def _fine_cells(extent):
    """The count grid that sizes tiles: FINE_CELLS along the longer side."""
    long_side = max(extent[0], extent[1])
    return max(1, round(FINE_CELLS * extent[0] / long_side)), max(1, round(FINE_CELLS * extent[1] / long_side))


def _per_rectangle(fine, fr, gx, gy):
    """Points per start-grid rectangle (rows x columns), each fine cell's count at its centre."""
    fy, fx = fine.shape
    cx = fr.lo[0] + (fr.hi[0] - fr.lo[0]) / fx * (np.arange(fx) + 0.5)
    cy = fr.lo[1] + (fr.hi[1] - fr.lo[1]) / fy * (np.arange(fy) + 0.5)
    ci = np.clip(np.searchsorted(gx, cx, "right") - 1, 0, len(gx) - 2)
    cj = np.clip(np.searchsorted(gy, cy, "right") - 1, 0, len(gy) - 2)
    per = np.zeros((len(gy) - 1, len(gx) - 1), np.int64)
    np.add.at(per, (np.repeat(cj, fx), np.tile(ci, fy)), fine.ravel())
    return per


def tile_points(memory, workers):
    """The points one tile may hold: a worker's share of the budget, less its own, at TILE_BYTES_PER_POINT."""
    budget = (memory or 4 * 10**9) / max(1, workers) - TILE_WORKER_BYTES
    return max(1.0, budget / TILE_BYTES_PER_POINT)


def _cells(cells):
    from .pipeline import _pair

    return _pair(cells, "cells", int)


def _split(counts, k, least):
    """k + 1 grid-line indices cutting the per-column counts into k runs of about equal sums, each
    at least ``least`` columns (the caller makes sure k * least fits)."""
    cum = np.concatenate([[0], np.cumsum(counts)])
    n = len(counts)
    cuts = [0]
    for i in range(1, k):
        j = int(np.searchsorted(cum, cum[-1] * i / k))
        cuts.append(min(max(j, cuts[-1] + least), n - (k - i) * least))
    cuts.append(n)
    return np.array(cuts)


def plan_tiles(per, tiles, memory, workers):
    """Tile lines (grid-line indices along x and y) for ``per`` (points per grid rectangle, rows x
    columns): NXxNY as asked, or (AUTO) the fewest tiles whose largest fits the memory budget with
    ``workers`` tiles meshed at once. Every tile is at least 2 * SEAM_STRIP_CELLS rectangles wide."""
    nsy, nsx = per.shape
    least = 2 * SEAM_STRIP_CELLS  # narrower, a tile would be mostly its seams' strips
    most_x, most_y = max(1, nsx // least), max(1, nsy // least)
    if tiles is not None:
        nx, ny = tiles
        if nx > most_x or ny > most_y:
            raise ParameterError(
                f"--tiles {nx}x{ny} on a {nsx}x{nsy} grid: a tile must span at least {2 * SEAM_STRIP_CELLS} "
                f"grid rectangles each way (at most {most_x}x{most_y} tiles); use fewer tiles or a finer --nseg"
            )
        return _split(per.sum(0), nx, least), _split(per.sum(1), ny, least)
    cap = tile_points(memory, workers)
    total = per.sum()
    k = max(1, math.ceil(total / cap))
    while True:
        aspect = nsx / nsy
        nx = min(most_x, max(1, round(math.sqrt(k * aspect))))
        ny = min(most_y, max(1, math.ceil(k / nx)))
        cols, rows = _split(per.sum(0), nx, least), _split(per.sum(1), ny, least)
        biggest = max(per[rows[b] : rows[b + 1], cols[a] : cols[a + 1]].sum() for a in range(nx) for b in range(ny))
        if biggest <= cap:
            return cols, rows
        if nx == most_x and ny == most_y:
            raise ParameterError(
                f"the memory budget holds about {cap:,.0f} points a tile and the {nsx}x{nsy} grid cannot be cut "
                f"finer than {nx}x{ny} tiles ({biggest:,} points in the largest): raise --memory or --nseg"
            )
        k = max(k + 1, int(k * 1.25))


# ---------------------------------------------------------------- bucketing


class Part(NamedTuple):
    """A piece of the work: its points' file, its start-grid columns and rows (lo, hi), its seam lines
    (centred x0, x1, y0, y1; NaN: none)."""

    name: str
    cols: tuple
    rows: tuple
    lines: tuple


NAN = float("nan")


def parts(sv, cols, rows, folder):
    """The pieces of step 3 and 4: corners (k, j): the 2 x 2 rectangles around the crossing of inner
    tile lines cols[k] and rows[j]; vertical seam segments (k, b): SEAM_STRIP_CELLS columns either
    side of cols[k] along tile row b; horizontal ones (j, a); and the tiles (a, b)."""
    nx, ny = len(cols) - 1, len(rows) - 1
    nsx, nsy = len(sv.gx) - 1, len(sv.gy) - 1
    w = SEAM_STRIP_CELLS
    f = os.path.join
    corners = {
        (k, j): Part(
            f(folder, f"corner_{k}_{j}.bin"),
            (cols[k] - 1, cols[k] + 1),
            (rows[j] - 1, rows[j] + 1),
            (sv.gx[cols[k]], NAN, sv.gy[rows[j]], NAN),
        )
        for k in range(1, nx)
        for j in range(1, ny)
    }
    vertical = {
        (k, b): Part(
            f(folder, f"vseam_{k}_{b}.bin"),
            (max(0, cols[k] - w), min(nsx, cols[k] + w)),
            (rows[b], rows[b + 1]),
            (sv.gx[cols[k]], NAN, NAN, NAN),
        )
        for k in range(1, nx)
        for b in range(ny)
    }
    horizontal = {
        (j, a): Part(
            f(folder, f"hseam_{j}_{a}.bin"),
            (cols[a], cols[a + 1]),
            (max(0, rows[j] - w), min(nsy, rows[j] + w)),
            (NAN, NAN, sv.gy[rows[j]], NAN),
        )
        for j in range(1, ny)
        for a in range(nx)
    }
    tiles = {}
    for b in range(ny):
        for a in range(nx):
            x0, x1, y0, y1 = sv.gx[cols[a]], sv.gx[cols[a + 1]], sv.gy[rows[b]], sv.gy[rows[b + 1]]
            lines = (x0 if a > 0 else NAN, x1 if a < nx - 1 else NAN, y0 if b > 0 else NAN, y1 if b < ny - 1 else NAN)
            tiles[(a, b)] = Part(f(folder, f"tile_{a}_{b}.bin"), (cols[a], cols[a + 1]), (rows[b], rows[b + 1]), lines)
    return corners, vertical, horizontal, tiles


def _near(lines, width, n):
    """For each of n grid columns (or rows): the index k of the line lines[k] it lies within ``width``
    of (columns lines[k] - width .. lines[k] + width - 1), or -1."""
    out = np.full(n, -1, np.int64)
    for k, c in enumerate(lines):
        out[max(0, c - width) : min(n, c + width)] = k
    return out


@njit(parallel=True, **NUMBA_OPTS)
def _piece_keys(x, y, cx, cy, gx, gy, nx, ny, tcol, trow, vk, hk, ck, cr, keys):
    """Each point's pieces, from its start-grid rectangle (i, j), of nx x ny tiles: keys[0] its tile,
    keys[1] its vertical seam strip, keys[2] its horizontal one, keys[3] its corner patch (-1: none)."""
    for p in prange(x.shape[0]):
        i = slab(x[p] - cx, gx)
        j = slab(y[p] - cy, gy)
        keys[0, p] = trow[j] * nx + tcol[i]
        keys[1, p] = vk[i] * ny + trow[j] if vk[i] >= 0 else -1
        keys[2, p] = hk[j] * nx + tcol[i] if hk[j] >= 0 else -1
        keys[3, p] = ck[i] * (ny - 1) + cr[j] if ck[i] >= 0 and cr[j] >= 0 else -1


@njit(parallel=True, **NUMBA_OPTS)
def _group_rows(key, nkeys, c, out):
    """The rows of c whose key is >= 0 into out, grouped by key, in input order within a group
    (cells.sort_plan in FILL_CHUNKS slices, filled on the cores); returns the groups' starts (nkeys + 1)."""
    n = key.shape[0]
    step = (n + FILL_CHUNKS - 1) // FILL_CHUNKS
    start, at = sort_plan(key, nkeys, FILL_CHUNKS)
    for s in prange(FILL_CHUNKS):
        for p in range(s * step, min(n, (s + 1) * step)):
            k = key[p]
            if k >= 0:
                i = at[s, k]
                at[s, k] = i + 1
                out[i, 0], out[i, 1], out[i, 2] = c[p, 0], c[p, 1], c[p, 2]
    return start


class _Stage:
    """One buffer aligned for direct writes, shared by the piece files of a bucket pass."""

    def __init__(self, size=PIECE_STAGE):
        raw = np.empty(size + PIECE_BLOCK, np.uint8)
        at = -raw.ctypes.data % PIECE_BLOCK
        self.buf = raw[at : at + size]


class _PieceFile:
    """A piece's temporary file, appended to: past the page cache in whole blocks where the system
    allows it (O_DIRECT), the last short block padded and the file cut back to its length on close;
    a plain buffered file elsewhere, or from the first direct write the file system refuses."""

    def __init__(self, name, stage):
        self.name, self.stage, self.size = name, stage, 0
        self.carry = b""  # the bytes past the last whole block written
        self.fd, self.fh = -1, None
        try:
            self.fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_DIRECT, 0o600)
        except (AttributeError, OSError):  # no O_DIRECT here (macOS, Windows) or not on this file system
            self.fh = open(name, "wb")  # noqa: SIM115 (closed by close())

    def write(self, data):
        data = memoryview(data).cast("B")
        self.size += len(data)
        buf, at = self.stage.buf, 0
        while self.fh is None and at < len(data):
            n = len(self.carry)
            take = min(len(data) - at, len(buf) - n)
            whole = (n + take) // PIECE_BLOCK * PIECE_BLOCK
            if whole == 0:  # less than a block in all: kept for the next write
                self.carry += bytes(data[at : at + take])
                return
            buf[:n] = np.frombuffer(self.carry, np.uint8)
            buf[n:whole] = np.frombuffer(data[at : at + whole - n], np.uint8)
            self.carry = b""
            at += whole - n
            self._direct(buf[:whole])
        if self.fh is not None:
            self.fh.write(data[at:])

    def _direct(self, block):
        try:
            if os.write(self.fd, block) != len(block):
                raise OSError(errno.EIO, f"{self.name}: a short write")
            return
        except OSError as exc:
            if exc.errno != errno.EINVAL:  # a full disk and the like are errors; EINVAL: no direct I/O
                raise
        os.close(self.fd)  # on as a buffered file after the whole blocks written
        self.fd = -1
        self.fh = open(self.name, "r+b")  # noqa: SIM115 (closed by close())
        self.fh.seek(0, os.SEEK_END)
        self.fh.write(block)

    def close(self):
        if self.fh is None and self.carry:
            pad = self.stage.buf[:PIECE_BLOCK]
            pad[: len(self.carry)] = np.frombuffer(self.carry, np.uint8)
            pad[len(self.carry) :] = 0
            self.carry = b""
            self._direct(pad)
        if self.fh is None:
            os.ftruncate(self.fd, self.size)
            os.close(self.fd)
        else:
            self.fh.write(self.carry)
            self.fh.truncate(self.size)
            self.fh.close()


def _write_groups(files, names, key, c, out, stage):
    """Append each group of rows of c (key >= 0 names the group's file in ``names``) to its file;
    ``out``: room for the rows, grouped there first."""
    start = _group_rows(key, len(names), c, out)
    for k in np.flatnonzero(np.diff(start)):
        name = names[k]
        if name not in files:
            files[name] = _PieceFile(name, stage)
        files[name].write(out[start[k] : start[k + 1]])


def bucket(path, tiling, folder):
    """Step 2: every finite point appended (raw float64 x, y, z) to the file of each piece it lies in
    (its tile, and the seam segments and corners whose rectangles hold it)."""
    sv, cols, rows = tiling.survey, tiling.cols, tiling.rows
    nx, ny = len(cols) - 1, len(rows) - 1
    nsx, nsy = len(sv.gx) - 1, len(sv.gy) - 1
    corners, vertical, horizontal, tiles = pieces = parts(sv, cols, rows, folder)
    tcol, trow = np.repeat(np.arange(nx), np.diff(cols)), np.repeat(np.arange(ny), np.diff(rows))
    # which inner line (1 .. n-1) a column or row is near, for the strips and the corners
    vk, hk = _near(cols[1:-1], SEAM_STRIP_CELLS, nsx), _near(rows[1:-1], SEAM_STRIP_CELLS, nsy)
    ck, cr = _near(cols[1:-1], 1, nsx), _near(rows[1:-1], 1, nsy)
    names = [
        [tiles[(a, b)].name for b in range(ny) for a in range(nx)],
        [vertical[(k, b)].name for k in range(1, nx) for b in range(ny)],
        [horizontal[(j, a)].name for j in range(1, ny) for a in range(nx)],
        [corners[(k, j)].name for k in range(1, nx) for j in range(1, ny)],
    ]
    files, stage = {}, _Stage()
    centre = sv.frame.centre
    keys = out = np.empty((0, 3))
    try:
        for c in chunks(path):
            c, _ = _finite(c)
            if not len(c):
                continue
            if len(out) < len(c):  # room for a chunk's keys and grouped rows, made once
                keys, out = np.empty((4, len(c)), np.int64), np.empty((len(c), 3))
            key4 = keys[:, : len(c)]
            _piece_keys(c[:, 0], c[:, 1], centre[0], centre[1], sv.gx, sv.gy, nx, ny, tcol, trow, vk, hk, ck, cr, key4)
            for key, group in zip(key4, names, strict=True):
                _write_groups(files, group, key, c, out, stage)
    finally:
        for fh in files.values():
            fh.close()
    return pieces


def _load(name):
    if not os.path.exists(name):
        return np.empty((0, 3))
    return np.fromfile(name, dtype=np.float64).reshape(-1, 3)


# ---------------------------------------------------------------- the pieces (run on the workers)


def _sub(sv, p):
    return sv._replace(gx=sv.gx[p.cols[0] : p.cols[1] + 1], gy=sv.gy[p.rows[0] : p.rows[1] + 1])


def _share_cores(threads):
    """numba's threads for this task (the calling thread's own setting): a worker's share of the
    machine's cores, so workers that each run a thread per core do not oversubscribe them (the
    kernels launched often, coarsening's batches, then wait on descheduled threads)."""
    if threads:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def mesh_seam(p, sv, o, pins, threads=None):
    """Step 3: a corner's patch or a seam segment's strip meshed by our method without the optimise
    stage (no triangle crosses its seam lines), ``pins`` (centred x, y, z) pinned first; returns its
    vertices on its seam lines (centred x, y, z). Without points to mesh, the start grid's vertices on
    the lines, at heights interpolated between the pins (0 without any), so both sides still agree.
    ``threads``: numba's threads for it (_share_cores)."""
    _share_cores(threads)
    cloud = _load(p.name)
    meth = dataclasses.replace(METHODS[o.method], optimise=())
    seams = Seams(p.lines, pins, False)
    part = _sub(sv, p)
    if len(cloud) >= 3:
        try:
            return _run(cloud, 0, o, None, part=part, seams=seams, meth=meth).seam
        except NothingToMesh:
            pass
    x0, _, y0, _ = p.lines
    xy = []
    if x0 == x0:
        xy.append(np.column_stack([np.full(len(part.gy), x0), part.gy]))
    if y0 == y0:
        xy.append(np.column_stack([part.gx, np.full(len(part.gx), y0)]))
    xy = np.unique(np.concatenate(xy), axis=0)
    return np.column_stack([xy, line_heights(xy, pins)])


def mesh_tile(p, sv, o, xyz, threads=None):
    """Step 4: one tile with its seam vertices pinned and its seams locked; returns its
    Triangulation (None when it holds too few points to mesh)."""
    _share_cores(threads)
    cloud = _load(p.name)
    if len(cloud) < 3:
        return None
    try:
        return _run(cloud, 0, o, None, part=_sub(sv, p), seams=Seams(p.lines, xyz, True))
    except NothingToMesh:
        return None  # a tile of a few stray points


# ---------------------------------------------------------------- coordinating


def _client(scheduler, workers, processes):
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    # the memory budget is kept by the tile sizes: Dask's own limit would restart a busy worker
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=processes,
        memory_limit=0,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def triangulate_tiled(
    path, o, tiles=None, memory=None, scheduler=None, workers=None, processes=True, progress=None, folder=None
):
    """Mesh the cloud at ``path`` in tiles on Dask (see the module docstring); returns a Triangulation
    whose stats cover the whole cloud (``stats.tiles`` lists each tile's)."""
    t0 = time.perf_counter()
    workers = workers or os.cpu_count() or 1
    seconds = {}
    tiling = survey_file(path, o, memory, tiles, workers)
    sv, cols, rows = tiling.survey, tiling.cols, tiling.rows
    nx, ny = len(cols) - 1, len(rows) - 1
    seconds["survey"] = time.perf_counter() - t0
    if progress:
        progress("tiles", tiles=(nx, ny), points=tiling.points)
    folder = tempfile.mkdtemp(prefix="scanmesh-tiles-", dir=folder)
    try:
        t = time.perf_counter()
        pieces = bucket(path, tiling, folder)
        seconds["bucket"] = time.perf_counter() - t
        t = time.perf_counter()
        client, cluster = _client(scheduler, workers, processes)
        try:
            # a local cluster's workers share this machine's cores; a real cluster's keep their own
            threads = None if scheduler else max(1, (os.cpu_count() or 1) // workers)
            results = _mesh_parts(client, pieces, sv, o, cols, rows, threads)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        seconds["mesh"] = time.perf_counter() - t
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    t = time.perf_counter()
    result = merge(results, tiling, o, seconds)
    seconds["merge"] = time.perf_counter() - t
    result.stats.stage_seconds = dict(seconds)
    result.stats.seconds = time.perf_counter() - t0
    return result


def _mesh_parts(client, pieces, sv, o, cols, rows, threads=None):
    """Steps 3 and 4 on the cluster: the corners, then every seam segment pinned at its corners, then
    the tiles pinned on their seams; returns the tiles' Triangulations. ``threads``: numba's threads
    per task (None: the workers' own)."""
    corners, vertical, horizontal, tiles = pieces
    none = np.empty((0, 3))
    futures = {key: client.submit(mesh_seam, p, sv, o, none, threads, pure=False) for key, p in corners.items()}
    corner_z = {}
    for key, xyz in zip(futures, client.gather(list(futures.values())), strict=True):
        p = corners[key]
        at = xyz[(xyz[:, 0] == p.lines[0]) & (xyz[:, 1] == p.lines[2])]
        corner_z[key] = at[0] if len(at) else np.array([p.lines[0], p.lines[2], 0.0])

    def pins(*keys):
        got = [corner_z[k] for k in keys if k in corner_z]
        return np.array(got) if got else none

    seg = {}
    for (k, b), p in vertical.items():
        seg["v", k, b] = client.submit(mesh_seam, p, sv, o, pins((k, b), (k, b + 1)), threads, pure=False)
    for (j, a), p in horizontal.items():
        seg["h", j, a] = client.submit(mesh_seam, p, sv, o, pins((a, j), (a + 1, j)), threads, pure=False)
    seam = dict(zip(seg, client.gather(list(seg.values())), strict=True))
    futures = []
    for (a, b), p in tiles.items():
        xyz = [seam[key] for key in (("v", a, b), ("v", a + 1, b), ("h", b, a), ("h", b + 1, a)) if key in seam]
        xyz = np.unique(np.concatenate(xyz), axis=0) if xyz else none
        futures.append(client.submit(mesh_tile, p, sv, o, xyz, threads, pure=False))
    return client.gather(futures)


def merge(results, tiling, o, seconds):
    """Step 5: one Triangulation of the tiles, the equal vertices welded (in sorted order: the same
    input gives the same bytes)."""
    parts = [r for r in results if r is not None]
    if not parts:
        raise InputError("no tile holds 3 points off one line: nothing to triangulate")
    verts = np.concatenate([r.vertices for r in parts])
    offset = np.cumsum([0] + [len(r.vertices) for r in parts])
    tris = np.concatenate([r.triangles + offset[i] for i, r in enumerate(parts)])
    vertices, inverse = np.unique(verts, axis=0, return_inverse=True)
    triangles = inverse.reshape(-1)[tris]
    st = [r.stats for r in parts]
    s = dataclasses.replace(st[0])
    s.points = tiling.points
    s.points_dropped_nonfinite = tiling.dropped
    for name in (
        "points_covered",
        "quality_filtered",
        "unreachable_triangles",
        "unreachable_points",
        "non_height_field_points",
        "outlier_points",
        "named_points_removed",
        "pinned_points",
        "collapsed_edges",
        "flipped_edges",
        "height_moves",
        "regular_triangles",
        "splits_refused",
    ):
        setattr(s, name, int(sum(getattr(x, name) for x in st)))
    for name in ("error", "ratio_height_max", "unreachable_max_error", "named_max_error", "noise_rms"):
        setattr(s, name, float(max(getattr(x, name) for x in st)))
    s.supported_precision = float(max(x.supported_precision for x in st))
    s.precision_below_noise = any(x.precision_below_noise for x in st)
    s.triangle_cap_reached = any(x.triangle_cap_reached for x in st)
    s.points_uncovered = s.points - s.points_covered
    s.covered_fraction = s.points_covered / s.points
    s.triangles, s.vertices = len(triangles), len(vertices)
    s.precision_met = bool(
        all(x.error <= x.precision for x in st) and s.covered_fraction >= stats_mod.MIN_COVERED_FRACTION
    )
    s.splits = {k: int(sum(x.splits.get(k, 0) for x in st)) for k in st[0].splits}
    s.rounds = []
    s.bbox_min = [float(v) for v in tiling.survey.frame.pmin]
    s.bbox_max = [float(v) for v in tiling.survey.frame.pmax]
    s.point_spacing = tiling.survey.spacing
    s.holes_opened = s.gaps_meshed = s.gap_widest = s.trimmed_triangles = None
    s.parameters = dict(st[0].parameters, nseg=[len(tiling.survey.gx) - 1, len(tiling.survey.gy) - 1])
    s.tiles = [
        dict(tile=i, points=x.points, triangles=x.triangles, error=x.error, seconds=round(x.seconds, 3))
        for i, x in enumerate(st)
    ]
    return Triangulation(vertices, triangles.reshape(-1, 3), s)


TILED_OPTIONS = (
    "precision",
    "cells",
    "nseg",
    "seg_length",
    "area_min",
    "percent_subd",
    "ratio_height",
    "origin",
    "method",
    "min_hole",
)  # of triangulate's keywords, the ones a tiled run takes (the rest need the whole cloud at once)


def tiled_options(**kw):
    """Options for triangulate_tiled from triangulate's keywords (the others at triangulate's defaults)."""
    from .pipeline import triangulate

    unknown = set(kw) - set(TILED_OPTIONS)
    if unknown:
        raise ParameterError(f"a tiled run does not take {', '.join(sorted(unknown))}")
    base = {k: v for k, v in triangulate.__kwdefaults__.items() if k in Options._fields}
    base["precision"] = triangulate.__defaults__[0]
    base.update(kw)
    if base["method"] != "ours":
        raise ParameterError("--tiles meshes with our method only (the paper's has no seams to keep)")
    return Options(**base)
