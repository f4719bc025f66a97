"""One edge collapse v -> u on its star: its error (``collapse_error``: every point of the star
against the new triangles, heights held), the best candidate u of a vertex (``best``), and the
collapse itself (``commit``: triangles rewritten, neighbours relinked, points moved into place).
``coarsen`` decides which vertices go and in what order."""

import cython

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs
    from cython.cimports.scanmesh.core.layout import C_PEND, DIRTY, FILTERED
    from cython.cimports.scanmesh.core.mesh import settle_homes
    from cython.cimports.scanmesh.core.predicates import facet_plane, fine
    from cython.cimports.scanmesh.core.tolerances import COARSEN_GEOMETRY, COARSEN_MAX_STAR, COARSEN_STAR3, CORE_POINTS
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.optimise.stars import star_total
else:
    from math import fabs
    from math import inf as INFINITY

    from ...core.layout import C_PEND, DIRTY, FILTERED
    from ...core.mesh import settle_homes
    from ...core.predicates import facet_plane, fine
    from ...core.tolerances import COARSEN_GEOMETRY, COARSEN_MAX_STAR, COARSEN_STAR3, CORE_POINTS
    from ...core.views import MeshArrays, Params
    from .stars import star_total

Doubles = cython.typedef(cython.p_double)
Longs = cython.typedef(cython.pointer(cython.longlong))
# the new triangles' geometry, in blocks of COARSEN_STAR3: corners' x, y, sides' x, y, planes
NY = cython.declare(cython.Py_ssize_t, COARSEN_STAR3)
EX = cython.declare(cython.Py_ssize_t, 2 * COARSEN_STAR3)
EY = cython.declare(cython.Py_ssize_t, 3 * COARSEN_STAR3)
PL = cython.declare(cython.Py_ssize_t, 4 * COARSEN_STAR3)


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _new_triangles(
    M: MeshArrays,
    vz: cython.double[::1],
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    u: cython.Py_ssize_t,
    area_floor: cython.double,
    g: Doubles,
    place: Longs,
    base: Longs,
) -> cython.Py_ssize_t:
    """The triangles of the star without u, v replaced by u, worked out once, not once per point:
    corner k of new triangle q at g[3q + k] (x), g[NY + 3q + k] (y), its side k as a vector (corner
    k + 1 minus corner k) at EX and EY, its plane's coefficients at PL; place[q] its place in star,
    base[j] where star triangle j's points start. Returns how many, or -1 when one is not fine."""
    m: cython.Py_ssize_t = 0
    n_own: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    for j in range(ns):
        t = star[j]
        base[j] = n_own
        n_own += M.tc[t]
        a: cython.Py_ssize_t = M.tv[t, 0]
        b: cython.Py_ssize_t = M.tv[t, 1]
        c: cython.Py_ssize_t = M.tv[t, 2]
        if a == u or b == u or c == u:
            continue
        a = u if a == v else a
        b = u if b == v else b
        c = u if c == v else c
        if not fine(M.vx[a], M.vy[a], M.vx[b], M.vy[b], M.vx[c], M.vy[c], area_floor):
            return -1
        q: cython.Py_ssize_t = 3 * m
        g[q], g[q + 1], g[q + 2] = M.vx[a], M.vx[b], M.vx[c]
        g[NY + q], g[NY + q + 1], g[NY + q + 2] = M.vy[a], M.vy[b], M.vy[c]
        g[EX + q], g[EX + q + 1], g[EX + q + 2] = M.vx[b] - M.vx[a], M.vx[c] - M.vx[b], M.vx[a] - M.vx[c]
        g[EY + q], g[EY + q + 1], g[EY + q + 2] = M.vy[b] - M.vy[a], M.vy[c] - M.vy[b], M.vy[a] - M.vy[c]
        g[PL + q], g[PL + q + 1], g[PL + q + 2] = facet_plane(
            M.vx[a], M.vy[a], vz[a], M.vx[b], M.vy[b], vz[b], M.vx[c], M.vy[c], vz[c]
        )
        place[m] = j
        m += 1
    return m


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _holder(
    g: Doubles, m: cython.Py_ssize_t, last: cython.Py_ssize_t, x: cython.double, y: cython.double
) -> cython.Py_ssize_t:
    """The new triangle holding (x, y), trying them from ``last`` on, round to it (-1: none)."""
    r: cython.Py_ssize_t
    for r in range(m):
        k: cython.Py_ssize_t = last + r if last + r < m else last + r - m
        q: cython.Py_ssize_t = 3 * k
        # orient(corner k, corner k + 1, the point) >= 0 for k = 0, 1, 2, its sums as orient's
        if (
            g[EX + q] * (y - g[NY + q]) - g[EY + q] * (x - g[q]) >= 0.0
            and g[EX + q + 1] * (y - g[NY + q + 1]) - g[EY + q + 1] * (x - g[q + 1]) >= 0.0
            and g[EX + q + 2] * (y - g[NY + q + 2]) - g[EY + q + 2] * (x - g[q + 2]) >= 0.0
        ):
            return k
    return -1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def collapse_error(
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
    place in star), in the order of the star's point ranges, for commit."""
    g = cython.declare(cython.double[COARSEN_GEOMETRY])
    place = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    base = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    has_own: cython.bint = own is not None
    m: cython.Py_ssize_t = _new_triangles(M, vz, star, ns, v, u, area_floor, g, place, base)
    if m < 0:
        return INFINITY
    worst: cython.double = 0.0
    last: cython.Py_ssize_t = 0  # neighbouring points mostly fall in the same new triangle: try it first
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    # each triangle's worst points lead its range (worst_first): a collapse that fails mostly fails there
    for j in range(ns if cores_only else 2 * ns):
        js = j if j < ns else j - ns
        t = star[js]
        cut = M.ts[t] + min(M.tc[t], CORE_POINTS)
        lo, hi = (M.ts[t], cut) if j < ns else (cut, M.ts[t] + M.tc[t])
        for i in range(lo, hi):
            x, y = M.px[i], M.py[i]
            found: cython.Py_ssize_t = _holder(g, m, last, x, y)
            if found < 0:
                return INFINITY
            last = found
            if has_own:
                own[base[js] + i - M.ts[t]] = place[found]
            q: cython.Py_ssize_t = PL + 3 * found
            e = fabs(M.pz[i] - (g[q] * x + g[q + 1] * y + g[q + 2]))
            if e > worst:
                worst = e
                if worst > precision:
                    return INFINITY
    return worst


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def best(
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
        bound[q] = collapse_error(M, vz, star, ns, v, cand[q], prm.precision, prm.area_floor, True)
    best_e: cython.double = INFINITY
    best_q: cython.Py_ssize_t = -1
    in_own: cython.bint = False  # which array holds the best's owners: the scans alternate them
    for _ in range(nc):
        q = -1
        for r in range(nc):  # the unscanned candidate of least bound (first on a tie)
            if bound[r] <= prm.precision and (q < 0 or bound[r] < bound[q]):
                q = r
        if q < 0 or bound[q] > best_e or (bound[q] == best_e and q > best_q):
            break  # it and every later one can at most tie the best, from a later place
        e = collapse_error(
            M, vz, star, ns, v, cand[q], min(prm.precision, best_e), prm.area_floor, False, spare if in_own else own
        )
        bound[q] = INFINITY  # scanned
        if e < best_e or (e == best_e and q < best_q):
            best_e, best_q = e, q
            in_own = not in_own
    if best_q >= 0 and not in_own:
        for r in range(star_total(M, star, ns)):
            own[r] = spare[r]
    return cand[best_q] if best_q >= 0 else -1


def best_candidate(M, vz, star, ns, v, cand, nc, prm, bound, own, spare):
    """``best`` for Python (the tests): (u, the array of its points' new triangles)."""
    return best(M, vz, star, ns, v, cand, nc, prm, bound, own, spare), own


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _relink(
    M: MeshArrays, star: cython.longlong[::1], ns: cython.Py_ssize_t, v: cython.Py_ssize_t, u: cython.Py_ssize_t
) -> cython.void:
    """Each triangle (v, u, x) the collapse drops: the triangles across u-x and x-v joined."""
    j: cython.Py_ssize_t
    s: cython.int
    kk: cython.int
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


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _count_owners(owner: cython.schar[::1], total: cython.Py_ssize_t, count: Longs) -> cython.void:
    """count[q] += the points whose new triangle is q, by runs (neighbouring points mostly share it)."""
    n: cython.Py_ssize_t
    run: cython.Py_ssize_t = 0
    prev: cython.Py_ssize_t = owner[0] if total > 0 else 0
    for n in range(total):
        if owner[n] != prev:
            count[prev] += run
            run, prev = 0, owner[n]
        run += 1
    count[prev] += run


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _places(
    home: Longs, count: Longs, ns: cython.Py_ssize_t, fill: Longs, at: Longs, end: cython.Py_ssize_t
) -> cython.Py_ssize_t:
    """Where each new triangle's points are written first: from fill[q] in the scratch when they go
    back into a freed range (home[q] >= 0), else from at[q] after the end; returns the new end."""
    f: cython.Py_ssize_t = 0
    q: cython.Py_ssize_t
    for q in range(ns):
        if home[q] >= 0:
            fill[q] = f
            f += count[q]
        elif count[q] > 0:
            at[q] = end
            end += count[q]
    return end


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _move_points(
    M: MeshArrays,
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    owner: cython.schar[::1],
    s0: Longs,
    c0: Longs,
    count: Longs,
    home: Longs,
    fill: Longs,
    at: Longs,
    sx: cython.double[::1],
    sy: cython.double[::1],
    sz: cython.double[::1],
) -> cython.void:
    """The star's points (old ranges s0, c0) to their new triangles' ranges: those going back into
    the freed ranges through the scratch sx, sy, sz (the ranges may still hold points not yet read),
    the others straight to their place after the end, room nothing reads."""
    px, py, pz, ts, tc = M.px, M.py, M.pz, M.ts, M.tc
    n: cython.Py_ssize_t = 0
    f: cython.Py_ssize_t
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    q: cython.Py_ssize_t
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


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _rewrite(
    M: MeshArrays,
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    u: cython.Py_ssize_t,
    vt: cython.longlong[::1],
) -> cython.void:
    """The star's triangles on v-u dropped, v replaced by u in the others (DIRTY), vt kept live."""
    q: cython.Py_ssize_t
    kk: cython.int
    for q in range(ns):
        t = star[q]
        if M.tv[t, 0] == u or M.tv[t, 1] == u or M.tv[t, 2] == u:
            M.tflag[t] = FILTERED  # dropped: nothing points at it any more
            M.tc[t] = 0
            continue
        for kk in range(3):
            if M.tv[t, kk] == v:
                M.tv[t, kk] = u
        M.tflag[t] |= DIRTY
        vt[u] = t
        for kk in range(3):
            vt[M.tv[t, kk]] = t


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def commit(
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
    each one's new triangle, as collapse_error wrote it) into place by new triangle, as
    mesh.settle_ptr places them (back into the freed ranges where they fit, else after the end,
    closed up, in star order: mesh.settle_homes)."""
    s0 = cython.declare(cython.longlong[COARSEN_MAX_STAR])  # the star's old ranges, saved first
    c0 = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    count = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    fill = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    home = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    at = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    _relink(M, star, ns, v, u)
    total: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    for j in range(ns):
        s0[j] = M.ts[star[j]]
        c0[j] = M.tc[star[j]]
        count[j] = 0
        total += c0[j]
    _count_owners(owner, total, count)
    settle_homes(s0, c0, count, ns, home)
    end: cython.Py_ssize_t = _places(home, count, ns, fill, at, M.ctr[C_PEND])
    _move_points(M, star, ns, owner, s0, c0, count, home, fill, at, sx, sy, sz)
    _rewrite(M, star, ns, v, u, vt)
    M.ctr[C_PEND] = end
    vt[v] = -1
