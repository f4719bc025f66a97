"""Stage: optimise. Passes after refinement that take triangles away and keep the guarantee.

Three passes, each one function to replace, run in rounds by ``optimise``
until a round changes nothing:

``coarsen``: error-bounded edge collapse.  An interior vertex v is merged
into one of its neighbours u (the triangles v shares with u go, the others
of v's star take u instead of v) when, with every height held, every point
of v's star is still within the precision of the mesh, no triangle turns over
or becomes a sliver, and no point loses its triangle: a vertex on the outline
merges along it, into an outline neighbour, where the outline is straight or
convex (the corner it cuts off holds no point), and at a reflex corner over a
low empty ear.  The points are checked before anything changes, so a pass
never breaks the bound and needs no undo.  The star's points are partitioned
among the new triangles, back into the star's old ranges where they fit
(mesh.settle), else at the end of the point arrays.  A pass takes the
vertices cheapest first (collapse_bounds), and works out each batch's best
collapses on the cores first (think_ahead): an answer is used only while no
earlier collapse of the batch has touched that star, so the result is the
serial pass's.

``flip``: data-dependent edge flips.  The diagonal of two live triangles is
swapped when the other diagonal gives their points a lower max error; this
grows long triangles along ridges, valleys and saddle directions.

``fit_heights``: heights for the max error.  Each vertex moves to the height
that minimises the max error over its star's points (a 1-D minimax, exact up
to a tolerance), kept only when the error measured again is lower.  This
leaves room under the precision for the next round's collapses.

A vertex mark per pass (``marks``) says whose star changed since that pass
last looked at it, so later rounds only look where something moved.

Each pass is a pure function of the mesh arrays (``Mesh.arrays``) that leaves
the mesh valid: conforming, up, every covered point within the precision.
"""

from collections import namedtuple

import numpy as np
from numba import get_num_threads, njit, prange

from .fit import c0_errors, facet_plane, triangle_error
from .layout import ALL_FLAGS, C_NT, C_PEND, DIRTY, FILTERED
from .mesh import settle
from .moves import fine, flip_side, on_seam_lines, orient
from .tolerances import (
    COARSEN_BATCH,
    COARSEN_BATCH_POINTS,
    COARSEN_MAX_POINTS,
    COARSEN_MAX_STAR,
    COARSEN_PASSES,
    CORE_POINTS,
    EAR_HEIGHT_REL,
    EAR_MAX_OUTLINE,
    FLIP_GAIN_REL,
    FLIP_SWEEPS,
    HEIGHT_GAIN_REL,
    HEIGHT_SWEEPS,
    HOLE_MARGIN_REL,
    MINIMAX_STEPS,
    MINIMAX_TOL_REL,
    NUMBA_OPTS,
    OPTIMISE_ROUNDS,
    SLIVER_REL,
)

# vertex marks (uint8): the passes that must look at a vertex again; a flip sweep marks for the next sweep
MARK_COARSEN, MARK_FLIP, MARK_HEIGHT, MARK_FLIP_NEXT = 1, 2, 4, 8
MARK_ALL = MARK_COARSEN | MARK_FLIP | MARK_HEIGHT

# The passes' tunables, passed to the kernels as an argument so a caller (a benchmark, a test) can
# vary them; numba freezes module globals into its disk cache, and an edit of tolerances.py alone
# does not invalidate that cache (touch the kernel's module too)
Tuning = namedtuple("Tuning", "flip_gain height_gain minimax_tol minimax_steps")
TUNING = Tuning(FLIP_GAIN_REL, HEIGHT_GAIN_REL, MINIMAX_TOL_REL, MINIMAX_STEPS)


@njit(**NUMBA_OPTS)
def _ccw(tv, tn, tflag, t0, v, out_t):
    """The triangles around v counter-clockwise from t0 into out_t, until the walk closes at t0 or
    reaches the outline; (count, 0 closed / 1 at the outline / -1 at a filtered triangle or past
    the size of out_t)."""
    n = 0
    t = t0
    while True:
        if n >= out_t.shape[0] or (tflag[t] & FILTERED):
            return n, -1
        out_t[n] = t
        n += 1
        k = 0
        while tv[t, k] != v:
            k += 1
        t = tn[t, (k + 2) % 3]  # across the side w -> v: the next triangle counter-clockwise
        if t < 0:
            return n, 1
        if t == t0:
            return n, 0


@njit(**NUMBA_OPTS)
def _star(tv, tn, tflag, t0, v, out_t):
    """Triangles around v counter-clockwise from t0 into out_t; their count, or -1 when v is
    on the outline (or next to a filtered triangle) or its star is larger than out_t."""
    n, end = _ccw(tv, tn, tflag, t0, v, out_t)
    return n if end == 0 else -1


@njit(**NUMBA_OPTS)
def _open_star(tv, tn, tflag, t0, v, out_t):
    """The triangles around an outline vertex v, counter-clockwise from the one whose side v -> w is
    on the outline to the one whose side w' -> v is; their count, or -1 when v is not on the outline,
    touches a filtered triangle, or its star is larger than out_t."""
    t = t0
    steps = 0
    while True:  # clockwise, across the side v -> next, to the outline
        k = 0
        while tv[t, k] != v:
            k += 1
        s = tn[t, k]
        if s < 0:
            break
        if tflag[s] & FILTERED or s == t0 or steps >= out_t.shape[0]:
            return -1
        t = s
        steps += 1
    n, end = _ccw(tv, tn, tflag, t, v, out_t)
    return n if end == 1 else -1


# The "triangle after v -> u" and containment tests below are written out in
# each loop on purpose: folded into helper functions they made the pass 2.7x
# slower (0.58 s -> 1.55 s on the 13.9 M point case), numba not inlining them.


@njit(**NUMBA_OPTS)
def _neighbours(tv, star, ns, v, out):
    """The vertex after v in each triangle of v's (closed) star: v's neighbours, once each."""
    for q in range(ns):
        t = star[q]
        k = 0
        while tv[t, k] != v:
            k += 1
        out[q] = tv[t, (k + 1) % 3]
    return ns


