"""The referee's other side: every mesh vertex against the data's own surface, measured with a
triangulation and a location of the referee's own (Shewchuk's Triangle and referee/locate), none
of the mesher's code.

The data's surface of a cloud is the linear interpolant over the Delaunay triangulation of its
points, where that triangle is at most DOMAIN_SPACINGS point spacings long (the spacing of the
bounding box: sqrt(width * height / N)); of a raster, the bilinear interpolant of its pixel
centres (SciPy's RegularGridInterpolator; nodata pixels left out). A vertex outside that domain
must lie within the z range of the points in its own facets (sides and corners included; when
they hold none, of the facets around them: a corner within PINCH_REACH_REL of a side of one, a
solid's pinch copy, is the same corner), plus or minus the precision.

Only the points near the vertices are triangulated: those in the square cells within ``ring`` cells
of a vertex's cell. A vertex's triangle is the whole cloud's when its circumcircle lies inside the
cells looked at; the rest are triangulated again with more rings.
"""

from __future__ import annotations

import numpy as np

from ..core.tolerances import DOMAIN_SPACINGS, ON_SIDE_ULPS
from .locate import locate

RINGS = (4, 8, 24)  # the cells around each vertex triangulated, growing for the vertices not yet sure
PINCH_REACH_REL = 5e-4  # corners this close (in the facets' longest side) are one: tools/solid.py nudges 1e-4
MAX_CELLS = 1 << 26  # the cell grid's size (a coarser cell past it)


def vertex_side(verts, tri, cloud, centre, precision, raster=None, origin=(0.0, 0.0, 0.0), pinches=False):
    """The vertex side of a mesh (vertices ``verts`` relative to ``centre``, the cloud not, the file's
    coordinates relative to ``origin``): a dict of figures, and ``vertices_over`` counted against
    ``precision`` (none without one). ``pinches``: a solid's top, whose pinch vertices were split
    into copies a nudge apart (tools/solid.py): measured as the one vertex of the surface."""
    if pinches:
        verts, tri = _join_pinch_copies(verts, tri)
    z_abs = np.abs(verts[:, 2] + centre[2])
    slack = 2.0**-23 * float(z_abs.max()) if len(z_abs) else 0.0  # one float32 step of the file
    pts = np.column_stack([cloud[:, :2] - centre[:2], cloud[:, 2] - centre[2]])
    spacing = bbox_spacing(pts)
    grid = raster_grid(pts, raster) if raster is not None else None
    if grid is not None:
        gap = raster_gap(verts, grid)
    else:
        gap = cloud_gap(verts, pts, spacing)
    inside = np.isfinite(gap)
    written = verts[:, :2] + (np.asarray(centre, float) - np.asarray(origin, float))[:2]
    excess = star_excess(verts, tri, pts, ~inside, ON_SIDE_ULPS * 2.0**-23 * np.abs(written).max(axis=1))
    limit = np.inf if precision is None else precision + slack
    over = (np.nan_to_num(gap) > limit) | (np.nan_to_num(excess) > limit)
    g = gap[inside]
    worst = int(np.flatnonzero(inside)[np.argmax(g)]) if len(g) else None
    return dict(
        data_surface="bilinear over the pixel centres" if grid is not None else "Delaunay over the points",
        data_spacing=spacing,
        vertices_measured=int(inside.sum()),
        vertices_outside=int((~inside).sum()),
        max_vertex_error=float(g.max()) if len(g) else 0.0,
        vertex_outside_excess=float(np.nanmax(excess)) if np.isfinite(excess).any() else 0.0,
        vertices_over=int(over.sum()) if precision is not None else None,
        worst_vertex=[float(c) for c in verts[worst] + centre] if worst is not None else None,
    )


def _join_pinch_copies(verts, tri):
    """The vertices closer than PINCH_REACH_REL of their longest side to another welded into it."""
    f = verts[tri][:, :, :2]
    side = np.hypot(*(f - f[:, [1, 2, 0]]).reshape(-1, 2).T).reshape(-1, 3).max(axis=1)
    longest = np.zeros(len(verts))
    for k in range(3):
        np.maximum.at(longest, tri[:, k], side)
    into = np.arange(len(verts))
    for a, b in close_pairs(verts[:, :2], PINCH_REACH_REL * float(longest.max())):
        if np.hypot(*(verts[a, :2] - verts[b, :2])) <= PINCH_REACH_REL * max(longest[a], longest[b]):
            into[max(a, b)] = into[min(a, b)]
    used, tri = np.unique(into[tri], return_inverse=True)
    return verts[used], tri.reshape(-1, 3)


