"""Edge flips: the diagonal of two triangles swapped, their points partitioned anew."""

import numpy as np
from numba import njit

from ...core.layout import C_PEND, DIRTY, FILTERED, MADE, NEED_POINTS, QUEUED, REFUSED
from ...core.mesh import settle
from ...core.predicates import fine, orient
from ...core.tolerances import NUMBA_OPTS
from ..fit import fit_range
from .base import longest_side, on_seam, push, side_index


@njit(**NUMBA_OPTS)
def flip_side(M, t, k, s, d):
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
    m = 0
    while tv[s, m] != b:
        m += 1
    n_ad, n_db = tn[s, (m + 1) % 3], tn[s, (m + 2) % 3]  # s: b -> a is side m, a -> d m+1, d -> b m+2
    start = ctr[C_PEND]
    k_out = start
    mid = start
    for r in range(2):  # (c, a, d)'s points (left of d -> c, or on it) first, then (d, b, c)'s
        for rr in range(2):
            src = t if rr == 0 else s
            for i in range(ts[src], ts[src] + tc[src]):
                if (orient(vx[d], vy[d], vx[c], vy[c], px[i], py[i]) >= 0.0) == (r == 0):
                    px[k_out], py[k_out], pz[k_out] = px[i], py[i], pz[i]
                    k_out += 1
        if r == 0:
            mid = k_out
    pair = np.array([t, s])
    count = np.array([mid - start, k_out - mid])
    # the pair's points were partitioned into the room from start on: settle reads them there
    new = px[start:], py[start:], pz[start:]
    ctr[C_PEND] = settle(px, py, pz, ts, tc, pair, 2, ts[pair], tc[pair], count, start, *new)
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


@njit(**NUMBA_OPTS)
def _thinness(ax, ay, bx, by, cx, cy):
    """Height over longest side of (a, b, c) (signed: < 0 when clockwise)."""
    longest2 = max((bx - ax) ** 2 + (by - ay) ** 2, (cx - bx) ** 2 + (cy - by) ** 2, (ax - cx) ** 2 + (ay - cy) ** 2)
    return orient(ax, ay, bx, by, cx, cy) / longest2 if longest2 > 0.0 else 0.0


@njit(**NUMBA_OPTS)
def unsliver(M, prm, t):
    """Flip the longest side of t, a triangle no split or pin could enter (a sliver a cavity left
    along a side at a high point density), when that makes two fatter, fine triangles: the pair is
    then refined again. Returns MADE, REFUSED or NEED_POINTS (the point arrays need room first)."""
    px, py, pz, vx, vy, tv, tn, ts, tc = M.px, M.py, M.pz, M.vx, M.vy, M.tv, M.tn, M.ts, M.tc
    tplane, terr, tstat, tflag, tlast, ctr = M.tplane, M.terr, M.tstat, M.tflag, M.tlast, M.ctr
    k, _ = longest_side(M, t)
    s = tn[t, k]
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
        u = t if r == 0 else np.int64(s)
        i0, i1, i2 = tv[u, 0], tv[u, 1], tv[u, 2]
        x0, y0, x1, y1, x2, y2 = vx[i0], vy[i0], vx[i1], vy[i1], vx[i2], vy[i2]
        _, err = fit_range(px, py, pz, ts[u], tc[u], x0, y0, x1, y1, x2, y2, tplane[u], tstat[u])
        terr[u] = err
        tlast[u] = np.inf
        tflag[u] = (tflag[u] & (QUEUED | FILTERED)) | DIRTY
        push(M, u)
    return MADE
