"""Each point's facet: the facets bucketed by XY bounding box over a square grid, each point
tested against its bucket's facets in index order (the referee's own predicates)."""

from __future__ import annotations

from typing import NamedTuple

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import INSIDE_REL

if cython.compiled:
    from cython.cimports.libc.math import fabs
else:
    from math import fabs

_INSIDE_REL = cython.declare(cython.double, INSIDE_REL)


def _bucket_facets(vx, vy, tri, x0, y0, w, nx, ny):
    """Facet indices per bucket (CSR) over an nx x ny grid, by facet bounding box."""
    count = np.zeros(nx * ny + 1, np.int64)
    _count_facets(vx, vy, tri, x0, y0, w, nx, ny, count)
    np.cumsum(count, out=count)
    items = np.empty(count[nx * ny], np.int64)
    _fill_facets(vx, vy, tri, x0, y0, w, nx, ny, count[: nx * ny].copy(), items)
    return count, items


@cython.ccall
def _count_facets(
    vx: cython.double[::1],
    vy: cython.double[::1],
    tri: cython.longlong[:, :],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    count: cython.longlong[::1],
) -> cython.void:
    t: cython.Py_ssize_t
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    with cython.nogil:
        for t in range(tri.shape[0]):
            i0, i1, j0, j1 = _bbox_cells(t, vx, vy, tri, x0, y0, w, nx, ny)
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    count[j * nx + i + 1] += 1


@cython.ccall
def _fill_facets(
    vx: cython.double[::1],
    vy: cython.double[::1],
    tri: cython.longlong[:, :],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    fill: cython.longlong[::1],
    items: cython.longlong[::1],
) -> cython.void:
    t: cython.Py_ssize_t
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    with cython.nogil:
        for t in range(tri.shape[0]):
            i0, i1, j0, j1 = _bbox_cells(t, vx, vy, tri, x0, y0, w, nx, ny)
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    items[fill[j * nx + i]] = t
                    fill[j * nx + i] += 1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _cell(v: cython.double, lo: cython.double, w: cython.double, n: cython.Py_ssize_t) -> cython.Py_ssize_t:
    i = cython.cast(cython.Py_ssize_t, (v - lo) / w)
    return min(max(i, 0), n - 1)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _bbox_cells(
    t: cython.Py_ssize_t,
    vx: cython.double[::1],
    vy: cython.double[::1],
    tri: cython.longlong[:, :],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t, cython.Py_ssize_t, cython.Py_ssize_t]:
    a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
    i0 = _cell(min(vx[a], vx[b], vx[c]), x0, w, nx)
    i1 = _cell(max(vx[a], vx[b], vx[c]), x0, w, nx)
    j0 = _cell(min(vy[a], vy[b], vy[c]), y0, w, ny)
    j1 = _cell(max(vy[a], vy[b], vy[c]), y0, w, ny)
    return i0, i1, j0, j1


def facet_table(vx, vy, tri):
    """Per facet, in one row of 8 (one cache line): its first corner (ax, ay), its two sides from
    there (ux, uy), (wx, wy) and their cross product: what locating a point reads of it."""
    a, b, d = tri[:, 0], tri[:, 1], tri[:, 2]
    ux, uy, wx, wy = vx[b] - vx[a], vy[b] - vy[a], vx[d] - vx[a], vy[d] - vy[a]
    f = np.zeros((len(tri), 8))
    f[:, 0], f[:, 1], f[:, 2], f[:, 3], f[:, 4], f[:, 5] = vx[a], vy[a], ux, uy, wx, wy
    f[:, 6] = ux * wy - uy * wx
    return f


