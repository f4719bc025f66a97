"""Stage: cells. Bucket the cloud into n_x x n_y rectangular XY cells (paper 3.1).

The result is a counting sort: ``cell_pts[cell_start[c]:cell_start[c+1]]``
are the indices of the points in cell ``c = j * n_x + i``.  The grid stage
then tests each triangle only against the points of the cells it overlaps.
The cells also give the noise estimate (``noise_estimate``): quadratic
surfaces fitted to patches of neighbouring cells.
"""

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from ..core.tolerances import COARSE_CELL_POINTS, FILL_CHUNKS, NUMBA_OPTS, SPARSE_SAMPLE


@njit(**NUMBA_OPTS)
def cell_of(v, lo, width, n):
    """Index of the cell holding coordinate v (the last cell is closed)."""
    i = int((v - lo) / width)
    if i < 0:
        return 0
    if i >= n:
        return n - 1
    return i


@njit(parallel=True, **NUMBA_OPTS)
def bounds(cloud):
    """(min, max) of an (N, 3) cloud in one pass, in FILL_CHUNKS slices on the cores (numpy's axis-0
    reductions stride through it); min and max are exact, so any thread count gives the same."""
    n = cloud.shape[0]
    chunks = max(1, min(FILL_CHUNKS, n))
    step = (n + chunks - 1) // chunks
    lo = np.empty((chunks, 3))
    hi = np.empty((chunks, 3))
    for c in prange(chunks):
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
    out_lo = lo[0].copy()
    out_hi = hi[0].copy()
    for c in range(1, chunks):
        for k in range(3):
            out_lo[k] = min(out_lo[k], lo[c, k])
            out_hi[k] = max(out_hi[k], hi[c, k])
    return out_lo, out_hi


@njit(parallel=True, **NUMBA_OPTS)
def sort_plan(key, nkeys, chunks):
    """A counting sort of ``key`` (values in [0, nkeys); an item whose key is negative is left out) in
    ``chunks`` contiguous slices of the input, counted on the cores: (start, at), key k's items at
    [start[k], start[k + 1]) and slice c's first one at at[c, k], after the earlier slices' ones.
    Filling slice by slice from ``at`` keeps each key's items in input order whatever the number of
    threads."""
    n = key.shape[0]
    step = (n + chunks - 1) // chunks
    at = np.zeros((chunks, nkeys), np.int64)
    for c in prange(chunks):
        for p in range(c * step, min(n, (c + 1) * step)):
            if key[p] >= 0:
                at[c, key[p]] += 1
    start = np.zeros(nkeys + 1, np.int64)
    s = 0
    for k in range(nkeys):
        start[k] = s
        for c in range(chunks):
            m = at[c, k]
            at[c, k] = s
            s += m
    start[nkeys] = s
    return start, at