@njit(**NUMBA_OPTS)
def _collapse_error(M, vz, star, ns, v, u, precision, area_floor, cores_only=False, own=None):
    """Max |z - mesh| over the star's points after v -> u; inf when the collapse is not allowed or the
    error passes ``precision`` (the caller passes the best error so far when that is lower).
    ``cores_only``: over each triangle's worst points only (worst_first), the scan's first half, so
    a lower bound of the whole scan's result. ``own``: where to write each point's new triangle (its
    place in star), in the order of the star's point ranges, for _commit."""
    px, py, pz, vx, vy, tv, ts, tc = M[0], M[1], M[2], M[3], M[4], M[6], M[8], M[9]
    # the new triangles: those of the star without u, with v replaced by u; they must stay fine.
    # Their corners and planes are worked out once here, not once per point.
    nx = np.empty((ns, 3))
    ny = np.empty((ns, 3))
    pl = np.empty((ns, 3))
    place = np.empty(ns, np.int64)  # new triangle -> its place in star
    base = np.empty(ns, np.int64)  # where each star triangle's points start in own
    m = 0
    n_own = 0
    for j in range(ns):
        t = star[j]
        base[j] = n_own
        n_own += tc[t]
        a, b, c = tv[t, 0], tv[t, 1], tv[t, 2]
        if a == u or b == u or c == u:
            continue
        a = u if a == v else a
        b = u if b == v else b
        c = u if c == v else c
        if not fine(vx[a], vy[a], vx[b], vy[b], vx[c], vy[c], area_floor):
            return np.inf
        nx[m, 0], nx[m, 1], nx[m, 2] = vx[a], vx[b], vx[c]
        ny[m, 0], ny[m, 1], ny[m, 2] = vy[a], vy[b], vy[c]
        pl[m, 0], pl[m, 1], pl[m, 2] = facet_plane(vx[a], vy[a], vz[a], vx[b], vy[b], vz[b], vx[c], vy[c], vz[c])
        place[m] = j
        m += 1
    worst = 0.0
    last = 0  # neighbouring points mostly fall in the same new triangle: try it first
    # each triangle's worst points lead its range (worst_first): a collapse that fails mostly fails there
    for j in range(ns if cores_only else 2 * ns):
        t = star[j % ns]
        cut = ts[t] + min(tc[t], CORE_POINTS)
        lo, hi = (ts[t], cut) if j < ns else (cut, ts[t] + tc[t])
        for i in range(lo, hi):
            x, y = px[i], py[i]
            found = -1
            for r in range(m):
                q = (last + r) % m
                if (
                    orient(nx[q, 0], ny[q, 0], nx[q, 1], ny[q, 1], x, y) >= 0.0
                    and orient(nx[q, 1], ny[q, 1], nx[q, 2], ny[q, 2], x, y) >= 0.0
                    and orient(nx[q, 2], ny[q, 2], nx[q, 0], ny[q, 0], x, y) >= 0.0
                ):
                    found = q
                    break
            if found < 0:
                return np.inf
            last = found
            if own is not None:
                own[base[j % ns] + i - ts[t]] = place[found]
            e = abs(pz[i] - (pl[found, 0] * x + pl[found, 1] * y + pl[found, 2]))
            if e > worst:
                worst = e
                if worst > precision:
                    return np.inf
    return worst


@njit(**NUMBA_OPTS)
def _best_candidate(M, vz, star, ns, v, cand, nc, prm, bound, own, spare):
    """The candidate u of least error within the precision for v -> u, the first in cand's order
    on a tie (-1 when none), and the array of own/spare that holds its points' new triangles. The
    same choice as trying them in order, but each is first bounded below on the star's worst
    points, and the whole scans go in the order of those bounds: the best comes early, and a
    candidate whose bound passes it is never scanned."""
    for q in range(nc):
        bound[q] = _collapse_error(M, vz, star, ns, v, cand[q], prm.precision, prm.area_floor, True)
    best, best_q = np.inf, -1
    for _ in range(nc):
        q = -1
        for r in range(nc):  # the unscanned candidate of least bound (first on a tie)
            if bound[r] <= prm.precision and (q < 0 or bound[r] < bound[q]):
                q = r
        if q < 0 or bound[q] > best or (bound[q] == best and q > best_q):
            break  # it and every later one can at most tie the best, from a later place
        e = _collapse_error(M, vz, star, ns, v, cand[q], min(prm.precision, best), prm.area_floor, False, spare)
        bound[q] = np.inf  # scanned
        if e < best or (e == best and q < best_q):
            best, best_q = e, q
            own, spare = spare, own
    return (cand[best_q] if best_q >= 0 else -1), own


@njit(**NUMBA_OPTS)
def _commit(M, star, ns, v, u, vt, owner, sx, sy, sz):
    """Collapse v into u: drop the two triangles on v-u, rewrite the rest, move the points (owner:
    each one's new triangle, as _collapse_error wrote it) by new triangle into sx, sy, sz, and from
    there into place (mesh.settle)."""
    px, py, pz, tv, tn, ts, tc, tflag, ctr = M[0], M[1], M[2], M[6], M[7], M[8], M[9], M[13], M[16]
    # relink across each dropped triangle: (v, u, x) joins the triangles across u-x and x-v
    for j in range(ns):
        t = star[j]
        if not (tv[t, 0] == u or tv[t, 1] == u or tv[t, 2] == u):
            continue
        k = 0
        while tv[t, k] != v:
            k += 1
        # sides of t: v -> tv[k+1], tv[k+1] -> tv[k+2], tv[k+2] -> v; the two not on v-u face outward
        outer = np.empty(2, np.int64)
        m = 0
        for s in range(3):
            a, b = tv[t, s], tv[t, (s + 1) % 3]
            if (a == v and b == u) or (a == u and b == v):
                continue
            outer[m] = tn[t, s]
            m += 1
        n0, n1 = outer[0], outer[1]
        for kk in range(3):
            if n0 >= 0 and tn[n0, kk] == t:
                tn[n0, kk] = n1
            if n1 >= 0 and tn[n1, kk] == t:
                tn[n1, kk] = n0
    # the points of the star, by new triangle (old ranges saved first)
    s0 = np.empty(ns, np.int64)
    c0 = np.empty(ns, np.int64)
    total = 0
    for j in range(ns):
        s0[j] = ts[star[j]]
        c0[j] = tc[star[j]]
        total += c0[j]
    count = np.zeros(ns, np.int64)
    run, prev = 0, owner[0] if total > 0 else 0
    for n in range(total):  # by runs: neighbouring points mostly share their new triangle
        if owner[n] != prev:
            count[prev] += run
            run, prev = 0, owner[n]
        run += 1
    count[prev] += run
    fill = np.empty(ns, np.int64)
    k = 0
    for q in range(ns):
        fill[q] = k
        k += count[q]
    # into the scratch arrays by new triangle: a few cache-warm streams, where the free room at
    # the end of the point arrays is cold memory (measured on mask 25.6 M at Nseg 200x200: this
    # copy 3.0 -> 1.3 s)
    n = 0
    for j in range(ns):
        for i in range(s0[j], s0[j] + c0[j]):
            q = owner[n]
            n += 1
            f = fill[q]
            sx[f], sy[f], sz[f] = px[i], py[i], pz[i]
            fill[q] = f + 1
    # back into the old ranges where they fit (the two triangles on v-u hold no point now)
    k_out = settle(px, py, pz, ts, tc, star, ns, s0, c0, count, ctr[C_PEND], sx, sy, sz)
    for q in range(ns):
        t = star[q]
        if tv[t, 0] == u or tv[t, 1] == u or tv[t, 2] == u:
            tflag[t] = FILTERED  # dropped: nothing points at it any more
            tc[t] = 0
            continue
        for kk in range(3):
            if tv[t, kk] == v:
                tv[t, kk] = u
        tflag[t] |= DIRTY
        vt[u] = t
        for kk in range(3):
            vt[tv[t, kk]] = t
    ctr[C_PEND] = k_out
    vt[v] = -1


