"""Point insertions (ours: pins): a Delaunay cavity remade as a fan, or a 1-to-3 split, or a side
split at the point's foot."""

import cython

from ...core.tolerances import PIN_SNAP_FLOORS, SIDE_MARGIN_REL

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs, hypot, isnan, sqrt
    from cython.cimports.scanmesh.core.layout import C_PEND, DIRTY, FILTERED, MADE, NEED_POINTS, QUEUED, REFUSED
    from cython.cimports.scanmesh.core.predicates import fine, incircle, orient, snap
    from cython.cimports.scanmesh.core.tolerances import CAVITY_ROOM, MAX_CAVITY
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.fit import fit_range
    from cython.cimports.scanmesh.stages.moves.base import (
        Scratch,
        fit_child,
        new_triangle,
        new_vertex,
        on_seam,
        partition_star,
        push,
        relink,
        set_triangle,
        side_index,
        store,
    )
    from cython.cimports.scanmesh.stages.moves.split import split_side
else:
    from math import fabs, hypot, isnan, sqrt
    from math import inf as INFINITY

    from ...core.layout import C_PEND, DIRTY, FILTERED, MADE, NEED_POINTS, QUEUED, REFUSED
    from ...core.predicates import fine, incircle, orient, snap
    from ...core.tolerances import CAVITY_ROOM, MAX_CAVITY
    from ...core.views import MeshArrays, Params
    from ..fit import fit_range
    from .base import (
        Scratch,
        fit_child,
        new_triangle,
        new_vertex,
        on_seam,
        partition_star,
        push,
        relink,
        set_triangle,
        side_index,
        store,
    )
    from .split import split_side

