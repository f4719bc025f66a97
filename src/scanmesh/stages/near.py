"""The k nearest points in XY, by buckets: what ``condition.name_points`` asks of each point
refinement would pin next. The same distances as a k-d tree's query, bit for bit (the square root
of dx * dx + dy * dy), nearest first, ties in any order (a k-d tree's order among ties is its
own too). The points are counted into square buckets once (``cells.sort_plan``), about one a
bucket, and each query looks at rings of buckets around its own: a round pays for the points it
looks at, not for a tree over every point around (docs/decisions.md). Points so clumped that a
bucket holds more than BUCKET_MAX (piled on one XY, or dense patches far apart) go to SciPy's
k-d tree."""

import cython
import numpy as np

from .cells import sort_plan

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, sqrt
else:
    from math import inf as INFINITY
    from math import sqrt

BUCKET_MAX = 256  # the fullest bucket a query may have to look through, else the k-d tree
RING_MAX = 24  # a query whose neighbours lie farther than this many rings looks at every point


def nearest(px, py, qx, qy, k):
    """For each query (qx, qy): the distances to its ``k`` nearest points of (px, py) and their
    indices, (Q, k) each, nearest first. Needs 1 <= k <= len(px)."""
    px, py = np.ascontiguousarray(px, np.float64), np.ascontiguousarray(py, np.float64)
    qx, qy = np.ascontiguousarray(qx, np.float64), np.ascontiguousarray(qy, np.float64)
    x0, y0 = float(px.min()), float(py.min())
    wx, wy = float(px.max()) - x0, float(py.max()) - y0
    h = max(np.sqrt(wx * wy / len(px)), max(wx, wy) / len(px))  # about one point a bucket
    h = h if h > 0 else 1.0
    nx, ny = int(wx / h) + 1, int(wy / h) + 1
    col = np.minimum(((px - x0) / h).astype(np.int64), nx - 1)
    cell = np.minimum(((py - y0) / h).astype(np.int64), ny - 1) * nx + col
    start, at = sort_plan(cell, nx * ny, 1)  # the buckets' counting sort: where each one's points go
    if np.diff(start).max() > BUCKET_MAX:
        from scipy.spatial import cKDTree

        dist, nbr = cKDTree(np.column_stack([px, py])).query(np.column_stack([qx, qy]), k=k)
        return dist.reshape(len(qx), k), nbr.reshape(len(qx), k).astype(np.int64)
    order = np.empty(len(px), np.int64)
    dist = np.empty((len(qx), k))
    nbr = np.empty((len(qx), k), np.int64)
    _nearest(px, py, qx, qy, cell, start, at[0], order, x0, y0, h, nx, ny, RING_MAX, dist, nbr)
    return dist, nbr


@cython.ccall
@cython.boundscheck(False)
@cython.wraparound(False)
def _nearest(
    px: cython.double[::1],
    py: cython.double[::1],
    qx: cython.double[::1],
    qy: cython.double[::1],
    cell: cython.longlong[::1],
    start: cython.longlong[::1],
    at: cython.longlong[::1],
    order: cython.longlong[::1],
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.longlong,
    ny: cython.longlong,
    ring_max: cython.longlong,
    dist: cython.double[:, ::1],
    nbr: cython.longlong[:, ::1],
) -> cython.void:
    """The points into their buckets (order, from each bucket's first place ``at``), then each
    query's rings."""
    k: cython.Py_ssize_t = dist.shape[1]
    q: cython.Py_ssize_t
    j: cython.Py_ssize_t
    with cython.nogil:
        for j in range(px.shape[0]):
            order[at[cell[j]]] = j
            at[cell[j]] += 1
        for q in range(qx.shape[0]):
            if not _rings(px, py, qx[q], qy[q], order, start, x0, y0, h, nx, ny, ring_max, k, dist[q], nbr[q]):
                _every(px, py, qx[q], qy[q], k, dist[q], nbr[q])
            for j in range(k):
                dist[q, j] = sqrt(dist[q, j])


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
@cython.boundscheck(False)
@cython.wraparound(False)
def _rings(
    px: cython.double[::1],
    py: cython.double[::1],
    x: cython.double,
    y: cython.double,
    order: cython.longlong[::1],
    start: cython.longlong[::1],
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.longlong,
    ny: cython.longlong,
    ring_max: cython.longlong,
    k: cython.Py_ssize_t,
    d2: cython.double[::1],
    out: cython.longlong[::1],
) -> cython.bint:
    """Rings of buckets around (x, y)'s own, outward, until the k-th nearest so far lies within the
    rings seen (a bucket r + 1 rings out is at least r widths away): the squared distances in d2.
    False when that takes more than ``ring_max`` rings."""
    found: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    for j in range(k):
        d2[j] = INFINITY
        out[j] = -1
    fx: cython.double = (x - x0) / h
    fy: cython.double = (y - y0) / h
    cx: cython.longlong = 0 if fx < 0 else min(cython.cast(cython.longlong, fx), nx - 1)
    cy: cython.longlong = 0 if fy < 0 else min(cython.cast(cython.longlong, fy), ny - 1)
    r: cython.longlong = 0
    i: cython.longlong
    row: cython.longlong
    step: cython.longlong
    b: cython.longlong
    p: cython.Py_ssize_t
    while r <= ring_max:
        for row in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
            step = 1 if (row == cy - r or row == cy + r or r == 0) else 2 * r
            i = cx - r
            while i <= cx + r:
                if 0 <= i < nx:
                    b = row * nx + i
                    for p in range(start[b], start[b + 1]):
                        found = _keep(px, py, x, y, order[p], d2, out, found, k)
                i += step
        if found == k and d2[k - 1] <= (r * h) * (r * h):
            return True
        if r >= nx and r >= ny:  # every bucket seen
            return found == k
        r += 1
    return False


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
@cython.boundscheck(False)
@cython.wraparound(False)
def _every(
    px: cython.double[::1],
    py: cython.double[::1],
    x: cython.double,
    y: cython.double,
    k: cython.Py_ssize_t,
    d2: cython.double[::1],
    out: cython.longlong[::1],
) -> cython.void:
    """The k nearest by looking at every point (a query far from the points' clumps)."""
    found: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    for j in range(k):
        d2[j] = INFINITY
        out[j] = -1
    for j in range(px.shape[0]):
        found = _keep(px, py, x, y, j, d2, out, found, k)


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
@cython.boundscheck(False)
@cython.wraparound(False)
def _keep(
    px: cython.double[::1],
    py: cython.double[::1],
    x: cython.double,
    y: cython.double,
    p: cython.longlong,
    d2: cython.double[::1],
    out: cython.longlong[::1],
    found: cython.Py_ssize_t,
    k: cython.Py_ssize_t,
) -> cython.Py_ssize_t:
    """Point p into the sorted best k (d2, out) when nearer than the k-th; returns how many are held."""
    dx: cython.double = px[p] - x
    dy: cython.double = py[p] - y
    d: cython.double = dx * dx + dy * dy
    if found == k and d >= d2[k - 1]:
        return found
    j: cython.Py_ssize_t = found if found < k else k - 1
    while j > 0 and d2[j - 1] > d:
        d2[j] = d2[j - 1]
        out[j] = out[j - 1]
        j -= 1
    d2[j] = d
    out[j] = p
    return found + 1 if found < k else k
