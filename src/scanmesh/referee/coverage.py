"""How a mesh covers its cloud: the error summary, the overreach over empty XY, the holes."""

from __future__ import annotations

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import ERROR_CHUNKS, INSIDE_REL, OVERREACH_CELL
from .locate import facet_table

if cython.compiled:
    from cython.cimports.libc.math import fabs, floor
    from cython.cimports.scanmesh.referee.locate import _cell
else:
    from math import fabs, floor

    from .locate import _cell

_INSIDE_REL = cython.declare(cython.double, INSIDE_REL)


def bucket_points(x, y, x0, y0, w, nx, ny):
    """The points by cell (CSR: ``items[count[c]:count[c + 1]]``) over an nx x ny grid."""
    cell = np.empty(len(x), np.int64)
    _cells(x, y, x0, y0, w, nx, ny, cell)
    count = np.zeros(nx * ny + 1, np.int64)
    count[1:] = np.cumsum(np.bincount(cell, minlength=nx * ny))
    return count, np.argsort(cell, kind="stable").astype(np.int64)


@cython.ccall
def _cells(
    x: cython.double[::1],
    y: cython.double[::1],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    out: cython.longlong[::1],
) -> cython.void:
    p: cython.Py_ssize_t
    with cython.nogil:
        for p in range(x.shape[0]):
            out[p] = _cell(y[p], y0, w, ny) * nx + _cell(x[p], x0, w, nx)


def occupancy(pts, centre, x0, y0, w, nx, ny, out):
    """Mark the cells of an nx x ny grid that hold at least one point (out: bool)."""
    _occupancy(pts, np.asarray(centre, np.float64), x0, y0, w, nx, ny, out.view(np.uint8))


@cython.ccall
def _occupancy(
    pts: cython.const[cython.double][:, :],
    centre: cython.const[cython.double][:],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    out: cython.uchar[::1],
) -> cython.void:
    p: cython.Py_ssize_t
    cx: cython.double = centre[0]
    cy: cython.double = centre[1]
    for p in prange(pts.shape[0], nogil=True, schedule="static"):
        x = pts[p, 0] - cx
        y = pts[p, 1] - cy
        i = cython.cast(cython.Py_ssize_t, floor((x - x0) / w))
        j = cython.cast(cython.Py_ssize_t, floor((y - y0) / w))
        if 0 <= i < nx and 0 <= j < ny:
            out[j * nx + i] = True


def boundary_loops(verts, tri):
    """Holes of a mesh: (area, width, perimeter) of each clockwise loop of boundary edges.

    Boundary edges (used by one facet) are grouped by the vertices they share;
    a group's signed area (shoelace over its directed edges) is negative for
    a hole and positive for an outline.
    """
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, uses = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    b = e[uses[inv.ravel()] == 1]
    if len(b) == 0:
        return []
    # union-find over the boundary vertices
    parent = np.arange(len(verts))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, c in b:
        ra, rc = root(a), root(c)
        if ra != rc:
            parent[max(ra, rc)] = min(ra, rc)
    group = np.array([root(a) for a in b[:, 0]])
    x, y = verts[:, 0], verts[:, 1]
    cross = x[b[:, 0]] * y[b[:, 1]] - x[b[:, 1]] * y[b[:, 0]]
    length = np.hypot(x[b[:, 1]] - x[b[:, 0]], y[b[:, 1]] - y[b[:, 0]])
    ids, g = np.unique(group, return_inverse=True)
    area = 0.5 * np.bincount(g, weights=cross, minlength=len(ids))
    perim = np.bincount(g, weights=length, minlength=len(ids))
    holes = area < 0
    return [(float(-a), float(-4 * a / p), float(p)) for a, p in zip(area[holes], perim[holes], strict=False)]


def error_summary(owner, err, precision):
    """How many points are covered (owner >= 0), the first index of the largest |err| (err is 0 where
    uncovered), that |err|, the sum of err^2, and how many |err| exceed ``precision``: one pass in
    ERROR_CHUNKS slices on the cores, combined in order (no |err| array of the cloud's size)."""
    cov = np.zeros(ERROR_CHUNKS, np.int64)
    arg = np.zeros(ERROR_CHUNKS, np.int64)
    top = np.full(ERROR_CHUNKS, -1.0)
    sq = np.zeros(ERROR_CHUNKS)
    over = np.zeros(ERROR_CHUNKS, np.int64)
    _error_chunks(
        np.ascontiguousarray(owner, np.int64), np.ascontiguousarray(err, np.float64), precision, cov, arg, top, sq, over
    )
    worst, best = 0, -1.0
    for c in range(ERROR_CHUNKS):
        if top[c] > best:
            best, worst = top[c], arg[c]
    return int(cov.sum()), int(worst), max(float(best), 0.0), float(sq.sum()), int(over.sum())


@cython.ccall
def _error_chunks(
    owner: cython.longlong[::1],
    err: cython.double[::1],
    precision: cython.double,
    cov: cython.longlong[::1],
    arg: cython.longlong[::1],
    top: cython.double[::1],
    sq: cython.double[::1],
    over: cython.longlong[::1],
) -> cython.void:
    n: cython.Py_ssize_t = err.shape[0]
    chunks: cython.Py_ssize_t = cov.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    c: cython.Py_ssize_t
    p: cython.Py_ssize_t
    for c in prange(chunks, nogil=True, schedule="static"):
        for p in range(c * step, min(n, (c + 1) * step)):
            e = fabs(err[p])  # 0 where uncovered
            if owner[p] >= 0:
                cov[c] += 1
                sq[c] += err[p] * err[p]
            if e > precision:
                over[c] += 1
            if e > top[c]:
                top[c], arg[c] = e, p


