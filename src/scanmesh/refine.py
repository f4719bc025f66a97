"""Stage: refine. Adaptive subdivision (paper 3.6-3.10, stages 2 and 3) and pinned points.

Stage 2 (``run_queue``) pops triangles and gives each the paper's split
(``choose_split``: categories 1-4 by which vertices and side midpoints have
points near them, category 5 at the longest side when its plane misses the
precision).  Stage 3 (``refine``) unifies the vertex heights, and sends the
triangles whose mesh error is still above the precision back:

- to a category-5 split while splitting pays (the triangle holds enough
  points and its last split lowered its error: ``wants_split``);
- otherwise, our guarantee: its worst point is pinned as a vertex at the
  point's own z (``pin_worst``), unless ``condition.name_points`` finds it is
  a point no height field can hold (a wall, a gross outlier), which is then
  taken out of the mesh's points and named.

Each pin satisfies one point for good and a triangle may hold 0, 1 or 2
points, so refinement ends on any height field with every covered point
within the precision.  ``--method paper`` turns pins off and keeps the
paper's termination (children must hold 3 points off a line).
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from . import condition
from .fit import Heights, extend_heights, facet_plane, unify
from .layout import (
    ALL_FLAGS,
    C_CAT,
    C_NT,
    C_NV,
    C_PINS,
    C_QLEN,
    C_REFUSED,
    CAPPED,
    DIRTY,
    DONE,
    FILTERED,
    FORCED,
    MADE,
    NEED_POINTS,
    NEED_SPACE,
    PAUSED,
    REFUSED,
    ST_FAR_S,
    ST_NEAR_M,
    ST_NEAR_S,
    STUCK,
)
from .moves import (
    ROOM_TRIANGLES,
    ROOM_VERTICES,
    cut_corner,
    insert_cavity,
    insert_point,
    orient,
    pop,
    push,
    scratch,
    split_longest,
    split_midpoint,
    swap_points,
    unsliver,
)
from .tolerances import (
    FLOAT32_HALF_ULP,
    LOCAL_MAX_FRACTION,
    LOCAL_RINGS,
    NAME_NEIGHBOURS,
    NUMBA_OPTS,
    PIN_SNAP_FLOORS,
    POINT_ROOM_MIN,
    SPLIT_GAIN,
    SPLIT_MIN_POINTS,
    WORST_FIRST,
    WORST_FIRST_ROUNDS,
)


@njit(**NUMBA_OPTS)
def choose_split(t, vx, vy, tv, tstat, area_min, percent, min_close):
    """Which of categories 1-4 applies to t (paper 3.7-3.8), as (category, vertex or side, distance).

    Returns category 0 when none applies.  Side k runs v[k] -> v[k+1]; the
    distance is where C1/C2 go from the vertex (categories 1, 2, 4).  No
    threshold is taken below ``min_close`` (a few point spacings): a gap
    smaller than that is sampling, not an empty region.
    """
    x0, y0 = vx[tv[t, 0]], vy[tv[t, 0]]
    x1, y1 = vx[tv[t, 1]], vy[tv[t, 1]]
    x2, y2 = vx[tv[t, 2]], vy[tv[t, 2]]
    area = 0.5 * orient(x0, y0, x1, y1, x2, y2)
    if area < area_min:
        return 0, -1, 0.0
    side = np.empty(3)
    side[0] = np.hypot(x1 - x0, y1 - y0)
    side[1] = np.hypot(x2 - x1, y2 - y1)
    side[2] = np.hypot(x0 - x2, y0 - y2)
    nclose = 0
    last_close = -1
    last_far = -1
    for k in range(3):
        # eq. 3 and 5: vertex k touches sides k and k-1
        thr = max(percent * max(side[k], side[(k + 2) % 3]), min_close)
        if tstat[t, ST_NEAR_S + k] <= thr:
            nclose += 1
            last_close = k
        else:
            last_far = k
    if nclose == 1:
        # category 1: points cluster at vertex k; cut at R / cos(half angle)
        k = last_close
        xs, ys = vx[tv[t, k]], vy[tv[t, k]]
        xb, yb = vx[tv[t, (k + 1) % 3]], vy[tv[t, (k + 1) % 3]]
        xc, yc = vx[tv[t, (k + 2) % 3]], vy[tv[t, (k + 2) % 3]]
        lb = np.hypot(xb - xs, yb - ys)
        lc = np.hypot(xc - xs, yc - ys)
        ux = (xb - xs) / lb + (xc - xs) / lc
        uy = (yb - ys) / lb + (yc - ys) / lc
        cos_half = ((xb - xs) / lb * ux + (yb - ys) / lb * uy) / np.hypot(ux, uy)
        return 1, k, tstat[t, ST_FAR_S + k] / cos_half
    if nclose == 2:
        # category 2: points are far from vertex k only
        return 2, last_far, tstat[t, ST_NEAR_S + last_far]
    if nclose == 0:
        # category 4: category 2 at the vertex whose nearest point is farthest
        k = 0
        for j in range(1, 3):
            if tstat[t, ST_NEAR_S + j] > tstat[t, ST_NEAR_S + k]:
                k = j
        return 4, k, tstat[t, ST_NEAR_S + k]
    # category 3: all vertices close; the midpoint farthest beyond its threshold (eq. 4 and 6)
    best = -1
    worst = 1.0
    for k in range(3):
        thr = max(percent * side[k], min_close)
        r = tstat[t, ST_NEAR_M + k] / thr if thr > 0.0 else 0.0
        if r > worst:
            worst = r
            best = k
    if best >= 0:
        return 3, best, 0.0
    return 0, -1, 0.0


@njit(**NUMBA_OPTS)
def run_queue(M, S, prm, max_splits):
    """Stage 2: pop triangles and split them until the queue is empty.

    Returns DONE, NEED_SPACE (the caller grows the arrays and calls again),
    PAUSED (after max_splits, so the caller can show progress) or CAPPED (the
    triangle cap was reached; the caller reports it).
    """
    vx, vy, tv, tc, terr, tstat, tflag, queue, ctr = M[3], M[4], M[6], M[9], M[11], M[12], M[13], M[15], M[16]
    done = 0
    while ctr[C_QLEN] > 0:
        # one pop may split a whole propagation path, then t itself
        if ctr[C_NT] + ROOM_TRIANGLES > tv.shape[0] or ctr[C_NV] + ROOM_VERTICES > vx.shape[0]:
            return NEED_SPACE
        if ctr[C_NT] + ROOM_TRIANGLES > prm.tcap_limit:
            return CAPPED
        if done >= max_splits:
            return PAUSED
        t = pop(tflag, queue, ctr)
        forced = (tflag[t] & FORCED) != 0
        tflag[t] &= ALL_FLAGS ^ FORCED
        if (tflag[t] & FILTERED) or tc[t] == 0:
            continue
        ok = False
        cat, k, dist = choose_split(t, vx, vy, tv, tstat, prm.area_min, prm.percent, prm.min_close)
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


@njit(**NUMBA_OPTS)
def push_many(idx, tflag, queue, ctr):
    for t in idx:
        push(t, tflag, queue, ctr)


@njit(**NUMBA_OPTS)
def worst_point(M, vz, t):
    """(index, |error|) of the point of t farthest from the mesh; (-1, 0) when t is empty."""
    px, py, pz, vx, vy, tv, ts, tc = M[0], M[1], M[2], M[3], M[4], M[6], M[8], M[9]
    i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
    a, b, c = facet_plane(vx[i0], vy[i0], vz[i0], vx[i1], vy[i1], vz[i1], vx[i2], vy[i2], vz[i2])
    best = -1
    worst = 0.0
    for i in range(ts[t], ts[t] + tc[t]):
        e = abs(pz[i] - (a * px[i] + b * py[i] + c))
        if e > worst:
            worst = e
            best = i
    return best, worst


@njit(**NUMBA_OPTS)
def worst_points(M, vz, tris):
    """worst_point of each triangle of ``tris``."""
    idx = np.empty(tris.shape[0], np.int64)
    err = np.empty(tris.shape[0])
    for j in range(tris.shape[0]):
        idx[j], err[j] = worst_point(M, vz, tris[j])
    return idx, err


@njit(**NUMBA_OPTS)
def take_out(M, tris, idx):
    """Take point idx[j] out of triangle tris[j]'s range (it moves to a slot no triangle owns)."""
    px, py, pz, ts, tc = M[0], M[1], M[2], M[8], M[9]
    for j in range(tris.shape[0]):
        t = tris[j]
        last = ts[t] + tc[t] - 1
        swap_points(px, py, pz, idx[j], last)
        tc[t] -= 1
        M[13][t] |= DIRTY