def bbox_spacing(pts):
    w, h = float(np.ptp(pts[:, 0])), float(np.ptp(pts[:, 1]))
    return float(np.sqrt(w * h / len(pts))) if w * h > 0 else (max(w, h) / len(pts) or 1.0)


def raster_grid(pts, pixel):
    """(z grid, NaN for nodata, with row 0 at the lowest y; x0, y0, sx, sy) of points on one lattice
    of pitch ``pixel``, or None when they are not (a raster turned by --up is a cloud)."""
    sx, sy = float(pixel[0]), float(pixel[1])
    x0, y0 = pts[:, 0].min(), pts[:, 1].min()
    col, row = np.rint((pts[:, 0] - x0) / sx), np.rint((pts[:, 1] - y0) / sy)
    if np.abs(pts[:, 0] - x0 - col * sx).max() > 1e-6 * sx or np.abs(pts[:, 1] - y0 - row * sy).max() > 1e-6 * sy:
        return None
    col, row = col.astype(np.int64), row.astype(np.int64)
    z = np.full((row.max() + 1, col.max() + 1), np.nan)
    z[row, col] = pts[:, 2]
    return z, x0, y0, sx, sy


def raster_gap(verts, grid):
    """|z - bilinear| at each vertex; NaN off the pixel centres or beside a nodata pixel."""
    from scipy.interpolate import RegularGridInterpolator

    z, x0, y0, sx, sy = grid
    ys, xs = y0 + sy * np.arange(z.shape[0]), x0 + sx * np.arange(z.shape[1])
    f = RegularGridInterpolator((ys, xs), z, bounds_error=False, fill_value=np.nan)
    return np.abs(verts[:, 2] - f(verts[:, [1, 0]]))


def cloud_gap(verts, pts, spacing):
    """|z - data| at each vertex inside the data's domain (NaN outside it), the triangles made for
    the points near the vertices and kept where their circumcircles lie among those points."""
    gap = np.full(len(verts), np.nan)
    todo = np.arange(len(verts))
    h = spacing
    x0, y0 = pts[:, 0].min(), pts[:, 1].min()
    while (np.ptp(pts[:, 0]) / h + 2) * (np.ptp(pts[:, 1]) / h + 2) > MAX_CELLS:
        h *= 2.0
    nx = int(np.ptp(pts[:, 0]) / h) + 2
    ny = int(np.ptp(pts[:, 1]) / h) + 2
    pcell = _cells(pts, x0, y0, h, nx, ny)
    for n, ring in enumerate(RINGS):
        if not len(todo):
            break
        last = n == len(RINGS) - 1
        todo = _measure(verts, pts, pcell, todo, x0, y0, h, nx, ny, ring, spacing, gap, last)
    return gap


def _cells(xy, x0, y0, h, nx, ny):
    i = np.clip(((xy[:, 0] - x0) / h).astype(np.int64), 0, nx - 1)
    j = np.clip(((xy[:, 1] - y0) / h).astype(np.int64), 0, ny - 1)
    return j * nx + i


def grow(mark, r):
    """The (ny, nx) mask ``mark`` grown by ``r`` cells each way: SciPy's binary_dilation with a
    square of (2r + 1)^2 ones, cell for cell (its import, scipy.ndimage's, cost check 0.15 s)."""
    for axis in (0, 1):
        m = mark.copy()
        n = mark.shape[axis]
        for k in range(1, min(r, n - 1) + 1):
            if axis == 0:
                m[k:] |= mark[:-k]
                m[:-k] |= mark[k:]
            else:
                m[:, k:] |= mark[:, :-k]
                m[:, :-k] |= mark[:, k:]
        mark = m
    return mark


def _measure(verts, pts, pcell, todo, x0, y0, h, nx, ny, ring, spacing, gap, last):
    """One pass: the points within ``ring`` cells of the vertices ``todo``, their triangulation, each
    vertex's triangle; fills ``gap`` where that triangle is sure (or on the last pass) and returns
    the vertices left."""
    import triangle

    mark = np.zeros(nx * ny, bool)
    mark[_cells(verts[todo], x0, y0, h, nx, ny)] = True
    mark = grow(mark.reshape(ny, nx), ring).ravel()
    near = pts[mark[pcell]]
    if len(near) < 3:
        return np.empty(0, np.int64)  # no data near: outside
    try:
        dt = triangle.triangulate({"vertices": near[:, :2]}, "Q")["triangles"]
    except Exception:  # all on one line: no triangle holds a vertex
        return np.empty(0, np.int64)
    owner, err = locate(near, dt, verts[todo], centre=np.zeros(3))
    found = owner >= 0
    t = dt[np.maximum(owner, 0)]
    a, b, c = near[t[:, 0], :2], near[t[:, 1], :2], near[t[:, 2], :2]
    centre, radius = _circles(a, b, c)
    reach = ring * h  # every point this close to the vertex is among ``near``
    sure = found & (np.hypot(*(centre - verts[todo, :2]).T) + radius <= reach)
    longest = np.max([np.hypot(*(a - b).T), np.hypot(*(b - c).T), np.hypot(*(c - a).T)], axis=0)
    short = longest <= DOMAIN_SPACINGS * spacing
    # a triangle not sure to be the cloud's but long (or none): the cloud's would be long too (or none)
    # when every point within the domain's reach was looked at
    far = reach >= DOMAIN_SPACINGS * spacing
    settled = sure | last | ((~short | ~found) & far)
    keep = settled & found & short
    gap[todo[keep]] = np.abs(err[keep])
    return todo[~settled]


