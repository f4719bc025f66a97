"""Stage: cells. Bucket the cloud into n_x x n_y rectangular XY cells (paper 3.1).

The result is a counting sort: ``cell_pts[cell_start[c]:cell_start[c+1]]``
are the indices of the points in cell ``c = j * n_x + i``.  The grid stage
then tests each triangle only against the points of the cells it overlaps.
The cells also give the noise estimate (``noise_estimate``): quadratic
surfaces fitted to patches of neighbouring cells.
"""

import math
from typing import NamedTuple

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import COARSE_CELL_POINTS, FILL_CHUNKS, SPARSE_SAMPLE

if cython.compiled:
    from cython.cimports.libc.math import fabs, sqrt
else:
    from math import fabs, sqrt

index = cython.fused_type(cython.int, cython.longlong)  # point and cell indices: int32 unless past 2**31


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def cell_of(v: cython.double, lo: cython.double, width: cython.double, n: cython.Py_ssize_t) -> cython.Py_ssize_t:
    """Index of the cell holding coordinate v (the last cell is closed)."""
    i = cython.cast(cython.Py_ssize_t, (v - lo) / width)
    if i < 0:
        return 0
    if i >= n:
        return n - 1
    return i


def bounds(cloud):
    """(min, max) of an (N, 3) cloud in one pass, in FILL_CHUNKS slices on the cores (numpy's axis-0
    reductions stride through it); min and max are exact, so any thread count gives the same."""
    n = len(cloud)
    chunks = max(1, min(FILL_CHUNKS, n))
    lo, hi = np.empty((chunks, 3)), np.empty((chunks, 3))
    _bounds(np.asarray(cloud, np.float64), chunks, lo, hi)
    return lo.min(axis=0), hi.max(axis=0)


@cython.ccall
def _bounds(
    cloud: cython.const[cython.double][:, :],
    chunks: cython.Py_ssize_t,
    lo: cython.double[:, ::1],
    hi: cython.double[:, ::1],
) -> cython.void:
    n: cython.Py_ssize_t = cloud.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    c: cython.Py_ssize_t
    p: cython.Py_ssize_t
    k: cython.int
    for c in prange(chunks, nogil=True, schedule="static"):
        a = min(n - 1, c * step)
        for k in range(3):
            lo[c, k] = cloud[a, k]
            hi[c, k] = cloud[a, k]
        for p in range(a + 1, min(n, (c + 1) * step)):
            for k in range(3):
                v = cloud[p, k]
                if v < lo[c, k]:
                    lo[c, k] = v
                elif v > hi[c, k]:
                    hi[c, k] = v


def sort_plan(key, nkeys, chunks):
    """A counting sort of ``key`` (values in [0, nkeys); an item whose key is negative is left out) in
    ``chunks`` contiguous slices of the input, counted on the cores: (start, at), key k's items at
    [start[k], start[k + 1]) and slice c's first one at at[c, k], after the earlier slices' ones.
    Filling slice by slice from ``at`` keeps each key's items in input order whatever the number of
    threads."""
    at = np.zeros((chunks, nkeys), np.int64)
    start = np.zeros(nkeys + 1, np.int64)
    _sort_plan(key, nkeys, chunks, at, start)
    return start, at


def _sort_plan(
    key: cython.const[index][::1],
    nkeys: cython.Py_ssize_t,
    chunks: cython.Py_ssize_t,
    at: cython.longlong[:, ::1],
    start: cython.longlong[::1],
) -> cython.void:
    n: cython.Py_ssize_t = key.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    c: cython.Py_ssize_t
    p: cython.Py_ssize_t
    for c in prange(chunks, nogil=True, schedule="static"):
        for p in range(c * step, min(n, (c + 1) * step)):
            if key[p] >= 0:
                at[c, key[p]] += 1
    plan_places(at, start)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def plan_places(at: cython.longlong[:, ::1], start: cython.longlong[::1]) -> cython.void:
    """The counted plan's places: key k's items at [start[k], start[k + 1]), and at[c, k] (slice c's
    count of key k) made the first place of slice c's items of key k, after the earlier slices'
    (input order within a key)."""
    s: cython.longlong = 0
    k: cython.Py_ssize_t
    c: cython.Py_ssize_t
    for k in range(at.shape[1]):
        start[k] = s
        for c in range(at.shape[0]):
            m = at[c, k]
            at[c, k] = s
            s += m
    start[at.shape[1]] = s