# What a coarsening pass keeps of the outline: its edges (oe), whether each is still there (olive)
# and how many (ctr_e), for the ear test; each vertex's hole and each hole's area and perimeter;
# how far the outline edge leaving each vertex may lie outside trimming's (overhang); the ear
# height reflex merges may add up to (0: no reflex merges)
Outline = namedtuple("Outline", "oe olive ctr_e hole_of hole_area hole_perim overhang ear_height")


@njit(**NUMBA_OPTS)
def _ear_clear(vx, vy, oe, olive, ne, b, v, a):
    """Whether no other part of the outline enters the ear (b, v, a) (clockwise: v is a reflex
    corner): no outline vertex in it or on its new side b-a, no outline edge across b-a."""
    # a vertex a hair outside b-a would sit on the new side: the referee reads that as a T-junction
    near = -SLIVER_REL * ((vx[a] - vx[b]) ** 2 + (vy[a] - vy[b]) ** 2)
    for e in range(ne):
        if not olive[e]:
            continue
        p, q = oe[e, 0], oe[e, 1]
        if p != b and p != v and p != a:
            if (
                orient(vx[b], vy[b], vx[a], vy[a], vx[p], vy[p]) >= near
                and orient(vx[a], vy[a], vx[v], vy[v], vx[p], vy[p]) >= 0.0
                and orient(vx[v], vy[v], vx[b], vy[b], vx[p], vy[p]) >= 0.0
            ):
                return False
        if p == a or p == b or q == a or q == b:
            continue  # it meets b-a at b or a only
        d1 = orient(vx[b], vy[b], vx[a], vy[a], vx[p], vy[p])
        d2 = orient(vx[b], vy[b], vx[a], vy[a], vx[q], vy[q])
        d3 = orient(vx[p], vy[p], vx[q], vy[q], vx[b], vy[b])
        d4 = orient(vx[p], vy[p], vx[q], vy[q], vx[a], vy[a])
        if ((d1 <= 0.0 <= d2) or (d2 <= 0.0 <= d1)) and ((d3 <= 0.0 <= d4) or (d4 <= 0.0 <= d3)):
            return False
    return True


@njit(**NUMBA_OPTS)
def _outline_merge(oe, olive, ctr_e, b, v, a):
    """The outline edges b -> v and v -> a go; b -> a comes (the list has room: one edge per merge)."""
    for e in range(ctr_e[0]):
        if olive[e] and ((oe[e, 0] == b and oe[e, 1] == v) or (oe[e, 0] == v and oe[e, 1] == a)):
            olive[e] = False
    n = ctr_e[0]
    oe[n, 0], oe[n, 1] = b, a
    olive[n] = True
    ctr_e[0] = n + 1


@njit(**NUMBA_OPTS)
def _merged_hole(vx, vy, area, perim, b, v, a):
    """A hole's area and perimeter once its outline b -> v -> a becomes b -> a."""
    turn = orient(vx[b], vy[b], vx[v], vy[v], vx[a], vy[a])
    grow = np.hypot(vx[a] - vx[b], vy[a] - vy[b]) - np.hypot(vx[v] - vx[b], vy[v] - vy[b])
    return area + 0.5 * turn, perim + grow - np.hypot(vx[a] - vx[v], vy[a] - vy[v])


@njit(**NUMBA_OPTS)
def _outline_move(M, prm, v, t0, deg, star, ol):
    """For an outline vertex v: its fan into star, and the outline neighbours (a, b) it may merge
    into along the outline b -> v -> a (mesh on the left); (count, a, b), count -1 when it may not.

    Straight or convex there, the merged fan covers the same area or less (the cut-off corner must
    hold no point: the error test finds every point a new triangle). At a reflex corner it grows
    over the empty ear (b, v, a): only when the new side b -> a stays within ear_height of the
    outline trimming made (overhang: how far each outline edge, by the vertex it leaves, may already
    lie outside it, plus the ear's height), no other part of the outline enters the ear, and a hole
    it shrinks stays at least --min-hole wide (4 area / perimeter). ``ol``: the Outline."""
    vx, vy, tv = M[3], M[4], M[6]
    overhang, ear_height = ol.overhang, ol.ear_height
    ns = _open_star(tv, M[7], M[13], t0, v, star)
    if ns < 2 or ns != deg[v]:
        return -1, -1, -1  # the outline touches itself at v (two fans): merging one would leave the other
    t, t1 = star[0], star[ns - 1]
    k = 0
    while tv[t, k] != v:
        k += 1
    k1 = 0
    while tv[t1, k1] != v:
        k1 += 1
    a, b = tv[t, (k + 1) % 3], tv[t1, (k1 + 2) % 3]
    turn = orient(vx[b], vy[b], vx[v], vy[v], vx[a], vy[a])
    if turn < 0.0:
        if -turn > (ear_height - max(overhang[b], overhang[v])) * np.hypot(vx[a] - vx[b], vy[a] - vy[b]):
            return -1, -1, -1
        h = ol.hole_of[v]
        if h >= 0:
            area, perim = _merged_hole(vx, vy, ol.hole_area[h], ol.hole_perim[h], b, v, a)
            if perim <= 0.0 or 4.0 * area < prm.min_hole * (1.0 + HOLE_MARGIN_REL) * perim:
                return -1, -1, -1
        if not _ear_clear(vx, vy, ol.oe, ol.olive, ol.ctr_e[0], b, v, a):
            return -1, -1, -1
    return ns, a, b


