"""Error-bounded edge collapse: an interior vertex merges into a neighbour when every point of its
star stays within the precision (heights held), no triangle turns over or becomes a sliver, and
no point loses its triangle. The points are checked before anything changes, so a pass never
breaks the bound. Vertices go cheapest first (``collapse_bounds``), and each batch's collapses
are worked out on the cores first (``think_ahead``), used only while no earlier collapse of the
batch touched that star: the serial pass's result, byte for byte."""

import cython
import numpy as np
from cython.parallel import prange, threadid

from ...core.threads import adapt, cores
from ...core.tolerances import (
    COARSEN_BATCH,
    COARSEN_BATCH_POINTS,
    COARSEN_MAX_POINTS,
    COARSEN_PASSES,
    EAR_HEIGHT_REL,
    EAR_MAX_OUTLINE,
)
from .outline import Outline, hole_loops, outline_edges
from .stars import seam_vertices, star_points

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, NAN, fabs, hypot
    from cython.cimports.scanmesh.core.layout import (
        ALL_FLAGS,
        C_PEND,
        DIRTY,
        FILTERED,
        MARK_ALL,
        MARK_COARSEN,
        NOT_AHEAD,
    )
    from cython.cimports.scanmesh.core.mesh import settle_homes
    from cython.cimports.scanmesh.core.predicates import facet_plane, fine, orient
    from cython.cimports.scanmesh.core.tolerances import COARSEN_MAX_STAR, COARSEN_STAR3, CORE_POINTS
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.optimise.outline import merged_hole, outline_merge, outline_move
    from cython.cimports.scanmesh.stages.optimise.stars import closed_star, mark_corners, star_neighbours, worst_first
else:
    from math import fabs, hypot
    from math import inf as INFINITY
    from math import nan as NAN

    from ...core.layout import ALL_FLAGS, C_PEND, DIRTY, FILTERED, MARK_ALL, MARK_COARSEN, NOT_AHEAD
    from ...core.mesh import settle_homes
    from ...core.predicates import facet_plane, fine, orient
    from ...core.tolerances import COARSEN_MAX_STAR, COARSEN_STAR3, CORE_POINTS
    from ...core.views import MeshArrays, Params
    from .outline import merged_hole, outline_merge, outline_move
    from .stars import closed_star, mark_corners, star_neighbours, worst_first