def _circles(a, b, c):
    """Centres (K, 2) and radii (K,) of the circles through a, b, c."""
    bx, by = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    cx, cy = c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]
    d = 2.0 * (bx * cy - by * cx)
    with np.errstate(divide="ignore", invalid="ignore"):
        ox = (cy * (bx * bx + by * by) - by * (cx * cx + cy * cy)) / d
        oy = (bx * (cx * cx + cy * cy) - cx * (bx * bx + by * by)) / d
    return a + np.column_stack([ox, oy]), np.hypot(ox, oy)


def star_excess(verts, tri, pts, outside, reach):
    """For each vertex of the mask ``outside``: how far it lies beyond the z range of the points in
    its own facets, sides and corners included (within ``reach`` of the vertex's own written
    float32 steps: the (V,) slack per vertex; 0 within; the facets around its own when those hold
    none; NaN when those hold none either)."""
    excess = np.full(len(verts), np.nan)
    vs = np.flatnonzero(outside)
    if not len(vs):
        return excess
    owner, _ = locate(verts, tri, pts, centre=np.zeros(3))
    ptr, around = _incidence(tri, len(verts))
    lo, hi = _closed_ranges(verts, tri, pts, owner, vs, reach)
    for v in vs:
        star = around[ptr[v] : ptr[v + 1]]
        a, b = lo[star].min(), hi[star].max()
        if not a <= b:  # its facets hold no point: the facets around them
            ring = _around(verts, tri, star)
            a, b = lo[ring].min(), hi[ring].max()
        if a <= b:
            excess[v] = max(a - verts[v, 2], verts[v, 2] - b, 0.0)
    return excess


def _incidence(tri, nv):
    """The facets at each vertex as CSR (ptr, facets)."""
    ptr = np.zeros(nv + 1, np.int64)
    np.cumsum(np.bincount(tri.ravel(), minlength=nv), out=ptr[1:])
    return ptr, np.argsort(tri.ravel(), kind="stable") // 3


def _around(verts, tri, star):
    """The facets with a corner at (or a pinch copy's nudge from) a corner of the facets ``star``."""
    corners = np.unique(tri[star])
    reach = PINCH_REACH_REL * float(
        np.hypot(*(verts[tri[star]][:, :, :2] - verts[tri[star]][:, [1, 2, 0], :2]).reshape(-1, 2).T).max()
    )
    c = verts[corners, :2]
    k, near = box_pairs(c - reach, c + reach, verts[:, :2])
    near = near[np.hypot(*(verts[near, :2] - c[k]).T) <= reach]
    return np.flatnonzero(np.isin(tri, np.unique(near)).any(axis=1))


def _closed_ranges(verts, tri, pts, owner, vs, reach):
    """The z range of the points in each facet near the vertices ``vs`` (their facets and the facets
    around those), a point on a side or at a corner in each facet it touches: the covered points
    within the facet's circle (grown by its reach) are tested against it, so a facet costs the points
    near it, not the facets at its corners (3,000 stacked facets: N^2 of those)."""
    star = np.isin(tri, vs).any(axis=1)
    ring = np.flatnonzero(np.isin(tri, np.unique(tri[star])).any(axis=1))
    lo, hi = np.full(len(tri), np.inf), np.full(len(tri), -np.inf)
    near = np.zeros(len(tri) + 1, bool)  # the facets sharing a corner with the ring's: whose points may touch it
    near[np.flatnonzero(np.isin(tri, np.unique(tri[ring])).any(axis=1))] = True
    mine = np.flatnonzero(near[owner])  # owner -1 (not covered) reads near[-1], always False
    if not len(mine) or not len(ring):
        return lo, hi
    corners = verts[tri[ring], :2]  # (R, 3, 2)
    slack = reach[tri[ring]].max(axis=1)
    with np.errstate(invalid="ignore"):  # a corner of no angle and no slack: none beyond its sides
        grown = np.nan_to_num(slack * _corner_reach(corners), nan=-np.inf)
    f, i = box_pairs(corners.min(axis=1) - grown[:, None], corners.max(axis=1) + grown[:, None], pts[mine, :2])
    held = _near_facets(corners[f], pts[mine[i], :2], slack[f])
    f, z = ring[f[held]], pts[mine[i[held]], 2]
    if len(f):  # each facet's min and max over its runs (ufunc.at is slow)
        order = np.argsort(f, kind="stable")
        f, z = f[order], z[order]
        first = np.flatnonzero(np.r_[True, f[1:] != f[:-1]])
        lo[f[first]], hi[f[first]] = np.minimum.reduceat(z, first), np.maximum.reduceat(z, first)
    return lo, hi