@njit(**NUMBA_OPTS)
def coarsen_pass(M, vz, prm, vt, deg, order, marks, ol, scratch, ahead=None):
    """One pass of edge collapses over the marked vertices of ``order`` (vt: a live triangle at each
    vertex, deg: how many; ol: the Outline, kept up to date); returns (collapses made, where it
    stopped): short of the end when the point arrays need room, to resume there. ``scratch``: (3,
    COARSEN_MAX_POINTS) room for a star's points in _commit. ``ahead``: the answers of
    ``think_ahead`` for ``order`` and the vertex stamps it checks them by."""
    px, vx, vy, vpin, tv, tc, ctr = M[0], M[3], M[4], M[5], M[6], M[9], M[16]
    hole_of, hole_area, hole_perim, overhang = ol.hole_of, ol.hole_area, ol.hole_perim, ol.overhang
    star = np.empty(COARSEN_MAX_STAR, np.int64)
    cand = np.empty(COARSEN_MAX_STAR, np.int64)
    bound = np.empty(COARSEN_MAX_STAR)
    own = np.empty(COARSEN_MAX_POINTS, np.int8)  # a place in the star: < COARSEN_MAX_STAR
    spare = np.empty(COARSEN_MAX_POINTS, np.int8)
    made = 0
    for j in range(order.shape[0]):
        v = order[j]
        t0 = vt[v]
        if t0 < 0 or not (marks[v] & MARK_COARSEN):
            continue
        ns = _star(tv, M[7], M[13], t0, v, star)
        nc = 0
        outline = ns < 0
        if ns >= 3:  # an interior vertex: into any neighbour
            nc = _neighbours(tv, star, ns, v, cand)
        elif outline:  # along the outline, into either outline neighbour
            ns, cand[0], cand[1] = _outline_move(M, prm, v, t0, deg, star, ol)
            nc = 2 if ns > 0 else 0
        if nc == 0:
            continue
        total = 0
        for q in range(ns):
            total += tc[star[q]]
        if total > COARSEN_MAX_POINTS:
            continue
        if ctr[C_PEND] + total > px.shape[0]:
            return made, j
        marks[v] &= ALL_FLAGS ^ MARK_COARSEN
        if ahead is not None and not outline and ahead.u[j] != NOT_AHEAD and ahead.stamp[v] != ahead.batch:
            # worked out on the cores against this same star: no collapse since has touched it
            best_u, owner = ahead.u[j], ahead.owner[ahead.off[j] : ahead.off[j] + total]
        else:
            best_u, owner = _best_candidate(M, vz, star, ns, v, cand, nc, prm, bound, own, spare)
        if best_u < 0:
            continue
        if ahead is not None:  # every vertex whose star this collapse changes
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
                hole_area[h], hole_perim[h] = _merged_hole(vx, vy, hole_area[h], hole_perim[h], b, v, a)
            # b -> a lies within the ear's height of b -> v -> a (not outside it at a convex corner)
            turn = orient(vx[b], vy[b], vx[v], vy[v], vx[a], vy[a])
            ear = -turn / np.hypot(vx[a] - vx[b], vy[a] - vy[b]) if turn < 0.0 else 0.0
            overhang[b] = max(overhang[b], overhang[v]) + ear
            _outline_merge(ol.oe, ol.olive, ol.ctr_e, b, v, a)
        _commit(M, star, ns, v, best_u, vt, owner, scratch[0], scratch[1], scratch[2])
        for q in range(ns):
            if not (M[13][star[q]] & FILTERED):
                worst_first(M, vz, star[q])
        vpin[v] = np.nan
        _mark_corners(tv, M[13], star, ns, marks, MARK_ALL)
        made += 1
    return made, order.shape[0]


@njit(**NUMBA_OPTS)
def _mark_corners(tv, tflag, tris, n, marks, bits):
    for j in range(n):
        t = tris[j]
        if not (tflag[t] & FILTERED):
            for k in range(3):
                marks[tv[t, k]] |= bits


@njit(**NUMBA_OPTS)
def worst_first(M, vz, t):
    """Put t's CORE_POINTS largest |z - mesh| points at the front of its range (ties may add more), in
    place: the passes test those first, and the heights are solved on them."""
    px, py, pz, vx, vy, tv, ts, tc = M[0], M[1], M[2], M[3], M[4], M[6], M[8], M[9]
    s, n = ts[t], tc[t]
    if n <= CORE_POINTS:
        return
    a, b, c = tv[t, 0], tv[t, 1], tv[t, 2]
    p = facet_plane(vx[a], vy[a], vz[a], vx[b], vy[b], vz[b], vx[c], vy[c], vz[c])
    top = np.full(CORE_POINTS, -1.0)  # the CORE_POINTS largest so far, smallest at top[0]
    for i in range(s, s + n):
        e = abs(pz[i] - (p[0] * px[i] + p[1] * py[i] + p[2]))
        if e > top[0]:
            k = 0
            while k + 1 < CORE_POINTS and top[k + 1] < e:
                top[k] = top[k + 1]
                k += 1
            top[k] = e
    lo = s
    for i in range(s, s + n):  # the few with |r| >= top[0] swap forward; the rest stay put
        if abs(pz[i] - (p[0] * px[i] + p[1] * py[i] + p[2])) >= top[0]:
            px[lo], px[i] = px[i], px[lo]
            py[lo], py[i] = py[i], py[lo]
            pz[lo], pz[i] = pz[i], pz[lo]
            lo += 1