def _bucket(x, y, cx, cy, x0, y0, wx, wy, nx, ny, pts):
    """The points by cell (sort_plan in FILL_CHUNKS slices, filled on the cores); returns the starts."""
    n = len(x)
    nc = nx * ny
    chunks = max(1, min(FILL_CHUNKS, n // max(nc, 1)))
    cell = np.empty(n, np.int32)
    _cells_of(x, y, cx, cy, x0, y0, wx, wy, nx, ny, cell)
    start, at = sort_plan(cell, nc, chunks)
    _fill(cell, chunks, at, pts)
    return start


def every_cell_holds(x, y, centre, lo, hi, nx, ny):
    """Whether each of the nx x ny cells over [lo, hi] (centred) holds at least one point."""
    cell = np.empty(len(x), np.int32)
    _cells_of(x, y, centre[0], centre[1], lo[0], lo[1], (hi[0] - lo[0]) / nx, (hi[1] - lo[1]) / ny, nx, ny, cell)
    return bool(np.all(np.bincount(cell, minlength=nx * ny)))


@cython.ccall
def _cells_of(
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
    cell: cython.int[::1],
) -> cython.void:
    p: cython.Py_ssize_t
    for p in prange(x.shape[0], nogil=True, schedule="static"):
        cell[p] = cell_of(y[p] - cy, y0, wy, ny) * nx + cell_of(x[p] - cx, x0, wx, nx)


def _fill(
    cell: cython.int[::1], chunks: cython.Py_ssize_t, at: cython.longlong[:, ::1], pts: index[::1]
) -> cython.void:
    n: cython.Py_ssize_t = cell.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    c: cython.Py_ssize_t
    p: cython.Py_ssize_t
    for c in prange(chunks, nogil=True, schedule="static"):
        for p in range(c * step, min(n, (c + 1) * step)):
            k = cell[p]
            pts[at[c, k]] = p
            at[c, k] += 1


class Cells:
    """Points bucketed into XY cells; ``lo``/``width`` are in centred coordinates."""

    def __init__(self, x, y, centre, lo, hi, nx, ny):
        self.nx, self.ny = nx, ny
        self.lo = lo
        self.width = ((hi[0] - lo[0]) / nx, (hi[1] - lo[1]) / ny)
        self.pts = np.empty(len(x), np.int32 if len(x) < 2**31 else np.int64)
        self.start = _bucket(x, y, centre[0], centre[1], lo[0], lo[1], self.width[0], self.width[1], nx, ny, self.pts)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _solve6(a: cython.double[:, ::1], b: cython.double[::1]) -> cython.bint:
    """Solve the 6x6 system a x = b in place by Gaussian elimination; False when singular."""
    n: cython.int = 6
    col: cython.int
    r: cython.int
    k: cython.int
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if fabs(a[r, col]) > fabs(a[piv, col]):
                piv = r
        if fabs(a[piv, col]) <= 1e-12 * (fabs(a[0, 0]) + 1e-300):
            return False
        for k in range(n):
            a[col, k], a[piv, k] = a[piv, k], a[col, k]
        b[col], b[piv] = b[piv], b[col]
        for r in range(col + 1, n):
            f = a[r, col] / a[col, col]
            for k in range(col, n):
                a[r, k] -= f * a[col, k]
            b[r] -= f * b[col]
    for col in range(n - 1, -1, -1):
        s = b[col]
        for k in range(col + 1, n):
            s -= a[col, k] * b[k]
        b[col] = s / a[col, col]
    return True


def patch_noise(
    x: cython.const[cython.double][:],
    y: cython.const[cython.double][:],
    z: cython.const[cython.double][:],
    centre: cython.const[cython.double][:],
    cstart: cython.const[cython.longlong][::1],
    cpts: cython.const[index][::1],
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    g: cython.Py_ssize_t,
    stride: cython.Py_ssize_t,
    cap: cython.Py_ssize_t,
    min_points: cython.Py_ssize_t,
    out: cython.double[::1],
) -> cython.Py_ssize_t:
    """RMS residual of a quadratic surface over patches of g x g cells (every ``stride``-th patch).

    At most ``cap`` points of a patch are used, spread over its cells.
    Writes one value per patch examined into ``out`` (NaN when the patch has
    fewer than ``min_points`` points or they do not span a quadratic); returns
    how many were written.
    """
    px_, py_, pz_ = np.empty(cap), np.empty(cap), np.empty(cap)
    px: cython.double[::1] = px_
    py: cython.double[::1] = py_
    pz: cython.double[::1] = pz_
    a_ = np.empty((6, 6))
    a: cython.double[:, ::1] = a_
    b_, phi_ = np.empty(6), np.empty(6)
    b: cython.double[::1] = b_
    phi: cython.double[::1] = phi_
    npx: cython.Py_ssize_t = (nx + g - 1) // g
    npy: cython.Py_ssize_t = (ny + g - 1) // g
    written: cython.Py_ssize_t = 0
    patch: cython.Py_ssize_t
    ci: cython.Py_ssize_t
    cj: cython.Py_ssize_t
    q: cython.Py_ssize_t
    i: cython.Py_ssize_t
    r: cython.int
    k: cython.int
    nan: cython.double = float("nan")
    with cython.nogil:
        patch = -stride
        while patch + stride < npx * npy:  # every stride-th patch
            patch += stride
            if written >= out.shape[0]:
                break
            pi = patch % npx
            pj = patch // npx
            total: cython.Py_ssize_t = 0
            for cj in range(pj * g, min((pj + 1) * g, ny)):
                for ci in range(pi * g, min((pi + 1) * g, nx)):
                    c = cj * nx + ci
                    total += cstart[c + 1] - cstart[c]
            out[written] = nan
            written += 1
            if total < min_points:
                continue
            step = max(1, total // cap)
            n: cython.Py_ssize_t = 0
            seen: cython.Py_ssize_t = 0
            for cj in range(pj * g, min((pj + 1) * g, ny)):
                for ci in range(pi * g, min((pi + 1) * g, nx)):
                    c = cj * nx + ci
                    for q in range(cstart[c], cstart[c + 1]):
                        if seen % step == 0 and n < cap:
                            p = cpts[q]
                            px[n] = x[p] - centre[0]
                            py[n] = y[p] - centre[1]
                            pz[n] = z[p] - centre[2]
                            n += 1
                        seen += 1
            if n < min_points:
                continue
            mx: cython.double = 0.0  # the means as numpy's mean of the first n (a plain sum)
            my: cython.double = 0.0
            mz: cython.double = 0.0
            for i in range(n):
                mx += px[i]
                my += py[i]
                mz += pz[i]
            mx, my, mz = mx / n, my / n, mz / n
            spread: cython.double = 0.0
            for i in range(n):
                spread += (px[i] - mx) * (px[i] - mx) + (py[i] - my) * (py[i] - my)
            sc = max(sqrt(spread / n), 1e-300)
            for r in range(6):
                b[r] = 0.0
                for k in range(6):
                    a[r, k] = 0.0
            for i in range(n):
                u = (px[i] - mx) / sc
                v = (py[i] - my) / sc
                phi[0] = 1.0
                phi[1] = u
                phi[2] = v
                phi[3] = u * u
                phi[4] = u * v
                phi[5] = v * v
                for r in range(6):
                    b[r] += phi[r] * (pz[i] - mz)
                    for k in range(6):
                        a[r, k] += phi[r] * phi[k]
            if not _solve6(a, b):
                continue
            s: cython.double = 0.0
            for i in range(n):
                u = (px[i] - mx) / sc
                v = (py[i] - my) / sc
                res = (pz[i] - mz) - (b[0] + b[1] * u + b[2] * v + b[3] * u * u + b[4] * u * v + b[5] * v * v)
                s += res * res
            out[written - 1] = sqrt(s / (n - 6))
    return written


class _CSR(NamedTuple):
    start: np.ndarray
    pts: np.ndarray
    nx: int
    ny: int


def _sparse_cells(cloud, centre, cells, target):
    """Occupied cells only, sized so each holds about ``target`` points, over an even subsample of the cloud.

    The mesher's cells cover the bounding box; with one point a kilometre
    away or two islands far apart, a cell holds a whole part and a patch of
    it is no longer local.  Keys of occupied cells need no grid over the box.
    Returns (the subsample, cells as CSR with the occupied cells in a row).
    """
    sub = cloud[:: max(1, len(cloud) // SPARSE_SAMPLE)]
    xy = sub[:, :2] - centre[:2]
    lo = xy.min(axis=0)
    occupied = np.count_nonzero(np.diff(cells.start)) * cells.width[0] * cells.width[1]
    w = np.sqrt(target * occupied / len(sub))
    for _ in range(3):  # the occupied area at the new width, and the width again
        keys = np.unique(_cell_keys(xy, lo, w))
        w = np.sqrt(target * len(keys) * w * w / len(sub))
    keys = _cell_keys(xy, lo, w)
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    bounds = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[: len(sorted_keys) - 1], True])
    return sub, _CSR(bounds.astype(np.int64), order.astype(np.int64), len(bounds) - 1, 1)


def _cell_keys(xy, lo, w):
    ij = np.floor((xy - lo) / w).astype(np.int64)
    return ij[:, 1] * (int(ij[:, 0].max()) + 1) + ij[:, 0]


def vertex_share(patch_rms, precision):
    """The share of points a mesh within ``precision`` would keep as vertices, estimated from the
    patches' residual RMS: the mean chance a point of a patch lies beyond the precision of the
    smooth surface (residuals taken as Gaussian), the points no triangle holds but as its corner."""
    if len(patch_rms) == 0:
        return 0.0
    return float(np.mean([math.erfc(precision / (max(r, 1e-300) * math.sqrt(2.0))) for r in patch_rms]))


def noise_estimate(cloud, centre, cells, patch_points, min_points, max_patches, sigmas):
    """(noise RMS, supported precision, each patch's RMS): the median quadratic-patch residual, and
    sigmas times it.

    Quadratics over a few point spacings leave only the scatter of the
    points, so a noise-free cloud gives (nearly) zero; the supported
    precision is rounded up to two significant digits.
    """
    occupied = np.count_nonzero(np.diff(cells.start))
    per_cell = len(cloud) / max(occupied, 1)
    if per_cell > COARSE_CELL_POINTS:  # a cell spans far more than a few spacings (stray points, islands)
        cloud, cells = _sparse_cells(cloud, centre, cells, patch_points)
        per_cell = patch_points
    g = max(1, int(round(np.sqrt(patch_points / per_cell))))
    npatch = ((cells.nx + g - 1) // g) * ((cells.ny + g - 1) // g)
    stride = max(1, npatch // max_patches)
    out = np.empty(max_patches + 1)
    n = patch_noise(
        cloud[:, 0],
        cloud[:, 1],
        cloud[:, 2],
        centre,
        cells.start,
        cells.pts,
        cells.nx,
        cells.ny,
        g,
        stride,
        2 * patch_points,
        min_points,
        out,
    )
    vals = out[:n][np.isfinite(out[:n])]
    if len(vals) == 0:
        return 0.0, 0.0, vals
    sigma = float(np.median(vals))
    supported = sigmas * sigma
    if supported > 0:
        digits = 1 - int(np.floor(np.log10(supported)))
        supported = float(np.ceil(supported * 10.0**digits) / 10.0**digits)
    return sigma, supported, vals
