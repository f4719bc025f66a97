"""Heights for the max error: each vertex moves to the height that minimises the max error over
its star's points (a 1-D minimax), kept only when the error measured again is lower."""

import numpy as np
from numba import njit

from ...core.layout import ALL_FLAGS, MARK_ALL, MARK_HEIGHT
from ...core.predicates import orient
from ...core.tolerances import CORE_POINTS, HEIGHT_SWEEPS, NUMBA_OPTS
from ..fit import triangle_error
from .stars import TUNING, incidence, seam_vertices, star_points


@njit(**NUMBA_OPTS)
def _weights(M, vz, inc_ptr, inc_t, v, per_triangle, aa, ww, zr):
    """The star of v as lines: point i's residual is aa[i] - ww[i] * vz[v] (ww the barycentric
    weight of v at the point, aa its z less the other two corners' part), for the first
    ``per_triangle`` points of each triangle; zr gets their z range. Returns the count."""
    px, py, pz, vx, vy, tv, ts, tc = M.px, M.py, M.pz, M.vx, M.vy, M.tv, M.ts, M.tc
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
        worst = max(worst, triangle_error(M, vz, inc_t[j]))
        if worst > limit:
            return np.inf
    return worst


@njit(**NUMBA_OPTS)
def height_pass(M, vz, inc_ptr, inc_t, order, precision, zshift, tune, marks, aa, ww):
    """Move each marked vertex of ``order`` to the float32-exact height that minimises the max error
    over its star's worst points (each triangle's CORE_POINTS first ones). A move is kept only when the
    error over all the star's points, measured again, is lower than before by ``tune.height_gain``
    and within the precision. Returns the moves."""
    tv = M.tv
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
