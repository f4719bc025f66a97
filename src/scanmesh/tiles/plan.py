"""Step 1 of a tiled run: the survey of the whole cloud, streamed (its bounds, then the cells'
occupancy), and the tiles: blocks of whole start-grid rectangles sized for the memory budget."""

from __future__ import annotations

import math
from typing import NamedTuple

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import (
    CORNER_MARGIN,
    FINE_CELLS,
    MAX_GRID_SIDE,
    SEAM_STRIP_CELLS,
    TILE_BYTES_PER_POINT,
    TILE_MIN_POINTS,
    TILE_WORKER_BYTES,
)
from ..errors import InputError, ParameterError
from ..methods import METHODS
from ..stages.cells import bounds
from ..survey import Survey, default_cells, frame_of, grid_pad, grid_size, refuse_absurd_spread, start_lines
from .stream import chunks, finite_rows

if cython.compiled:
    from cython.cimports.scanmesh.stages.cells import cell_of
else:
    from ..stages.cells import cell_of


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
    if not (value > 0 and value < 2.0**63):  # inf and 1e400 included
        raise ParameterError(f"--memory must be a size between 1 byte and 8 EiB, got {text!r}")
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
    if nx * ny > MAX_GRID_SIDE:
        raise ParameterError(f"--tiles {text}: at most {MAX_GRID_SIDE:,} tiles")
    return nx, ny


@cython.ccall
def _count_cells(
    x: cython.const[cython.double][:],
    y: cython.const[cython.double][:],
    cx: cython.double,
    cy: cython.double,
    x0: cython.double,
    y0: cython.double,
    wx: cython.double,
    wy: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    counts: cython.longlong[:, ::1],
    chunks_: cython.Py_ssize_t,
) -> cython.void:
    """Add each point's cell (cells.Cells' rule) to counts (chunks_ x cells, summed by the caller)."""
    n: cython.Py_ssize_t = x.shape[0]
    step: cython.Py_ssize_t = (n + chunks_ - 1) // chunks_
    c: cython.Py_ssize_t
    p: cython.Py_ssize_t
    for c in prange(chunks_, nogil=True, schedule="static"):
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
        ncx, ncy, fx, fy = count_grids(fr, cells)
        occ, fine = np.zeros(ncx * ncy, np.int64), np.zeros(fx * fy, np.int64)
    for c in chunks(path):
        c, d = finite_rows(c)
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


def count_grids(fr, cells):
    """The survey's two count grids over the frame: the cells (--cells, or the default), whose
    occupancy gives the spacing as untiled, and the fine grid that sizes the tiles."""
    ncx, ncy = default_cells(fr.extent[:2]) if cells is None else cells_pair(cells)
    return (ncx, ncy, *_fine_cells(fr.extent))


def _header_box(path):
    """A LAS/LAZ file's bounds as its header states them (None for other formats, or a box a frame
    cannot be made of): the survey counts over it at once, and checks it against the points."""
    from ..io.load import sniff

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
    refuse_absurd_spread(s.sample, s.lo, s.hi)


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
    ncx, ncy, fx, fy = count_grids(fr, o.cells)
    occupied_area = np.count_nonzero(occ) * ((fr.hi[0] - fr.lo[0]) / ncx) * ((fr.hi[1] - fr.lo[1]) / ncy)
    spacing = float(np.sqrt(occupied_area / n))
    nsx, nsy = grid_size(fr, o.nseg, o.seg_length, occupied_area, n, check_memory=False)
    cap = tile_points(memory, workers)
    if tiles != (1, 1) and cap < TILE_MIN_POINTS:
        need = max(1, workers) * (TILE_WORKER_BYTES + TILE_MIN_POINTS * TILE_BYTES_PER_POINT)
        raise ParameterError(
            f"--memory {memory / 1e6:.0f} MB is too little for tiles: each of {max(1, workers)} workers needs "
            f"{TILE_WORKER_BYTES / 2**20:.0f} MiB of its own and room for a tile; give at least {need / 1e6:.0f} MB"
        )
    pad = grid_pad(o, meth, spacing)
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


def cells_pair(cells):
    from ..options import parse_pair

    return parse_pair(cells, "cells", int)


def _split(counts, k, least):
    """k + 1 grid-line indices cutting the per-column counts into k runs of about equal sums, each
    at least ``least`` columns (the caller makes sure k * least fits)."""
    cum = np.concatenate([[0], np.cumsum(counts)])
    n = len(counts)
    cuts, last, total = [0], 0, cum[len(cum) - 1]
    for i in range(1, k):
        j = int(np.searchsorted(cum, total * i / k))
        last = min(max(j, last + least), n - (k - i) * least)
        cuts.append(last)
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
