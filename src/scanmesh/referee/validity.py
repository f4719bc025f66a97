"""Whether a mesh is a valid height-field surface: XY overlaps between facets and T-junctions."""

from __future__ import annotations

import cython

if cython.compiled:
    from cython.cimports.libc.math import fabs, hypot
    from cython.cimports.scanmesh.referee.locate import _cell
else:
    from math import fabs, hypot

    from .locate import _cell


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _orient(
    ax: cython.double, ay: cython.double, bx: cython.double, by: cython.double, cx: cython.double, cy: cython.double
) -> cython.double:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _separated(
    vx: cython.double[::1],
    vy: cython.double[::1],
    tri: cython.longlong[:, :],
    ta: cython.Py_ssize_t,
    tb: cython.Py_ssize_t,
    tol: cython.double,
) -> cython.bint:
    """Whether an edge line of facet ta separates facet tb from it (touching allowed)."""
    sa: cython.double = (
        1.0
        if _orient(vx[tri[ta, 0]], vy[tri[ta, 0]], vx[tri[ta, 1]], vy[tri[ta, 1]], vx[tri[ta, 2]], vy[tri[ta, 2]]) > 0
        else -1.0
    )
    k: cython.int
    j: cython.int
    for k in range(3):
        a = tri[ta, k]
        b = tri[ta, (k + 1) % 3]
        length = hypot(vx[b] - vx[a], vy[b] - vy[a])
        if length == 0.0:
            return True
        out: cython.bint = True
        for j in range(3):
            # signed distance of tb's vertex to the edge line, positive inside ta
            d = sa * _orient(vx[a], vy[a], vx[b], vy[b], vx[tri[tb, j]], vy[tri[tb, j]]) / length
            if d > tol * length:
                out = False
                break
        if out:
            return True
    return False


@cython.ccall
def count_overlaps(
    vx: cython.double[::1],
    vy: cython.double[::1],
    tri: cython.longlong[:, :],
    start: cython.longlong[::1],
    items: cython.longlong[::1],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    tol: cython.double,
) -> cython.Py_ssize_t:
    """Pairs of facets whose XY projections overlap with positive area."""
    found: cython.Py_ssize_t = 0
    c: cython.Py_ssize_t
    qa: cython.Py_ssize_t
    qb: cython.Py_ssize_t
    with cython.nogil:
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
                    if _separated(vx, vy, tri, ta, tb, tol) or _separated(vx, vy, tri, tb, ta, tol):
                        continue
                    found += 1
    return found


@cython.ccall
def count_tjunctions(
    vx: cython.double[::1],
    vy: cython.double[::1],
    edges: cython.longlong[:, :],
    vstart: cython.longlong[::1],
    vitems: cython.longlong[::1],
    x0: cython.double,
    y0: cython.double,
    w: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    tol: cython.double,
) -> cython.Py_ssize_t:
    """Edges with a vertex (not an end) lying on them in XY."""
    found: cython.Py_ssize_t = 0
    e: cython.Py_ssize_t
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    q: cython.Py_ssize_t
    with cython.nogil:
        for e in range(edges.shape[0]):
            a = edges[e, 0]
            b = edges[e, 1]
            ax, ay, bx, by = vx[a], vy[a], vx[b], vy[b]
            length = hypot(bx - ax, by - ay)
            if length == 0.0:
                continue
            i0 = _cell(min(ax, bx), x0, w, nx)
            i1 = _cell(max(ax, bx), x0, w, nx)
            j0 = _cell(min(ay, by), y0, w, ny)
            j1 = _cell(max(ay, by), y0, w, ny)
            hit: cython.bint = False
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
                        d = fabs(_orient(ax, ay, bx, by, vx[v], vy[v])) / length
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