# The "triangle after v -> u" and the point-in-triangle tests are written out in each loop on purpose:
# inlined by hand, the pass ran 2.7x faster than with helpers (docs/decisions.md).


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _collapse_error(
    M: MeshArrays,
    vz: cython.double[::1],
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    u: cython.Py_ssize_t,
    precision: cython.double,
    area_floor: cython.double,
    cores_only: cython.bint = False,
    own: cython.schar[::1] = None,
) -> cython.double:
    """Max |z - mesh| over the star's points after v -> u; inf when the collapse is not allowed or the
    error passes ``precision`` (the caller passes the best error so far when that is lower).
    ``cores_only``: over each triangle's worst points only (worst_first), the scan's first half, so
    a lower bound of the whole scan's result. ``own``: where to write each point's new triangle (its
    place in star), in the order of the star's point ranges, for _commit."""
    # the new triangles: those of the star without u, with v replaced by u; they must stay fine.
    # Their corners and planes are worked out once here, not once per point.
    nx = cython.declare(cython.double[COARSEN_STAR3])  # corner k of new triangle q at 3 * q + k
    ny = cython.declare(cython.double[COARSEN_STAR3])
    ex = cython.declare(cython.double[COARSEN_STAR3])  # its side k as a vector: corner k + 1 minus corner k
    ey = cython.declare(cython.double[COARSEN_STAR3])
    pl = cython.declare(cython.double[COARSEN_STAR3])
    place = cython.declare(cython.longlong[COARSEN_MAX_STAR])  # new triangle -> its place in star
    base = cython.declare(cython.longlong[COARSEN_MAX_STAR])  # where each star triangle's points start in own
    has_own: cython.bint = own is not None
    a: cython.Py_ssize_t
    b: cython.Py_ssize_t
    c: cython.Py_ssize_t
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    r: cython.Py_ssize_t
    k: cython.Py_ssize_t
    m: cython.Py_ssize_t = 0
    n_own: cython.Py_ssize_t = 0
    for j in range(ns):
        t = star[j]
        base[j] = n_own
        n_own += M.tc[t]
        a, b, c = M.tv[t, 0], M.tv[t, 1], M.tv[t, 2]
        if a == u or b == u or c == u:
            continue
        a = u if a == v else a
        b = u if b == v else b
        c = u if c == v else c
        if not fine(M.vx[a], M.vy[a], M.vx[b], M.vy[b], M.vx[c], M.vy[c], area_floor):
            return INFINITY
        nx[3 * m], nx[3 * m + 1], nx[3 * m + 2] = M.vx[a], M.vx[b], M.vx[c]
        ny[3 * m], ny[3 * m + 1], ny[3 * m + 2] = M.vy[a], M.vy[b], M.vy[c]
        ex[3 * m], ex[3 * m + 1], ex[3 * m + 2] = M.vx[b] - M.vx[a], M.vx[c] - M.vx[b], M.vx[a] - M.vx[c]
        ey[3 * m], ey[3 * m + 1], ey[3 * m + 2] = M.vy[b] - M.vy[a], M.vy[c] - M.vy[b], M.vy[a] - M.vy[c]
        pl[3 * m], pl[3 * m + 1], pl[3 * m + 2] = facet_plane(
            M.vx[a], M.vy[a], vz[a], M.vx[b], M.vy[b], vz[b], M.vx[c], M.vy[c], vz[c]
        )
        place[m] = j
        m += 1
    worst: cython.double = 0.0
    last: cython.Py_ssize_t = 0  # neighbouring points mostly fall in the same new triangle: try it first
    # each triangle's worst points lead its range (worst_first): a collapse that fails mostly fails there
    for j in range(ns if cores_only else 2 * ns):
        js = j if j < ns else j - ns
        t = star[js]
        cut = M.ts[t] + min(M.tc[t], CORE_POINTS)
        lo, hi = (M.ts[t], cut) if j < ns else (cut, M.ts[t] + M.tc[t])
        for i in range(lo, hi):
            x, y = M.px[i], M.py[i]
            found: cython.Py_ssize_t = -1
            for r in range(m):  # the new triangles from last on, round to it (no division per point)
                k = last + r if last + r < m else last + r - m
                q = 3 * k
                # orient(corner k, corner k + 1, the point) >= 0 for k = 0, 1, 2, its sums as orient's
                if (
                    ex[q] * (y - ny[q]) - ey[q] * (x - nx[q]) >= 0.0
                    and ex[q + 1] * (y - ny[q + 1]) - ey[q + 1] * (x - nx[q + 1]) >= 0.0
                    and ex[q + 2] * (y - ny[q + 2]) - ey[q + 2] * (x - nx[q + 2]) >= 0.0
                ):
                    found = k
                    break
            if found < 0:
                return INFINITY
            last = found
            if has_own:
                own[base[js] + i - M.ts[t]] = place[found]
            e = fabs(M.pz[i] - (pl[3 * found] * x + pl[3 * found + 1] * y + pl[3 * found + 2]))
            if e > worst:
                worst = e
                if worst > precision:
                    return INFINITY
    return worst


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _best(
    M: MeshArrays,
    vz: cython.double[::1],
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    cand: cython.longlong[::1],
    nc: cython.Py_ssize_t,
    prm: Params,
    bound: cython.double[::1],
    own: cython.schar[::1],
    spare: cython.schar[::1],
) -> cython.Py_ssize_t:
    """The candidate u of least error within the precision for v -> u, the first in cand's order
    on a tie (-1 when none); its points' new triangles in ``own`` (``spare``: the scans' room). The
    same choice as trying them in order, but each is first bounded below on the star's worst
    points, and the whole scans go in the order of those bounds: the best comes early, and a
    candidate whose bound passes it is never scanned."""
    q: cython.Py_ssize_t
    r: cython.Py_ssize_t
    for q in range(nc):
        bound[q] = _collapse_error(M, vz, star, ns, v, cand[q], prm.precision, prm.area_floor, True)
    best: cython.double = INFINITY
    best_q: cython.Py_ssize_t = -1
    in_own: cython.bint = False  # which array holds the best's owners: the scans alternate them
    for _ in range(nc):
        q = -1
        for r in range(nc):  # the unscanned candidate of least bound (first on a tie)
            if bound[r] <= prm.precision and (q < 0 or bound[r] < bound[q]):
                q = r
        if q < 0 or bound[q] > best or (bound[q] == best and q > best_q):
            break  # it and every later one can at most tie the best, from a later place
        e = _collapse_error(
            M, vz, star, ns, v, cand[q], min(prm.precision, best), prm.area_floor, False, spare if in_own else own
        )
        bound[q] = INFINITY  # scanned
        if e < best or (e == best and q < best_q):
            best, best_q = e, q
            in_own = not in_own
    if best_q >= 0 and not in_own:
        total: cython.Py_ssize_t = 0
        for r in range(ns):
            total += M.tc[star[r]]
        for r in range(total):
            own[r] = spare[r]
    return cand[best_q] if best_q >= 0 else -1


