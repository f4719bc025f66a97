"""Heights for the max error: each vertex moves to the height that minimises the max error over
its star's points (a 1-D minimax), kept only when the error measured again is lower."""

import cython
import numpy as np

from ...core.tolerances import HEIGHT_SWEEPS
from ..surface import boxes
from .stars import TUNING, incidence, seam_vertices, star_points

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs
    from cython.cimports.scanmesh.core.layout import ALL_FLAGS, MARK_ALL, MARK_HEIGHT
    from cython.cimports.scanmesh.core.predicates import orient, snap
    from cython.cimports.scanmesh.core.tolerances import CORE_POINTS
    from cython.cimports.scanmesh.core.views import MeshArrays
    from cython.cimports.scanmesh.stages.fit import triangle_error
    from cython.cimports.scanmesh.stages.optimise.stars import Tuning
else:
    from math import fabs
    from math import inf as INFINITY

    from ...core.layout import ALL_FLAGS, MARK_ALL, MARK_HEIGHT
    from ...core.predicates import orient, snap
    from ...core.tolerances import CORE_POINTS
    from ...core.views import MeshArrays
    from ..fit import triangle_error
    from .stars import Tuning


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _weights(
    M: MeshArrays,
    vz: cython.double[::1],
    inc_ptr: cython.longlong[::1],
    inc_t: cython.longlong[::1],
    v: cython.Py_ssize_t,
    per_triangle: cython.Py_ssize_t,
    aa: cython.double[::1],
    ww: cython.double[::1],
) -> tuple[cython.Py_ssize_t, cython.double, cython.double]:
    """The star of v as lines: point i's residual is aa[i] - ww[i] * vz[v] (ww the barycentric
    weight of v at the point, aa its z less the other two corners' part), for the first
    ``per_triangle`` points of each triangle. Returns (the count, the points' lowest z, highest z)."""
    n: cython.Py_ssize_t = 0
    zlo: cython.double = INFINITY
    zhi: cython.double = -INFINITY
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    k: cython.int
    for j in range(inc_ptr[v], inc_ptr[v + 1]):
        t = inc_t[j]
        k = 0
        while M.tv[t, k] != v:
            k += 1
        b, c = M.tv[t, (k + 1) % 3], M.tv[t, (k + 2) % 3]
        den = orient(M.vx[v], M.vy[v], M.vx[b], M.vy[b], M.vx[c], M.vy[c])
        for i in range(M.ts[t], M.ts[t] + min(M.tc[t], per_triangle)):
            wv = orient(M.vx[b], M.vy[b], M.vx[c], M.vy[c], M.px[i], M.py[i]) / den
            wb = orient(M.vx[c], M.vy[c], M.vx[v], M.vy[v], M.px[i], M.py[i]) / den
            aa[n] = M.pz[i] - wb * vz[b] - (1.0 - wv - wb) * vz[c]
            ww[n] = wv
            zlo, zhi = min(zlo, M.pz[i]), max(zhi, M.pz[i])
            n += 1
    return n, zlo, zhi


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _finite(x: cython.double) -> cython.bint:
    return -INFINITY < x < INFINITY


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def minimax_height(
    aa: cython.double[::1],
    ww: cython.double[::1],
    n: cython.Py_ssize_t,
    h: cython.double,
    tol: cython.double,
    steps: cython.Py_ssize_t,
) -> tuple[cython.double, cython.double]:
    """An h within ``tol`` of minimising max_i |aa_i - ww_i h| (ww_i >= 0), from the start h; returns
    (h, the max there). U(h) = max(aa - ww h) falls and D(h) = max(ww h - aa) rises: the optimum is
    where they cross. Newton steps on their active lines, inside a bracket [lo, hi] that each step
    shrinks (bisection when a step leaves it). In the bracket the optimum is at least
    lb = max(D(lo), U(hi)): it stops when the best is within ``tol`` of lb, and drops the points
    that cannot reach lb anywhere in the bracket (aa, ww are reordered)."""
    lo: cython.double = -INFINITY
    hi: cython.double = INFINITY
    d_lo: cython.double = -INFINITY
    u_hi: cython.double = -INFINITY
    best_h: cython.double = h
    best_f: cython.double = INFINITY
    i: cython.Py_ssize_t
    p: cython.Py_ssize_t
    q: cython.Py_ssize_t
    for _ in range(steps):
        up: cython.double = -INFINITY
        dn: cython.double = -INFINITY
        p, q = -1, -1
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
        if _finite(lo) and _finite(hi):
            m: cython.Py_ssize_t = 0
            for i in range(n):
                if max(fabs(aa[i] - ww[i] * lo), fabs(aa[i] - ww[i] * hi)) >= lb:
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
            if _finite(lo) and _finite(hi):
                nh = 0.5 * (lo + hi)
            else:
                break
        if nh == h:
            break
        h = nh
    return best_h, best_f


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _star_error(
    M: MeshArrays,
    vz: cython.double[::1],
    inc_ptr: cython.longlong[::1],
    inc_t: cython.longlong[::1],
    v: cython.Py_ssize_t,
    limit: cython.double,
) -> cython.double:
    """Max error over the triangles around v (plane form); inf as soon as it passes ``limit``."""
    worst: cython.double = 0.0
    j: cython.Py_ssize_t
    for j in range(inc_ptr[v], inc_ptr[v + 1]):
        worst = max(worst, triangle_error(M, vz, inc_t[j]))
        if worst > limit:
            return INFINITY
    return worst


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def height_pass(
    M: MeshArrays,
    vz: cython.double[::1],
    inc_ptr: cython.longlong[::1],
    inc_t: cython.longlong[::1],
    order: cython.longlong[::1],
    precision: cython.double,
    zshift: cython.double,
    tune: Tuning,
    marks: cython.uchar[::1],
    aa: cython.double[::1],
    ww: cython.double[::1],
    vlo: cython.double[::1],
    vhi: cython.double[::1],
) -> cython.Py_ssize_t:
    """Move each marked vertex of ``order`` to the float32-exact height that minimises the max error
    over its star's worst points (each triangle's CORE_POINTS first ones). A move is kept only when the
    error over all the star's points, measured again, is lower than before by ``tune.height_gain``
    and within the precision, and the height within the vertex's box [vlo, vhi] (the data's surface,
    stages/surface). Returns the moves."""
    tv = M.tv
    made: cython.Py_ssize_t = 0
    o: cython.Py_ssize_t
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    k: cython.int
    for o in range(order.shape[0]):
        v = order[o]
        if not (marks[v] & MARK_HEIGHT):
            continue
        marks[v] &= ALL_FLAGS ^ MARK_HEIGHT
        n, zmin, zmax = _weights(M, vz, inc_ptr, inc_t, v, CORE_POINTS, aa, ww)
        if n == 0:
            continue
        h0 = vz[v]
        f0: cython.double = 0.0  # the star's error (its worst points lead each range)
        for i in range(n):
            f0 = max(f0, fabs(aa[i] - ww[i] * h0))
        if f0 > precision or f0 <= 0.0:
            continue  # a star holding a point no height meets is left to the named points
        h, f = minimax_height(aa, ww, n, h0, tune.minimax_tol * f0, tune.minimax_steps)
        # never outside the z range of the points it is fitted to (by the precision): a vertex that
        # only far points see (a padded grid corner) would otherwise fly off to where tiny weights
        # balance them
        zlo, zhi = max(zmin - precision, vlo[v]), min(zmax + precision, vhi[v])
        if zlo > zhi:
            continue  # the star's points and the data's surface leave no room: the height stays
        if not zlo <= h <= zhi:
            h = min(max(h, zlo), zhi)
            f = 0.0
            for i in range(n):
                f = max(f, fabs(aa[i] - ww[i] * h))
        goal = f0 * (1.0 - tune.height_gain)
        if not f < goal:
            continue
        vz[v] = snap(h, zshift)  # the height the STL will hold
        if not vlo[v] <= vz[v] <= vhi[v]:
            vz[v] = h0  # snapping left the box (a box an ulp wide): no move
            continue
        if _star_error(M, vz, inc_ptr, inc_t, v, goal) > goal:  # every point, not only the worst
            vz[v] = h0
            continue
        for j in range(inc_ptr[v], inc_ptr[v + 1]):
            for k in range(3):
                marks[tv[inc_t[j], k]] |= MARK_ALL
        marks[v] &= ALL_FLAGS ^ MARK_HEIGHT  # v itself sits at its optimum now
        made += 1
    return made


def fit_heights(mesh, vz, prm, marks=None, tune=TUNING):
    """Sweeps of ``height_pass`` over the marked vertices, the lightest stars first, until one moves
    nothing (at most HEIGHT_SWEEPS); vz changes in place. Returns the moves."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8) if marks is None else marks
    ptr, tris = incidence(mesh)
    order = np.flatnonzero(np.diff(ptr) > 0)
    order = order[np.argsort(star_points(mesh, mesh.live())[order], kind="stable")]
    order = order[~seam_vertices(mesh, prm)[order]]
    size = CORE_POINTS * int(np.diff(ptr).max()) if len(order) else 0
    aa, ww = np.empty(size), np.empty(size)
    vlo, vhi = boxes(mesh)
    total = 0
    for _ in range(HEIGHT_SWEEPS):
        made = height_pass(
            mesh.arrays(), vz, ptr, tris, order, prm.precision, prm.zshift, tune, marks, aa, ww, vlo, vhi
        )
        total += made
        if made == 0:
            break
    return total