@njit(parallel=True, **NUMBA_OPTS)
def worst_first_all(M, vz):
    """worst_first on every live triangle, on the cores (each reorders only its own range)."""
    tflag, ctr = M[13], M[16]
    for t in prange(ctr[C_NT]):
        if not (tflag[t] & FILTERED):
            worst_first(M, vz, t)


def star_points(mesh, live):
    """How many points the live triangles around each vertex hold."""
    return np.bincount(mesh.tv[live].ravel(), weights=np.repeat(mesh.tc[live], 3), minlength=mesh.nv)


def outline_edges(mesh, live):
    """The outline's edges (sides of live triangles with nothing across), mesh on their left, in an
    array with room for one more per merge; whether each is still there; how many."""
    tv, tn = mesh.tv[live], mesh.tn[live]
    t_k = np.argwhere(tn < 0)
    edges = np.column_stack([tv[t_k[:, 0], t_k[:, 1]], tv[t_k[:, 0], (t_k[:, 1] + 1) % 3]]).astype(np.int64)
    oe = np.zeros((2 * len(edges) + 1, 2), np.int64)
    oe[: len(edges)] = edges
    olive = np.zeros(len(oe), np.bool_)
    olive[: len(edges)] = True
    return oe, olive, np.array([len(edges)], np.int64)


@njit(**NUMBA_OPTS)
def _hole_loops(oe, ne, vx, vy, nv):
    """The outline edges traced into loops (mesh on the left; where loops touch at a vertex the
    first unused edge out of it is taken). A loop of negative area is a hole. Returns the hole of
    each vertex (-1: none), and each loop's area (positive for holes) and perimeter."""
    out_n = np.zeros(nv + 1, np.int64)
    for e in range(ne):
        out_n[oe[e, 0] + 1] += 1
    for i in range(nv):
        out_n[i + 1] += out_n[i]
    fill = out_n[:nv].copy()
    out_e = np.empty(ne, np.int64)
    for e in range(ne):
        out_e[fill[oe[e, 0]]] = e
        fill[oe[e, 0]] += 1
    used = np.zeros(ne, np.bool_)
    hole_of = np.full(nv, -1, np.int64)
    area = np.zeros(ne + 1)
    perim = np.zeros(ne + 1)
    loop = np.empty(ne, np.int64)
    nl = 0
    for e0 in range(ne):
        if used[e0]:
            continue
        n = 0
        a2 = 0.0
        e = e0
        while e >= 0 and not used[e]:
            used[e] = True
            loop[n] = e
            n += 1
            p, q = oe[e, 0], oe[e, 1]
            a2 += vx[p] * vy[q] - vx[q] * vy[p]
            perim[nl] += np.hypot(vx[q] - vx[p], vy[q] - vy[p])
            nxt = -1
            for j in range(out_n[q], out_n[q + 1]):
                if not used[out_e[j]]:
                    nxt = out_e[j]
                    break
            e = nxt
        area[nl] = -0.5 * a2
        if a2 < 0.0:
            for j in range(n):
                hole_of[oe[loop[j], 0]] = nl
                hole_of[oe[loop[j], 1]] = nl
        nl += 1
    return hole_of, area, perim


NOT_AHEAD = -2  # think_ahead's answer for a vertex it left to the pass

Ahead = namedtuple("Ahead", "u off owner stamp batch")


@njit(parallel=True, **NUMBA_OPTS)
def think_ahead(M, vz, prm, vt, order, marks, u, off, owner):
    """_best_candidate for each marked interior vertex of ``order``, on the cores, against the mesh as
    it is: u[j] the answer for order[j] (NOT_AHEAD: left to the pass), its points' new triangles in
    owner[off[j]:]. Only reads the mesh (the scratch is per vertex), so the answers do not depend
    on the number of threads; the vertices past COARSEN_BATCH_POINTS points are left to the pass."""
    tv, tn, tflag, tc = M[6], M[7], M[13], M[9]
    n = order.shape[0]
    total = np.zeros(n, np.int64)
    for j in prange(n):
        u[j] = NOT_AHEAD
        v = order[j]
        if vt[v] < 0 or not (marks[v] & MARK_COARSEN):
            continue
        star = np.empty(COARSEN_MAX_STAR, np.int64)
        ns = _star(tv, tn, tflag, vt[v], v, star)
        if ns < 3:
            continue
        for q in range(ns):
            total[j] += tc[star[q]]
        if total[j] > COARSEN_MAX_POINTS:
            total[j] = 0
    s = 0
    for j in range(n):  # room for the answer's owners and the candidate scans' spare
        off[j] = s
        if total[j] > 0 and s + 2 * total[j] <= owner.shape[0]:
            s += 2 * total[j]
        else:
            total[j] = 0
    for j in prange(n):
        if total[j] == 0:
            continue
        v = order[j]
        star = np.empty(COARSEN_MAX_STAR, np.int64)
        cand = np.empty(COARSEN_MAX_STAR, np.int64)
        bound = np.empty(COARSEN_MAX_STAR)
        ns = _star(tv, tn, tflag, vt[v], v, star)
        nc = _neighbours(tv, star, ns, v, cand)
        mine = owner[off[j] : off[j] + total[j]]
        best, held = _best_candidate(
            M, vz, star, ns, v, cand, nc, prm, bound, mine, owner[off[j] + total[j] : off[j] + 2 * total[j]]
        )
        mine[:] = held  # the answer in the first half, wherever the scans left it
        u[j] = best


@njit(parallel=True, **NUMBA_OPTS)
def collapse_bounds(M, vz, prm, vt, order):
    """For each vertex of ``order``: the least lower bound, over its neighbours, of the error a
    collapse into it leaves (_collapse_error on the star's worst points), inf where none is
    allowed; 0 for outline vertices (their merges are tested along the outline)."""
    tv, tn, tflag = M[6], M[7], M[13]
    out = np.full(order.shape[0], np.inf)
    for j in prange(order.shape[0]):  # read only: on the cores
        v = order[j]
        if vt[v] < 0:
            continue
        star = np.empty(COARSEN_MAX_STAR, np.int64)
        ns = _star(tv, tn, tflag, vt[v], v, star)
        if ns < 0:
            out[j] = 0.0
            continue
        cand = np.empty(COARSEN_MAX_STAR, np.int64)
        for q in range(_neighbours(tv, star, ns, v, cand)):
            out[j] = min(out[j], _collapse_error(M, vz, star, ns, v, cand[q], prm.precision, prm.area_floor, True))
    return out


