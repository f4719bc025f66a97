"""The other side of the error, measured apart from scanmesh's code: every mesh vertex against the
data's own surface, with SciPy and matplotlib only (the tests' and benchmarks' referee of the
referee).

The data's surface of a cloud is the linear interpolant over SciPy's Delaunay triangulation of
its points, where that triangle is at most 3 point spacings long (the spacing from the bounding
box: sqrt(width * height / N)); of a raster, the bilinear interpolant of its pixel centres. A
vertex outside that domain must stay within the z range of the points in its own triangles (sides
and corners included), plus or minus the precision (the triangles around them when its own hold
none).
"""

import numpy as np

DOMAIN_SPACINGS = 3.0


def bbox_spacing(xy):
    """sqrt(width * height / N) of (N, 2) points."""
    w, h = np.ptp(xy[:, 0]), np.ptp(xy[:, 1])
    return float(np.sqrt(max(w * h, 1e-300) / len(xy)))


WHOLE = 1_500_000  # clouds up to this many points are triangulated whole, larger ones near the vertices


def cloud_gap(verts, pts):
    """|z_v - data(x_v, y_v)| of each vertex (NaN outside the data's domain), by SciPy's Delaunay.
    The XY are centred first: Qhull on UTM-sized coordinates is not Delaunay (its lifted coordinate,
    x^2 + y^2 ~ 1e13, leaves it too few digits: on the hexbin ground cloud its interpolant is off by
    0.1 m at 1% of places, 1.6 m at worst, against the centred triangulation). A large cloud is
    triangulated near the vertices only (``_near_gap``)."""
    c = 0.5 * (pts[:, :2].min(axis=0) + pts[:, :2].max(axis=0))
    spacing = bbox_spacing(pts[:, :2])
    pts = np.column_stack([pts[:, :2] - c, pts[:, 2]])
    verts = np.column_stack([verts[:, :2] - c, verts[:, 2]])
    if len(pts) > WHOLE:
        return _near_gap(verts, pts, spacing)
    return _gap(verts, pts, spacing, np.full(len(verts), np.inf))[0]


def _near_gap(verts, pts, spacing):
    """cloud_gap of a large cloud: the points within r of each vertex triangulated together, a
    vertex's triangle kept where its circumcircle lies within r of it (no point outside could be in
    it), r growing for the rest."""
    from scipy.spatial import cKDTree

    tree = cKDTree(pts[:, :2])
    gap = np.full(len(verts), np.nan)
    todo = np.arange(len(verts))
    for r in (4 * spacing, 10 * spacing, 30 * spacing):
        found = tree.query_ball_point(verts[todo, :2], r, workers=-1)
        near = np.unique(np.concatenate([np.asarray(f, np.int64) for f in found] + [np.empty(0, np.int64)]))
        if len(near) < 3:
            break
        g, sure = _gap(verts[todo], pts[near], spacing, np.full(len(todo), r))
        gap[todo[sure]] = g[sure]
        todo = todo[~sure]
        if not len(todo):
            break
    return gap


def _gap(verts, pts, spacing, reach):
    """(gaps, sure): each vertex's gap over SciPy's Delaunay of ``pts``; sure where its triangle's
    circumcircle lies within ``reach`` of it (or it lies in none)."""
    from scipy.spatial import Delaunay

    d = Delaunay(pts[:, :2])
    s = d.find_simplex(verts[:, :2])
    gap = np.full(len(verts), np.nan)
    inside = np.flatnonzero(s >= 0)
    simp = d.simplices[s[inside]]
    xy = pts[:, :2]
    sides = np.max([np.hypot(*(xy[simp[:, i]] - xy[simp[:, (i + 1) % 3]]).T) for i in range(3)], axis=0)
    t = d.transform[s[inside]]
    b = np.einsum("ijk,ik->ij", t[:, :2], verts[inside, :2] - t[:, 2])
    w = np.column_stack([b, 1 - b.sum(1)])
    g = np.abs(verts[inside, 2] - (w * pts[simp, 2]).sum(1))
    ok = sides <= DOMAIN_SPACINGS * spacing
    gap[inside[ok]] = g[ok]
    # the circumcircle of each triangle found, against the reach every point near was taken within
    a, bb, cc = xy[simp[:, 0]], xy[simp[:, 1]], xy[simp[:, 2]]
    ux, uy, vx, vy = bb[:, 0] - a[:, 0], bb[:, 1] - a[:, 1], cc[:, 0] - a[:, 0], cc[:, 1] - a[:, 1]
    den = 2 * (ux * vy - uy * vx)
    ox = (vy * (ux**2 + uy**2) - uy * (vx**2 + vy**2)) / den
    oy = (ux * (vx**2 + vy**2) - vx * (ux**2 + uy**2)) / den
    far = np.hypot(a[:, 0] + ox - verts[inside, 0], a[:, 1] + oy - verts[inside, 1]) + np.hypot(ox, oy)
    sure = np.ones(len(verts), bool)
    sure[inside] = far <= reach[inside]
    return gap, sure


