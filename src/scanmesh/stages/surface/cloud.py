"""The data's surface of a cloud: the linear interpolant over the Delaunay triangulation of its
points, found for each query from the points in square buckets around it.

The rings of buckets grow until the Delaunay triangle of the points looked at, at the query, has
its circumcircle inside them (so no other point of the cloud can lie in it: the triangle is the
whole cloud's), or until they hold every point within ``reach`` (then a triangle of the whole cloud
short enough to be data would be among them). The triangle is built on the fly: gift wrapping from
the nearest point's nearest neighbour (an edge of every Delaunay triangulation), then a visibility
walk towards the query. Where points are cocircular, every triangle some Delaunay triangulation
may hold at the query counts (the referee's may take either diagonal); duplicates of one XY count
with their z range.
"""

import cython
import numpy as np
from cython.parallel import prange, threadid

from ...core.threads import cores
from ...core.tolerances import COCIRCLE_REL, DOMAIN_BAND_REL, SURFACE_MAX_CANDIDATES

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs, floor, sqrt
    from cython.cimports.scanmesh.core.layout import D_BOTH, D_INSIDE, D_OUTSIDE
    from cython.cimports.scanmesh.core.tolerances import COCIRCLE_ROOM, MAX_COCIRCLE
    from cython.cimports.scanmesh.stages.surface.buckets import clamp_cell
else:
    from math import fabs, floor, sqrt
    from math import inf as INFINITY

    from ...core.layout import D_BOTH, D_INSIDE, D_OUTSIDE
    from ...core.tolerances import COCIRCLE_ROOM, MAX_COCIRCLE
    from .buckets import clamp_cell

WALK_STEPS = cython.declare(cython.int, 64)  # a visibility walk longer than this gives up (rounding, degenerate)
_COCIRCLE_REL = cython.declare(cython.double, COCIRCLE_REL)
_DOMAIN_BAND_REL = cython.declare(cython.double, DOMAIN_BAND_REL)


def cloud_bounds(ix, reach, same2, qx, qy, out):
    """out[:, j] for each query (see Surface.bounds)."""
    scratch = np.empty((cores(), 4, SURFACE_MAX_CANDIDATES))
    _cloud_bounds(*ix.args(), reach, same2, qx, qy, out, scratch)