def _corner_reach(corners):
    """How far beyond its corners (in reaches) a triangle's sides moved out by a reach meet: the
    largest 1 / sin(angle / 2) of its corners (infinite at a corner of no angle)."""
    u = np.roll(corners, -1, axis=1) - corners
    w = np.roll(corners, 1, axis=1) - corners
    lengths = np.hypot(u[..., 0], u[..., 1]) * np.hypot(w[..., 0], w[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_a = np.where(lengths > 0, (u * w).sum(axis=2) / lengths, 1.0)
        return (1.0 / np.sqrt(np.maximum(0.5 * (1.0 - cos_a), 0.0))).max(axis=1)


def _near_facets(corners, q, reach):
    """Which points q[k] (K, 2) lie in the triangle corners[k] (K, 3, 2), or within reach[k] of it
    side by side."""
    held = np.ones(len(q), bool)
    for i in range(3):
        a, b = corners[:, i], corners[:, (i + 1) % 3]
        cross = (b[:, 0] - a[:, 0]) * (q[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (q[:, 0] - a[:, 0])
        held &= cross >= -reach * np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    return held


def box_pairs(lo, hi, q):
    """(box, point) index pairs of every point of q (K, 2) within each box [lo, hi] (B, 2; an
    infinite side takes every point that way, an empty box none), found over a grid of cells about
    a quarter of the boxes' median size: a box costs the points in the cells it spans."""
    none = np.empty(0, np.int64), np.empty(0, np.int64)
    if not len(q):
        return none
    qmin, qmax = q.min(axis=0), q.max(axis=0)
    lo, hi = np.maximum(lo, qmin), np.minimum(hi, qmax)
    live = np.flatnonzero((lo <= hi).all(axis=1))
    if not len(live):
        return none
    span = np.maximum(qmax - qmin, 1e-300)
    fine = np.sqrt(span[0] * span[1] / (4.0 * len(q)))  # about 4 cells a point at most
    h = max(0.25 * float(np.median((hi - lo)[live].max(axis=1))), fine, float(span.max()) / 2048.0, 1e-300)
    n = np.minimum((span / h).astype(np.int64) + 1, 2048)
    cell = lambda p: np.minimum(((p - qmin) / h).astype(np.int64), n - 1)  # noqa: E731
    cq = cell(q)
    key = cq[:, 1] * n[0] + cq[:, 0]
    order = np.argsort(key, kind="stable")
    start = np.searchsorted(key[order], np.arange(n[0] * n[1] + 1))
    c0, c1 = cell(lo[live]), cell(hi[live])
    w = c1 - c0 + 1
    box, k = _expand(w[:, 0] * w[:, 1])
    cid = (c0[box, 1] + k // w[box, 0]) * n[0] + c0[box, 0] + k % w[box, 0]
    at, m = _expand(start[cid + 1] - start[cid])
    b, p = live[box[at]], order[start[cid[at]] + m]
    x, y = q[p, 0], q[p, 1]
    inside = (x >= lo[b, 0]) & (x <= hi[b, 0]) & (y >= lo[b, 1]) & (y <= hi[b, 1])
    return b[inside], p[inside]


def _expand(counts):
    """(owner, k) for every k < counts[owner], owner by owner."""
    owner = np.repeat(np.arange(len(counts)), counts)
    return owner, np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)


def close_pairs(xy, r):
    """The pairs (a, b), a < b, of the points xy (N, 2) within r of each other, in sorted order
    (SciPy's cKDTree.query_pairs, sorted)."""
    a, b = box_pairs(xy - r, xy + r, xy)
    keep = (a < b) & (np.hypot(*(xy[a] - xy[b]).T) <= r)
    a, b = a[keep], b[keep]
    order = np.lexsort((b, a))
    return list(zip(a[order].tolist(), b[order].tolist(), strict=True))