def _use_cores():
    """Whether coarsening works its collapses out ahead on the cores: not on one thread, where each
    answer a later collapse makes stale would only be worked out twice (the tiled runs' workers get
    one thread each)."""
    return get_num_threads() > 1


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
        hole_of, hole_area, hole_perim = _hole_loops(oe, int(ctr_e[0]), mesh.vx, mesh.vy, nv)
        # reflex merges test the ear against the whole outline: off when that is too long to scan
        ear = EAR_HEIGHT_REL * prm.min_close if ctr_e[0] <= EAR_MAX_OUTLINE else 0.0
        ol = Outline(oe, olive, ctr_e, hole_of, hole_area, hole_perim, mesh.overhang, ear)
        # the collapses that look cheapest go first: by the least bound of the error each vertex's
        # collapse leaves (outline vertices first), then by the points of its star (fewest first).
        # Measured on 1 M point clouds, the four Nseg cases of Tables 3, 7 and 9: fewer triangles in
        # 7 of the 9 precisions (mask 0.5: 2,547 -> 2,464 over the four, second 0.05: 7,688 ->
        # 7,507), and the spread of mask 0.5 25% -> 19%, second 0.05 11% -> 7%
        order = np.argsort(star_points(mesh, live), kind="stable")
        order = order[(vt[order] >= 0) & ((marks[order] & MARK_COARSEN) != 0) & ~seam_vertices(mesh, prm)[order]]
        order = order[np.argsort(collapse_bounds(mesh.arrays(), vz, prm, vt, order), kind="stable")]
        made, j = 0, 0
        u = np.empty(COARSEN_BATCH, np.int64)
        off = np.empty(COARSEN_BATCH, np.int64)
        owner = np.empty(COARSEN_BATCH_POINTS, np.int8)  # places in a star, as coarsen_pass's own
        stamp = np.full(nv, -1, np.int64)
        batch = 0
        cores = _use_cores()
        while j < len(order):
            ahead = None
            part = order[j:]
            if cores:  # the next batch's collapses worked out on the cores, then made in order
                part = order[j : j + COARSEN_BATCH]
                batch += 1
                think_ahead(mesh.arrays(), vz, prm, vt, part, marks, u, off, owner)
                ahead = Ahead(u, off, owner, stamp, batch)
            m, stop = coarsen_pass(mesh.arrays(), vz, prm, vt, deg, part, marks, ol, scratch, ahead)
            made, j = made + m, j + stop
            if stop < len(part):
                mesh.ensure_points(COARSEN_MAX_POINTS)  # compacts in place while the room allows
        total += made
        if made == 0:
            break
    return total


@njit(**NUMBA_OPTS)
def _tri_error(M, vz, t):
    """Max |z - mesh| over the points of t (the plane form c0_errors uses)."""
    return triangle_error(M[6], M[8], M[9], M[3], M[4], vz, M[0], M[1], M[2], t)


def errors(mesh, vz):
    """The mesh (C0) error of every triangle (0 for filtered ones)."""
    m = mesh
    err_t = np.zeros(m.nt)
    c0_errors(np.arange(m.nt), m.tv, m.ts, m.tc, m.tflag, m.vx, m.vy, vz, m.px, m.py, m.pz, err_t)
    return err_t


# ---- flips -------------------------------------------------------------------------------------


@njit(**NUMBA_OPTS)
def _pair_error(M, vz, a, b, c, d, i0, n0, i1, n1, limit):
    """Max |z - mesh| over the points [i0, i0+n0) and [i1, i1+n1) on (c, a, d) and (d, b, c): the
    quad split along c-d, a point on c-d counted to the first. inf as soon as it passes ``limit``."""
    px, py, pz, vx, vy = M[0], M[1], M[2], M[3], M[4]
    p0 = facet_plane(vx[c], vy[c], vz[c], vx[a], vy[a], vz[a], vx[d], vy[d], vz[d])
    p1 = facet_plane(vx[d], vy[d], vz[d], vx[b], vy[b], vz[b], vx[c], vy[c], vz[c])
    worst = 0.0
    for r in range(4):  # the worst points of each (at the front of its range) first
        s, n = (i0, n0) if r % 2 == 0 else (i1, n1)
        lo, hi = (s, s + min(n, CORE_POINTS)) if r < 2 else (s + min(n, CORE_POINTS), s + n)
        for i in range(lo, hi):
            if orient(vx[d], vy[d], vx[c], vy[c], px[i], py[i]) >= 0.0:
                e = abs(pz[i] - (p0[0] * px[i] + p0[1] * py[i] + p0[2]))
            else:
                e = abs(pz[i] - (p1[0] * px[i] + p1[1] * py[i] + p1[2]))
            if e > worst:
                worst = e
                if worst > limit:
                    return np.inf
    return worst


@njit(**NUMBA_OPTS)
def flip_pass(M, vz, err_t, area_floor, tune, marks, start):  # err_t: each triangle's error, < 0 when unknown
    """One sweep of data-dependent flips over the sides with a marked corner (each side once), from
    triangle ``start`` on: the diagonal of two live triangles is swapped when the other one gives
    their points a max error lower by ``tune.flip_gain`` (heights held) and both new triangles are
    fine. A flip lowers the larger of the two errors, so sweeps cannot cycle. Returns (flips, where
    it stopped): short of the end when the point arrays need room (the caller makes room and goes
    on from there, so the sweep is the same whenever the room runs out)."""
    px, vx, vy, tv, tn, ts, tc, tflag, ctr = M[0], M[3], M[4], M[6], M[7], M[8], M[9], M[13], M[16]
    nt = ctr[C_NT]
    made = 0
    for t in range(start, nt):
        if tflag[t] & FILTERED:
            continue
        for k in range(3):
            s = tn[t, k]
            if s < t or (tflag[s] & FILTERED):  # s < t: seen from s (and -1: the outline)
                continue
            a, b, c = tv[t, k], tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
            m = 0
            while tv[s, m] != b:
                m += 1
            d = tv[s, (m + 2) % 3]
            if not ((marks[a] | marks[b] | marks[c] | marks[d]) & MARK_FLIP):
                continue
            if tc[t] + tc[s] > COARSEN_MAX_POINTS:
                continue  # the same bound on the work of one move as coarsening has
            if err_t[t] < 0.0:  # measured when first needed (most sides are not looked at)
                err_t[t] = _tri_error(M, vz, t)
            if err_t[s] < 0.0:
                err_t[s] = _tri_error(M, vz, s)
            old = max(err_t[t], err_t[s])
            if old <= 0.0:
                continue
            # the new pair must be counter-clockwise and fine (so the quad is convex)
            if not (
                fine(vx[c], vy[c], vx[a], vy[a], vx[d], vy[d], area_floor)
                and fine(vx[d], vy[d], vx[b], vy[b], vx[c], vy[c], area_floor)
            ):
                continue
            limit = old * (1.0 - tune.flip_gain)
            if _pair_error(M, vz, a, b, c, d, ts[t], tc[t], ts[s], tc[s], limit) > limit:
                continue
            if ctr[C_PEND] + tc[t] + tc[s] > px.shape[0]:
                return made, t
            flip_side(M, t, k, s, d)
            worst_first(M, vz, t)
            worst_first(M, vz, s)
            err_t[t] = _tri_error(M, vz, t)
            err_t[s] = _tri_error(M, vz, s)
            for w in (a, b, c, d):
                marks[w] |= MARK_COARSEN | MARK_HEIGHT | MARK_FLIP_NEXT
            made += 1
            break  # t is another triangle now: its sides are looked at next sweep
    return made, nt