def _best_candidate(M, vz, star, ns, v, cand, nc, prm, bound, own, spare):
    """``_best`` for Python (the tests): (u, the array of its points' new triangles)."""
    return _best(M, vz, star, ns, v, cand, nc, prm, bound, own, spare), own


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _commit(
    M: MeshArrays,
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    u: cython.Py_ssize_t,
    vt: cython.longlong[::1],
    owner: cython.schar[::1],
    sx: cython.double[::1],
    sy: cython.double[::1],
    sz: cython.double[::1],
) -> cython.void:
    """Collapse v into u: drop the two triangles on v-u, rewrite the rest, move the points (owner:
    each one's new triangle, as _collapse_error wrote it) into place by new triangle, as
    mesh.settle_ptr places them (through the scratch sx, sy, sz only where they go back into the
    freed ranges)."""
    tc = M.tc
    ts = M.ts
    pz = M.pz
    py = M.py
    px = M.px
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    q: cython.Py_ssize_t
    kk: cython.int
    s: cython.int
    # relink across each dropped triangle: (v, u, x) joins the triangles across u-x and x-v
    for j in range(ns):
        t = star[j]
        if not (M.tv[t, 0] == u or M.tv[t, 1] == u or M.tv[t, 2] == u):
            continue
        # sides of t: v -> M.tv[k+1], M.tv[k+1] -> M.tv[k+2], M.tv[k+2] -> v; the two not on v-u face outward
        n0: cython.Py_ssize_t = -1
        n1: cython.Py_ssize_t = -1
        m: cython.int = 0
        for s in range(3):
            a, b = M.tv[t, s], M.tv[t, (s + 1) % 3]
            if (a == v and b == u) or (a == u and b == v):
                continue
            if m == 0:
                n0 = M.tn[t, s]
            else:
                n1 = M.tn[t, s]
            m += 1
        for kk in range(3):
            if n0 >= 0 and M.tn[n0, kk] == t:
                M.tn[n0, kk] = n1
            if n1 >= 0 and M.tn[n1, kk] == t:
                M.tn[n1, kk] = n0
    # the points of the star, by new triangle (old ranges saved first)
    s0 = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    c0 = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    count = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    fill = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    total: cython.Py_ssize_t = 0
    for j in range(ns):
        s0[j] = ts[star[j]]
        c0[j] = tc[star[j]]
        count[j] = 0
        total += c0[j]
    n: cython.Py_ssize_t
    run: cython.Py_ssize_t = 0
    prev: cython.Py_ssize_t = owner[0] if total > 0 else 0
    for n in range(total):  # by runs: neighbouring points mostly share their new triangle
        if owner[n] != prev:
            count[prev] += run
            run, prev = 0, owner[n]
        run += 1
    count[prev] += run
    # where each new triangle's points go (mesh.settle_homes): back into the freed ranges where they
    # fit, else after the end, closed up, in star order. Those going back pass through the scratch
    # arrays (their ranges may still hold points not yet read); the others go straight to their place
    # after the end, room nothing reads
    home = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    at = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    settle_homes(s0, c0, count, ns, home)
    f: cython.Py_ssize_t = 0
    end: cython.Py_ssize_t = M.ctr[C_PEND]
    for q in range(ns):
        if home[q] >= 0:
            fill[q] = f
            f += count[q]
        elif count[q] > 0:
            at[q] = end
            end += count[q]
    n = 0
    for j in range(ns):
        for i in range(s0[j], s0[j] + c0[j]):
            q = owner[n]
            n += 1
            if home[q] >= 0:
                f = fill[q]
                sx[f], sy[f], sz[f] = px[i], py[i], pz[i]
                fill[q] = f + 1
            else:
                f = at[q]
                px[f], py[f], pz[f] = px[i], py[i], pz[i]
                at[q] = f + 1
    f = 0
    for q in range(ns):
        if home[q] >= 0:
            for i in range(count[q]):
                px[home[q] + i], py[home[q] + i], pz[home[q] + i] = sx[f + i], sy[f + i], sz[f + i]
            f += count[q]
            ts[star[q]] = home[q]
        elif count[q] > 0:
            ts[star[q]] = at[q] - count[q]
        else:
            ts[star[q]] = s0[q]
        tc[star[q]] = count[q]
    for q in range(ns):
        t = star[q]
        if M.tv[t, 0] == u or M.tv[t, 1] == u or M.tv[t, 2] == u:
            M.tflag[t] = FILTERED  # dropped: nothing points at it any more
            tc[t] = 0
            continue
        for kk in range(3):
            if M.tv[t, kk] == v:
                M.tv[t, kk] = u
        M.tflag[t] |= DIRTY
        vt[u] = t
        for kk in range(3):
            vt[M.tv[t, kk]] = t
    M.ctr[C_PEND] = end
    vt[v] = -1