@njit(**NUMBA_OPTS)
def pin_worst(M, S, prm, tris, vz, cand, cand_xyz, cand_z, first, in_cav):
    """Pin the worst point of each triangle of ``tris`` still above the precision.

    ``vz`` holds the current heights and room for the new vertices; a pinned
    vertex's height is written into it, so later triangles of the same pass
    see the mesh as it now is.  The worst point must still be the candidate
    ``cand[j]`` (slot) at ``cand_xyz[j]``: it is pinned at ``cand_z[j]`` (the
    middle of the points at its XY); else t is left for the next round.
    Where the pin would make a sliver, t gets a category-5 split instead and
    the next round pins again; when that is refused too, t is
    marked STUCK.  Starts at ``tris[first]``; returns (moves made, where it
    stopped): j short of the end when the arrays need to grow, -1 - j when
    the point arrays need room for a cavity.
    """
    vx, vpin, tv, tc, tflag, ctr = M[3], M[5], M[6], M[9], M[13], M[16]
    made = 0
    for j in range(first, tris.shape[0]):
        if ctr[C_NT] + ROOM_TRIANGLES > tv.shape[0] or ctr[C_NV] + ROOM_VERTICES > vx.shape[0]:
            return made, j  # the caller grows the arrays and resumes at j
        t = tris[j]
        if (tflag[t] & FILTERED) or tc[t] == 0:
            continue
        i, e = worst_point(M, vz, t)
        if e <= prm.precision:
            continue
        # an earlier move of this pass may have reordered t's points: the same slot, the same point?
        c = cand[j]
        same = i == c and M[0][i] == cand_xyz[j, 0] and M[1][i] == cand_xyz[j, 1] and M[2][i] == cand_xyz[j, 2]
        if not same:
            continue  # t changed under this pass: the next round names or pins its worst point afresh
        z = cand_z[j]
        made_cavity = REFUSED
        if prm.lepp > 0.0:  # ours: Delaunay insertion first
            made_cavity = insert_cavity(M, prm, t, M[0][i], M[1][i], z, in_cav)
            if made_cavity == NEED_POINTS:
                return made, -1 - j  # the caller makes room in the point arrays and resumes at j
        if made_cavity == MADE or insert_point(M, S, prm, t, M[0][i], M[1][i], z):
            for k in range(3):
                v = tv[t, k]
                if not np.isnan(vpin[v]):
                    vz[v] = vpin[v]
            made += 1
            ctr[C_PINS] += 1
        elif split_longest(M, S, prm, t):
            # the pin would make a sliver here: change the geometry, the next round pins again
            ctr[C_CAT + 4] += 1
            made += 1
        else:
            flipped = unsliver(M, prm, t)  # t is a sliver no move enters: its longest side flips
            if flipped == NEED_POINTS:
                return made, -1 - j
            if flipped == MADE:
                made += 1
            else:
                tflag[t] |= STUCK
    return made, tris.shape[0]