@cython.ccall
def _cloud_bounds(
    cloud: cython.const[cython.double][:, ::1],
    centre: cython.double[::1],
    items: cython.int[::1],
    start: cython.longlong[::1],
    dead: cython.uchar[::1],
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    reach: cython.double,
    same2: cython.double,
    qx: cython.double[::1],
    qy: cython.double[::1],
    out: cython.double[:, ::1],
    scratch: cython.double[:, :, ::1],
) -> cython.void:
    j: cython.Py_ssize_t
    for j in prange(qx.shape[0], nogil=True, schedule="dynamic", chunksize=64):
        _cloud_one(
            cloud,
            centre,
            items,
            start,
            dead,
            x0,
            y0,
            h,
            nx,
            ny,
            reach,
            same2,
            qx[j],
            qy[j],
            out,
            j,
            scratch[threadid()],
        )


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _cloud_one(
    cloud: cython.const[cython.double][:, ::1],
    centre: cython.double[::1],
    items: cython.int[::1],
    start: cython.longlong[::1],
    dead: cython.uchar[::1],
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    reach: cython.double,
    same2: cython.double,
    qx: cython.double,
    qy: cython.double,
    out: cython.double[:, ::1],
    j: cython.Py_ssize_t,
    buf: cython.double[:, ::1],
) -> cython.void:
    """One query: rings of buckets around it until its Delaunay triangle is the cloud's, or the rings
    hold every point within ``reach``; then classify (see the module doc)."""
    bx = clamp_cell(floor((qx - x0) / h), nx)
    by = clamp_cell(floor((qy - y0) / h), ny)
    n: cython.Py_ssize_t = 0
    r: cython.Py_ssize_t = 0
    t = cython.declare(cython.longlong[3])
    while True:
        m = _gather_ring(cloud, centre, items, start, dead, nx, ny, bx, by, r, qx, qy, buf, n)
        full: cython.bint = m < 0
        if not full:
            n = m
        # the square the whole rings in the buffer have looked at, around q (ring r, when it did not
        # fit, is not among them): nothing beyond the grid's edge
        g: cython.Py_ssize_t = r - 1 if full else r
        lox = -INFINITY if bx - g <= 0 else x0 + (bx - g) * h - qx
        hix = INFINITY if bx + g >= nx - 1 else x0 + (bx + g + 1) * h - qx
        loy = -INFINITY if by - g <= 0 else y0 + (by - g) * h - qy
        hiy = INFINITY if by + g >= ny - 1 else y0 + (by + g + 1) * h - qy
        seen = min(min(-lox, hix), min(-loy, hiy))  # every point this close to q is in the buffer
        whole: cython.bint = seen >= reach or full
        if n > 0:
            found = _locate(buf, n, t, same2)
            sure: cython.bint = found >= 0 and _circle_inside(buf, t, lox, hix, loy, hiy)
            if sure or whole:
                _classify(buf, n, t, found, sure, reach, out, j)
                a, _ = _nearest_to(buf, n, 0.0, 0.0, -1)
                out[3, j] = buf[2, a]  # the nearest point's z (the lowest, of duplicates)
                return
        elif whole:
            out[2, j] = D_OUTSIDE  # no point within reach: nothing known
            return
        r += 1


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _gather_ring(
    cloud: cython.const[cython.double][:, ::1],
    centre: cython.double[::1],
    items: cython.int[::1],
    start: cython.longlong[::1],
    dead: cython.uchar[::1],
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    bx: cython.Py_ssize_t,
    by: cython.Py_ssize_t,
    r: cython.Py_ssize_t,
    qx: cython.double,
    qy: cython.double,
    buf: cython.double[:, ::1],
    n: cython.Py_ssize_t,
) -> cython.Py_ssize_t:
    """Add the live points of the buckets r rings around (bx, by) to buf (relative to q; one entry per
    XY, its duplicates' z range in buf[2:4]); returns the new count, -1 when buf is full."""
    cap: cython.Py_ssize_t = buf.shape[1]
    a: cython.Py_ssize_t
    b: cython.Py_ssize_t
    i: cython.Py_ssize_t
    k: cython.Py_ssize_t
    for b in range(max(0, by - r), min(ny, by + r + 1)):
        for a in range(max(0, bx - r), min(nx, bx + r + 1)):
            if b != by - r and b != by + r and a != bx - r and a != bx + r:
                continue  # inside the ring: looked at already
            first = n
            for i in range(start[b * nx + a], start[b * nx + a + 1]):
                if dead[i]:
                    continue
                p = items[i]
                dx, dy = cloud[p, 0] - centre[0] - qx, cloud[p, 1] - centre[1] - qy
                pz = cloud[p, 2] - centre[2]
                k = first
                while k < n and not (buf[0, k] == dx and buf[1, k] == dy):
                    k += 1
                if k < n:  # the same XY as one already here: one place, its z range
                    buf[2, k], buf[3, k] = min(buf[2, k], pz), max(buf[3, k], pz)
                    continue
                if n == cap:
                    return -1
                buf[0, n], buf[1, n], buf[2, n], buf[3, n] = dx, dy, pz, pz
                n += 1
    return n


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _cross(
    buf: cython.double[:, ::1], a: cython.Py_ssize_t, b: cython.Py_ssize_t, c: cython.Py_ssize_t
) -> cython.double:
    """orient(a, b, c) of buffer entries (> 0: c left of a -> b); c = -1 is the query (0, 0)."""
    cx: cython.double = 0.0
    cy: cython.double = 0.0
    if c >= 0:
        cx, cy = buf[0, c], buf[1, c]
    return (buf[0, b] - buf[0, a]) * (cy - buf[1, a]) - (buf[1, b] - buf[1, a]) * (cx - buf[0, a])


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _nearest_to(
    buf: cython.double[:, ::1], n: cython.Py_ssize_t, px: cython.double, py: cython.double, skip: cython.Py_ssize_t
) -> tuple[cython.Py_ssize_t, cython.double]:
    best: cython.Py_ssize_t = -1
    d2: cython.double = INFINITY
    i: cython.Py_ssize_t
    for i in range(n):
        if i == skip:
            continue
        e = (buf[0, i] - px) * (buf[0, i] - px) + (buf[1, i] - py) * (buf[1, i] - py)
        if e < d2:
            best, d2 = i, e
    return best, d2


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _third(
    buf: cython.double[:, ::1], n: cython.Py_ssize_t, a: cython.Py_ssize_t, b: cython.Py_ssize_t
) -> cython.Py_ssize_t:
    """Gift wrapping: the point left of a -> b whose circle through a and b has its centre farthest
    to the right (no other point left of the edge lies inside it); -1 when none is left of it."""
    mx = 0.5 * (buf[0, a] + buf[0, b])
    my = 0.5 * (buf[1, a] + buf[1, b])
    ra = (buf[0, a] - mx) * (buf[0, a] - mx) + (buf[1, a] - my) * (buf[1, a] - my)
    best: cython.Py_ssize_t = -1
    tbest: cython.double = INFINITY
    i: cython.Py_ssize_t
    for i in range(n):
        cr = _cross(buf, a, b, i)
        if cr <= 0.0:
            continue
        t = ((buf[0, i] - mx) * (buf[0, i] - mx) + (buf[1, i] - my) * (buf[1, i] - my) - ra) / (2.0 * cr)
        if t < tbest:
            best, tbest = i, t
    return best


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _locate(buf: cython.double[:, ::1], n: cython.Py_ssize_t, t: cython.p_longlong, same2: cython.double) -> cython.int:
    """The Delaunay triangle of buf's points holding the query, counter-clockwise in t: 1; 0 when the
    query is one of the points (t[0]); -2 when it lies beyond the points' hull; -3 when the walk
    does not arrive (rounding in a degenerate place)."""
    a, d2 = _nearest_to(buf, n, 0.0, 0.0, -1)
    t[0], t[1], t[2] = a, -1, -1
    if d2 <= same2:
        return 0
    if n < 3:
        return -2
    b, _d2 = _nearest_to(buf, n, buf[0, a], buf[1, a], a)  # nearest neighbours share a Delaunay edge
    if _cross(buf, a, b, -1) < 0.0:
        a, b = b, a
    steps: cython.int
    for steps in range(WALK_STEPS):  # noqa: B007
        c = _third(buf, n, a, b)
        if c < 0:
            return -2
        o1 = _cross(buf, b, c, -1)
        o2 = _cross(buf, c, a, -1)
        if o1 >= 0.0 and o2 >= 0.0:
            t[0], t[1], t[2] = a, b, c
            return 1
        if o1 < 0.0:
            a = c  # across b -> c: the edge c -> b has the query on its left
        else:
            b = c  # across c -> a: the edge a -> c
    return -3


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _circle(buf: cython.double[:, ::1], t: cython.p_longlong) -> tuple[cython.double, cython.double, cython.double]:
    """Centre and squared radius of the circle through t's three points."""
    ax, ay = buf[0, t[0]], buf[1, t[0]]
    bx, by = buf[0, t[1]] - ax, buf[1, t[1]] - ay
    cx, cy = buf[0, t[2]] - ax, buf[1, t[2]] - ay
    d = 2.0 * (bx * cy - by * cx)
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    ox = (cy * b2 - by * c2) / d
    oy = (bx * c2 - cx * b2) / d
    return ax + ox, ay + oy, ox * ox + oy * oy


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _circle_inside(
    buf: cython.double[:, ::1],
    t: cython.p_longlong,
    lox: cython.double,
    hix: cython.double,
    loy: cython.double,
    hiy: cython.double,
) -> cython.bint:
    """Whether t's circumcircle lies in the box the rings have looked at (so no point outside the
    buffer can lie in it); a query on a point needs no circle."""
    if t[1] < 0:
        return True
    ox, oy, r2 = _circle(buf, t)
    r = sqrt(r2) * (1.0 + 1e-9)
    return ox - r >= lox and ox + r <= hix and oy - r >= loy and oy + r <= hiy


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _at_query(
    buf: cython.double[:, ::1], a: cython.Py_ssize_t, b: cython.Py_ssize_t, c: cython.Py_ssize_t, row: cython.int
) -> cython.double:
    """The linear interpolant of buf[row] (2: the lowest z of an XY, 3: the highest) over (a, b, c) at the query."""
    den = _cross(buf, a, b, c)
    wa = _cross(buf, b, c, -1) / den
    wb = _cross(buf, c, a, -1) / den
    return wa * buf[row, a] + wb * buf[row, b] + (1.0 - wa - wb) * buf[row, c]


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _longest(
    buf: cython.double[:, ::1], a: cython.Py_ssize_t, b: cython.Py_ssize_t, c: cython.Py_ssize_t
) -> cython.double:
    ab = sqrt((buf[0, a] - buf[0, b]) ** 2 + (buf[1, a] - buf[1, b]) ** 2)
    bc = sqrt((buf[0, b] - buf[0, c]) ** 2 + (buf[1, b] - buf[1, c]) ** 2)
    ca = sqrt((buf[0, c] - buf[0, a]) ** 2 + (buf[1, c] - buf[1, a]) ** 2)
    return max(ab, max(bc, ca))


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _cocircular(
    buf: cython.double[:, ::1], n: cython.Py_ssize_t, t: cython.p_longlong, cc: cython.p_longlong
) -> cython.int:
    """The buffer's points on t's circumcircle (t's own first) into cc; MAX_COCIRCLE + 1 when more."""
    ox, oy, r2 = _circle(buf, t)
    cc[0], cc[1], cc[2] = t[0], t[1], t[2]
    m: cython.int = 3
    i: cython.Py_ssize_t
    for i in range(n):
        if i == t[0] or i == t[1] or i == t[2]:
            continue
        if fabs((buf[0, i] - ox) ** 2 + (buf[1, i] - oy) ** 2 - r2) <= _COCIRCLE_REL * r2:
            if m == MAX_COCIRCLE:
                return MAX_COCIRCLE + 1
            cc[m] = i
            m += 1
    return m


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _classify(
    buf: cython.double[:, ::1],
    n: cython.Py_ssize_t,
    t: cython.p_longlong,
    found: cython.int,
    verified: cython.bint,
    reach: cython.double,
    out: cython.double[:, ::1],
    j: cython.Py_ssize_t,
) -> cython.void:
    """out[:, j] from the triangle found: the heights of every triangle a Delaunay triangulation may
    hold there (cocircular points), inside when all are short and the triangle is the cloud's,
    outside when all are long, both otherwise."""
    if found == 0:
        out[0, j], out[1, j], out[2, j] = buf[2, t[0]], buf[3, t[0]], D_INSIDE
        return
    out[2, j] = D_OUTSIDE
    if found < 0:
        return
    cc = cython.declare(cython.longlong[COCIRCLE_ROOM])
    m = _cocircular(buf, n, t, cc)
    dlo: cython.double = INFINITY
    dhi: cython.double = -INFINITY
    sure_short: cython.bint = verified and m <= MAX_COCIRCLE
    sure_long: cython.bint = m <= MAX_COCIRCLE
    if m > MAX_COCIRCLE:
        m = 3  # too many to enumerate: t alone, and both rules
    p: cython.int
    q: cython.int
    s: cython.int
    for p in range(m):
        for q in range(p + 1, m):
            for s in range(q + 1, m):
                a, b, c = cc[p], cc[q], cc[s]
                if _cross(buf, a, b, c) < 0.0:
                    b, c = c, b
                if not (_cross(buf, a, b, -1) >= 0.0 and _cross(buf, b, c, -1) >= 0.0 and _cross(buf, c, a, -1) >= 0.0):
                    continue
                longest = _longest(buf, a, b, c)
                sure_short = sure_short and longest <= reach * (1.0 - _DOMAIN_BAND_REL)
                if longest > reach * (1.0 + _DOMAIN_BAND_REL):
                    continue
                sure_long = False
                dlo = min(dlo, _at_query(buf, a, b, c, 2))
                dhi = max(dhi, _at_query(buf, a, b, c, 3))
    if sure_long or not dlo <= dhi:
        return
    out[0, j], out[1, j] = dlo, dhi
    out[2, j] = D_INSIDE if sure_short else D_BOTH