@cython.cclass
class Ahead:
    """think_ahead's answers for a batch: u[j] for order[j], its owners at owner[off[j]:], and
    the stamp of the last batch whose collapses touched each vertex's star."""

    u: cython.longlong[::1]
    off: cython.longlong[::1]
    owner: cython.schar[::1]
    stamp: cython.longlong[::1]
    batch: cython.longlong

    def __init__(self, u, off, owner, stamp, batch):
        self.u, self.off, self.owner, self.stamp, self.batch = u, off, owner, stamp, batch


@cython.ccall
def coarsen_pass(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    deg: cython.longlong[::1],
    order: cython.longlong[::1],
    marks: cython.uchar[::1],
    ol: Outline,
    scratch: cython.double[:, ::1],
    ahead: Ahead = None,
):
    """One pass of edge collapses over the marked vertices of ``order`` (vt: a live triangle at each
    vertex, deg: how many; ol: the Outline, kept up to date); returns (collapses made, where it
    stopped): short of the end when the point arrays need room, to resume there. ``scratch``: (3,
    COARSEN_MAX_POINTS) room for a star's points in _commit. ``ahead``: the answers of
    ``think_ahead`` for ``order`` and the vertex stamps it checks them by."""
    px, vx, vy, vpin, tv, tc, tflag, ctr = M.px, M.vx, M.vy, M.vpin, M.tv, M.tc, M.tflag, M.ctr
    hole_of, hole_area, hole_perim, overhang = ol.hole_of, ol.hole_area, ol.hole_perim, ol.overhang
    star_ = np.empty(COARSEN_MAX_STAR, np.int64)
    cand_ = np.empty(COARSEN_MAX_STAR, np.int64)
    bound_ = np.empty(COARSEN_MAX_STAR)
    max_points: cython.Py_ssize_t = scratch.shape[1]  # the most points one collapse moves
    own_ = np.empty(max_points, np.int8)  # a place in the star: < COARSEN_MAX_STAR
    spare_ = np.empty(max_points, np.int8)
    star: cython.longlong[::1] = star_
    cand: cython.longlong[::1] = cand_
    bound: cython.double[::1] = bound_
    own: cython.schar[::1] = own_
    spare: cython.schar[::1] = spare_
    owner: cython.schar[::1]
    has_ahead: cython.bint = ahead is not None
    made: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    q: cython.Py_ssize_t
    k: cython.int
    n_order: cython.Py_ssize_t = order.shape[0]
    for j in range(n_order):
        v = order[j]
        t0 = vt[v]
        if t0 < 0 or not (marks[v] & MARK_COARSEN):
            continue
        ns: cython.Py_ssize_t = closed_star(M, t0, v, star)
        nc: cython.Py_ssize_t = 0
        outline: cython.bint = ns < 0
        if ns >= 3:  # an interior vertex: into any neighbour
            nc = star_neighbours(tv, star, ns, v, cand)
        elif outline:  # along the outline, into either outline neighbour
            ns, cand[0], cand[1] = outline_move(M, prm, v, t0, deg, star, ol)
            nc = 2 if ns > 0 else 0
        if nc == 0:
            continue
        total: cython.Py_ssize_t = 0
        for q in range(ns):
            total += tc[star[q]]
        if total > max_points:
            continue
        if ctr[C_PEND] + total > px.shape[0]:
            return made, j
        marks[v] &= ALL_FLAGS ^ MARK_COARSEN
        if has_ahead and not outline and ahead.u[j] != NOT_AHEAD and ahead.stamp[v] != ahead.batch:
            # worked out on the cores against this same star: no collapse since has touched it
            best_u = ahead.u[j]
            if best_u >= 0:
                owner = ahead.owner[ahead.off[j] : ahead.off[j] + total]
        else:
            best_u = _best(M, vz, star, ns, v, cand, nc, prm, bound, own, spare)
            owner = own
        if best_u < 0:
            continue
        if has_ahead:  # every vertex whose star this collapse changes
            for q in range(ns):
                for k in range(3):
                    ahead.stamp[tv[star[q], k]] = ahead.batch
        for q in range(ns):  # live triangles per vertex, after the collapse
            t = star[q]
            if tv[t, 0] == best_u or tv[t, 1] == best_u or tv[t, 2] == best_u:
                for k in range(3):
                    deg[tv[t, k]] -= 1
            else:
                deg[best_u] += 1
        deg[v] = 0
        if outline:  # b -> v -> a becomes b -> a
            b, a = cand[1], cand[0]
            h = hole_of[v]
            if h >= 0:
                hole_area[h], hole_perim[h] = merged_hole(vx, vy, hole_area[h], hole_perim[h], b, v, a)
            # b -> a lies within the ear's height of b -> v -> a (not outside it at a convex corner)
            turn = orient(vx[b], vy[b], vx[v], vy[v], vx[a], vy[a])
            ear = -turn / hypot(vx[a] - vx[b], vy[a] - vy[b]) if turn < 0.0 else 0.0
            overhang[b] = max(overhang[b], overhang[v]) + ear
            outline_merge(ol, b, v, a)
        _commit(M, star, ns, v, best_u, vt, owner, scratch[0], scratch[1], scratch[2])
        for q in range(ns):
            if not (tflag[star[q]] & FILTERED):
                worst_first(M, vz, star[q])
        vpin[v] = NAN
        mark_corners(M, star, ns, marks, MARK_ALL)
        made += 1
    return made, n_order


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _star_total(
    M: MeshArrays,
    vt: cython.longlong[::1],
    v: cython.Py_ssize_t,
    marks: cython.uchar[::1],
    star: cython.longlong[::1],
    max_points: cython.Py_ssize_t,
) -> cython.Py_ssize_t:
    """The points of v's closed star when think_ahead should work v out (marked, interior, not
    past COARSEN_MAX_POINTS), else 0."""
    if vt[v] < 0 or not (marks[v] & MARK_COARSEN):
        return 0
    ns = closed_star(M, vt[v], v, star)
    if ns < 3:
        return 0
    total: cython.Py_ssize_t = 0
    q: cython.Py_ssize_t
    for q in range(ns):
        total += M.tc[star[q]]
    return total if total <= max_points else 0


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _ahead_one(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    v: cython.Py_ssize_t,
    vt: cython.longlong[::1],
    owner: cython.schar[::1],
    off: cython.Py_ssize_t,
    total: cython.Py_ssize_t,
    star: cython.longlong[::1],
    cand: cython.longlong[::1],
    bound: cython.double[::1],
) -> cython.longlong:
    ns = closed_star(M, vt[v], v, star)
    nc = star_neighbours(M.tv, star, ns, v, cand)
    return _best(
        M, vz, star, ns, v, cand, nc, prm, bound, owner[off : off + total], owner[off + total : off + 2 * total]
    )


