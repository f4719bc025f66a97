"""Edge flips: the diagonal of two triangles swapped, their points partitioned anew."""

import cython

if cython.compiled:
    from cython.cimports.libc.math import INFINITY
    from cython.cimports.scanmesh.core.layout import C_PEND, DIRTY, FILTERED, MADE, NEED_POINTS, QUEUED, REFUSED
    from cython.cimports.scanmesh.core.mesh import settle_ptr
    from cython.cimports.scanmesh.core.predicates import fine, orient
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.fit import fit_range
    from cython.cimports.scanmesh.stages.moves.base import longest_side, on_seam, push, side_index
else:
    from math import inf as INFINITY

    from ...core.layout import C_PEND, DIRTY, FILTERED, MADE, NEED_POINTS, QUEUED, REFUSED
    from ...core.mesh import settle_ptr
    from ...core.predicates import fine, orient
    from ...core.views import MeshArrays, Params
    from ..fit import fit_range
    from .base import longest_side, on_seam, push, side_index


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def flip_side(
    M: MeshArrays, t: cython.Py_ssize_t, k: cython.int, s: cython.Py_ssize_t, d: cython.Py_ssize_t
) -> cython.void:
    """Replace t = (a, b, c) (side k is a -> b) and s = (b, a, d) by (c, a, d) in t's slot and
    (d, b, c) in s's; their points partitioned by c-d (mesh.settle: back into an old range that
    holds them, else to the end of the point arrays)."""
    px, py, pz, vx, vy, tv, tn, ts, tc, tflag, ctr = (
        M.px,
        M.py,
        M.pz,
        M.vx,
        M.vy,
        M.tv,
        M.tn,
        M.ts,
        M.tc,
        M.tflag,
        M.ctr,
    )
    a, b, c = tv[t, k], tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
    n_bc, n_ca = tn[t, (k + 1) % 3], tn[t, (k + 2) % 3]
    m: cython.int = 0
    while tv[s, m] != b:
        m += 1
    n_ad, n_db = tn[s, (m + 1) % 3], tn[s, (m + 2) % 3]  # s: b -> a is side m, a -> d m+1, d -> b m+2
    start: cython.Py_ssize_t = ctr[C_PEND]
    k_out: cython.Py_ssize_t = start
    mid: cython.Py_ssize_t = start
    i: cython.Py_ssize_t
    for r in range(2):  # (c, a, d)'s points (left of d -> c, or on it) first, then (d, b, c)'s
        for rr in range(2):
            src: cython.Py_ssize_t = t if rr == 0 else s
            for i in range(ts[src], ts[src] + tc[src]):
                if (orient(vx[d], vy[d], vx[c], vy[c], px[i], py[i]) >= 0.0) == (r == 0):
                    px[k_out], py[k_out], pz[k_out] = px[i], py[i], pz[i]
                    k_out += 1
        if r == 0:
            mid = k_out
    pair = cython.declare(cython.longlong[2])
    s0 = cython.declare(cython.longlong[2])
    c0 = cython.declare(cython.longlong[2])
    count = cython.declare(cython.longlong[2])
    pair[0], pair[1] = t, s
    s0[0], s0[1] = ts[t], ts[s]
    c0[0], c0[1] = tc[t], tc[s]
    count[0], count[1] = mid - start, k_out - mid
    # the pair's points were partitioned into the room from start on: settle reads them there
    ctr[C_PEND] = settle_ptr(px, py, pz, ts, tc, pair, 2, s0, c0, count, start, px[start:], py[start:], pz[start:])
    tv[t, 0], tv[t, 1], tv[t, 2] = c, a, d
    tn[t, 0], tn[t, 1], tn[t, 2] = n_ca, n_ad, s
    tv[s, 0], tv[s, 1], tv[s, 2] = d, b, c
    tn[s, 0], tn[s, 1], tn[s, 2] = n_db, n_bc, t
    for kk in range(3):  # a -> d now borders t, b -> c borders s
        if n_ad >= 0 and tn[n_ad, kk] == s:
            tn[n_ad, kk] = t
        if n_bc >= 0 and tn[n_bc, kk] == t:
            tn[n_bc, kk] = s
    tflag[t] |= DIRTY
    tflag[s] |= DIRTY


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _thinness(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    """Height over longest side of (a, b, c) (signed: < 0 when clockwise)."""
    longest2: float = max(
        (bx - ax) * (bx - ax) + (by - ay) * (by - ay),
        (cx - bx) * (cx - bx) + (cy - by) * (cy - by),
        (ax - cx) * (ax - cx) + (ay - cy) * (ay - cy),
    )
    return orient(ax, ay, bx, by, cx, cy) / longest2 if longest2 > 0.0 else 0.0


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def unsliver(M: MeshArrays, prm: Params, t: cython.Py_ssize_t) -> cython.int:
    """Flip the longest side of t, a triangle no split or pin could enter (a sliver a cavity left
    along a side at a high point density), when that makes two fatter, fine triangles: the pair is
    then refined again. Returns MADE, REFUSED or NEED_POINTS (the point arrays need room first)."""
    px, py, pz, vx, vy, tv, tn, ts, tc = M.px, M.py, M.pz, M.vx, M.vy, M.tv, M.tn, M.ts, M.tc
    tplane, terr, tstat, tflag, tlast, ctr = M.tplane, M.terr, M.tstat, M.tflag, M.tlast, M.ctr
    k, _ = longest_side(M, t)
    s: cython.Py_ssize_t = tn[t, k]
    if s < 0 or (tflag[s] & FILTERED):
        return REFUSED
    a, b, c = tv[t, k], tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
    if on_seam(prm, vx[a], vy[a], vx[b], vy[b]):
        return REFUSED
    m = side_index(tv, s, b, a)
    if m < 0:
        return REFUSED
    d = tv[s, (m + 2) % 3]
    if not (
        fine(vx[c], vy[c], vx[a], vy[a], vx[d], vy[d], prm.area_floor)
        and fine(vx[d], vy[d], vx[b], vy[b], vx[c], vy[c], prm.area_floor)
    ):
        return REFUSED
    old = min(_thinness(vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]), _thinness(vx[b], vy[b], vx[a], vy[a], vx[d], vy[d]))
    new = min(_thinness(vx[c], vy[c], vx[a], vy[a], vx[d], vy[d]), _thinness(vx[d], vy[d], vx[b], vy[b], vx[c], vy[c]))
    if not new > old:
        return REFUSED
    if ctr[C_PEND] + tc[t] + tc[s] > px.shape[0]:
        return NEED_POINTS
    flip_side(M, t, k, s, d)
    for r in range(2):
        u: cython.Py_ssize_t = t if r == 0 else s
        i0, i1, i2 = tv[u, 0], tv[u, 1], tv[u, 2]
        x0, y0, x1, y1, x2, y2 = vx[i0], vy[i0], vx[i1], vy[i1], vx[i2], vy[i2]
        _, err = fit_range(px, py, pz, ts[u], tc[u], x0, y0, x1, y1, x2, y2, tplane[u], tstat[u])
        terr[u] = err
        tlast[u] = INFINITY
        tflag[u] = (tflag[u] & (QUEUED | FILTERED)) | DIRTY
        push(M, u)
    return MADE