@njit(parallel=True, **NUMBA_OPTS)
def _bucket(x, y, cx, cy, x0, y0, wx, wy, nx, ny, pts):
    """The points by cell (sort_plan in FILL_CHUNKS slices, filled on the cores); returns the starts."""
    n = x.shape[0]
    nc = nx * ny
    chunks = max(1, min(FILL_CHUNKS, n // max(nc, 1)))
    step = (n + chunks - 1) // chunks
    cell = np.empty(n, np.int32)
    for p in prange(n):
        cell[p] = cell_of(y[p] - cy, y0, wy, ny) * nx + cell_of(x[p] - cx, x0, wx, nx)
    start, at = sort_plan(cell, nc, chunks)
    for c in prange(chunks):
        for p in range(c * step, min(n, (c + 1) * step)):
            k = cell[p]
            pts[at[c, k]] = p
            at[c, k] += 1
    return start


class Cells:
    """Points bucketed into XY cells; ``lo``/``width`` are in centred coordinates."""

    def __init__(self, x, y, centre, lo, hi, nx, ny):
        self.nx, self.ny = nx, ny
        self.lo = lo
        self.width = ((hi[0] - lo[0]) / nx, (hi[1] - lo[1]) / ny)
        self.pts = np.empty(len(x), np.int32 if len(x) < 2**31 else np.int64)
        self.start = _bucket(x, y, centre[0], centre[1], lo[0], lo[1], self.width[0], self.width[1], nx, ny, self.pts)


@njit(**NUMBA_OPTS)
def _solve6(a, b):
    """Solve the 6x6 system a x = b in place by Gaussian elimination; False when singular."""
    n = 6
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(a[r, col]) > abs(a[piv, col]):
                piv = r
        if abs(a[piv, col]) <= 1e-12 * (abs(a[0, 0]) + 1e-300):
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


@njit(**NUMBA_OPTS)
def patch_noise(x, y, z, centre, cstart, cpts, nx, ny, g, stride, cap, min_points, out):
    """RMS residual of a quadratic surface over patches of g x g cells (every ``stride``-th patch).

    At most ``cap`` points of a patch are used, spread over its cells.
    Writes one value per patch examined into ``out`` (NaN when the patch has
    fewer than ``min_points`` points or they do not span a quadratic); returns
    how many were written.
    """
    px = np.empty(cap)
    py = np.empty(cap)
    pz = np.empty(cap)
    a = np.empty((6, 6))
    b = np.empty(6)
    phi = np.empty(6)
    npx = (nx + g - 1) // g
    npy = (ny + g - 1) // g
    written = 0
    for patch in range(0, npx * npy, stride):
        if written >= out.shape[0]:
            break
        pi = patch % npx
        pj = patch // npx
        total = 0
        for cj in range(pj * g, min((pj + 1) * g, ny)):
            for ci in range(pi * g, min((pi + 1) * g, nx)):
                c = cj * nx + ci
                total += cstart[c + 1] - cstart[c]
        out[written] = np.nan
        written += 1
        if total < min_points:
            continue
        step = max(1, total // cap)
        n = 0
        seen = 0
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
        mx = px[:n].mean()
        my = py[:n].mean()
        mz = pz[:n].mean()
        sc = max(np.sqrt(((px[:n] - mx) ** 2 + (py[:n] - my) ** 2).mean()), 1e-300)
        a[:, :] = 0.0
        b[:] = 0.0
        for i in range(n):
            u = (px[i] - mx) / sc
            v = (py[i] - my) / sc
            phi[0], phi[1], phi[2], phi[3], phi[4], phi[5] = 1.0, u, v, u * u, u * v, v * v
            for r in range(6):
                b[r] += phi[r] * (pz[i] - mz)
                for k in range(6):
                    a[r, k] += phi[r] * phi[k]
        if not _solve6(a, b):
            continue
        s = 0.0
        for i in range(n):
            u = (px[i] - mx) / sc
            v = (py[i] - my) / sc
            r = (pz[i] - mz) - (b[0] + b[1] * u + b[2] * v + b[3] * u * u + b[4] * u * v + b[5] * v * v)
            s += r * r
        out[written - 1] = np.sqrt(s / (n - 6))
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
    bounds = np.flatnonzero(np.r_[True, keys[order][1:] != keys[order][:-1], True])
    return sub, _CSR(bounds.astype(np.int64), order.astype(np.int64), len(bounds) - 1, 1)


def _cell_keys(xy, lo, w):
    ij = np.floor((xy - lo) / w).astype(np.int64)
    return ij[:, 1] * (int(ij[:, 0].max()) + 1) + ij[:, 0]


def noise_estimate(cloud, centre, cells, patch_points, min_points, max_patches, sigmas):
    """(noise RMS, supported precision): the median quadratic-patch residual, and sigmas times it.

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
        return 0.0, 0.0
    sigma = float(np.median(vals))
    supported = sigmas * sigma
    if supported > 0:
        digits = 1 - int(np.floor(np.log10(supported)))
        supported = float(np.ceil(supported * 10.0**digits) / 10.0**digits)
    return sigma, supported