def _per_thread(*shape_dtype):
    """Scratch rows, one per thread of a parallel loop (the loop's threadid() picks its row)."""
    return [np.empty((cores(), n), dt) for n, dt in shape_dtype]


def think_ahead(M, vz, prm, vt, order, marks, u, off, owner, lower, stamp):
    """_best_candidate for each marked interior vertex of ``order``, on the cores, against the mesh as
    it is: u[j] the answer for order[j] (NOT_AHEAD: left to the pass), its points' new triangles in
    owner[off[j]:]. Only reads the mesh (the scratch is per thread), so the answers do not depend
    on the number of threads; the vertices past COARSEN_BATCH_POINTS points are left to the pass.
    ``lower``: collapse_bounds of ``order`` at the pass's start, ``stamp`` the pass's vertex stamps:
    a vertex whose bound passes the precision everywhere and whose star no collapse has touched
    since gets no collapse (-1) without its scan (_best's own first step, which would find the same)."""
    _think_ahead(
        M,
        vz,
        prm,
        vt,
        order,
        marks,
        u,
        off,
        owner,
        lower,
        stamp,
        COARSEN_MAX_POINTS,
        *_per_thread((COARSEN_MAX_STAR, np.int64), (COARSEN_MAX_STAR, np.int64), (COARSEN_MAX_STAR, np.float64)),
    )


