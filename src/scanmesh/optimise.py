"""Stage: optimise. Passes after refinement that take triangles away and keep the guarantee.

``coarsen``: error-bounded edge collapse.  An interior vertex v is merged
into one of its neighbours u (the triangles v shares with u go, the others
of v's star take u instead of v) when, with every height held, every point
of v's star is still within the precision of the mesh, no triangle turns over
or becomes a sliver, and the outline is untouched.  The points are checked
before anything changes, so a pass never breaks the bound and needs no undo.
The star's points go to the end of the point arrays (see mesh.py),
partitioned among the new triangles.

Each pass is a pure function of the mesh arrays (``Mesh.arrays``) that leaves
the mesh valid: conforming, up, every covered point within the precision.
"""

import numpy as np
from numba import njit

from .fit import facet_plane
from .layout import C_PEND, DIRTY, FILTERED
from .moves import fine, orient
from .tolerances import COARSEN_MAX_POINTS, COARSEN_MAX_STAR, COARSEN_PASSES, NUMBA_OPTS


@njit(**NUMBA_OPTS)
def _star(tv, tn, tflag, t0, v, out_t):
    """Triangles around v counter-clockwise from t0 into out_t; their count, or -1 when v is
    on the outline (or next to a filtered triangle) or its star is larger than out_t."""
    n = 0
    t = t0
    while True:
        if n >= out_t.shape[0] or (tflag[t] & FILTERED):
            return -1
        out_t[n] = t
        n += 1
        k = 0
        while tv[t, k] != v:
            k += 1
        t = tn[t, (k + 2) % 3]  # across the side w -> v: the next triangle counter-clockwise
        if t < 0:
            return -1
        if t == t0:
            return n


# The "triangle after v -> u" and containment tests below are written out in
# each loop on purpose: folded into helper functions they made the pass 2.7x
# slower (0.58 s -> 1.55 s on the 13.9 M point case), numba not inlining them.


@njit(**NUMBA_OPTS)
def _collapse_error(M, vz, star, ns, v, u, precision, area_floor):
    """Max |z - mesh| over the star's points after v -> u; inf when the collapse is not allowed or the
    error passes ``precision`` (the caller passes the best error so far when that is lower)."""
    px, py, pz, vx, vy, tv, ts, tc = M[0], M[1], M[2], M[3], M[4], M[6], M[8], M[9]
    # the new triangles: those of the star without u, with v replaced by u; they must stay fine.
    # Their corners and planes are worked out once here, not once per point.
    nx = np.empty((ns, 3))
    ny = np.empty((ns, 3))
    pl = np.empty((ns, 3))
    m = 0
    for j in range(ns):
        t = star[j]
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
        m += 1
    worst = 0.0
    last = 0  # neighbouring points mostly fall in the same new triangle: try it first
    for j in range(ns):
        for i in range(ts[star[j]], ts[star[j]] + tc[star[j]]):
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
            e = abs(pz[i] - (pl[found, 0] * x + pl[found, 1] * y + pl[found, 2]))
            if e > worst:
                worst = e
                if worst > precision:
                    return np.inf
    return worst