_PIN_SNAP_FLOORS = cython.declare(cython.double, PIN_SNAP_FLOORS)
_SIDE_MARGIN_REL = cython.declare(cython.double, SIDE_MARGIN_REL)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def insert_star(
    M: MeshArrays, S: Scratch, prm: Params, t: cython.Py_ssize_t, mx: float, my: float, pin_z: float
) -> cython.bint:
    """Insert a vertex at (mx, my) strictly inside t: children (a, b, m), (b, c, m), (c, a, m)."""
    vx, vy, tv, tn, ts, tc, tflag, tlast = M.vx, M.vy, M.tv, M.tn, M.ts, M.tc, M.tflag, M.tlast
    a = tv[t, 0]
    b = tv[t, 1]
    c = tv[t, 2]
    xa, ya, xb, yb, xc, yc = vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]
    if not (
        fine(xa, ya, xb, yb, mx, my, prm.area_floor)
        and fine(xb, yb, xc, yc, mx, my, prm.area_floor)
        and fine(xc, yc, xa, ya, mx, my, prm.area_floor)
    ):
        return False
    s = ts[t]
    c0, c1 = partition_star(M.px, M.py, M.pz, s, tc[t], mx, my, xa, ya, xb, yb, xc, yc)
    fit_child(M, S, 0, s, c0, xa, ya, xb, yb, mx, my)
    fit_child(M, S, 1, s + c0, c1, xb, yb, xc, yc, mx, my)
    fit_child(M, S, 2, s + c0 + c1, tc[t] - c0 - c1, xc, yc, xa, ya, mx, my)
    n0, n1, n2 = tn[t, 0], tn[t, 1], tn[t, 2]
    filt: cython.bint = (tflag[t] & FILTERED) != 0
    last: float = tlast[t]
    m = new_vertex(M, mx, my, pin_z)
    t1 = new_triangle(M)
    t2 = new_triangle(M)
    set_triangle(M, t, a, b, m, n0, t1, t2)
    set_triangle(M, t1, b, c, m, n1, t2, t)
    set_triangle(M, t2, c, a, m, n2, t, t1)
    relink(tn, n1, t, t1)
    relink(tn, n2, t, t2)
    store(M, S, t, 0, filt, False, last)
    store(M, S, t1, 1, filt, False, last)
    store(M, S, t2, 2, filt, False, last)
    return True


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def insert_point(
    M: MeshArrays, S: Scratch, prm: Params, t: cython.Py_ssize_t, x: float, y: float, z: float
) -> cython.bint:
    """Pin the point (x, y, z) of t as a vertex at its own height, conformingly.

    Inside t: a 1-to-3 split; on (or too close to) a side: a side split there
    (2 + 2 with the neighbour); at a free vertex: that vertex is pinned.
    Returns False when none of these can be made (the point coincides with a
    vertex already pinned elsewhere: no height field holds both).
    """
    vx, vy, vpin, tv = M.vx, M.vy, M.vpin, M.tv
    mx = snap(x, prm.xshift)
    my = snap(y, prm.yshift)
    mz = snap(z, prm.zshift)
    if insert_star(M, S, prm, t, mx, my, mz):
        return True
    # too close to a side: put the vertex on the side nearest to the point, at its foot
    best: cython.int = -1
    dmin: float = INFINITY
    k: cython.int
    for k in range(3):
        a = tv[t, k]
        b = tv[t, (k + 1) % 3]
        length = hypot(vx[b] - vx[a], vy[b] - vy[a])
        d = fabs(orient(vx[a], vy[a], vx[b], vy[b], mx, my)) / length
        if d < dmin:
            dmin = d
            best = k
    a = tv[t, best]
    b = tv[t, (best + 1) % 3]
    ex: float = vx[b] - vx[a]
    ey: float = vy[b] - vy[a]
    u: float = ((mx - vx[a]) * ex + (my - vy[a]) * ey) / (ex * ex + ey * ey)
    if _SIDE_MARGIN_REL < u < 1.0 - _SIDE_MARGIN_REL:
        fx = snap(vx[a] + u * ex, prm.xshift)
        fy = snap(vy[a] + u * ey, prm.yshift)
        if split_side(M, S, prm, t, best, fx, fy, mz):
            return True
    # at a vertex: pin the nearest one if it is still free
    v = tv[t, 0]
    for k in range(1, 3):
        w = tv[t, k]
        if hypot(vx[w] - mx, vy[w] - my) < hypot(vx[v] - mx, vy[v] - my):
            v = w
    if isnan(vpin[v]) and hypot(vx[v] - mx, vy[v] - my) <= _PIN_SNAP_FLOORS * sqrt(prm.area_floor):
        vpin[v] = mz
        M.tflag[t] |= DIRTY
        return True
    return False


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def cavity_boundary(
    M: MeshArrays,
    cav: cython.p_longlong,
    ncav: cython.Py_ssize_t,
    in_cav: cython.uchar[::1],
    ea: cython.p_longlong,
    eb: cython.p_longlong,
    en: cython.p_longlong,
    eo: cython.p_longlong,
) -> cython.Py_ssize_t:
    """The sides of the cavity's triangles that face outside it: a -> b, the triangle across, the owner."""
    tv, tn = M.tv, M.tn
    ne: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    k: cython.int
    for j in range(ncav):
        t = cav[j]
        for k in range(3):
            n = tn[t, k]
            if n < 0 or not in_cav[n]:
                ea[ne] = tv[t, k]
                eb[ne] = tv[t, (k + 1) % 3]
                en[ne] = n
                eo[ne] = t
                ne += 1
    return ne


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def insert_cavity(
    M: MeshArrays, prm: Params, t: cython.Py_ssize_t, x: float, y: float, z: float, in_cav: cython.uchar[::1]
) -> cython.int:
    """Pin (x, y, z) of t as a vertex by Bowyer-Watson: remake its Delaunay cavity as a fan.

    The cavity is t and the live triangles around it, across sides, whose
    circumcircle holds the point (at most MAX_CAVITY); it is shrunk, last
    added first, until it is a disc with no vertex inside and every fan
    triangle (a side of its outline and the new vertex) is ``fine``.  Its
    points are copied to the end of the point arrays and partitioned there
    among the fan triangles.  Returns MADE, REFUSED (the caller falls back to
    ``insert_point``) or NEED_POINTS (the caller makes room and calls again).
    ``in_cav`` is a scratch flag per triangle, all False, left all False.
    """
    tv = M.tv
    pz = M.pz
    py = M.py
    px = M.px
    mx = snap(x, prm.xshift)
    my = snap(y, prm.yshift)
    mz = snap(z, prm.zshift)
    cav = cython.declare(cython.longlong[MAX_CAVITY])
    ea = cython.declare(cython.longlong[CAVITY_ROOM])
    eb = cython.declare(cython.longlong[CAVITY_ROOM])
    en = cython.declare(cython.longlong[CAVITY_ROOM])
    eo = cython.declare(cython.longlong[CAVITY_ROOM])
    count = cython.declare(cython.longlong[CAVITY_ROOM])
    fill = cython.declare(cython.longlong[CAVITY_ROOM])
    slot = cython.declare(cython.longlong[CAVITY_ROOM])
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    k: cython.int
    cav[0] = t
    ncav: cython.Py_ssize_t = 1
    in_cav[t] = True
    head: cython.Py_ssize_t = 0
    while head < ncav and ncav < MAX_CAVITY:
        u = cav[head]
        head += 1
        for k in range(3):
            n = M.tn[u, k]
            if n < 0 or in_cav[n] or (M.tflag[n] & FILTERED) or ncav >= MAX_CAVITY:
                continue
            p = tv[u, k]
            q = tv[u, (k + 1) % 3]
            if on_seam(prm, M.vx[p], M.vy[p], M.vx[q], M.vy[q]):
                continue  # a seam stays a line of sides: the tiles on both sides are meshed against it
            a, b, c = tv[n, 0], tv[n, 1], tv[n, 2]
            if incircle(M.vx[a], M.vy[a], M.vx[b], M.vy[b], M.vx[c], M.vy[c], mx, my) > 0.0:
                cav[ncav] = n
                ncav += 1
                in_cav[n] = True
    ok: cython.bint = False
    ne: cython.Py_ssize_t = 0
    while True:
        ne = cavity_boundary(M, cav, ncav, in_cav, ea, eb, en, eo)
        ok = ne == ncav + 2 and ne <= MAX_CAVITY + 2  # a disc with no vertex inside it
        if ok:
            for j in range(ne):
                if not fine(M.vx[ea[j]], M.vy[ea[j]], M.vx[eb[j]], M.vy[eb[j]], mx, my, prm.area_floor):
                    ok = False
                    break
        if ok or ncav == 1:
            break
        ncav -= 1
        in_cav[cav[ncav]] = False
    if ok:
        total: cython.Py_ssize_t = 0
        for j in range(ncav):
            total += M.tc[cav[j]]
        if M.ctr[C_PEND] + total > px.shape[0]:
            for j in range(ncav):
                in_cav[cav[j]] = False
            return NEED_POINTS
    for j in range(ncav):
        in_cav[cav[j]] = False
    if not ok:
        return REFUSED
    # order the outline as a counter-clockwise cycle: edge j + 1 starts where edge j ends
    for j in range(ne - 1):
        for i in range(j + 1, ne):
            if ea[i] == eb[j]:
                ea[j + 1], ea[i] = ea[i], ea[j + 1]
                eb[j + 1], eb[i] = eb[i], eb[j + 1]
                en[j + 1], en[i] = en[i], en[j + 1]
                eo[j + 1], eo[i] = eo[i], eo[j + 1]
                break
    # copy the cavity's points to the end, by fan triangle (counting sort)
    for j in range(ne + 1):
        count[j] = 0
    base: cython.Py_ssize_t = M.ctr[C_PEND]
    for pas in range(2):
        if pas == 1:
            for j in range(ne):
                count[j + 1] += count[j]
            for j in range(ne):
                fill[j] = count[j]
            base = M.ctr[C_PEND]
        for c_ in range(ncav):
            u = cav[c_]
            for i in range(M.ts[u], M.ts[u] + M.tc[u]):
                w: cython.Py_ssize_t = 0
                for j in range(ne):
                    # fan triangle j = (a_j, b_j, m): between the rays m -> a_j (on) and m -> b_j (not on)
                    if (
                        orient(mx, my, M.vx[ea[j]], M.vy[ea[j]], px[i], py[i]) >= 0.0
                        and orient(mx, my, M.vx[eb[j]], M.vy[eb[j]], px[i], py[i]) < 0.0
                    ):
                        w = j
                        break
                if pas == 0:
                    count[w + 1] += 1
                else:
                    kk = base + fill[w]
                    px[kk], py[kk], pz[kk] = px[i], py[i], pz[i]
                    fill[w] += 1
    M.ctr[C_PEND] += count[ne]
    # slots: the cavity's triangles, then two new ones
    for j in range(ncav):
        slot[j] = cav[j]
    m = new_vertex(M, mx, my, mz)
    slot[ncav] = new_triangle(M)
    slot[ncav + 1] = new_triangle(M)
    for j in range(ne):
        s = slot[j]
        a = ea[j]
        b = eb[j]
        set_triangle(M, s, a, b, m, en[j], slot[(j + 1) % ne], slot[(j - 1 + ne) % ne])
        if en[j] >= 0:  # by the side itself: a slot may be reused by another part of the outline
            M.tn[en[j], side_index(tv, en[j], b, a)] = s
        M.ts[s] = base + count[j]
        M.tc[s] = count[j + 1] - count[j]
        st, err = fit_range(
            px, py, pz, M.ts[s], M.tc[s], M.vx[a], M.vy[a], M.vx[b], M.vy[b], mx, my, M.tplane[s], M.tstat[s]
        )
        M.terr[s] = err
        M.tlast[s] = INFINITY
        M.tflag[s] = (M.tflag[s] & QUEUED) | DIRTY
        push(M, s)
    return MADE