@cython.ccall
def _think_ahead(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    order: cython.longlong[::1],
    marks: cython.uchar[::1],
    u: cython.longlong[::1],
    off: cython.longlong[::1],
    owner: cython.schar[::1],
    lower: cython.double[::1],
    stamp: cython.longlong[::1],
    max_points: cython.Py_ssize_t,
    star: cython.longlong[:, ::1],
    cand: cython.longlong[:, ::1],
    bound: cython.double[:, ::1],
) -> cython.void:
    n: cython.Py_ssize_t = order.shape[0]
    total_ = np.zeros(n, np.int64)
    total: cython.longlong[::1] = total_
    j: cython.Py_ssize_t
    for j in prange(n, nogil=True, schedule="dynamic"):
        u[j] = NOT_AHEAD
        total[j] = _star_total(M, vt, order[j], marks, star[threadid()], max_points)
        if total[j] > 0 and lower[j] == INFINITY and stamp[order[j]] < 0:
            u[j] = -1  # every candidate's bound passes the precision, on the star collapse_bounds saw
            total[j] = 0
    s: cython.Py_ssize_t = 0
    room: cython.Py_ssize_t = owner.shape[0]
    for j in range(n):  # room for the answer's owners and the candidate scans' spare
        off[j] = s
        if total[j] > 0 and s + 2 * total[j] <= room:
            s += 2 * total[j]
        else:
            total[j] = 0
    for j in prange(n, nogil=True, schedule="dynamic"):
        if total[j] > 0:
            u[j] = _ahead_one(
                M, vz, prm, order[j], vt, owner, off[j], total[j], star[threadid()], cand[threadid()], bound[threadid()]
            )


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _bound_one(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    v: cython.Py_ssize_t,
    star: cython.longlong[::1],
    cand: cython.longlong[::1],
) -> cython.double:
    if vt[v] < 0:
        return INFINITY
    ns = closed_star(M, vt[v], v, star)
    if ns < 0:
        return 0.0
    out: cython.double = INFINITY
    q: cython.Py_ssize_t
    for q in range(star_neighbours(M.tv, star, ns, v, cand)):
        out = min(out, _collapse_error(M, vz, star, ns, v, cand[q], prm.precision, prm.area_floor, True))
    return out


def collapse_bounds(M, vz, prm, vt, order):
    """For each vertex of ``order``: the least lower bound, over its neighbours, of the error a
    collapse into it leaves (_collapse_error on the star's worst points), inf where none is
    allowed; 0 for outline vertices (their merges are tested along the outline)."""
    out = np.full(len(order), np.inf)
    _collapse_bounds(
        M, vz, prm, vt, order, out, *_per_thread((COARSEN_MAX_STAR, np.int64), (COARSEN_MAX_STAR, np.int64))
    )
    return out