class Named(NamedTuple):
    """Points taken out of the mesh because no height field can hold them (centred coordinates)."""

    xyz: np.ndarray  # (K, 3)
    kind: np.ndarray  # (K,) condition.NON_HEIGHT_FIELD or condition.OUTLIER


class Refinement(NamedTuple):
    heights: Heights  # the final unification
    capped: bool  # the triangle cap stopped refinement
    rounds: list  # one dict per stage-3 round: triangles, error, rule
    named: Named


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
    push_many(np.asarray(idx, np.int64), mesh.tflag, mesh.queue, mesh.ctr)


def wants_split(mesh, tris, err_t, prm):
    """Which of the triangles ``tris`` above the precision get a category-5 split (the rest a pin).

    A split pays while the triangle holds enough points to shape its
    children and its last forced split lowered its error by SPLIT_GAIN.
    """
    v = mesh.tv[tris]
    area = 0.5 * orient(
        mesh.vx[v[:, 0]], mesh.vy[v[:, 0]], mesh.vx[v[:, 1]], mesh.vy[v[:, 1]], mesh.vx[v[:, 2]], mesh.vy[v[:, 2]]
    )
    return (
        (mesh.tc[tris] >= SPLIT_MIN_POINTS)
        & (err_t[tris] <= SPLIT_GAIN * mesh.tlast[tris])
        & (area >= 8.0 * prm.area_floor)
    )