def xy_extent(cloud):
    """(x range, y range) of the cloud, in slices on the cores (min and max are exact)."""
    lo = np.full((ERROR_CHUNKS, 2), np.inf)
    hi = np.full((ERROR_CHUNKS, 2), -np.inf)
    _xy_extent(cloud, lo, hi)
    return hi[:, 0].max() - lo[:, 0].min(), hi[:, 1].max() - lo[:, 1].min()


@cython.ccall
def _xy_extent(
    cloud: cython.const[cython.double][:, :], lo: cython.double[:, ::1], hi: cython.double[:, ::1]
) -> cython.void:
    n: cython.Py_ssize_t = cloud.shape[0]
    chunks: cython.Py_ssize_t = lo.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    c: cython.Py_ssize_t
    p: cython.Py_ssize_t
    k: cython.int
    for c in prange(chunks, nogil=True, schedule="static"):
        for p in range(c * step, min(n, (c + 1) * step)):
            for k in range(2):
                lo[c, k] = min(lo[c, k], cloud[p, k])
                hi[c, k] = max(hi[c, k], cloud[p, k])


def overreach(v, tri, cloud, centre):
    """Share of the mesh's XY area over cells (OVERREACH_CELL spacings wide) that hold no point."""
    vx, vy = v[:, 0], v[:, 1]
    ex, ey = xy_extent(cloud)
    lo, hi = np.percentile(cloud[:: max(1, len(cloud) // 100000), :2], [1, 99], axis=0)
    if max(ex, ey) > 1e3 * max(hi - lo):  # a few stray points set the box: the spacing is the others'
        ex, ey = hi - lo
    cw = OVERREACH_CELL * np.sqrt(max(ex * ey, 1e-300) / len(cloud))
    cnx = int(min(max(np.ceil((vx.max() - vx.min()) / cw), 1), 4096))
    cny = int(min(max(np.ceil((vy.max() - vy.min()) / cw), 1), 4096))
    cw = max((vx.max() - vx.min()) / cnx, (vy.max() - vy.min()) / cny) * (1 + 1e-12)
    cx0, cy0 = vx.min(), vy.min()
    occ = np.zeros(cnx * cny, np.bool_)
    occupancy(cloud, centre, cx0, cy0, cw, cnx, cny, occ)
    in_mesh = np.zeros(cnx * cny, np.bool_)
    centres_in_mesh(facet_table(vx, vy, tri), cx0, cy0, cw, cnx, cny, in_mesh)
    return float((in_mesh & ~occ).sum() / max(in_mesh.sum(), 1))


def centres_in_mesh(ftab, x0, y0, w, nx, ny, out):
    """Mark the cells of an nx x ny grid whose centre lies in a facet: each facet tests the centres
    in its box (a cell wider, for the slack) by _locate_points' own test, so the same cells as
    locating every centre, without a point array of the grid (3 M centres for 25 M points)."""
    _centres_in_mesh(ftab, x0, y0, w, nx, ny, out.view(np.uint8))


@cython.ccall
def _centres_in_mesh(
    ftab: cython.double[:, ::1],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    out: cython.uchar[::1],
) -> cython.void:
    t: cython.Py_ssize_t
    for t in prange(ftab.shape[0], nogil=True, schedule="dynamic", chunksize=256):
        _centres_of(t, ftab, x0, y0, w, nx, ny, out)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _centres_of(
    t: cython.Py_ssize_t,
    ftab: cython.double[:, ::1],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    out: cython.uchar[::1],
) -> cython.void:
    ax, ay, ux, uy = ftab[t, 0], ftab[t, 1], ftab[t, 2], ftab[t, 3]
    wx, wy, den = ftab[t, 4], ftab[t, 5], ftab[t, 6]
    if den == 0.0:
        return
    i0 = max(cython.cast(cython.Py_ssize_t, floor((ax + min(0.0, ux, wx) - x0) / w)) - 1, 0)
    i1 = min(cython.cast(cython.Py_ssize_t, floor((ax + max(0.0, ux, wx) - x0) / w)) + 1, nx - 1)
    j0 = max(cython.cast(cython.Py_ssize_t, floor((ay + min(0.0, uy, wy) - y0) / w)) - 1, 0)
    j1 = min(cython.cast(cython.Py_ssize_t, floor((ay + max(0.0, uy, wy) - y0) / w)) + 1, ny - 1)
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    for j in range(j0, j1 + 1):
        y = y0 + (j + 0.5) * w
        for i in range(i0, i1 + 1):
            if out[j * nx + i]:
                continue
            qx, qy = (x0 + (i + 0.5) * w) - ax, y - ay
            l1 = (qx * wy - qy * wx) / den
            l2 = (ux * qy - uy * qx) / den
            l0 = 1.0 - l1 - l2
            if l0 >= -_INSIDE_REL and l1 >= -_INSIDE_REL and l2 >= -_INSIDE_REL:
                out[j * nx + i] = True