@njit(parallel=True, **NUMBA_OPTS)
def measure_marked(M, vz, err_t, marks):
    """err_t of each live triangle with a corner marked for flips, where still unknown, on the cores:
    the numbers the sweep would measure one by one as it reaches them."""
    tv, tflag, ctr = M[6], M[13], M[16]
    for t in prange(ctr[C_NT]):
        if err_t[t] < 0.0 and not (tflag[t] & FILTERED):
            if (marks[tv[t, 0]] | marks[tv[t, 1]] | marks[tv[t, 2]]) & MARK_FLIP:
                err_t[t] = _tri_error(M, vz, t)


def flip(mesh, vz, prm, marks=None, tune=TUNING):
    """Sweeps of ``flip_pass`` until one flips nothing (at most FLIP_SWEEPS); returns the flips."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8) if marks is None else marks
    err_t = np.full(mesh.nt, -1.0)  # unknown yet
    total = 0
    for _ in range(FLIP_SWEEPS):
        measure_marked(mesh.arrays(), vz, err_t, marks)
        made, stop = 0, 0
        while True:
            m, stop = flip_pass(mesh.arrays(), vz, err_t, prm.area_floor, tune, marks, stop)
            made += m
            if stop >= mesh.nt:
                break
            mesh.ensure_points(COARSEN_MAX_POINTS)  # compacts in place while the room allows
        # what this sweep flipped is looked at by the next one
        marks[:] = (marks & (MARK_ALL ^ MARK_FLIP)) | ((marks & MARK_FLIP_NEXT) >> 2)
        total += made
        if made == 0:
            break
    return total


# ---- heights for the max error -----------------------------------------------------------------


@njit(**NUMBA_OPTS)
def _weights(M, vz, inc_ptr, inc_t, v, per_triangle, aa, ww, zr):
    """The star of v as lines: point i's residual is aa[i] - ww[i] * vz[v] (ww the barycentric
    weight of v at the point, aa its z less the other two corners' part), for the first
    ``per_triangle`` points of each triangle; zr gets their z range. Returns the count."""
    px, py, pz, vx, vy, tv, ts, tc = M[0], M[1], M[2], M[3], M[4], M[6], M[8], M[9]
    n = 0
    zr[0], zr[1] = np.inf, -np.inf
    for j in range(inc_ptr[v], inc_ptr[v + 1]):
        t = inc_t[j]
        k = 0
        while tv[t, k] != v:
            k += 1
        b, c = tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
        den = orient(vx[v], vy[v], vx[b], vy[b], vx[c], vy[c])
        for i in range(ts[t], ts[t] + min(tc[t], per_triangle)):
            wv = orient(vx[b], vy[b], vx[c], vy[c], px[i], py[i]) / den
            wb = orient(vx[c], vy[c], vx[v], vy[v], px[i], py[i]) / den
            aa[n] = pz[i] - wb * vz[b] - (1.0 - wv - wb) * vz[c]
            ww[n] = wv
            zr[0], zr[1] = min(zr[0], pz[i]), max(zr[1], pz[i])
            n += 1
    return n


@njit(**NUMBA_OPTS)
def minimax_height(aa, ww, n, h, tol, steps):
    """An h within ``tol`` of minimising max_i |aa_i - ww_i h| (ww_i >= 0), from the start h; returns
    (h, the max there). U(h) = max(aa - ww h) falls and D(h) = max(ww h - aa) rises: the optimum is
    where they cross. Newton steps on their active lines, inside a bracket [lo, hi] that each step
    shrinks (bisection when a step leaves it). In the bracket the optimum is at least
    lb = max(D(lo), U(hi)): it stops when the best is within ``tol`` of lb, and drops the points
    that cannot reach lb anywhere in the bracket (aa, ww are reordered)."""
    lo, hi = -np.inf, np.inf
    d_lo, u_hi = -np.inf, -np.inf
    best_h, best_f = h, np.inf
    for _ in range(steps):
        up, dn, p, q = -np.inf, -np.inf, -1, -1
        for i in range(n):
            r = aa[i] - ww[i] * h
            if r > up:
                up, p = r, i
            if -r > dn:
                dn, q = -r, i
        f = max(up, dn)
        if f < best_f:
            best_h, best_f = h, f
        if up > dn:
            lo, d_lo = h, dn
        elif dn > up:
            hi, u_hi = h, up
        else:
            break
        lb = max(d_lo, u_hi)
        if best_f - lb <= tol:
            break
        if np.isfinite(lo) and np.isfinite(hi):
            m = 0
            for i in range(n):
                if max(abs(aa[i] - ww[i] * lo), abs(aa[i] - ww[i] * hi)) >= lb:
                    aa[m], ww[m] = aa[i], ww[i]
                    if i == p:
                        p = m
                    if i == q:
                        q = m
                    m += 1
            n = m
        w = ww[p] + ww[q]
        if w <= 0.0:
            break  # both active points sit where v has no weight: h cannot change them
        nh = (aa[p] + aa[q]) / w
        if not (lo < nh < hi):
            if np.isfinite(lo) and np.isfinite(hi):
                nh = 0.5 * (lo + hi)
            else:
                break
        if nh == h:
            break
        h = nh
    return best_h, best_f


@njit(**NUMBA_OPTS)
def _star_error(M, vz, inc_ptr, inc_t, v, limit):
    """Max error over the triangles around v (plane form); inf as soon as it passes ``limit``."""
    worst = 0.0
    for j in range(inc_ptr[v], inc_ptr[v + 1]):
        worst = max(worst, _tri_error(M, vz, inc_t[j]))
        if worst > limit:
            return np.inf
    return worst


@njit(**NUMBA_OPTS)
def height_pass(M, vz, inc_ptr, inc_t, order, precision, zshift, tune, marks, aa, ww):
    """Move each marked vertex of ``order`` to the float32-exact height that minimises the max error
    over its star's worst points (each triangle's CORE_POINTS first ones). A move is kept only when the
    error over all the star's points, measured again, is lower than before by ``tune.height_gain``
    and within the precision. Returns the moves."""
    tv = M[6]
    zr = np.empty(2)
    made = 0
    for v in order:
        if not (marks[v] & MARK_HEIGHT):
            continue
        marks[v] &= ALL_FLAGS ^ MARK_HEIGHT
        n = _weights(M, vz, inc_ptr, inc_t, v, CORE_POINTS, aa, ww, zr)
        if n == 0:
            continue
        h0 = vz[v]
        f0 = 0.0  # the star's error (its worst points lead each range)
        for i in range(n):
            f0 = max(f0, abs(aa[i] - ww[i] * h0))
        if f0 > precision or f0 <= 0.0:
            continue  # a star holding a point no height meets is left to the named points
        h, f = minimax_height(aa, ww, n, h0, tune.minimax_tol * f0, tune.minimax_steps)
        # never outside the z range of the points it is fitted to (by the precision): a vertex that
        # only far points see (a padded grid corner) would otherwise fly off to where tiny weights
        # balance them
        zlo, zhi = zr[0] - precision, zr[1] + precision
        if not zlo <= h <= zhi:
            h = min(max(h, zlo), zhi)
            f = 0.0
            for i in range(n):
                f = max(f, abs(aa[i] - ww[i] * h))
        goal = f0 * (1.0 - tune.height_gain)
        if not f < goal:
            continue
        vz[v] = np.float64(np.float32(h + zshift)) - zshift  # the height the STL will hold
        if _star_error(M, vz, inc_ptr, inc_t, v, goal) > goal:  # every point, not only the worst
            vz[v] = h0
            continue
        for j in range(inc_ptr[v], inc_ptr[v + 1]):
            for k in range(3):
                marks[tv[inc_t[j], k]] |= MARK_ALL
        marks[v] &= ALL_FLAGS ^ MARK_HEIGHT  # v itself sits at its optimum now
        made += 1
    return made


def incidence(mesh):
    """The live triangles around each vertex as CSR (ptr, triangles), in triangle order."""
    live = mesh.live()
    corners = mesh.tv[live].ravel().astype(np.int64)
    order = np.argsort(corners, kind="stable")
    ptr = np.zeros(mesh.nv + 1, np.int64)
    np.cumsum(np.bincount(corners, minlength=mesh.nv), out=ptr[1:])
    return ptr, np.repeat(live, 3)[order]


def fit_heights(mesh, vz, prm, marks=None, tune=TUNING):
    """Sweeps of ``height_pass`` over the marked vertices, the lightest stars first, until one moves
    nothing (at most HEIGHT_SWEEPS); vz changes in place. Returns the moves."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8) if marks is None else marks
    ptr, tris = incidence(mesh)
    order = np.flatnonzero(ptr[1:] > ptr[:-1])
    order = order[np.argsort(star_points(mesh, mesh.live())[order], kind="stable")]
    order = order[~seam_vertices(mesh, prm)[order]]
    size = CORE_POINTS * int(np.diff(ptr).max()) if len(order) else 0
    aa, ww = np.empty(size), np.empty(size)
    total = 0
    for _ in range(HEIGHT_SWEEPS):
        made = height_pass(mesh.arrays(), vz, ptr, tris, order, prm.precision, prm.zshift, tune, marks, aa, ww)
        total += made
        if made == 0:
            break
    return total


