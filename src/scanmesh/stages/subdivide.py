"""Stage 2 (paper 3.6-3.8): pop triangles and give each the paper's split.

``choose_split`` picks categories 1-4 by which vertices and side
midpoints have points near them; category 5 splits the longest side
when the triangle's plane misses the precision."""

import cython
import numpy as np

if cython.compiled:
    from cython.cimports.libc.math import hypot
    from cython.cimports.scanmesh.core.layout import (
        ALL_FLAGS,
        C_CAT,
        C_NT,
        C_NV,
        C_QLEN,
        C_REFUSED,
        CAPPED,
        DONE,
        FILTERED,
        FORCED,
        MADE,
        NEED_SPACE,
        PAUSED,
        ROOM_TRIANGLES,
        ROOM_VERTICES,
        ST_FAR_S,
        ST_NEAR_M,
        ST_NEAR_S,
        STUCK,
    )
    from cython.cimports.scanmesh.core.predicates import orient
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.moves.base import Scratch, pop, push
    from cython.cimports.scanmesh.stages.moves.flip import unsliver
    from cython.cimports.scanmesh.stages.moves.split import cut_corner, split_longest, split_midpoint
else:
    from math import hypot

    from ..core.layout import (
        ALL_FLAGS,
        C_CAT,
        C_NT,
        C_NV,
        C_QLEN,
        C_REFUSED,
        CAPPED,
        DONE,
        FILTERED,
        FORCED,
        MADE,
        NEED_SPACE,
        PAUSED,
        ROOM_TRIANGLES,
        ROOM_VERTICES,
        ST_FAR_S,
        ST_NEAR_M,
        ST_NEAR_S,
        STUCK,
    )
    from ..core.predicates import orient
    from ..core.views import MeshArrays, Params
    from .moves.base import Scratch, pop, push
    from .moves.flip import unsliver
    from .moves.split import cut_corner, split_longest, split_midpoint


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def choose_split(M: MeshArrays, prm: Params, t: cython.Py_ssize_t) -> tuple[cython.int, cython.int, float]:
    """Which of categories 1-4 applies to t (paper 3.7-3.8), as (category, vertex or side, distance).

    Returns category 0 when none applies.  Side k runs v[k] -> v[k+1]; the
    distance is where C1/C2 go from the vertex (categories 1, 2, 4).  No
    threshold is taken below ``min_close`` (a few point spacings): a gap
    smaller than that is sampling, not an empty region.
    """
    area_min: float = prm.area_min
    percent: float = prm.percent
    min_close: float = prm.min_close
    x0, y0 = M.vx[M.tv[t, 0]], M.vy[M.tv[t, 0]]
    x1, y1 = M.vx[M.tv[t, 1]], M.vy[M.tv[t, 1]]
    x2, y2 = M.vx[M.tv[t, 2]], M.vy[M.tv[t, 2]]
    area = 0.5 * orient(x0, y0, x1, y1, x2, y2)
    if area < area_min:
        return 0, -1, 0.0
    side = cython.declare(cython.double[3])
    side[0] = hypot(x1 - x0, y1 - y0)
    side[1] = hypot(x2 - x1, y2 - y1)
    side[2] = hypot(x0 - x2, y0 - y2)
    nclose: cython.int = 0
    last_close: cython.int = -1
    last_far: cython.int = -1
    k: cython.int
    for k in range(3):
        # eq. 3 and 5: vertex k touches sides k and k-1
        thr = max(percent * max(side[k], side[(k + 2) % 3]), min_close)
        if M.tstat[t, ST_NEAR_S + k] <= thr:
            nclose += 1
            last_close = k
        else:
            last_far = k
    if nclose == 1:
        # category 1: points cluster at vertex k; cut at R / cos(half angle)
        k = last_close
        xs, ys = M.vx[M.tv[t, k]], M.vy[M.tv[t, k]]
        xb, yb = M.vx[M.tv[t, (k + 1) % 3]], M.vy[M.tv[t, (k + 1) % 3]]
        xc, yc = M.vx[M.tv[t, (k + 2) % 3]], M.vy[M.tv[t, (k + 2) % 3]]
        lb = hypot(xb - xs, yb - ys)
        lc = hypot(xc - xs, yc - ys)
        ux = (xb - xs) / lb + (xc - xs) / lc
        uy = (yb - ys) / lb + (yc - ys) / lc
        cos_half = ((xb - xs) / lb * ux + (yb - ys) / lb * uy) / hypot(ux, uy)
        return 1, k, M.tstat[t, ST_FAR_S + k] / cos_half
    if nclose == 2:
        # category 2: points are far from vertex k only
        return 2, last_far, M.tstat[t, ST_NEAR_S + last_far]
    if nclose == 0:
        # category 4: category 2 at the vertex whose nearest point is farthest
        k = 0
        for j in range(1, 3):
            if M.tstat[t, ST_NEAR_S + j] > M.tstat[t, ST_NEAR_S + k]:
                k = j
        return 4, k, M.tstat[t, ST_NEAR_S + k]
    # category 3: all vertices close; the midpoint farthest beyond its threshold (eq. 4 and 6)
    best: cython.int = -1
    worst: float = 1.0
    for k in range(3):
        thr = max(percent * side[k], min_close)
        r = M.tstat[t, ST_NEAR_M + k] / thr if thr > 0.0 else 0.0
        if r > worst:
            worst = r
            best = k
    if best >= 0:
        return 3, best, 0.0
    return 0, -1, 0.0


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def run_queue(M: MeshArrays, S: Scratch, prm: Params, max_splits: cython.Py_ssize_t) -> cython.int:
    """Stage 2: pop triangles and split them until the queue is empty.

    Returns DONE, NEED_SPACE (the caller grows the arrays and calls again),
    PAUSED (after max_splits, so the caller can show progress) or CAPPED (the
    triangle cap was reached; the caller reports it).
    """
    vx, tv, tc, terr, tflag, ctr = M.vx, M.tv, M.tc, M.terr, M.tflag, M.ctr
    done: cython.Py_ssize_t = 0
    ok: cython.bint
    cat: cython.int
    while ctr[C_QLEN] > 0:
        # one pop may split a whole propagation path, then t itself
        if ctr[C_NT] + ROOM_TRIANGLES > tv.shape[0] or ctr[C_NV] + ROOM_VERTICES > vx.shape[0]:
            return NEED_SPACE
        if ctr[C_NT] + ROOM_TRIANGLES > prm.tcap_limit:
            return CAPPED
        if done >= max_splits:
            return PAUSED
        t = pop(M)
        forced: cython.bint = (tflag[t] & FORCED) != 0
        tflag[t] &= ALL_FLAGS ^ FORCED
        if (tflag[t] & FILTERED) or tc[t] == 0:
            continue
        ok = False
        cat, k, dist = choose_split(M, prm, t)
        if cat == 3:
            ok = split_midpoint(M, S, prm, t, k)
        elif cat != 0:
            ok = cut_corner(M, S, prm, t, k, dist)
        if not ok and (terr[t] > prm.precision or forced):
            cat = 5
            ok = split_longest(M, S, prm, t)
            if not ok and prm.lepp > 0.0:  # ours: a sliver no split enters flips its longest side
                ok = unsliver(M, prm, t) == MADE
            if not ok:
                tflag[t] |= STUCK
                ctr[C_REFUSED] += 1
        if ok:
            ctr[C_CAT + cat - 1] += 1
            done += 1
    return DONE


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def push_many(M: MeshArrays, idx: cython.longlong[::1]) -> cython.void:
    j: cython.Py_ssize_t
    for j in range(idx.shape[0]):
        push(M, idx[j])


def run_stage2(mesh, S, prm, progress, round_no):
    """Run the subdivision queue to its end, growing arrays and reporting progress."""
    while True:
        code = run_queue(mesh.arrays(), S, prm, 20000)
        if code == NEED_SPACE:
            mesh.ensure(mesh.nv + ROOM_VERTICES + 1024, mesh.nt + ROOM_TRIANGLES + 1024)
        elif code == PAUSED:
            if progress:
                progress("subdivide", triangles=mesh.nt, round=round_no, queue=int(mesh.ctr[C_QLEN]))
        else:
            return code


def push_all(mesh, idx):
    push_many(mesh.arrays(), np.ascontiguousarray(idx, np.int64))