@cython.ccall
def _collapse_bounds(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    order: cython.longlong[::1],
    out: cython.double[::1],
    star: cython.longlong[:, ::1],
    cand: cython.longlong[:, ::1],
) -> cython.void:
    j: cython.Py_ssize_t
    for j in prange(order.shape[0], nogil=True, schedule="dynamic"):  # read only: on the cores
        out[j] = _bound_one(M, vz, prm, vt, order[j], star[threadid()], cand[threadid()])


def _use_cores():
    """Whether coarsening works its collapses out ahead on the cores: not on one thread, where each
    answer a later collapse makes stale would only be worked out twice (the tiled runs' workers get
    one thread each)."""
    return cores() > 1


def coarsen(mesh, vz, prm, marks=None, tune=None):
    """Collapse edges while every point stays within the precision (heights held); returns the count.
    With ``marks``, only marked vertices are looked at (and the marks kept up to date); ``tune`` is unused."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8) if marks is None else marks
    scratch = np.empty((3, COARSEN_MAX_POINTS))  # a star's points, for _commit
    total = 0
    for _ in range(COARSEN_PASSES):
        nt, nv = mesh.nt, mesh.nv
        vt = np.full(nv, -1, np.int64)
        live = np.flatnonzero((mesh.tflag[:nt] & FILTERED) == 0)
        vt[mesh.tv[live].ravel()] = np.repeat(live, 3)
        deg = np.bincount(mesh.tv[live].ravel(), minlength=nv).astype(np.int64)
        oe, olive, ctr_e = outline_edges(mesh, live)
        hole_of, hole_area, hole_perim = hole_loops(oe, int(ctr_e[0]), mesh.vx, mesh.vy, nv)
        # reflex merges test the ear against the whole outline: off when that is too long to scan
        ear = EAR_HEIGHT_REL * prm.min_close if ctr_e[0] <= EAR_MAX_OUTLINE else 0.0
        ol = Outline(oe, olive, ctr_e, hole_of, hole_area, hole_perim, mesh.overhang, ear)
        # the collapses that look cheapest go first: by the least bound of the error each vertex's
        # collapse leaves (outline vertices first), then by the points of its star (fewest first):
        # fewer triangles and a smaller spread over Nseg than any order tried (docs/decisions.md)
        # (the marked vertices sorted alone: the same order as all sorted then picked, at the cost of
        # the few a later pass looks at)
        order = np.flatnonzero((vt >= 0) & ((marks[:nv] & MARK_COARSEN) != 0) & ~seam_vertices(mesh, prm))
        order = order[np.argsort(star_points(mesh, live)[order], kind="stable")]
        lower = collapse_bounds(mesh.arrays(), vz, prm, vt, order)
        by = np.argsort(lower, kind="stable")
        order, lower = order[by], lower[by]
        made, j = 0, 0
        u = np.empty(COARSEN_BATCH, np.int64)
        off = np.empty(COARSEN_BATCH, np.int64)
        owner = np.empty(COARSEN_BATCH_POINTS, np.int8)  # places in a star, as coarsen_pass's own
        stamp = np.full(nv, -1, np.int64)
        batch, on_cores = 0, True
        while j < len(order):
            adapt()  # batches on the cores while they are free; once on one thread, so is the rest of
            on_cores = on_cores and _use_cores()  # the pass (only the batches keep the stamps)
            ahead = None
            part = order[j:]
            if on_cores:  # the next batch's collapses worked out on the cores, then made in order
                part = order[j : j + COARSEN_BATCH]
                batch += 1
                think_ahead(mesh.arrays(), vz, prm, vt, part, marks, u, off, owner, lower[j : j + COARSEN_BATCH], stamp)
                ahead = Ahead(u, off, owner, stamp, batch)
            m, stop = coarsen_pass(mesh.arrays(), vz, prm, vt, deg, part, marks, ol, scratch, ahead)
            made, j = made + m, j + stop
            if stop < len(part):
                mesh.ensure_points(COARSEN_MAX_POINTS)  # compacts in place while the room allows
        total += made
        if made == 0:
            break
    return total