def raster_gap(verts, z, x0, y0, sx, sy):
    """|z_v - bilinear(x_v, y_v)| of each vertex (NaN outside the pixel centres or next to nodata);
    ``z`` is (ny, nx) with row 0 at the top, NaN for nodata; pixel (row, col)'s centre is
    (x0 + col * sx, y0 + (ny - 1 - row) * sy)."""
    from scipy.interpolate import RegularGridInterpolator

    ny, nx = z.shape
    xs = x0 + np.arange(nx) * sx
    ys = y0 + np.arange(ny) * sy
    f = RegularGridInterpolator((ys, xs), z[::-1], bounds_error=False, fill_value=np.nan)
    return np.abs(verts[:, 2] - f(verts[:, [1, 0]]))


def facet_ranges(verts, tri, pts, reach=0.0):
    """The z range (lo, hi) of the points in each facet, sides and corners included (a point on a side
    is in both facets, and so is one within ``reach`` of it, a number or one per facet: a pin's vertex
    is written at float32's place, its point is not): each point's facet by matplotlib's trapezoid
    map (or, for a point it leaves out, among the facets whose centroids are nearest it: SciPy's k-d
    tree), then the facets around that one; inf, -inf for a facet holding none."""
    from scipy.spatial import cKDTree

    f = verts[tri][:, :, :2]
    owner = _trifinder(verts, tri, pts)
    todo = np.flatnonzero(owner < 0)
    tree = cKDTree(f.mean(axis=1))
    # a point the trapezoid map leaves out may still be on a side (to rounding): the facets whose
    # centroids are nearest it (more, then all of them, when the map could not be made)
    for k in (24,) if len(todo) < len(pts) else (24, 200, len(tri)):
        k = min(k, len(tri))
        _, cand = tree.query(pts[todo, :2], k=k)
        cand = cand.reshape(len(todo), k)
        for j in range(k):
            held = _holds(f[cand[:, j]], pts[todo, :2]) & (owner[todo] < 0)
            owner[todo[held]] = cand[held, j]
        todo = todo[owner[todo] < 0]
        if not len(todo) or k == len(tri):
            break
    lo, hi = np.full(len(tri), np.inf), np.full(len(tri), -np.inf)
    has = np.flatnonzero(owner >= 0)
    reach = np.broadcast_to(np.asarray(reach, float), (len(tri),))
    # a point further inside its facet than any reach (and rounding) from every side is that facet's
    # alone: no other facet is within reach of it
    longest = float(np.hypot(*(f - f[:, [1, 2, 0]]).reshape(-1, 2).T).max()) if len(f) else 0.0
    deep = _margin(f[owner[has]], pts[has, :2]) > 2.0 * float(reach.max(initial=0.0)) + 2e-9 * longest
    _widen(lo, hi, owner[has[deep]], pts[has[deep], 2])
    has = has[~deep]
    table = _facets_around(tri)
    for j in range(table.shape[1]):  # each point near a side against every facet around its own
        c = table[owner[has], j]
        held = _holds(f[c], pts[has, :2], reach[c])
        _widen(lo, hi, c[held], pts[has[held], 2])
    return lo, hi


