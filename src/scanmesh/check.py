"""`scanmesh check`: an independent referee of any mesh against its cloud.

Nothing here uses the triangulation code: only the readers are shared.
The predicates (point in facet, orientation) are the referee's own copies,
on purpose: a bug in the mesher's ``trim.locate`` or ``moves`` must not be
able to hide itself.  The mesh is read from its file (``read_mesh``: STL
binary/ASCII, PLY, OBJ), its vertices welded by exact coordinates, and then
measured:

- counts: facets, unique vertices, boundary and non-manifold edges;
- accuracy: every point whose XY falls in a facet is located over a bucket
  grid (numba, parallel) and its vertical distance to the facet's plane
  taken: max, RMS, the worst point, covered fraction, points over precision;
- validity: XY overlaps between facets, T-junctions, degenerate facets,
  facets facing down, stored normals that disagree with the vertex order;
- overreach: the share of mesh area over XY regions with no points;
- holes: the interior boundary loops (clockwise seen from +Z, as a hole in a
  counter-clockwise mesh runs), each with its area and width (4 area /
  perimeter: the diameter of a round hole).
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .errors import InputError, ScanmeshError
from .read import read_cloud
from .read_mesh import mesh_with_origin
from .tolerances import MIN_COVERED_FRACTION, NUMBA_OPTS

# relative tolerances of the referee (of a facet's or edge's own size)
INSIDE_REL = 1e-9  # barycentric slack when locating a point in a facet
OVERLAP_REL = 1e-6  # penetration (in edge lengths) beyond which two facets overlap
TJUNCTION_REL = 1e-5  # a vertex closer than this (in edge lengths) to an edge lies on it
NORMAL_DOT_MIN = 0.99  # a stored normal disagrees below this cosine
OVERREACH_CELL = 3.0  # occupancy cells are this many mean point spacings wide


def weld(facets):
    """Unique vertices (V, 3) and facet indices (T, 3) from exact coordinates."""
    flat = facets.reshape(-1, 3)
    verts, inverse = np.unique(flat, axis=0, return_inverse=True)
    return verts, inverse.reshape(-1, 3)


# ---------------------------------------------------------------- kernels


@njit(**NUMBA_OPTS)
def _bucket_facets(vx, vy, tri, x0, y0, w, nx, ny):
    """Facet indices per bucket (CSR) over an nx x ny grid, by facet bounding box."""
    nt = tri.shape[0]
    count = np.zeros(nx * ny + 1, np.int64)
    for t in range(nt):
        i0, i1, j0, j1 = _bbox_cells(t, vx, vy, tri, x0, y0, w, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                count[j * nx + i + 1] += 1
    for c in range(nx * ny):
        count[c + 1] += count[c]
    items = np.empty(count[-1], np.int64)
    fill = count[:-1].copy()
    for t in range(nt):
        i0, i1, j0, j1 = _bbox_cells(t, vx, vy, tri, x0, y0, w, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                items[fill[j * nx + i]] = t
                fill[j * nx + i] += 1
    return count, items


@njit(**NUMBA_OPTS)
def _cell(v, lo, w, n):
    i = int((v - lo) / w)
    return min(max(i, 0), n - 1)


@njit(**NUMBA_OPTS)
def _bbox_cells(t, vx, vy, tri, x0, y0, w, nx, ny):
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


@njit(parallel=True, **NUMBA_OPTS)
def _locate_points(pts, centre, ftab, vz, tri, start, items, x0, y0, w, nx, ny, out_err, out_tri):
    """Signed vertical error z - mesh(x, y) of each point (rows of pts less centre),
    and the facet it lies in (-1: uncovered)."""
    n = pts.shape[0]
    for p in prange(n):
        x = pts[p, 0] - centre[0]
        y = pts[p, 1] - centre[1]
        out_tri[p] = -1
        out_err[p] = 0.0
        if x < x0 or y < y0 or x > x0 + w * nx or y > y0 + w * ny:
            continue
        c = _cell(y, y0, w, ny) * nx + _cell(x, x0, w, nx)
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
            slack = 1.000001 * INSIDE_REL * abs(den)
            if den > 0.0:
                if s1 < -slack or s2 < -slack or den - s1 - s2 < -slack:
                    continue
            elif s1 > slack or s2 > slack or den - s1 - s2 > slack:
                continue
            l1 = s1 / den
            l2 = s2 / den
            l0 = 1.0 - l1 - l2
            if l0 >= -INSIDE_REL and l1 >= -INSIDE_REL and l2 >= -INSIDE_REL:
                a, b, d = tri[t, 0], tri[t, 1], tri[t, 2]
                out_err[p] = (pts[p, 2] - centre[2]) - (l0 * vz[a] + l1 * vz[b] + l2 * vz[d])
                out_tri[p] = t
                break


@njit(**NUMBA_OPTS)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(**NUMBA_OPTS)
def _separated(vx, vy, ta, tb, tol):
    """Whether an edge line of facet ta separates facet tb from it (touching allowed)."""
    sa = 1.0 if _orient(vx[ta[0]], vy[ta[0]], vx[ta[1]], vy[ta[1]], vx[ta[2]], vy[ta[2]]) > 0 else -1.0
    for k in range(3):
        a = ta[k]
        b = ta[(k + 1) % 3]
        length = np.hypot(vx[b] - vx[a], vy[b] - vy[a])
        if length == 0.0:
            return True
        out = True
        for j in range(3):
            # signed distance of tb's vertex to the edge line, positive inside ta
            d = sa * _orient(vx[a], vy[a], vx[b], vy[b], vx[tb[j]], vy[tb[j]]) / length
            if d > tol * length:
                out = False
                break
        if out:
            return True
    return False


@njit(**NUMBA_OPTS)
def _count_overlaps(vx, vy, tri, start, items, x0, y0, w, nx, ny, tol):
    """Pairs of facets whose XY projections overlap with positive area."""
    found = 0
    for c in range(nx * ny):
        ci = c % nx
        cj = c // nx
        for qa in range(start[c], start[c + 1]):
            ta = items[qa]
            for qb in range(qa + 1, start[c + 1]):
                tb = items[qb]
                # test each pair once: in the bucket holding the low corner of the bbox overlap
                ax0 = max(
                    min(vx[tri[ta, 0]], vx[tri[ta, 1]], vx[tri[ta, 2]]),
                    min(vx[tri[tb, 0]], vx[tri[tb, 1]], vx[tri[tb, 2]]),
                )
                ay0 = max(
                    min(vy[tri[ta, 0]], vy[tri[ta, 1]], vy[tri[ta, 2]]),
                    min(vy[tri[tb, 0]], vy[tri[tb, 1]], vy[tri[tb, 2]]),
                )
                if _cell(ax0, x0, w, nx) != ci or _cell(ay0, y0, w, ny) != cj:
                    continue
                if _separated(vx, vy, tri[ta], tri[tb], tol) or _separated(vx, vy, tri[tb], tri[ta], tol):
                    continue
                found += 1
    return found


@njit(**NUMBA_OPTS)
def _count_tjunctions(vx, vy, edges, vstart, vitems, x0, y0, w, nx, ny, tol):
    """Edges with a vertex (not an end) lying on them in XY."""
    found = 0
    for e in range(edges.shape[0]):
        a = edges[e, 0]
        b = edges[e, 1]
        ax, ay, bx, by = vx[a], vy[a], vx[b], vy[b]
        length = np.hypot(bx - ax, by - ay)
        if length == 0.0:
            continue
        i0 = _cell(min(ax, bx), x0, w, nx)
        i1 = _cell(max(ax, bx), x0, w, nx)
        j0 = _cell(min(ay, by), y0, w, ny)
        j1 = _cell(max(ay, by), y0, w, ny)
        hit = False
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = j * nx + i
                for q in range(vstart[c], vstart[c + 1]):
                    v = vitems[q]
                    if v == a or v == b:
                        continue
                    s = ((vx[v] - ax) * (bx - ax) + (vy[v] - ay) * (by - ay)) / (length * length)
                    if s <= tol or s >= 1.0 - tol:
                        continue
                    d = abs(_orient(ax, ay, bx, by, vx[v], vy[v])) / length
                    if d <= tol * length:
                        hit = True
                        break
                if hit:
                    break
            if hit:
                break
        if hit:
            found += 1
    return found


@njit(**NUMBA_OPTS)
def _bucket_points(x, y, x0, y0, w, nx, ny):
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
def _occupancy(pts, centre, x0, y0, w, nx, ny, out):
    """Mark the cells of an nx x ny grid that hold at least one point."""
    for p in prange(pts.shape[0]):
        x = pts[p, 0] - centre[0]
        y = pts[p, 1] - centre[1]
        i = int(np.floor((x - x0) / w))
        j = int(np.floor((y - y0) / w))
        if 0 <= i < nx and 0 <= j < ny:
            out[j * nx + i] = True


# ---------------------------------------------------------------- measuring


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


def _grid_for(xmin, ymin, xmax, ymax, n_items):
    """A square bucket grid over a box with two buckets per item: a facet's bounding box then
    overlaps few buckets beyond its own, so a point tests few facets (locating the 25 M points of
    the scale benchmark against 55 k facets: 2.6-3.3 s at two items per bucket, 1.9 s here; the
    same facets found, as each point takes the first facet in index order that holds it)."""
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
    x0, y0, w, nx, ny = _grid_for(vx.min(), vy.min(), vx.max(), vy.max(), len(tri))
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
    _locate_points(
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


def _facet_faults(v, tri, normals):
    """Edges and their uses, degenerate and downward facets, stored normals that disagree, XY areas."""
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    edges, uses = np.unique(e, axis=0, return_counts=True)
    repeated = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0])
    f = v[tri]
    cross = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    area_xy = 0.5 * cross[:, 2]
    longest = np.max(np.linalg.norm(f - np.roll(f, 1, axis=1), axis=2), axis=1)
    degenerate = repeated | (np.abs(area_xy) <= 1e-12 * np.maximum(longest, 1e-300) ** 2)
    down = (~degenerate) & (area_xy < 0)
    normals_bad = 0
    if normals is not None:
        nlen = np.linalg.norm(normals, axis=1)
        unit = cross / np.maximum(np.linalg.norm(cross, axis=1), 1e-300)[:, None]
        has = (nlen > 0) & ~degenerate
        dots = np.einsum("ij,ij->i", normals[has] / nlen[has][:, None], unit[has])
        normals_bad = int((dots < NORMAL_DOT_MIN).sum())
    return dict(
        edges=edges,
        uses=uses,
        degenerate=int(degenerate.sum()),
        down=int(down.sum()),
        normals_bad=normals_bad,
        area_xy=float(np.abs(area_xy).sum()),
        area_3d=float(0.5 * np.linalg.norm(cross, axis=1).sum()),
    )


ERROR_CHUNKS = 8  # _error_summary's slices: its sums and ties do not depend on the number of threads


@njit(parallel=True, **NUMBA_OPTS)
def _error_summary(owner, err, precision):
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
def _xy_extent(cloud):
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


def _overreach(v, tri, cloud, centre):
    """Share of the mesh's XY area over cells (OVERREACH_CELL spacings wide) that hold no point."""
    vx, vy = v[:, 0], v[:, 1]
    ex, ey = _xy_extent(cloud)
    lo, hi = np.percentile(cloud[:: max(1, len(cloud) // 100000), :2], [1, 99], axis=0)
    if max(ex, ey) > 1e3 * max(hi - lo):  # a few stray points set the box: the spacing is the others'
        ex, ey = hi - lo
    cw = OVERREACH_CELL * np.sqrt(max(ex * ey, 1e-300) / len(cloud))
    cnx = int(min(max(np.ceil((vx.max() - vx.min()) / cw), 1), 4096))
    cny = int(min(max(np.ceil((vy.max() - vy.min()) / cw), 1), 4096))
    cw = max((vx.max() - vx.min()) / cnx, (vy.max() - vy.min()) / cny) * (1 + 1e-12)
    cx0, cy0 = vx.min(), vy.min()
    occ = np.zeros(cnx * cny, np.bool_)
    _occupancy(cloud, centre, cx0, cy0, cw, cnx, cny, occ)
    in_mesh = np.zeros(cnx * cny, np.bool_)
    _centres_in_mesh(facet_table(vx, vy, tri), cx0, cy0, cw, cnx, cny, in_mesh)
    return float((in_mesh & ~occ).sum() / max(in_mesh.sum(), 1))


@njit(parallel=True, **NUMBA_OPTS)
def _centres_in_mesh(ftab, x0, y0, w, nx, ny, out):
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


def check_mesh(
    facets: np.ndarray,
    cloud: np.ndarray,
    precision: float | None = None,
    normals: np.ndarray | None = None,
    min_covered: float = MIN_COVERED_FRACTION,
) -> dict:
    """Measure facets (T, 3, 3) against a cloud (N, 3); return a dict of figures.

    The mesh passes when it is valid (no overlap, T-junction, non-manifold,
    degenerate, downward or non-finite facet, no stored normal against its
    vertex order), covers at least ``min_covered`` of the points, and (with
    ``precision``) holds every covered point within it.
    """
    facets = np.asarray(facets, dtype=np.float64)
    cloud = np.asarray(cloud, dtype=np.float64)
    if facets.ndim != 3 or facets.shape[1:] != (3, 3) or len(facets) == 0:
        raise InputError("the mesh has no facets")
    finite = np.isfinite(facets).all(axis=(1, 2))
    if not finite.all():  # measured without them; they make the mesh invalid
        facets = facets[finite]
        normals = None if normals is None else normals[finite]
        if len(facets) == 0:
            raise InputError("the mesh has no facet with finite coordinates")
    with np.errstate(invalid="ignore", over="ignore"):
        if not np.isfinite(cloud.sum()):
            cloud = cloud[np.isfinite(cloud).all(axis=1)]
    if len(cloud) == 0:
        raise InputError("the cloud has no finite points")
    # centred on the mesh: a stray point at 1e30 must not take the mesh's own precision away
    flat = facets.reshape(-1, 3)
    centre = 0.5 * (flat.min(axis=0) + flat.max(axis=0))
    verts, tri = weld(facets)
    v = verts - centre
    vx, vy = np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])
    faults = _facet_faults(v, tri, normals)
    fi = facet_index(vx, vy, tri)
    owner, err = locate(v, tri, cloud, centre, fi)
    covered, worst, max_abs, sum_sq, over = _error_summary(owner, err, np.inf if precision is None else precision)
    overlaps = int(_count_overlaps(vx, vy, tri, fi.start, fi.items, fi.x0, fi.y0, fi.w, fi.nx, fi.ny, OVERLAP_REL))
    vstart, vitems = _bucket_points(vx, vy, fi.x0, fi.y0, fi.w, fi.nx, fi.ny)
    tj = int(
        _count_tjunctions(vx, vy, faults["edges"], vstart, vitems, fi.x0, fi.y0, fi.w, fi.nx, fi.ny, TJUNCTION_REL)
    )
    uses = faults["uses"]
    holes = sorted(boundary_loops(v, tri), key=lambda h: h[1])
    max_error = float(max_abs) if covered else 0.0
    valid = (
        overlaps == 0
        and tj == 0
        and int((uses > 2).sum()) == 0
        and faults["degenerate"] == 0
        and faults["down"] == 0
        and faults["normals_bad"] == 0
        and bool(finite.all())
    )
    covered_fraction = covered / len(cloud)
    return dict(
        triangles=int(len(tri)),
        vertices=int(len(verts)),
        edges=int(len(faults["edges"])),
        boundary_edges=int((uses == 1).sum()),
        non_manifold_edges=int((uses > 2).sum()),
        degenerate_facets=faults["degenerate"],
        downward_facets=faults["down"],
        normals_disagree=faults["normals_bad"],
        overlaps=overlaps,
        t_junctions=tj,
        points=int(len(cloud)),
        points_covered=covered,
        covered_fraction=covered_fraction,
        min_covered=min_covered,
        nonfinite_facets=int((~finite).sum()),
        max_error=max_error,
        rms_error=float(np.sqrt(sum_sq / covered)) if covered else 0.0,
        worst_point=[float(c) for c in cloud[worst]] if covered else None,
        worst_point_signed_error=float(err[worst]) if covered else 0.0,
        precision=precision,
        points_over_precision=int(over) if precision is not None else None,
        mesh_area=faults["area_xy"],
        mesh_area_3d=faults["area_3d"],
        overreach_fraction=_overreach(v, tri, cloud, centre),
        holes=len(holes),
        hole_narrowest=holes[0][1] if holes else None,
        hole_sizes=[dict(area=a, width=w) for a, w, _ in holes[:20]],
        valid=bool(valid),
        passed=bool(valid and covered_fraction >= min_covered and (precision is None or max_error <= precision)),
    )


def check_files(
    mesh_path: str | os.PathLike,
    cloud: str | os.PathLike | np.ndarray,
    precision: float | None = None,
    origin: tuple[float, float, float] | None = None,
    up: str = "+z",
    load_options: dict | None = None,
    min_covered: float = MIN_COVERED_FRACTION,
) -> dict:
    """Read a mesh and measure it against a cloud (a path, or an (N, 3) array already conditioned).

    A scanmesh STL that was written relative to a local origin says so in its
    header; that origin is added back (``origin`` overrides it).
    """
    if precision is not None and not (precision > 0):
        raise ScanmeshError(f"precision must be > 0, got {precision}")
    facets, normals, origin = mesh_with_origin(mesh_path, origin, with_normals=True)
    if isinstance(cloud, (str, os.PathLike)):
        from .condition import to_up

        cloud_name = os.path.abspath(cloud)
        cloud = to_up(read_cloud(cloud, **(load_options or {})), up)
    else:
        cloud_name = None
    report = check_mesh(
        facets + np.asarray(origin, dtype=np.float64), cloud, precision, normals=normals, min_covered=min_covered
    )
    report["mesh"] = os.path.abspath(mesh_path)
    report["cloud"] = cloud_name
    report["origin"] = list(origin)
    return report