@njit(**NUMBA_OPTS)
def _commit(M, star, ns, v, u, vt):
    """Collapse v into u: drop the two triangles on v-u, rewrite the rest, move the points."""
    px, py, pz, vx, vy, tv, tn, ts, tc, tflag, ctr = M[0], M[1], M[2], M[3], M[4], M[6], M[7], M[8], M[9], M[13], M[16]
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
    # the points of the star, by new triangle, to the end of the point arrays (old ranges saved first);
    # each point goes to the first new triangle (in star order) holding it, in one sweep: count, then fill
    s0 = np.empty(ns, np.int64)
    c0 = np.empty(ns, np.int64)
    total = 0
    for j in range(ns):
        s0[j] = ts[star[j]]
        c0[j] = tc[star[j]]
        total += c0[j]
    corner = np.empty((ns, 3), np.int64)
    for q in range(ns):
        t = star[q]
        corner[q, 0] = -1
        if tv[t, 0] == u or tv[t, 1] == u or tv[t, 2] == u:
            continue
        for kk in range(3):
            corner[q, kk] = u if tv[t, kk] == v else tv[t, kk]
    owner = np.empty(total, np.int64)
    count = np.zeros(ns, np.int64)
    n = 0
    for j in range(ns):
        for i in range(s0[j], s0[j] + c0[j]):
            owner[n] = -1
            for q in range(ns):
                a, b, c = corner[q, 0], corner[q, 1], corner[q, 2]
                if (
                    a >= 0
                    and orient(vx[a], vy[a], vx[b], vy[b], px[i], py[i]) >= 0.0
                    and orient(vx[b], vy[b], vx[c], vy[c], px[i], py[i]) >= 0.0
                    and orient(vx[c], vy[c], vx[a], vy[a], px[i], py[i]) >= 0.0
                ):
                    owner[n] = q
                    count[q] += 1
                    break
            n += 1
    k_out = ctr[C_PEND]
    fill = np.empty(ns, np.int64)
    for q in range(ns):
        fill[q] = k_out
        if corner[q, 0] >= 0:
            ts[star[q]] = k_out  # t keeps its slot; its old range is dead
            tc[star[q]] = count[q]
        k_out += count[q]
    n = 0
    for j in range(ns):
        for i in range(s0[j], s0[j] + c0[j]):
            q = owner[n]
            n += 1
            if q >= 0:
                px[fill[q]], py[fill[q]], pz[fill[q]] = px[i], py[i], pz[i]
                fill[q] += 1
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


@njit(**NUMBA_OPTS)
def coarsen_pass(M, vz, prm, vt, order):
    """One pass of edge collapses over the vertices of ``order``; returns (collapses made, where it
    stopped): short of the end when the point arrays need room, to resume there."""
    px, vpin, tv, tc, ctr = M[0], M[5], M[6], M[9], M[16]
    star = np.empty(COARSEN_MAX_STAR, np.int64)
    made = 0
    for j in range(order.shape[0]):
        v = order[j]
        t0 = vt[v]
        if t0 < 0:
            continue
        ns = _star(tv, M[7], M[13], t0, v, star)
        if ns < 3:
            continue
        total = 0
        for q in range(ns):
            total += tc[star[q]]
        if total > COARSEN_MAX_POINTS:
            continue
        if ctr[C_PEND] + total > px.shape[0]:
            return made, j
        best_u = -1
        best = np.inf
        for q in range(ns):
            t = star[q]
            k = 0
            while tv[t, k] != v:
                k += 1
            u = tv[t, (k + 1) % 3]
            # a candidate worse than the best so far can stop early: only the best is kept
            e = _collapse_error(M, vz, star, ns, v, u, min(prm.precision, best), prm.area_floor)
            if e < best:
                best = e
                best_u = u
        if best_u >= 0 and best <= prm.precision:
            _commit(M, star, ns, v, best_u, vt)
            vpin[v] = np.nan
            made += 1
    return made, order.shape[0]


def coarsen(mesh, vz, prm):
    """Collapse edges while every point stays within the precision (heights held); returns the count."""
    total = 0
    for _ in range(COARSEN_PASSES):
        nt, nv = mesh.nt, mesh.nv
        vt = np.full(nv, -1, np.int64)
        live = np.flatnonzero((mesh.tflag[:nt] & FILTERED) == 0)
        vt[mesh.tv[live].ravel()] = np.repeat(live, 3)
        # the vertices whose star holds the fewest points go first (cheap, and most likely to go)
        load = np.bincount(mesh.tv[live].ravel(), weights=np.repeat(mesh.tc[live], 3), minlength=nv)
        order = np.argsort(load, kind="stable")
        order = order[vt[order] >= 0]
        made, j = 0, 0
        while j < len(order):
            m, stop = coarsen_pass(mesh.arrays(), vz, prm, vt, order[j:])
            made, j = made + m, j + stop
            if j < len(order):
                mesh.ensure_points(COARSEN_MAX_POINTS)  # compacts in place while the room allows
        total += made
        if made == 0:
            break
    return total
