"""How a mesh covers its cloud: the error summary, the overreach over empty XY, the holes."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..core.tolerances import ERROR_CHUNKS, INSIDE_REL, NUMBA_OPTS, OVERREACH_CELL
from .locate import _cell, facet_table


@njit(**NUMBA_OPTS)
def bucket_points(x, y, x0, y0, w, nx, ny):
    count = np.zeros(nx * ny + 1, np.int64)
    for p in range(x.shape[0]):
        count[_cell(y[p], y0, w, ny) * nx + _cell(x[p], x0, w, nx) + 1] += 1
    for c in range(nx * ny):
        count[c + 1] += count[c]
    items = np.empty(x.shape[0], np.int64)
    fill = count[:-1].copy()
    for p in range(x.shape[0]):
        c = _cell(y[p], y0, w, ny) * nx + _cell(x[p], x0, w, nx)
        items[fill[c]] = p
        fill[c] += 1
    return count, items


@njit(parallel=True, **NUMBA_OPTS)
def occupancy(pts, centre, x0, y0, w, nx, ny, out):
    """Mark the cells of an nx x ny grid that hold at least one point."""
    for p in prange(pts.shape[0]):
        x = pts[p, 0] - centre[0]
        y = pts[p, 1] - centre[1]
        i = int(np.floor((x - x0) / w))
        j = int(np.floor((y - y0) / w))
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


@njit(parallel=True, **NUMBA_OPTS)
def error_summary(owner, err, precision):
    """How many points are covered (owner >= 0), the first index of the largest |err| (err is 0 where
    uncovered), that |err|, the sum of err^2, and how many |err| exceed ``precision``: one pass in
    ERROR_CHUNKS slices on the cores, combined in order (no |err| array of the cloud's size)."""
    n = err.shape[0]
    step = (n + ERROR_CHUNKS - 1) // ERROR_CHUNKS
    cov = np.zeros(ERROR_CHUNKS, np.int64)
    arg = np.zeros(ERROR_CHUNKS, np.int64)
    top = np.full(ERROR_CHUNKS, -1.0)
    sq = np.zeros(ERROR_CHUNKS)
    over = np.zeros(ERROR_CHUNKS, np.int64)
    for c in prange(ERROR_CHUNKS):
        for p in range(c * step, min(n, (c + 1) * step)):
            e = abs(err[p])  # 0 where uncovered
            if owner[p] >= 0:
                cov[c] += 1
                sq[c] += err[p] * err[p]
            if e > precision:
                over[c] += 1
            if e > top[c]:
                top[c], arg[c] = e, p
    worst, best = 0, -1.0
    for c in range(ERROR_CHUNKS):
        if top[c] > best:
            best, worst = top[c], arg[c]
    return cov.sum(), worst, max(best, 0.0), sq.sum(), over.sum()


@njit(parallel=True, **NUMBA_OPTS)
def xy_extent(cloud):
    """(x range, y range) of the cloud, in slices on the cores (min and max are exact)."""
    n = cloud.shape[0]
    step = (n + ERROR_CHUNKS - 1) // ERROR_CHUNKS
    lo = np.full((ERROR_CHUNKS, 2), np.inf)
    hi = np.full((ERROR_CHUNKS, 2), -np.inf)
    for c in prange(ERROR_CHUNKS):
        for p in range(c * step, min(n, (c + 1) * step)):
            for k in range(2):
                lo[c, k] = min(lo[c, k], cloud[p, k])
                hi[c, k] = max(hi[c, k], cloud[p, k])
    return hi[:, 0].max() - lo[:, 0].min(), hi[:, 1].max() - lo[:, 1].min()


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


@njit(parallel=True, **NUMBA_OPTS)
def centres_in_mesh(ftab, x0, y0, w, nx, ny, out):
    """Mark the cells of an nx x ny grid whose centre lies in a facet: each facet tests the centres
    in its box (a cell wider, for the slack) by _locate_points' own test, so the same cells as
    locating every centre, without a point array of the grid (3 M centres for 25 M points)."""
    for t in prange(ftab.shape[0]):
        ax, ay, ux, uy = ftab[t, 0], ftab[t, 1], ftab[t, 2], ftab[t, 3]
        wx, wy, den = ftab[t, 4], ftab[t, 5], ftab[t, 6]
        if den == 0.0:
            continue
        i0 = max(int(np.floor((ax + min(0.0, ux, wx) - x0) / w)) - 1, 0)
        i1 = min(int(np.floor((ax + max(0.0, ux, wx) - x0) / w)) + 1, nx - 1)
        j0 = max(int(np.floor((ay + min(0.0, uy, wy) - y0) / w)) - 1, 0)
        j1 = min(int(np.floor((ay + max(0.0, uy, wy) - y0) / w)) + 1, ny - 1)
        for j in range(j0, j1 + 1):
            y = y0 + (j + 0.5) * w
            for i in range(i0, i1 + 1):
                if out[j * nx + i]:
                    continue
                qx, qy = (x0 + (i + 0.5) * w) - ax, y - ay
                l1 = (qx * wy - qy * wx) / den
                l2 = (ux * qy - uy * qx) / den
                l0 = 1.0 - l1 - l2
                if l0 >= -INSIDE_REL and l1 >= -INSIDE_REL and l2 >= -INSIDE_REL:
                    out[j * nx + i] = True