def _margin(f, q):
    """The least signed distance of each point q[i] from the sides of the facet f[i] (inside: > 0)."""
    m = np.full(len(q), np.inf)
    for i in range(3):
        a, b = f[:, i], f[:, (i + 1) % 3]
        side = np.maximum(np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]), 1e-300)
        cross = (b[:, 0] - a[:, 0]) * (q[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (q[:, 0] - a[:, 0])
        m = np.minimum(m, cross / side)
    return m


def _widen(lo, hi, facet, z):
    """lo, hi widened by the heights z of the points in ``facet`` (one sort, not ufunc.at)."""
    if not len(facet):
        return
    order = np.argsort(facet, kind="stable")
    facet, z = facet[order], z[order]
    first = np.flatnonzero(np.r_[True, facet[1:] != facet[:-1]])
    at = facet[first]
    lo[at] = np.minimum(lo[at], np.minimum.reduceat(z, first))
    hi[at] = np.maximum(hi[at], np.maximum.reduceat(z, first))


def _trifinder(verts, tri, pts):
    """Each point's facet by matplotlib's trapezoid map (-1: none, or every point when the map
    cannot be made of this mesh)."""
    import matplotlib.tri as mtri

    try:
        find = mtri.Triangulation(verts[:, 0], verts[:, 1], tri).get_trifinder()
        return np.asarray(find(pts[:, 0], pts[:, 1]), np.int64)
    except (RuntimeError, ValueError):
        return np.full(len(pts), -1, np.int64)


def _facets_around(tri):
    """(T, W) the facets sharing a corner with each facet (itself first; rows padded with itself)."""
    nv = int(tri.max()) + 1
    order = np.argsort(tri.ravel(), kind="stable")
    ptr = np.zeros(nv + 1, np.int64)
    np.cumsum(np.bincount(tri.ravel(), minlength=nv), out=ptr[1:])
    of = order // 3  # the facets at each vertex, by ptr
    deg = np.diff(ptr)
    width = 1 + 3 * int(deg.max())
    table = np.repeat(np.arange(len(tri))[:, None], width, axis=1)
    col = np.ones(len(tri), np.int64)
    for k in range(3):
        v = tri[:, k]
        for j in range(int(deg.max())):
            ok = j < deg[v]
            table[ok, col[ok]] = of[ptr[v[ok]] + j]
            col[ok] += 1
    return table


def _holds(f, q, reach=0.0):
    """Whether each facet f[i] (3, 2) holds the point q[i], or lies within ``reach`` of it side by side
    (and a relative 1e-9 for rounding)."""
    held = np.ones(len(q), bool)
    for i in range(3):
        a, b = f[:, i], f[:, (i + 1) % 3]
        side = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
        cross = (b[:, 0] - a[:, 0]) * (q[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (q[:, 0] - a[:, 0])
        held &= cross >= -(reach + 1e-9 * side) * side
    return held


def star_range_gap(verts, tri, pts, outside, origin=(0.0, 0.0, 0.0)):
    """For the vertices ``outside`` (a mask): how far each lies beyond the z range of the points in
    its own triangles, sides and corners included (0 within it; the triangles that share a vertex
    with them when its own hold none; NaN when those hold none either). ``origin``: what the file's
    float32 coordinates were written relative to (two of their steps at a facet's own corners count
    as on its side: the whole mesh's largest step took in a point 4 steps beside one, in the facet
    across)."""
    reach = 2 * 2.0**-23 * np.abs(verts[tri][:, :, :2] - np.asarray(origin, float)[:2]).max(axis=(1, 2))
    if len(pts) > WHOLE:  # only the points under the facets near the vertices asked about
        pts = _under(verts, tri, pts, outside)
    lo, hi = facet_ranges(verts, tri, pts, reach)
    gap = np.full(len(verts), np.nan)
    for v in np.flatnonzero(outside):
        star = np.flatnonzero((tri == v).any(axis=1))
        if not np.isfinite(lo[star]).any():
            star = np.flatnonzero(np.isin(tri, tri[star]).any(axis=1))
        a, b = lo[star].min(), hi[star].max()
        if np.isfinite(a):
            gap[v] = max(a - verts[v, 2], verts[v, 2] - b, 0.0)
    return gap


def _under(verts, tri, pts, outside):
    """The points within the bounding boxes of the facets around the vertices ``outside`` (and the
    facets around those), found over a grid of cells."""
    star = np.isin(tri, np.flatnonzero(outside)).any(axis=1)
    ring = np.isin(tri, np.unique(tri[star])).any(axis=1)
    f = verts[tri[ring]][:, :, :2]
    lo, hi = f.min(axis=1), f.max(axis=1)
    h = float(np.median(np.max(hi - lo, axis=1))) or 1.0
    x0, y0 = pts[:, 0].min(), pts[:, 1].min()
    nx, ny = int(np.ptp(pts[:, 0]) / h) + 2, int(np.ptp(pts[:, 1]) / h) + 2
    mark = np.zeros((ny, nx), bool)
    for (a, b), (c, d) in zip(((lo - [x0, y0]) / h).astype(int), ((hi - [x0, y0]) / h).astype(int), strict=True):
        mark[max(b, 0) : min(d, ny - 1) + 1, max(a, 0) : min(c, nx - 1) + 1] = True
    i = np.clip(((pts[:, 0] - x0) / h).astype(int), 0, nx - 1)
    j = np.clip(((pts[:, 1] - y0) / h).astype(int), 0, ny - 1)
    return pts[mark[j, i]]


def over(gap, precision, zmax):
    """Vertices further than the precision plus one float32 step of the largest |z| (NaN never)."""
    return np.nan_to_num(gap, nan=0.0) > precision * (1 + 1e-6) + 2e-6 + 1.2e-7 * zmax


def islands(tri):
    """(islands of 1-2 triangles that touch the rest only at vertices, edge-connected pieces)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    nt = len(tri)
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(nt), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, owner = e[order], owner[order]
    same = np.flatnonzero((e[1:] == e[:-1]).all(axis=1))
    a, b = owner[same], owner[same + 1]
    g = coo_matrix((np.ones(len(a)), (a, b)), shape=(nt, nt))
    pieces, label = connected_components(g, directed=False)
    size = np.bincount(label, minlength=pieces)
    small = np.flatnonzero(size <= 2)
    touching = 0
    for piece in small:
        vs = np.unique(tri[label == piece])
        others = np.isin(tri, vs).any(axis=1) & (label != piece)
        touching += bool(others.any())
    return touching, int(pieces)