@njit(**NUMBA_OPTS)
def _sharing(tv, tflag, nt, nv, tris):
    near = np.zeros(nv, np.bool_)
    for t in tris:
        for k in range(3):
            near[tv[t, k]] = True
    mark = np.zeros(nt, np.bool_)
    for t in range(nt):
        if not (tflag[t] & FILTERED) and (near[tv[t, 0]] or near[tv[t, 1]] or near[tv[t, 2]]):
            mark[t] = True
    return np.flatnonzero(mark)


def local_triangles(mesh, tris):
    """The live triangles sharing a vertex with ``tris``."""
    return _sharing(mesh.tv, mesh.tflag, mesh.nt, mesh.nv, np.asarray(tris, np.int64))


def points_of(mesh, near):
    """Indices of the points of the triangles ``near``."""
    counts = mesh.tc[near]
    starts = np.repeat(mesh.ts[near] - np.cumsum(counts) + counts, counts)
    return starts + np.arange(int(counts.sum()))


def pin_or_name(mesh, S, prm, tris, vz, named, r_same_xy, relief):
    """Pin the worst point of each triangle of ``tris``, or name it when no height field holds it."""
    M = mesh.arrays()
    idx, _ = worst_points(M, vz, tris)
    has = idx >= 0
    tris, idx = tris[has], idx[has]
    around = local_triangles(mesh, tris)
    near = points_of(mesh, around)
    cand = np.column_stack([mesh.px[idx], mesh.py[idx], mesh.pz[idx]])
    local = np.column_stack([mesh.px[near], mesh.py[near], mesh.pz[near]])
    # the pinned vertices around stand for the points they were pinned at (indices -1 - v: no point's)
    pv = np.unique(mesh.tv[around].ravel())
    pv = pv[~np.isnan(mesh.vpin[pv])]
    local = np.vstack([local, np.column_stack([mesh.vx[pv], mesh.vy[pv], mesh.vpin[pv]])])
    near = np.concatenate([near, -1 - pv])
    r_pin = PIN_SNAP_FLOORS * np.sqrt(prm.area_floor)  # insert_point's own resolution
    # float32 resolves a written coordinate to its own magnitude: a stray point far away coarsens only itself
    written = np.maximum(np.abs(cand[:, 0] + prm.xshift), np.abs(cand[:, 1] + prm.yshift))
    r_same = np.maximum(r_same_xy, 4 * FLOAT32_HALF_ULP * written)[:, None]
    kind, pin_z = condition.name_points(cand, idx, local, near, prm.precision, r_same, r_pin, NAME_NEIGHBOURS, relief)
    out = kind != condition.KEPT
    if out.any():
        named.append((cand[out], kind[out]))
        take_out(M, tris[out], idx[out])
    keep = ~out
    tris, idx, cand, pin_z = tris[keep].astype(np.int64), idx[keep], cand[keep], pin_z[keep]
    made, j = 0, 0
    while j < len(tris):
        mesh.ensure(mesh.nv + 2 * len(tris) + ROOM_VERTICES + 1024, mesh.nt + 3 * len(tris) + ROOM_TRIANGLES + 1024)
        room = np.zeros(len(mesh.vx))
        room[: len(vz)] = vz
        in_cav = np.zeros(len(mesh.tv), np.bool_)
        done, j = pin_worst(mesh.arrays(), S, prm, tris, room, idx, cand, pin_z, j, in_cav)
        made, vz = made + done, room
        if j < 0:
            j = -1 - j
            mesh.ensure_points(POINT_ROOM_MIN)  # compacts in place while the room allows
    return made + int(out.sum())