@cython.ccall
def locate_points(
    pts: cython.const[cython.double][:, ::1],
    centre: cython.const[cython.double][::1],
    ftab: cython.double[:, ::1],
    vz: cython.double[::1],
    tri: cython.longlong[:, :],
    start: cython.longlong[::1],
    items: cython.longlong[::1],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    out_err: cython.double[::1],
    out_tri: cython.longlong[::1],
) -> cython.void:
    """Signed vertical error z - mesh(x, y) of each point (rows of pts less centre),
    and the facet it lies in (-1: uncovered)."""
    n: cython.Py_ssize_t = pts.shape[0]
    p: cython.Py_ssize_t
    for p in prange(n, nogil=True, schedule="static"):
        _locate_one(p, pts, centre, ftab, vz, tri, start, items, x0, y0, w, nx, ny, out_err, out_tri)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _locate_one(
    p: cython.Py_ssize_t,
    pts: cython.const[cython.double][:, ::1],
    centre: cython.const[cython.double][::1],
    ftab: cython.double[:, ::1],
    vz: cython.double[::1],
    tri: cython.longlong[:, :],
    start: cython.longlong[::1],
    items: cython.longlong[::1],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    out_err: cython.double[::1],
    out_tri: cython.longlong[::1],
) -> cython.void:
    x = pts[p, 0] - centre[0]
    y = pts[p, 1] - centre[1]
    out_tri[p] = -1
    out_err[p] = 0.0
    if x < x0 or y < y0 or x > x0 + w * nx or y > y0 + w * ny:
        return
    c = _cell(y, y0, w, ny) * nx + _cell(x, x0, w, nx)
    q: cython.Py_ssize_t
    for q in range(start[c], start[c + 1]):
        t = items[q]
        ax, ay, ux, uy = ftab[t, 0], ftab[t, 1], ftab[t, 2], ftab[t, 3]
        wx, wy, den = ftab[t, 4], ftab[t, 5], ftab[t, 6]
        if den == 0.0:
            continue
        qx, qy = x - ax, y - ay
        s1 = qx * wy - qy * wx
        s2 = ux * qy - uy * qx
        # most facets of a bucket are far: refuse them on the products alone, a hair more
        # loosely than the test below (so the divisions decide every close call as before)
        slack = 1.000001 * _INSIDE_REL * fabs(den)
        if den > 0.0:
            if s1 < -slack or s2 < -slack or den - s1 - s2 < -slack:
                continue
        elif s1 > slack or s2 > slack or den - s1 - s2 > slack:
            continue
        l1 = s1 / den
        l2 = s2 / den
        l0 = 1.0 - l1 - l2
        if l0 >= -_INSIDE_REL and l1 >= -_INSIDE_REL and l2 >= -_INSIDE_REL:
            a, b, d = tri[t, 0], tri[t, 1], tri[t, 2]
            out_err[p] = (pts[p, 2] - centre[2]) - (l0 * vz[a] + l1 * vz[b] + l2 * vz[d])
            out_tri[p] = t
            return


def grid_for(xmin, ymin, xmax, ymax, n_items):
    """A square bucket grid over a box with two buckets per item: a facet's bounding box then
    overlaps few buckets beyond its own, so a point tests few facets (docs/decisions.md); each point
    takes the first facet in index order that holds it, whatever the grid."""
    ex = max(xmax - xmin, 1e-12)
    ey = max(ymax - ymin, 1e-12)
    w = max(np.sqrt(ex * ey / max(2.0 * n_items, 1.0)), 1e-12)
    nx = int(min(max(np.ceil(ex / w), 1), 4096))
    ny = int(min(max(np.ceil(ey / w), 1), 4096))
    w = max(ex / nx, ey / ny) * (1 + 1e-12)
    return xmin, ymin, w, nx, ny


class FacetIndex(NamedTuple):
    """Facets bucketed by XY bounding box over a square grid (CSR: ``items[start[c]:start[c + 1]]``)."""

    start: np.ndarray
    items: np.ndarray
    x0: float
    y0: float
    w: float
    nx: int
    ny: int


def facet_index(vx, vy, tri):
    x0, y0, w, nx, ny = grid_for(vx.min(), vy.min(), vx.max(), vy.max(), len(tri))
    start, items = _bucket_facets(vx, vy, tri, x0, y0, w, nx, ny)
    return FacetIndex(start, items, x0, y0, w, nx, ny)


def locate(
    vertices: np.ndarray,
    triangles: np.ndarray,
    points: np.ndarray,
    centre: np.ndarray | None = None,
    index: FacetIndex | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each point's facet (-1: uncovered) and signed vertical error z - mesh(x, y) (0 where uncovered).

    ``vertices`` are relative to ``centre``, ``points`` are not.  Without
    ``centre`` both are absolute and the work is centred on the mesh (so UTM
    coordinates or a point at 1e30 cost the mesh no precision).  Pass
    ``index`` when it is already built for these (centred) facets.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if centre is None:
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        v = v - centre
    tri = np.ascontiguousarray(triangles, dtype=np.int64)
    vx, vy, vz = (np.ascontiguousarray(v[:, k]) for k in range(3))
    fi = index or facet_index(vx, vy, tri)
    pts = np.ascontiguousarray(points, dtype=np.float64)
    err = np.empty(len(pts))
    owner = np.empty(len(pts), np.int64)
    locate_points(
        pts,
        np.asarray(centre, np.float64),
        facet_table(vx, vy, tri),
        vz,
        tri,
        fi.start,
        fi.items,
        fi.x0,
        fi.y0,
        fi.w,
        fi.nx,
        fi.ny,
        err,
        owner,
    )
    return owner, err