def seam_vertices(mesh, prm):
    """The vertices on a tile's seams (prm.seam_*, tiles.py): held where they are, at their height,
    so the tiles on both sides of a seam keep the same vertices there."""
    if not prm.seam_lock > 0.0:
        return np.zeros(mesh.nv, bool)
    return on_seam_lines(mesh.vx[: mesh.nv], mesh.vy[: mesh.nv], prm)


def detach_filtered(mesh):
    """Make the sides of live triangles that face a filtered one outline sides (-1): the outline
    trimming left becomes the outline the passes see, so a vertex on a straight stretch of it (the
    start grid's staircase around a hole) can merge along it too. Nothing after this stage walks
    into filtered triangles."""
    live = mesh.live()
    tn = mesh.tn[live]
    across = tn >= 0
    across[across] = (mesh.tflag[tn[across]] & FILTERED) != 0
    tn[across] = -1
    mesh.tn[live] = tn


PASSES = {"coarsen": coarsen, "flip": flip, "heights": fit_heights}
"""The passes ``optimise`` may run, by name (pipeline.Method.optimise picks them): each takes
(mesh, vz, prm, marks, tune), changes the mesh or vz in place, and returns how many changes it made."""


def optimise(mesh, vz, prm, passes=("coarsen", "flip", "heights"), tune=TUNING):
    """Rounds of the ``passes`` (vz in place) until a round changes nothing (at most OPTIMISE_ROUNDS);
    returns the (collapses, flips, height moves) made."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8)
    detach_filtered(mesh)
    worst_first_all(mesh.arrays(), vz)
    done = dict.fromkeys(PASSES, 0)
    for _ in range(OPTIMISE_ROUNDS):
        step = {name: PASSES[name](mesh, vz, prm, marks, tune) for name in passes}
        for name, n in step.items():
            done[name] += n
        if not any(step.values()):
            break
    return done["coarsen"], done["flip"], done["heights"]