@njit(**NUMBA_OPTS)
def grow_free(tv, tflag, nt, nv, rings):
    """Vertices within ``rings`` rings of the DIRTY triangles (clearing the bit), and the live triangles
    touching one; returns (free mask, touching triangles, number of DIRTY triangles)."""
    free = np.zeros(nv, np.bool_)
    ndirty = 0
    for t in range(nt):
        if tflag[t] & DIRTY:
            tflag[t] &= ALL_FLAGS ^ DIRTY
            if not (tflag[t] & FILTERED):
                ndirty += 1
                for k in range(3):
                    free[tv[t, k]] = True
    mark = np.zeros(nt, np.bool_)
    for r in range(rings + 1):
        for t in range(nt):
            if mark[t] or (tflag[t] & FILTERED):
                continue
            if free[tv[t, 0]] or free[tv[t, 1]] or free[tv[t, 2]]:
                mark[t] = True
        if r < rings:
            for t in range(nt):
                if mark[t]:
                    for k in range(3):
                        free[tv[t, k]] = True
    return free, np.flatnonzero(mark), ndirty


def reunify(mesh, zshift, method, h):
    """The heights after a round: all over again, or (ours, few changes) only around what changed.

    The vertices within LOCAL_RINGS rings of the triangles the round made
    (DIRTY) are solved again, the others keep their heights, and only the
    triangles touching a solved vertex are measured again: the error is
    still exact, the heights are the least-squares ones of that region.
    """
    nt = mesh.nt
    free, touch, ndirty = grow_free(mesh.tv, mesh.tflag, nt, mesh.nv, LOCAL_RINGS)
    guess = None if h is None else extend_heights(mesh, h.vz)
    if h is None or not method.pins or ndirty > LOCAL_MAX_FRACTION * nt:
        return unify(mesh, zshift, method.rules, method.max_leverage, guess)
    # the touching triangles' vertices outside the rings stay as they are
    return unify(mesh, zshift, guess=guess, local=(h, free, touch))


def refine(mesh, prm, method, zshift, r_same_xy, relief, progress=None):
    """Stages 2 and 3: subdivide, unify, and act on the triangles still above precision.

    Stops when the mesh error meets the precision, when nothing more can be
    done (every triangle above it is STUCK), when the triangle cap is
    reached, or after ``method.max_rounds`` rounds.
    """
    S = scratch()
    push_all(mesh, mesh.live())
    rounds, named = [], []
    round_no = 0
    h = None
    while True:
        capped = run_stage2(mesh, S, prm, progress, round_no) == CAPPED
        h = reunify(mesh, zshift, method, h)
        live = mesh.live()
        rounds.append(
            dict(round=round_no, triangles=int(len(live)), error=h.error, rule=h.rule, pins=int(mesh.ctr[C_PINS]))
        )
        if progress:
            progress("unify", triangles=len(live), round=round_no, error=h.error)
        if h.error <= prm.precision or capped or round_no >= method.max_rounds:
            break
        # greedy by rounds: act on the worst WORST_FIRST of the triangles above the precision
        # (after WORST_FIRST_ROUNDS rounds on all of them, so the round cap is never what stops)
        bad = live[(h.err_t[live] > prm.precision) & ((mesh.tflag[live] & STUCK) == 0)]
        if method.pins and round_no < WORST_FIRST_ROUNDS and len(bad) > 1:
            keep = max(1, int(np.ceil(WORST_FIRST * len(bad))))
            bad = bad[np.argsort(-h.err_t[bad], kind="stable")[:keep]]
        if len(bad) == 0:
            break
        split = wants_split(mesh, bad, h.err_t, prm) if method.pins else np.ones(len(bad), bool)
        forced = bad[split]
        mesh.tlast[forced] = h.err_t[forced]
        mesh.tflag[forced] |= FORCED
        push_all(mesh, forced)
        if method.pins and not split.all():
            pin_or_name(mesh, S, prm, bad[~split], h.vz, named, r_same_xy, relief)
        round_no += 1
    if named:
        xyz = np.concatenate([n[0] for n in named])
        kind = np.concatenate([n[1] for n in named])
    else:
        xyz, kind = np.empty((0, 3)), np.empty(0, np.int8)
    return Refinement(h, capped, rounds, Named(xyz, kind))
